"""The whole-motion objectives on the default task, against the straight path in the same run.

For each objective (final, peak, integral) and number of shape terms K, plans the default
``cartesian`` task (t_f = 30 s) with the default hybrid planner for a few seeds and prints the
final and peak base rotation of each plan (recorded rollout), whether it is feasible (target
reached, rates kept, final rotation held), the peak between the rollout nodes and the time.
The straight path to the base-fixed final angles (which misses the target) is the baseline.

    python benches/objective_compare.py [--K 2 4 6] [--seeds 1 2 3] [--objectives final peak integral]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import fbswarm as fb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--K", type=int, nargs="+", default=[2, 4, 6])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--objectives", nargs="+", default=["final", "peak", "integral"])
    ap.add_argument("--method", default="iqpso", help="iqpso (hybrid) or local")
    args = ap.parse_args()

    base = fb.PlanningProblem("cartesian")
    roll = fb.rollout(base.robot, base.trajectory(base.straight()), steps=400)
    print(f"straight path: final {np.degrees(roll.attitude_change):.4g} deg, peak "
          f"{np.degrees(roll.peak_rotation):.4g} deg, misses the target by "
          f"{base.terms(base.straight())['ee_position_error_m']:.3f} m")
    print(f"{'objective':>9} {'K':>2} {'seed':>4} {'feasible':>8} {'final (deg)':>11} {'peak (deg)':>10} "
          f"{'between (deg)':>13} {'time (s)':>8}")
    for objective in args.objectives:
        for k in args.K:
            prob = fb.PlanningProblem("cartesian", shape_terms=k, objective=objective)
            peaks, times = [], []
            for seed in args.seeds:
                t0 = time.perf_counter()
                res = fb.plan(prob, method=args.method, seed=seed)
                dt = time.perf_counter() - t0
                peaks.append(np.degrees(res.peak_rotation) if res.feasible else np.inf)
                times.append(dt)
                print(f"{objective:>9} {k:>2} {seed:>4} {'yes' if res.feasible else 'NO':>8} "
                      f"{np.degrees(res.final_rotation):11.3g} {np.degrees(res.peak_rotation):10.4g} "
                      f"{np.degrees(res.between_nodes):13.2g} {dt:8.2f}")
            print(f"{objective:>9} {k:>2} best feasible peak {min(peaks):.4g} deg, median time "
                  f"{np.median(times):.2f} s")


if __name__ == "__main__":
    main()
