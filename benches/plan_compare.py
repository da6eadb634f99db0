"""Planning quality and speed: fbswarm's hybrid planner (IQPSO + SQP with exact derivatives)
against a multi-start SLSQP baseline measured in the same run, on the same problems.

The baseline is what a user would write with scipy: ``scipy.optimize.minimize(method="SLSQP")``
with finite-difference gradients over fbswarm's own trajectory and rollout used as a black
box, the rate limits on a grid of 401 times, and, for ``cartesian``, the end-effector pose at
t_f as an equality. Its rates hold on the grid only, so it counts as feasible when no peak
exceeds a limit by more than 1e-6 relative (ours: 1e-9 at the true peaks). Its objective is ours, ½‖δq_b‖² (scaled, so SLSQP's absolute tolerance
sees it), its starts those of ``method="local"`` (the straight path, then uniform draws).

Prints one row per scenario: base rotation, end-effector error, worst rate excess, feasibility
and time for the hybrid plan (seeds 1-3) and for the baseline's best start, the speed ratio,
and the targets of the planning-quality issue:
- default ``run`` (cartesian, 30 s, K = 2): target to 1e-6 m and 1e-6 rad, limits kept, base
  rotation <= 1e-4 deg, the whole ``fb.plan`` <= 0.5 s;
- ``examples/joint_slow.toml``: <= 1e-5 deg; tight ``joint`` at 10 s, K = 1: <= 17.250 deg;
- the hybrid turns the base no more than the baseline's best and is >= 10x faster.
Then the pure swarm's speed against the paper's MATLAB figure (Table 5).

Run: python benches/plan_compare.py [--starts 8] [--seeds 3]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import minimize as scipy_minimize

import fbswarm as fb

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER_IQPSO_S = 16.174  # Table 5, one MATLAB IQPSO planning run
SCALE = 1e2  # objective scale of the baseline, ½‖δq_b‖² · SCALE (best of 1, 1e2, 1e4, 1e8 tried)
#: The baseline keeps the rates on a grid only, so between grid times it may exceed a limit by
#: a little: it counts as feasible within this relative excess (and 1e-6 m, 1e-6 rad).
BASELINE_RATE_TOL = 1e-6


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def baseline(problem: fb.PlanningProblem, starts: list[list[float]], grid: int = 401) -> dict:
    """Multi-start SLSQP with finite differences over the black-box rollout."""
    robot, tf = problem.robot, problem.tf
    ts = np.linspace(0.0, tf, grid)
    vmax, amax = robot.max_velocity, robot.max_acceleration
    target = problem.target
    cache: dict[bytes, tuple] = {}

    def out(x: np.ndarray) -> tuple:
        key = np.asarray(x, dtype=float).tobytes()
        if key not in cache:
            traj = problem.trajectory(x)
            roll = fb.rollout(robot, traj, steps=problem.steps)
            _, dq, ddq = traj.evaluate(ts)
            rates = np.concatenate([1 - np.abs(dq / vmax).ravel(), 1 - np.abs(ddq / amax).ravel()])
            pose = np.zeros(0)
            if target is not None:
                qt, qe = target[1], roll.ee_quat[-1]
                qe = qe if qt @ qe >= 0 else -qe
                qinv = np.concatenate([[qt[0]], -qt[1:]])
                pose = np.concatenate([roll.ee_pos[-1] - target[0], _qmul(qinv, qe)[1:]])
            cache.clear()
            cache[key] = (roll.base_quat[-1][1:], pose, rates)
        return cache[key]

    cons = [{"type": "ineq", "fun": lambda x: out(x)[2]}]
    if target is not None:
        cons.append({"type": "eq", "fun": lambda x: out(x)[1]})
    lo, hi = problem.bounds
    best, t0 = None, time.perf_counter()
    for x0 in starts:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = scipy_minimize(lambda x: 0.5 * SCALE * float(out(x)[0] @ out(x)[0]), x0,
                               method="SLSQP", bounds=list(zip(lo, hi)), constraints=cons,
                               options={"maxiter": 300, "ftol": 1e-16})
        f = problem.feasibility(r.x)
        ok = (max(f["velocity"], f["acceleration"]) <= BASELINE_RATE_TOL and f["ee_position_m"] <= 1e-6
              and f["ee_attitude_rad"] <= 1e-6)
        att = problem.terms(r.x)["attitude_change_rad"]
        cand = (not ok, np.degrees(att), r.x, f)
        if best is None or cand[:2] < best[:2]:
            best = cand
    return {"time": time.perf_counter() - t0, "deg": best[1], "feasible": not best[0], "x": best[2],
            "feas": best[3]}


def describe(problem: fb.PlanningProblem, x: np.ndarray) -> str:
    f = problem.feasibility(x)
    t = problem.terms(x)
    return (f"{np.degrees(t['attitude_change_rad']):.3e} deg, ee {f['ee_position_m']:.1e} m "
            f"{f['ee_attitude_rad']:.1e} rad, rate excess {max(f['velocity'], f['acceleration']):.1e}, "
            f"{'feasible' if f['feasible'] else 'not feasible to 1e-9'}, tf_min {f['tf_min']:.4g} s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--starts", type=int, default=8, help="baseline starts (default 8)")
    ap.add_argument("--seeds", type=int, default=3, help="hybrid seeds (default 3)")
    args = ap.parse_args()
    scenarios = [
        ("cartesian 30 s K=2 (default run)", fb.PlanningProblem("cartesian"), None),
        ("joint 30 s K=2 (joint_slow.toml)", fb.PlanningProblem.from_config(EXAMPLES / "joint_slow.toml"), 1e-5),
        ("joint 10 s K=1 (limits bind)", fb.PlanningProblem("joint", tf=10.0, shape_terms=1), 17.250),
        ("cartesian 10 s K=2", fb.PlanningProblem("cartesian", tf=10.0), None),
        ("cartesian 30 s K=2, another start and target",
         fb.PlanningProblem("cartesian", theta0=[0.3, -0.4, 0.2, 0.9, -0.3, 0.7, 0.1],
                            thetaf=[-0.6, 0.8, 0.4, 1.5, 0.5, -0.2, -0.7]), None),
    ]
    rows = []
    for name, problem, target_deg in scenarios:
        print(f"\n== {name}: {problem.dim} parameters")
        plans = []
        for seed in range(1, args.seeds + 1):
            t0 = time.perf_counter()
            res = fb.plan(problem, seed=seed)
            plans.append((time.perf_counter() - t0, res))
            print(f"  hybrid seed {seed}: {time.perf_counter() - t0:.3f} s, {describe(problem, res.x)}")
        starts = problem.core.multistart_starts(args.starts, 1)
        base = baseline(problem, starts)
        print(f"  SLSQP baseline, {args.starts} starts: {base['time']:.2f} s, best "
              f"{describe(problem, base['x'])}")
        best = min((r for _, r in plans), key=lambda r: (not r.feasible, r.terms["attitude_change_rad"]))
        ours_deg = float(np.degrees(best.terms["attitude_change_rad"]))
        ours_t = float(np.median([t for t, _ in plans]))
        ratio = base["time"] / ours_t
        verdict = []
        if base["feasible"]:
            verdict.append("rotation <= baseline best: " + ("yes" if not (best.feasible is False)
                           and ours_deg <= base["deg"] * (1 + 1e-9) + 1e-12 else "NO"))
        verdict.append(f"speed {ratio:.1f}x (target >= 10x)")
        if target_deg is not None:
            verdict.append(f"target {target_deg} deg: {'met' if ours_deg <= target_deg else 'NOT met'}")
        print("  -> " + "; ".join(verdict))
        rows.append((name, ours_deg, best.feasible, ours_t, base["deg"], base["feasible"], base["time"], ratio))

    problem = scenarios[0][1]
    res = fb.plan(problem, seed=1)
    f = res.feasibility
    print("\ndefault run targets (seed 1): target to "
          f"{f['ee_position_m']:.1e} m / {f['ee_attitude_rad']:.1e} rad (<= 1e-6), rate excess "
          f"{max(f['velocity'], f['acceleration']):.1e} (<= 1e-9), base rotation "
          f"{np.degrees(res.terms['attitude_change_rad']):.2e} deg (<= 1e-4), whole plan "
          f"{rows[0][3]:.3f} s median (<= 0.5 s)")

    print("\n| scenario | hybrid: base rotation (deg) | feasible | time (s) | SLSQP best (deg) | "
          "feasible | time (s) | speed-up |")
    print("|---|---|---|---|---|---|---|---|")
    for name, od, of, ot, bd, bf, bt, ratio in rows:
        print(f"| {name} | {od:.4g} | {'yes' if of else 'no'} | {ot:.3f} | {bd:.4g} | "
              f"{'yes' if bf else 'no'} | {bt:.2f} | {ratio:.0f}x |")

    times = [fb.plan(fb.PlanningProblem("joint", tf=10.0, shape_terms=1), seed=s, refine=False).result.elapsed
             for s in range(5)]
    print(f"\npure swarm (IQPSO 30 x 100, joint 10 s): median {np.median(times):.3f} s; the paper's "
          f"MATLAB run {PAPER_IQPSO_S} s: {PAPER_IQPSO_S / np.median(times):.0f}x")


if __name__ == "__main__":
    main()
