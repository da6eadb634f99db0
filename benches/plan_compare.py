"""One default plan (IQPSO, 30 x 100, default robot, joint scenario): optimizer time, and the
ratios to the paper's MATLAB figure (Table 5: 16.174 s) and to the same plan computed with the
numpy implementation of the tests (extrapolated from timed evaluations at the same accuracy).

Run: python benches/plan_compare.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import fbswarm as fb

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import reference as ref  # noqa: E402

PAPER_IQPSO_S = 16.174
NUMPY_STEPS = 171  # RK4 steps the numpy reference needs for 1e-10 rad (benches/rollout_compare.py)


def main() -> None:
    problem = fb.PlanningProblem("joint")
    times = []
    for seed in range(5):
        res = fb.plan(problem, seed=seed)
        times.append(res.result.elapsed)
    ours = float(np.median(times))
    evals = res.result.nfev
    print(f"fbswarm: {evals} evaluations, optimizer time median {ours:.3f} s over 5 seeds "
          f"(min {min(times):.3f}, max {max(times):.3f}); target <= 0.3 s")
    print(f"  ratio to the paper's MATLAB IQPSO run ({PAPER_IQPSO_S} s): {PAPER_IQPSO_S / ours:.0f}x")

    # The numpy reference: one fitness evaluation = one RK4 rollout at the same accuracy plus
    # the rate peaks of the trajectory; time a few and extrapolate to the whole run.
    d = problem.robot.to_dict()
    lo, hi = problem.bounds
    rng = np.random.default_rng(0)
    xs = rng.uniform(lo, hi, size=(8, problem.dim))
    t0 = time.perf_counter()
    for x in xs:
        traj = ref.trajectory_function(ref.joint_trajectory, d, problem.theta0, problem.thetaf,
                                       x.reshape(7, 1), problem.tf)
        ref.rollout_rk4(d, traj, problem.tf, NUMPY_STEPS)
        ref.joint_trajectory(d, problem.theta0, problem.thetaf, x.reshape(7, 1), problem.tf,
                             np.linspace(0, problem.tf, 97))
    per_eval = (time.perf_counter() - t0) / len(xs)
    numpy_run = per_eval * evals
    print(f"numpy reference: {per_eval * 1e3:.2f} ms per evaluation -> {numpy_run:.1f} s per run "
          f"(extrapolated, one core)")
    print(f"  ratio numpy / fbswarm: {numpy_run / ours:.0f}x")


if __name__ == "__main__":
    main()
