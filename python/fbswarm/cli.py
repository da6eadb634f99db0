"""Command line: ``python -m fbswarm <command>``.

User errors print one line and exit with code 2; ``--debug`` shows the traceback instead.
``run`` exits with code 3 when no feasible plan was found (the plan is still saved, marked
infeasible, with the duration its path needs). ``validate`` (and ``run --validate``) exits with
code 1 when fbswarm's rollout and the MuJoCo replay disagree. ``sweep`` exits with code 4 when
some items failed (the table is written; their rows hold the error). Ctrl-C: code 130, with
what was done saved. A closed stdout (``run | head``): code 141.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path
from typing import Iterator, NoReturn, TextIO


class UserError(Exception):
    """An error in what the user asked for: printed as one line, exit code 2."""


def _mujoco_or_exit() -> None:
    """A one-line user error, before any work, when MuJoCo is not installed."""
    from fbswarm.validate import _mujoco

    try:
        _mujoco()
    except ImportError as exc:
        raise UserError(str(exc)) from None


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit code 2), like every other user error."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {message} (--help for usage)\n")


def _plotly_or_exit() -> None:
    """A one-line user error, before any work, when plotly (the report's) is not installed."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        raise UserError('the report needs plotly: pip install "fbswarm[report]"') from None


#: Exit code of ``run`` when the plan is saved but a later step (the retimed motion, the PNGs,
#: the animation, the validation) could not be done: one line on stderr names what was not
#: written.
LATER_STEP_FAILED = 5


def _import_meanwhile(module: str) -> None:
    """Imports ``module`` on a background thread: the planner runs with the GIL released, so
    matplotlib's import (about half a second) overlaps the search instead of following it. An
    import error is left to the later import in the main thread, which raises it there."""
    import importlib
    import threading

    def load() -> None:
        with contextlib.suppress(Exception):
            importlib.import_module(module)

    threading.Thread(target=load, name=f"import {module}", daemon=True).start()


def _later_step_failed(what: str, exc: BaseException) -> None:
    """The one line of a step after the save that failed: what was not written, and why."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    print(f"error: {what} not written: {text}", file=sys.stderr)


class _Version(argparse.Action):
    """``--version``: the version on stdout, and an error when it cannot be written (a full
    device: one line, exit code 2; a closed pipe: exit code 141, as for any command)."""

    def __init__(self, option_strings: list[str], version: str, dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str = "show the version and exit") -> None:
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)
        self.version = version

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: object,
                 option_string: str | None = None) -> NoReturn:
        if sys.stdout is None:
            parser.exit(141)
        try:
            sys.stdout.write(self.version + "\n")
            sys.stdout.flush()
        except BrokenPipeError:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            parser.exit(141)
        except OSError as exc:
            # What could not be flushed goes: the flush at exit would fail again.
            with contextlib.suppress(OSError):
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
            parser.exit(2, f"error: cannot write the version to stdout: {exc.strerror or exc}\n")
        parser.exit(0)


def _cmd_run(args: argparse.Namespace) -> int:
    from fbswarm import config, output, planning
    from fbswarm.output import prepare_folder

    if args.validate:
        _mujoco_or_exit()
    cfg = config.load(args.config) if args.config else config.default()
    report = bool(args.report or cfg.report)
    if report:
        _plotly_or_exit()
    # The output place, with every name to be written there, is checked before the search, and
    # the plan saved before anything is printed: a bad --out or a closed pipe never costs a
    # finished plan. So is what the retiming needs of the robot (finite rate limits).
    fastest = bool(args.fastest or cfg.fastest)
    if fastest:
        planning.check_retimable(cfg)
    names = [*planning.PLAN_FILES, *(planning.PLOT_FILES if cfg.plots else ()),
             *([planning.FASTEST_CSV] if fastest else []),
             *(["plan.gif"] + (["plan_fastest.gif"] if fastest else []) if args.animate else []),
             *(["validate.json"] + (["validate_fastest.json"] if fastest else []) if args.validate else []),
             *(["report.html"] + (["report_fastest.html"] if fastest else []) if report else [])]
    out = prepare_folder(args.out or cfg.out_dir, names)
    if cfg.plots:
        _import_meanwhile("fbswarm.plotting")
    # From the moment the search ends, Ctrl-C is held until the plan is in place: the retiming
    # and the save's start (its summary) run before it is, and a Ctrl-C there must not lose it.
    hold = output.Hold()
    failed = False
    try:
        res = planning.plan(cfg, method=args.method, seed=args.seed, progress=not args.quiet,
                            refine=False if args.no_refine else None, local_iter=args.local_iter,
                            hold=hold)
        interrupted = res.result.get("reason") == "interrupted" or bool(hold.held)
        # The same path under its minimum-time law, saved beside the plan.
        fast = None
        if fastest and not interrupted:
            try:
                fast = res.retimed()
            except Exception as exc:
                if args.debug:
                    raise
                _later_step_failed(planning.FASTEST_CSV, exc)
                failed = True
        # A Ctrl-C during the save raises output.SaveInterrupted once the plan is in place (main
        # prints it: which files are missing), exit code 130.
        try:
            res.save(out, plots=cfg.plots, fastest=fast, hold=hold)
        except output.PartlySaved as exc:
            if args.debug:
                raise
            _later_step_failed(", ".join(exc.missing), exc.cause)
            failed = True
    finally:
        hold.deliver()
    print(res.text())
    if fast is not None:
        print(fast.text())
    print(f"wrote {out}/result.json, trajectory.csv" + (f", {planning.FASTEST_CSV}" if fast else "")
          + (" and PNGs" if cfg.plots and not failed else ""))
    if interrupted:
        print(f"interrupted: the best plan found so far is saved in {out}", file=sys.stderr)
        return 130
    disagree = False
    # The pictures of the plan (and of its retimed motion): the GIF, the report.
    pictures = []
    if args.animate:
        from fbswarm.animate import animate

        pictures.append((animate, "plan.gif", "plan_fastest.gif"))
    if report:
        from fbswarm.report import report as write_report

        pictures.append((write_report, "report.html", "report_fastest.html"))
    for write, name, fast_name in pictures:
        for plan, file in [(res, name)] + ([(fast, fast_name)] if fast is not None else []):
            try:
                print(f"wrote {write(plan, Path(out) / file)}")
            except Exception as exc:  # whatever fails after the save: one line, and the next step
                if args.debug:
                    raise
                _later_step_failed(file, exc)
                failed = True
    if args.validate:
        from fbswarm.validate import validate

        for plan, name in [(res, "validate.json")] + ([(fast, "validate_fastest.json")] if fast is not None else []):
            try:
                check = validate(plan, save=out)
            except Exception as exc:  # whatever fails after the save: one line, and the next step
                if args.debug:
                    raise
                _later_step_failed(name, exc)
                failed = True
                continue
            print(check.table())
            print(f"wrote {out}/{name}")
            disagree = disagree or not check.passed()
    if failed:
        return LATER_STEP_FAILED
    if disagree:
        return 1
    if not res.feasible:
        print(f"no feasible plan: the best path needs t_f >= {res.tf_min:.4g} s "
              f"(t_f = {res.problem.tf:g} s)", file=sys.stderr)
        return 3
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from fbswarm.animate import animate

    folder = Path(args.out_dir)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder")
    path = Path(args.out) if args.out else folder / ("plan_fastest.gif" if args.fastest else "plan.gif")
    print(f"wrote {animate(folder, path, fps=args.fps, duration=args.duration, straight=args.straight or None, fastest=args.fastest)}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from fbswarm.report import FASTEST_REPORT_FILE, REPORT_FILE, report

    folder = Path(args.out_dir)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder")
    _plotly_or_exit()
    path = Path(args.out) if args.out else folder / (FASTEST_REPORT_FILE if args.fastest else REPORT_FILE)
    print(f"wrote {report(folder, path, fastest=args.fastest, frames=args.frames, point=args.tf)}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from fbswarm.validate import validate

    folder = Path(args.out_dir)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder")
    _mujoco_or_exit()
    check = validate(folder, tol=args.tol, fastest=args.fastest)
    print(check.table())
    print(f"wrote {folder / ('validate_fastest.json' if args.fastest else 'validate.json')}")
    return 0 if check.passed() else 1


def _cmd_compare(args: argparse.Namespace) -> int:
    from fbswarm.experiments import cmd_compare

    return cmd_compare(args)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from fbswarm.experiments import cmd_reproduce

    return cmd_reproduce(args)


def _cmd_functions(args: argparse.Namespace) -> int:
    from fbswarm.function_experiment import main as functions_main

    return functions_main(args)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from fbswarm.sweep import load, sweep

    spec = load(args.sweep)
    if args.scheduler is None and args.workers != 0:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise UserError('sweeps on workers need dask: pip install "fbswarm[dask]" '
                            "(--workers 0 runs the items here, one after another)") from None
    res = sweep(spec, scheduler=args.scheduler, workers=args.workers, out=args.out,
                      batch=args.batch, progress=not args.quiet)
    from fbswarm.planning import count

    print(f"{count(len(res.table), 'item')}: {res.ran} run now, {res.skipped} done before; "
          f"{res.feasible} feasible, {res.failed} failed")
    print("wrote " + ", ".join(str(p) for p in res.files))
    if res.failed:
        print(f"{res.failed} of {count(len(res.table), 'item')} failed: "
              f"{'its row holds' if res.failed == 1 else 'their rows hold'} the error", file=sys.stderr)
        return 4
    return 0


def _cmd_front(args: argparse.Namespace) -> int:
    from fbswarm.front import front
    from fbswarm.planning import count

    if args.scheduler is None and args.workers != 0:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise UserError('the front runs on workers with dask: pip install "fbswarm[dask]" '
                            "(--workers 0 plans the points here, one after another)") from None
    res = front(args.config, tf=args.tf, points=args.points, objective=args.objective,
                workers=args.workers, scheduler=args.scheduler, out=args.out, progress=not args.quiet)
    print(f"{'t_f (s)':>8} {'feasible':>8} {'case':>8} {'peak (deg)':>11} {'final (deg)':>11} {'t_f,min (s)':>11} "
          f"{'retimed (s)':>11} {'path from':>10}")
    for r in res.rows:
        fmt = (lambda v, f: "-" if v is None else format(v, f))
        origin = "own" if r["path_from_tf_s"] is None else f"{r['path_from_tf_s']:g} s"
        print(f"{r['tf_s']:8.4g} {'yes' if r['feasible'] else 'NO':>8} {r['objective_case'] or '-':>8} "
              f"{fmt(r['peak_rotation_deg'], '11.4g')} "
              f"{fmt(r['final_rotation_deg'], '11.3g')} {fmt(r['tf_min_s'], '11.4g')} "
              f"{fmt(r['retimed_duration_s'], '11.4g')} {origin:>10}")
    print(f"path from: the duration whose plan the point's path came from by a warm start "
          f"({count(res.passes, 'pass', 'passes')}, {res.warm_s:.1f} s); own: its own search's")
    print("wrote " + ", ".join(str(p) for p in res.files))
    if res.failed:
        print(f"{res.failed} of {count(len(res.rows), 'point')} failed: "
              f"{'its row holds' if res.failed == 1 else 'their rows hold'} the error", file=sys.stderr)
        return 4
    return 0


def _tf_range(text: str) -> tuple[float, float]:
    parts = text.split("..")
    try:
        a, b = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A..B (seconds), got {text!r}") from None
    if not (0 < a <= b < float("inf")):
        raise argparse.ArgumentTypeError(f"needs 0 < A <= B, got {text!r}")
    return a, b


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="python -m fbswarm",
        description="Plan arm motions of a free-floating space robot that disturb its base least.",
    )
    debug_help = "show the traceback of an error instead of one line"
    parser.add_argument("--debug", action="store_true", help=debug_help)
    from fbswarm._core import __version__

    parser.add_argument("--version", action=_Version, version=f"fbswarm {__version__}")
    # --debug after the command too (``run x.toml --debug``): each command takes it, leaving
    # the value the top-level flag set when it is not given there.
    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=debug_help)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser(
        "run", parents=[common],
        help="plan one scenario (default: the default robot's cartesian scenario, IQPSO + SQP)",
        description="Plan one scenario and write result.json, trajectory.csv and PNGs. Exit code "
                    "3: no feasible plan was found.",
    )
    run.add_argument("config", nargs="?", help="planning config (.toml); the default scenario if omitted")
    run.add_argument("--method", choices=("pso", "qpso", "iqpso", "sapso", "local"),
                     help="swarm optimizer, or local for a multi-start local solve (overrides the config)")
    run.add_argument("--no-refine", action="store_true",
                     help="the pure swarm (the paper's method), no local refinement")
    run.add_argument("--seed", type=int, help="random seed (overrides the config)")
    run.add_argument("--local-iter", type=int, metavar="N",
                     help="SQP iterations of each full local solve (overrides the config)")
    run.add_argument("--out", help="output folder (overrides the config; default out/run)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--animate", action="store_true", help="also write OUT/plan.gif, an animation of the plan")
    run.add_argument("--report", action="store_true",
                     help="also write OUT/report.html, the plan in one offline HTML page (needs fbswarm[report])")
    run.add_argument("--validate", action="store_true",
                     help="also replay the plan in MuJoCo and compare (exit code 1 if they disagree; "
                          "needs fbswarm[verify])")
    run.add_argument("--fastest", action="store_true",
                     help="also retime the plan's path to its minimum-time law within the rate limits "
                          "(the same base motion, faster) and write OUT/trajectory_fastest.csv")
    run.set_defaults(func=_cmd_run)

    val = sub.add_parser(
        "validate", parents=[common],
        help="replay a plan saved by run in MuJoCo and compare it with fbswarm's rollout",
        description="Build the plan's robot in MuJoCo (free-floating base, zero gravity), replay "
                    "the joint motion with zero momentum and compare the base attitude and "
                    "position and the end-effector pose with the recorded rollout; writes "
                    "OUT_DIR/validate.json. Exit code 1: they disagree. Needs "
                    'pip install "fbswarm[verify]".',
    )
    val.add_argument("out_dir", metavar="OUT_DIR", help="a folder written by run (result.json, trajectory.csv)")
    val.add_argument("--tol", type=_positive, default=1e-8,
                     help="tolerance, rad (positions: times the robot's reach, m); default 1e-8")
    val.add_argument("--fastest", action="store_true",
                     help="check the retimed motion (trajectory_fastest.csv of run --fastest); "
                          "writes validate_fastest.json")
    val.set_defaults(func=_cmd_validate)

    ani = sub.add_parser(
        "animate", parents=[common],
        help="an animation (GIF, or MP4 with ffmpeg) of a plan saved by run",
        description="Draw a saved plan in the inertial frame: the base box turning and shifting, "
                    "the arm, the end-effector path, the target, and the base rotation against time.",
    )
    ani.add_argument("out_dir", metavar="OUT_DIR", help="a folder written by run (result.json, trajectory.csv)")
    ani.add_argument("--out", help="animation file, .gif or .mp4 (default OUT_DIR/plan.gif)")
    ani.add_argument("--fps", type=float, default=20, help="frames per second (default 20)")
    ani.add_argument("--duration", type=float, help="length in seconds (default 4)")
    ani.add_argument("--straight", action="store_true",
                     help="draw the straight path of the plan's problem beside the plan")
    ani.add_argument("--fastest", action="store_true",
                     help="draw the retimed motion (trajectory_fastest.csv of run --fastest; default "
                          "OUT_DIR/plan_fastest.gif)")
    ani.set_defaults(func=_cmd_animate)

    rpt = sub.add_parser(
        "report", parents=[common],
        help="one offline HTML page of a plan saved by run (or of a front): turn it in 3-D, scrub its time",
        description="Write OUT_DIR/report.html: the robot in the inertial frame in 3-D, the base rotation "
                    "and each joint's angle, rate and acceleration with its limits, one time slider for "
                    "all, the summary and the config. Every script is inside the file. For a folder "
                    'written by front, the front and one of its points. Needs pip install "fbswarm[report]".',
    )
    rpt.add_argument("out_dir", metavar="OUT_DIR",
                     help="a folder written by run (result.json, trajectory.csv) or by front (front.json)")
    rpt.add_argument("--out", help="the HTML file (default OUT_DIR/report.html)")
    rpt.add_argument("--fastest", action="store_true",
                     help="the retimed motion (trajectory_fastest.csv of run --fastest; default "
                          "OUT_DIR/report_fastest.html)")
    rpt.add_argument("--tf", type=_positive, metavar="T",
                     help="for a front: the point at t_f nearest T s (default: the shortest feasible one)")
    rpt.add_argument("--frames", type=int, default=80, help="steps of the time slider (default 80)")
    rpt.set_defaults(func=_cmd_report)

    cmp = sub.add_parser(
        "compare", parents=[common],
        help="swarm-only, hybrid and local multi-start on one scenario, several seeds each",
        description="Run PSO, QPSO, SAPSO and IQPSO alone, IQPSO + SQP (hybrid) and an SQP "
                    "multi-start on one scenario and tabulate time, quality and feasibility.",
    )
    cmp.add_argument("config", nargs="?", help="planning config (.toml); the default scenario if omitted")
    cmp.add_argument("--runs", type=int, default=10, help="seeds per method (default 10)")
    cmp.add_argument("--out", help="output folder (default: the config's output dir + _compare)")
    cmp.add_argument("--animate", action="store_true",
                     help="also write compare.gif: the straight path and the best plan side by side")
    cmp.set_defaults(func=_cmd_compare)

    rep = sub.add_parser(
        "reproduce", parents=[common],
        help="every experiment of the paper into one Markdown report",
        description="Tables 3, 4, 5, eq 36-39, Figures 2 and 5-12, and the well-posed problems.",
    )
    rep.add_argument("--out", default="out/reproduce", help="output folder (default out/reproduce)")
    rep.add_argument("--runs", type=int, default=10, help="planning seeds per method (default 10)")
    rep.add_argument("--runs-functions", type=int, default=50,
                     help="test-function runs per method (default 50, as the paper)")
    rep.set_defaults(func=_cmd_reproduce)

    fun = sub.add_parser("functions", parents=[common],
                         help="the paper's test-function experiment (Tables 3-4, Figure 2)")
    fun.add_argument("--runs", type=int, default=50, help="independent runs per method (default 50)")
    fun.add_argument("--dim", type=int, default=10, help="dimension D (default 10)")
    fun.add_argument("--popsize", type=int, default=30, help="population M (default 30)")
    fun.add_argument("--maxiter", type=int, default=100, help="iterations N (default 100)")
    fun.add_argument("--out", default="out/functions", help="output folder (default out/functions)")
    fun.set_defaults(func=_cmd_functions)
    frt = sub.add_parser(
        "front", parents=[common], help="the disturbance-duration front: plan a scenario over a range of t_f",
        description="Plans CONFIG (default: the default scenario) at POINTS durations over "
                    "A..B seconds, as run would at each, and writes front.csv, front.json "
                    "and front.png (peak and final base rotation against t_f).")
    frt.add_argument("config", nargs="?", help="planning config (.toml); the default scenario if omitted")
    frt.add_argument("--tf", type=_tf_range, default=(10.0, 60.0), metavar="A..B",
                     help="durations in s (default 10..60)")
    frt.add_argument("--points", type=int, default=11, help="number of durations (default 11)")
    frt.add_argument("--objective", choices=("final", "peak", "integral"),
                     help="the objective (overrides the config's)")
    frt.add_argument("--workers", type=int,
                     help="local Dask worker processes (default: one per core; 0: plan here)")
    frt.add_argument("--scheduler", help="address of a running Dask scheduler")
    frt.add_argument("--out", default="out/front", help="output folder (default out/front)")
    frt.add_argument("--quiet", action="store_true", help="no progress bar")
    frt.set_defaults(func=_cmd_front)

    swp = sub.add_parser(
        "sweep", parents=[common],
        help="plan every item of a sweep file (a base config and axes), locally or on a Dask cluster",
        description="Plan each item of SWEEP.toml as an independent task, write OUT/items/<key>.json "
                    "per item (a rerun skips the items done), OUT/sweep.csv (and sweep.parquet with "
                    "pyarrow) and summary PNGs. Ctrl-C keeps what is done (exit code 130). Exit code 4: "
                    "some items failed (their rows hold the error).",
    )
    swp.add_argument("sweep", help="sweep file (.toml)")
    swp.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    swp.add_argument("--workers", type=int,
                     help="local worker processes (default: the CPU count); 0 runs the items here")
    swp.add_argument("--out", help="output folder (overrides the sweep file; default out/sweep)")
    swp.add_argument("--batch", type=int, default=1, help="items per task (default 1)")
    swp.add_argument("--quiet", action="store_true", help="no progress bar")
    swp.set_defaults(func=_cmd_sweep)
    return parser


def _interrupt_once(signum: int, frame: object) -> None:
    """Ctrl-C in the command line: a KeyboardInterrupt the first time, which ends the command
    (saving what it has); later ones are ignored, so that the ending is not cut short."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


@contextlib.contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """fbswarm's warnings (``FbswarmWarning``: a URDF's light root link taken for the base,
    joints without rate limits) as one line each on stderr, ``warning: plan.toml: robot.base:
    ...``, when they arise (before a search that may take long); ``run``'s summary repeats
    them. Other warnings show as Python shows them."""
    import warnings

    from fbswarm.errors import FbswarmWarning

    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: TextIO | None = None, line: str | None = None) -> None:
            if issubclass(category, FbswarmWarning):
                print(f"warning: {message}", file=sys.stderr, flush=True)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        warnings.simplefilter("default", FbswarmWarning)
        yield


def main(argv: list[str] | None = None) -> int:
    import signal

    import fbswarm
    from fbswarm.output import SaveInterrupted

    # As the process's command line (fbswarm's start-up handler is in place): Ctrl-C from here
    # on is ``_interrupt_once``, and once interrupted the process ends ignoring further ones
    # (Python's finalisation would set the default action back, which kills with no word).
    # Called from Python: the caller's handler is left alone.
    as_command = signal.getsignal(signal.SIGINT) is getattr(fbswarm, "_interrupted_while_starting", None)
    try:
        if as_command:
            signal.signal(signal.SIGINT, _interrupt_once)
        code = _main(argv)
    except KeyboardInterrupt as exc:
        if as_command:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        print(str(exc) if isinstance(exc, SaveInterrupted) else "interrupted", file=sys.stderr)
        return 130
    if code == 130 and as_command:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return code


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        with _warnings_as_lines():
            code = int(args.func(args) or 0)
        if sys.stdout is None:
            # Started with stdout closed (``>&-``): what was to be saved is saved, and nothing
            # could be printed, as with a closed pipe.
            return 141
        sys.stdout.flush()  # a closed pipe shows here, not in the flush at exit
        return code
    except BrokenPipeError:
        # The reader of stdout went away (``run | head``); what was to be saved is saved.
        # (Before OSError, of which it is one.) Python's flush of stdout at exit would fail
        # again: stdout goes to /dev/null from here.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except (UserError, ValueError, OSError, OverflowError, RecursionError) as exc:
        # OverflowError: an integer argument too large for the core; RecursionError: an
        # input nested too deeply to read.
        if args.debug:
            raise
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"error: {text}", file=sys.stderr)
        return 2
