"""Sweep throughput: the same 40-item sweep sequentially without Dask, then on a Dask
LocalCluster of 1 and of 2 single-threaded workers.

The sweep is ``optimizer.seed = "1..40"`` on ``examples/joint.toml`` (the full hybrid planner,
refine on). This process runs with ``RAYON_NUM_THREADS=1`` like the workers, so every item
plans on one core everywhere. Cluster start-up is not timed (a cluster is started, warmed up,
then the sweep is timed, its table included, plots excluded). Prints items/s per run, the
overhead per item of Dask with 1 worker over the sequential run, and the 1 -> 2 worker
speedup (aim: >= 1.8x on 2 cores).

Run: python benches/sweep_compare.py [--items 40] [--batch 1]
"""

from __future__ import annotations

import os

os.environ["RAYON_NUM_THREADS"] = "1"  # before the extension starts its thread pool

import argparse  # noqa: E402
import importlib  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import fbswarm as fb  # noqa: E402

sweeps = importlib.import_module("fbswarm.sweep")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def timed(spec: Any, out: Path, **kwargs: Any) -> float:
    t0 = time.perf_counter()
    res = fb.sweep(spec, out=out, progress=False, plots=False, **kwargs)
    elapsed = time.perf_counter() - t0
    assert res.ran == len(res.table) and res.failed == 0, "every item should run and succeed"
    return elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--items", type=int, default=40)
    ap.add_argument("--batch", type=int, default=1, help="items per Dask task")
    args = ap.parse_args()
    from distributed import Client

    spec = sweeps.from_dict({"base": str(EXAMPLES / "joint.toml"),
                             "axes": {"optimizer.seed": f"1..{args.items}"}})
    n = len(spec.items)
    times: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        times["sequential"] = timed(spec, Path(tmp) / "seq", workers=0)
        for w in (1, 2):
            cluster = sweeps.local_cluster(w)
            client = Client(cluster)
            try:
                client.wait_for_workers(w)
                client.run(importlib.import_module, "fbswarm.planning")  # warm the workers
                times[f"dask, {w} worker{'s' if w > 1 else ''}"] = timed(
                    spec, Path(tmp) / f"dask{w}", client=client, batch=args.batch)
            finally:
                client.close()
                cluster.close()
    print(f"{n}-item sweep (optimizer.seed = 1..{n} on examples/joint.toml), batch {args.batch}, "
          f"{os.cpu_count()} CPUs")
    print(f"{'run':<18} {'time (s)':>9} {'items/s':>8} {'s/item':>8}")
    for name, t in times.items():
        print(f"{name:<18} {t:9.2f} {n / t:8.2f} {t / n:8.3f}")
    t_seq, t1, t2 = times["sequential"], times["dask, 1 worker"], times["dask, 2 workers"]
    print(f"overhead per item, dask 1 worker over sequential: {(t1 - t_seq) / n * 1e3:.1f} ms")
    speedup = t1 / t2
    print(f"speedup 1 -> 2 workers: {speedup:.2f}x ({'meets' if speedup >= 1.8 else 'misses'} the 1.8x aim)")


if __name__ == "__main__":
    main()
