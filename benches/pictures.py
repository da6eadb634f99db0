"""The pictures of a plan, timed against a baseline measured in the same run: the 80-frame GIF
of ``run --animate``, the four PNGs of ``run`` and the HTML report.

    python benches/pictures.py [--baseline REV] [--repeat N] [--dir RUN_DIR]

The baseline is ``fbswarm/animate.py`` and ``fbswarm/plotting.py`` as they are at the git
revision REV (default: ``main``), loaded beside the installed package and run on the same
plan, alternating with the current code so that both see the same load. Each figure is the
least of N runs (default 4). The plan is the default scenario's (planned once), or the result
folder RUN_DIR. Prints one row per picture: the seconds of each, and current / baseline.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def baseline_module(rev: str, name: str):
    """``fbswarm/<name>.py`` at git revision ``rev`` as a module beside the installed package."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:python/fbswarm/{name}.py"],
                            check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp(prefix="fbswarm-baseline-")) / f"{name}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(f"fbswarm._baseline_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def least(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="main", help="git revision of the baseline (default main)")
    parser.add_argument("--repeat", type=int, default=4, help="runs of each, the least is kept (default 4)")
    parser.add_argument("--dir", help="a result folder written by run (default: plan the default scenario)")
    args = parser.parse_args()

    from fbswarm import animate, config, planning, plotting, report

    old_animate = baseline_module(args.baseline, "animate")
    old_plotting = baseline_module(args.baseline, "plotting")
    work = Path(tempfile.mkdtemp(prefix="fbswarm-pictures-"))
    res = planning.plan(config.default(), progress=False)
    folder = Path(args.dir) if args.dir else work / "run"
    if not args.dir:
        res.save(folder, plots=False)
    pngs = work / "png"
    pngs.mkdir()

    # Warm both up once (imports, font cache), then alternate.
    animate.animate(folder, work / "warm.gif", fps=2, duration=1)
    old_animate.animate(folder, work / "warm_old.gif", fps=2, duration=1)
    rows = []
    new_gif, old_gif, new_png, old_png = [], [], [], []
    for i in range(args.repeat):
        pairs = [(new_gif, lambda: animate.animate(folder, work / "new.gif")),
                 (old_gif, lambda: old_animate.animate(folder, work / "old.gif")),
                 (new_png, lambda: plotting.plan_figures(res, pngs)),
                 (old_png, lambda: old_plotting.plan_figures(res, pngs))]
        for times, fn in (pairs if i % 2 == 0 else pairs[::-1]):  # each goes first as often
            times.append(least(fn, 1))
    rows.append((f"animate, {animate.frame_count(20)} frames (GIF)", min(new_gif), min(old_gif)))
    rows.append(("the four PNGs of run", min(new_png), min(old_png)))
    html = work / "report.html"
    rows.append(("report.html", least(lambda: report.report(folder, html), args.repeat), None))

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"baseline {args.baseline}; least of {args.repeat} runs; load average {load:.1f} "
          f"on {os.cpu_count()} cores")
    print(f"{'picture':<34} {'now (s)':>9} {'baseline (s)':>13} {'now / baseline':>15}")
    for name, now, then in rows:
        ratio = f"{now / then:15.2f}" if then else f"{'(new)':>15}"
        print(f"{name:<34} {now:9.2f} {then if then else float('nan'):13.2f} {ratio}")
    print(f"sizes: plan.gif {os.path.getsize(work / 'new.gif') / 1e6:.2f} MB (baseline "
          f"{os.path.getsize(work / 'old.gif') / 1e6:.2f} MB), report.html {os.path.getsize(html) / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
