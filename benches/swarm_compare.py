"""The 50-run test-function experiment for one function: fbswarm against baselines measured in
the same run, with the same budget (M = 30 particles, 3030 evaluations per run, D = 10).

    python benches/swarm_compare.py [--function sphere] [--runs 50] [--repeat 3]

Baselines: pyswarms' GlobalBestPSO (w = 0.5, c1 = c2 = 2, the paper's PSO setting; 101
iterations, since pyswarms evaluates the initial swarm inside its first iteration, gives the
same 3030 evaluations) and the numpy QPSO of the tests (tests/swarm_numpy.py). Prints the
wall time of the runs (best of --repeat), the median final value (so a speed-up does not hide
a worse search) and the ratios, and checks the targets: <= 50 ms for 50 runs (the paper's
MATLAB: about 1.3 s, Table 4) and >= 20x faster than pyswarms.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

import fbswarm as fb

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import swarm_numpy  # noqa: E402

PAPER_TABLE4 = {"sphere": 1.26, "rastrigin": 1.30, "griewank": 1.31, "schwefel222": 1.51}  # mean of the 4 methods


def timed(fn, repeat: int) -> tuple[float, list[float]]:
    best, values = float("inf"), []
    for _ in range(repeat):
        t = time.perf_counter()
        values = fn()
        best = min(best, time.perf_counter() - t)
    return best, values


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--function", default="sphere", choices=[f.name for f in fb.functions.ALL])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--dim", type=int, default=10)
    ap.add_argument("--popsize", type=int, default=30)
    ap.add_argument("--maxiter", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3, help="repeat each measurement, keep the fastest")
    args = ap.parse_args()

    f = getattr(fb.functions, args.function)
    bounds = f.bounds(args.dim)
    lo, hi = (np.full(args.dim, v) for v in f.range)
    nfev = args.popsize * (args.maxiter + 1)
    seeds = range(args.runs)
    print(f"{args.function}, D = {args.dim}, M = {args.popsize}, N = {args.maxiter}: {args.runs} runs x {nfev} evaluations; "
          f"best of {args.repeat}")
    print(f"{'':28s} {'time (s)':>10s} {'per run (ms)':>13s} {'median final':>13s}")

    rows = {}

    def report(name: str, t: float, v: list[float]) -> None:
        rows[name] = t
        print(f"{name:28s} {t:10.4f} {1e3 * t / args.runs:13.3f} {np.median(v):13.3e}")

    for m in ("pso", "qpso", "iqpso", "sapso"):
        t, v = timed(lambda: [fb.minimize(f, bounds, method=m, popsize=args.popsize, maxiter=args.maxiter, seed=s).fun
                              for s in seeds], args.repeat)
        report(f"fbswarm {m}", t, v)

    for m in ("pso", "qpso", "iqpso", "sapso"):
        t, v = timed(lambda: [r.fun for r in fb.optimize.minimize_runs(f, bounds, seeds, method=m, popsize=args.popsize,
                                                                        maxiter=args.maxiter)], args.repeat)
        report(f"fbswarm {m} minimize_runs", t, v)

    ref = swarm_numpy.FUNCTIONS[args.function]
    t, v = timed(lambda: [swarm_numpy.qpso(ref, lo, hi, args.popsize, args.maxiter, seed=s)[0] for s in seeds],
                 args.repeat)
    report("numpy QPSO (tests)", t, v)

    try:
        import pyswarms as ps
    except ImportError as exc:  # pragma: no cover - depends on the machine
        print(f"pyswarms: not available ({exc}); skipping that baseline")
        ps = None
    if ps is not None:
        logging.getLogger("pyswarms").setLevel(logging.ERROR)
        logging.disable(logging.INFO)

        def run_pyswarms() -> list[float]:
            out = []
            for s in seeds:
                np.random.seed(s)
                opt = ps.single.GlobalBestPSO(n_particles=args.popsize, dimensions=args.dim,
                                              options={"c1": 2.0, "c2": 2.0, "w": 0.5}, bounds=(lo, hi))
                cost, _ = opt.optimize(ref, iters=args.maxiter + 1, verbose=False)
                out.append(cost)
            return out

        t, v = timed(run_pyswarms, args.repeat)
        report("pyswarms GlobalBestPSO", t, v)

    print()
    fq = rows["fbswarm qpso"]
    print(f"numpy QPSO / fbswarm qpso          {rows['numpy QPSO (tests)'] / fq:8.1f}x")
    if "pyswarms GlobalBestPSO" in rows:
        ratio = rows["pyswarms GlobalBestPSO"] / rows["fbswarm pso"]
        print(f"pyswarms PSO / fbswarm pso         {ratio:8.1f}x   (target >= 20x: {'met' if ratio >= 20 else 'NOT met'})")
    paper = PAPER_TABLE4[args.function] * args.runs / 50
    slowest = max(rows[k] for k in rows if k.startswith("fbswarm") and not k.endswith("minimize_runs"))
    print(f"paper MATLAB (Table 4) / fbswarm   {paper / slowest:8.1f}x   "
          f"(slowest fbswarm method vs the paper's ~{paper:.2f} s)")
    if args.runs == 50 and args.dim == 10 and args.popsize == 30 and args.maxiter == 100:
        for kind in ("one run after another", "minimize_runs"):
            keys = [k for k in rows if k.startswith("fbswarm") and (k.endswith("minimize_runs") == (kind == "minimize_runs"))]
            worst = max(keys, key=rows.get)
            ok = rows[worst] <= 0.050
            print(f"target 50 runs <= 50 ms ({kind}): slowest {worst} {1e3 * rows[worst]:.1f} ms: "
                  f"{'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
