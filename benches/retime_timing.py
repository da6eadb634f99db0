"""Retiming the default plan: duration against t_f,min, time per fb.retime, and toppra's
duration on the same grid.

    python benches/retime_timing.py [RESULT_DIR]

RESULT_DIR is a folder written by ``python -m fbswarm run`` (its result.json rebuilds the
plan's path); without it the default scenario is planned first (tens of seconds).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import fbswarm as fb
from fbswarm.planning import PlanningProblem


def toppra_duration(path: fb.Trajectory, grid: int) -> float | None:
    """toppra's minimum time of the same path (exact derivatives) on the same grid."""
    try:
        import toppra as ta
        import toppra.algorithm
        import toppra.constraint
        from toppra.interpolator import AbstractGeometricPath
    except ImportError:
        return None

    class Path_(AbstractGeometricPath):
        def __call__(self, s, order=0):
            q, d1, d2 = path.evaluate(np.atleast_1d(np.asarray(s, dtype=float)) * path.tf)
            return [q, d1 * path.tf, d2 * path.tf ** 2][order]

        @property
        def dof(self):
            return path.n

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

    robot = fb.Robot.default()
    v, a = np.asarray(robot.max_velocity), np.asarray(robot.max_acceleration)
    ss = np.linspace(0.0, 1.0, grid)
    inst = ta.algorithm.TOPPRA([ta.constraint.JointVelocityConstraint(np.column_stack([-v, v])),
                                ta.constraint.JointAccelerationConstraint(np.column_stack([-a, a]))],
                               Path_(), gridpoints=ss)
    _, sd, _ = inst.compute_parameterization(0, 0)
    return float(np.sum(2 * np.diff(ss) / (sd[:-1] + sd[1:])))


def main() -> None:
    if len(sys.argv) > 1:
        res = json.loads((Path(sys.argv[1]) / "result.json").read_text())
        prob = PlanningProblem.from_config(res["config"])
        path = prob.trajectory(np.asarray(res["x"], dtype=float))
    else:
        path = fb.plan().trajectory
    print(f"{'grid':>6} {'duration (s)':>13} {'t_f,min (s)':>12} {'shorter':>8} {'median (ms)':>12} "
          f"{'best (ms)':>10} {'repairs':>8} {'excess':>8} {'toppra (s)':>11} {'rel':>9}")
    for grid in (100, 250, 1000, 4000):
        times = []
        for _ in range(30):
            t0 = time.perf_counter()
            rt = fb.retime(path, grid=grid)
            times.append(time.perf_counter() - t0)
        theirs = toppra_duration(path, grid)
        rel = "-" if theirs is None else f"{(rt.duration - theirs) / theirs:+.1e}"
        print(f"{grid:>6} {rt.duration:>13.4f} {rt.tf_min:>12.4f} {1 - rt.duration / rt.tf_min:>8.1%} "
              f"{np.median(times) * 1e3:>12.2f} {min(times) * 1e3:>10.2f} {rt.repairs:>8} "
              f"{rt.max_excess:>8.0e} {'-' if theirs is None else f'{theirs:.4f}':>11} {rel:>9}")


if __name__ == "__main__":
    main()
