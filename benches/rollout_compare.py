"""Rollout speed against the numpy implementation of the tests, at the same accuracy.

Default robot, `joint` scenario (c = 0, t_f = 10 s). For each implementation: the final base
attitude error against a converged reference for several step counts, and the time per
rollout; then both at the 1e-10 rad target, with their ratio. Run: python benches/rollout_compare.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import fbswarm as fb

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import reference as ref  # noqa: E402

TARGET = 1e-10


def best_time(fn, repeat=5, min_time=0.2):
    """Best mean time per call over `repeat` batches of at least `min_time` seconds."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_time:
            break
        n *= 2
    best = dt / n
    for _ in range(repeat - 1):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    robot = fb.Robot.default()
    d = robot.to_dict()
    traj = fb.JointTrajectory(robot, ref.DEFAULT_THETA0, ref.DEFAULT_THETAF, np.zeros((7, 1)), 10.0)
    np_traj = ref.default_joint_traj(d)
    q_ref = fb.rollout(robot, traj, steps=8192).base_quat[-1]
    q_np = ref.converged_rollout(d, np_traj, 10.0, start=1024)["quat"][-1]
    print(f"references agree to {2 * np.arcsin(ref.attitude_error(q_ref, q_np)):.2e} rad")

    def err(q):
        return 2 * np.arcsin(min(1.0, ref.attitude_error(q_ref, q)))

    rows = []
    print("\nwork-precision (final base attitude error, rad; time per rollout)")
    print(f"  {'implementation':<28}{'steps':>6}{'error':>12}{'time':>12}")
    for steps in (8, 16, 24, 32, 48, 64):
        e = err(fb.rollout(robot, traj, steps=steps).base_quat[-1])
        t = best_time(lambda: fb.rollout(robot, traj, steps=steps))
        rows.append(("fbswarm magnus6", steps, e, t))
    for steps in (16, 32, 64):
        e = err(fb.rollout(robot, traj, steps=steps * 8, method="rk4").base_quat[-1])
        t = best_time(lambda: fb.rollout(robot, traj, steps=steps * 8, method="rk4"))
        rows.append(("fbswarm rk4", steps * 8, e, t))
    for steps in (64, 128, 171, 256):
        e = err(ref.rollout_rk4(d, np_traj, 10.0, steps)["quat"][-1])
        t = best_time(lambda: ref.rollout_rk4(d, np_traj, 10.0, steps), repeat=3)
        rows.append(("numpy rk4 (tests/reference)", steps, e, t))
    for name, steps, e, t in rows:
        print(f"  {name:<28}{steps:>6}{e:>12.2e}{t * 1e6:>10.1f}µs")

    def at_target(name):
        ok = [r for r in rows if r[0] == name and r[2] <= TARGET]
        return min(ok, key=lambda r: r[3]) if ok else None

    fast, slow = at_target("fbswarm magnus6"), at_target("numpy rk4 (tests/reference)")
    print(f"\nat {TARGET:g} rad (Python call, full recording included):")
    print(f"  fbswarm magnus6, {fast[1]} steps: {fast[3] * 1e6:.1f} µs per rollout")
    print(f"  numpy rk4,      {slow[1]} steps: {slow[3] * 1e6:.1f} µs per rollout")
    print(f"  ratio: {slow[3] / fast[3]:.0f}x")


if __name__ == "__main__":
    main()
