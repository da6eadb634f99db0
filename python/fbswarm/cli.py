"""Command line: ``python -m fbswarm <command>``.

User errors print one line and exit with code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys


class UserError(Exception):
    """An error in what the user asked for: printed as one line, exit code 2."""


def _cmd_run(args: argparse.Namespace) -> int:
    from fbswarm.experiments import run_summary

    print(run_summary(args))
    return 0


def _cmd_functions(args: argparse.Namespace) -> int:
    from fbswarm.function_experiment import main as functions_main

    return functions_main(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m fbswarm",
        description="Plan arm motions of a free-floating space robot that disturb its base least.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="roll out the default robot's scenario and summarise it")
    run.add_argument("config", nargs="?", help="robot file (.json or .toml); default robot if omitted")
    run.add_argument("--steps", type=int, default=None, help="integration steps (default: the documented default)")
    run.set_defaults(func=_cmd_run)

    fun = sub.add_parser("functions", help="the paper's test-function experiment (Tables 3-4, Figure 2)")
    fun.add_argument("--runs", type=int, default=50, help="independent runs per method (default 50)")
    fun.add_argument("--dim", type=int, default=10, help="dimension D (default 10)")
    fun.add_argument("--popsize", type=int, default=30, help="population M (default 30)")
    fun.add_argument("--maxiter", type=int, default=100, help="iterations N (default 100)")
    fun.add_argument("--out", default="out/functions", help="output folder (default out/functions)")
    fun.set_defaults(func=_cmd_functions)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (UserError, ValueError, OSError) as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
