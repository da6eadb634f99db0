"""Planning over many targets: how often the hybrid planner finds a feasible plan and how good
it is, with the final angles given and with the pose only.

What is run
    ``--n`` (default 50) targets of the default robot and ``--panda`` (default 20) of the Panda
    of ``examples/panda.toml`` (its robot, θ0 and t_f). Each target is the end-effector pose of
    a configuration θf drawn from a fixed seed: θf = θ0 + U(−``--spread``, ``--spread``) per
    joint (default 1.2 rad), clipped into the joint limits less 5% of each range. Such a pose
    is reachable by construction (θf reaches it with the base held fixed).
    Every target is planned by ``fb.plan`` with the default settings of the default scenario
    (``cartesian``, t_f = 30 s for the default robot, objective ``--objective``, default the
    default scenario's ``peak`` with K = 4; ``final`` uses K = 2), seed = the target's index:
    once with ``thetaf`` given (``theta``) and once with the pose only (``pose``: the planner
    finds the final configurations by inverse kinematics).

What is reported
    Per robot and mode: the share of feasible plans, the median and worst final base rotation
    and peak base rotation (degrees, the refined recorded rollout), the median and worst time
    per target (``PlanResult.result.elapsed``: search + local stage, wall clock; problem set-up,
    which includes the inverse kinematics, is timed apart).
    With ``--ipopt M`` (default 10; 0 skips it) the first M default-robot targets are also solved
    by CasADi + IPOPT (``benches/ipopt_compare.py``'s model, exact Hessian) from 6 of fbswarm's
    multistart points each, objective ``final`` at K = 2; fbswarm's ``final`` plans of the same
    targets are set beside it, and the count of targets where fbswarm is worse than IPOPT's
    best by more than 1e-6° is printed. ``--ipopt-objective peak`` compares the peak objective
    at K = 4 without the clearance instead (IPOPT's sampled rate limits shrunk by 1e-3; worse:
    above 1.02 times IPOPT's best; a minute or more of IPOPT per target).

``--family spline --segments M`` plans every target in the spline family instead (the joint
family's plans lifted into it, see docs/guide/planning.md), ``--clearance`` sets the clearance.
``--least-final`` (with ``--clearance 0``) also solves, for every default-robot plan that fell
back (no path found holds the final rotation: ``objective_case == "relaxed"``), the same task's
``final`` objective by IPOPT in the same family, size and box from 6 of fbswarm's multistart
points, and sets its best beside the fallback's least final rotation.

Usage: python benches/targets.py [--n 50] [--panda 20] [--objective peak|final] [--ipopt 10]
       [--spread 1.2] [--family joint|spline] [--segments M] [--clearance C] [--least-final]
       [--json FILE] [--quick]
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import fbswarm as fb
from fbswarm import config as fbconfig

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def targets(robot: fb.Robot, theta0, count: int, spread: float, seed: int):
    """``count`` (θf, position, quaternion) with θf = θ0 + U(−spread, spread) clipped."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_limits, robot.upper_limits
    pad = 0.05 * (hi - lo)
    out = []
    for _ in range(count):
        thf = np.clip(np.asarray(theta0) + rng.uniform(-spread, spread, robot.n), lo + pad, hi - pad)
        k = fb.kinematics(robot, thf)
        out.append((thf, np.asarray(k.ee_pos), np.asarray(k.ee_quat)))
    return out


def plan_one(base: dict, thf, pos, quat, mode: str, seed: int):
    kw = dict(base)
    kw["target"] = (pos, quat)
    if mode == "theta":
        kw["thetaf"] = list(thf)
    t0 = time.perf_counter()
    prob = fb.PlanningProblem(**kw)
    setup = time.perf_counter() - t0
    res = fb.plan(prob, seed=seed)
    return {"mode": mode, "feasible": bool(res.feasible), "final_deg": math.degrees(res.final_rotation),
            "peak_deg": math.degrees(res.peak_rotation), "time_s": float(res.result.elapsed),
            "setup_s": setup, "finals": int(len(prob.finals)), "x": [float(v) for v in res.x],
            "case": res.objective_case, "least_final_deg": least_found(res),
            "shape_terms": prob.shape_terms}


def least_found(res):
    """The least final rotation the fallback found (degrees), None unless it fell back: the
    plan's relaxed bound less its slack (``planning.RELAX_REL``, ``RELAX_ABS``)."""
    if res.objective_case != "relaxed":
        return None
    return (res.relaxed_final_rotation - fb.planning.RELAX_ABS) / (1.0 + fb.planning.RELAX_REL)


def summarize(rows, label):
    out = {}
    for mode in ("theta", "pose"):
        rs = [r for r in rows if r["mode"] == mode]
        if not rs:
            continue
        feas = [r for r in rs if r["feasible"]]
        finals = [r["final_deg"] for r in rs]
        peaks = [r["peak_deg"] for r in rs]
        times = [r["time_s"] for r in rs]
        s = {"targets": len(rs), "feasible_share": len(feas) / len(rs),
             "final_median_deg": statistics.median(finals), "final_worst_deg": max(finals),
             "peak_median_deg": statistics.median(peaks), "peak_worst_deg": max(peaks),
             "time_median_s": statistics.median(times), "time_worst_s": max(times),
             "setup_median_s": statistics.median(r["setup_s"] for r in rs)}
        out[mode] = s
        print(f"{label:8s} {mode:5s}  feasible {100 * s['feasible_share']:5.1f}% of {len(rs)}  "
              f"final median {s['final_median_deg']:.2e} worst {s['final_worst_deg']:.2e} deg  "
              f"peak median {s['peak_median_deg']:.3g} worst {s['peak_worst_deg']:.3g} deg  "
              f"time median {s['time_median_s']:.2f} worst {s['time_worst_s']:.2f} s "
              f"(+ set-up {s['setup_median_s']:.3f} s)", flush=True)
    return out


def run_robot(label, base, tlist, modes, report):
    rows = []
    for i, (thf, pos, quat) in enumerate(tlist):
        for mode in modes:
            r = plan_one(base, thf, pos, quat, mode, seed=i)
            r.update(robot=label, target=i)
            rows.append(r)
            print(f"  [{label} {i:2d} {mode:5s}] {'ok ' if r['feasible'] else 'NO '} final "
                  f"{r['final_deg']:.2e} peak {r['peak_deg']:.3g} deg, {r['time_s']:.2f} s, "
                  f"{r['finals']} IK configurations", flush=True)
    report["rows"].extend(rows)
    report["summary"][label] = summarize(rows, label)


def ipopt_subset(tlist, theta0, count, report, objective="final"):
    """IPOPT's best of 6 beside fbswarm's plan on the first ``count`` default-robot targets
    (θf given): ``final`` at K = 2, or ``peak`` at K = 4 without the clearance (IPOPT's model
    has no geometry), IPOPT's sampled rate limits shrunk by 1e-3 so that its plans pass
    fbswarm's exact checks. fbswarm "worse" by more than 1e-6° (final) or 2% (peak)."""
    sys.path.insert(0, str(HERE))
    import ipopt_compare as ic  # noqa: E402  (casadi: the [bench] extra)

    arm = ic.Arm(fb.Robot.default().to_dict())
    args = argparse.Namespace(max_iter=500, tol=1e-10, hessian="exact")
    peak = objective == "peak"
    K, margin = (4, 1e-3) if peak else (2, 0.0)
    key = "peak_deg" if peak else "final_deg"
    worse = 0
    rows = []
    for i, (thf, pos, quat) in enumerate(tlist[:count]):
        prob = fb.PlanningProblem("cartesian", theta0=list(theta0), thetaf=list(thf), target=(pos, quat),
                                  shape_terms=K, tf=ic.TF, objective=objective,
                                  **({"clearance": 0.0} if peak else {}))
        cp = ic.CasadiProblem(arm, theta0, prob.target, K, 32, 150, margin=margin)
        starts = prob.core.multistart_starts(6, 1)
        res, _ = ic.run_ipopt(cp, prob, objective, starts, args)
        judged = [ic.judge(prob, r["x"], 400) for r in res]
        feas = [j[key] for j in judged if j["feas"]]
        ip = min(feas) if feas else math.inf
        t0 = time.perf_counter()
        pr = fb.plan(prob, seed=i)
        mine = (math.degrees(pr.peak_rotation if peak else pr.final_rotation) if pr.feasible else math.inf)
        bad = mine > 1.02 * ip if peak else mine > ip + 1e-6
        worse += bad
        rows.append({"target": i, "ipopt_best_deg": ip, "fbswarm_deg": mine,
                     "ratio": mine / ip if peak and math.isfinite(ip) and ip > 0 else None,
                     "ipopt_s": sum(r["secs"] for r in res), "fbswarm_s": float(pr.result.elapsed)})
        ratio = f", ratio {rows[-1]['ratio']:.4f}" if rows[-1]["ratio"] is not None else ""
        print(f"  [ipopt {i:2d}] IPOPT best of 6 {ip:.3e} deg ({rows[-1]['ipopt_s']:.1f} s), fbswarm "
              f"{mine:.3e} deg ({rows[-1]['fbswarm_s']:.2f} s, wall {time.perf_counter() - t0:.2f} s){ratio}"
              f"{'  WORSE' if bad else ''}", flush=True)
    print(f"ipopt subset ({objective}): fbswarm worse than IPOPT's best of 6 on {worse} of {len(rows)} targets")
    report["ipopt"] = {"objective": objective, "rows": rows, "worse": worse}


def least_final_check(base, tlist, report, starts=6):
    """For every default-robot plan that fell back (no path found holds the final rotation),
    IPOPT's least final rotation for the same task, family, size and box (objective
    ``final``, exact Hessian, from ``starts`` of fbswarm's multistart points), beside the
    fallback's least; a ratio above 1.05 is printed as ABOVE."""
    sys.path.insert(0, str(HERE))
    import ipopt_compare as ic  # noqa: E402  (casadi: the [bench] extra)

    arm = ic.Arm(fb.Robot.default().to_dict())
    args = argparse.Namespace(max_iter=500, tol=1e-10, hessian="exact")
    rows = []
    for r in report["rows"]:
        if r["robot"] != "default" or r["least_final_deg"] is None:
            continue
        thf, pos, quat = tlist[r["target"]]
        kw = {**base, "target": (pos, quat), "objective": "final"}
        if base.get("segments") is None:
            kw["shape_terms"] = r["shape_terms"]  # the plan's K (``final`` alone defaults to 2)
        if r["mode"] == "theta":
            kw["thetaf"] = list(thf)
        prob = fb.PlanningProblem(**kw)
        m = prob.segments
        basis = ic.spline_basis(m) if m is not None else None
        cp = ic.CasadiProblem(arm, base["theta0"], prob.target, prob.shape_terms, 32, 150, basis=basis)
        res, _ = ic.run_ipopt(cp, prob, "final", prob.core.multistart_starts(starts, 1), args)
        judged = [ic.judge(prob, x["x"], 400) for x in res]
        feas = [j["final_deg"] for j in judged if j["feas"]]
        best = min(feas) if feas else math.inf
        ratio = r["least_final_deg"] / best if math.isfinite(best) and best > 0 else None
        rows.append({"target": r["target"], "mode": r["mode"], "fbswarm_deg": r["least_final_deg"],
                     "ipopt_best_deg": best, "ratio": ratio, "ipopt_s": sum(x["secs"] for x in res)})
        print(f"  [least final {r['target']:2d} {r['mode']:5s}] fallback {r['least_final_deg']:.6g} deg, "
              f"IPOPT best of {starts} {best:.6g} deg ({rows[-1]['ipopt_s']:.1f} s): "
              + ("IPOPT held no start's constraints" if ratio is None
                 else f"ratio {ratio:.4f}{'  ABOVE' if ratio > 1.05 else ''}"), flush=True)
    above = sum(x["ratio"] is not None and x["ratio"] > 1.05 for x in rows)
    print(f"least final: the fallback above 1.05x IPOPT's best on {above} of {len(rows)} plans that fell back")
    report["least_final"] = {"rows": rows, "above": above}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=50, help="default-robot targets")
    ap.add_argument("--panda", type=int, default=20, help="Panda targets")
    ap.add_argument("--objective", choices=("peak", "final"), default=fbconfig.DEFAULT_OBJECTIVE)
    ap.add_argument("--ipopt", type=int, default=10, help="default-robot targets also solved by IPOPT")
    ap.add_argument("--ipopt-objective", choices=("final", "peak"), default="final",
                    help="the IPOPT subset's objective: final at K = 2, or peak at K = 4 without the "
                         "clearance")
    ap.add_argument("--spread", type=float, default=1.2)
    ap.add_argument("--modes", default="theta,pose")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--family", choices=("joint", "spline"), default="joint",
                    help="the path family of every plan (spline: --segments M)")
    ap.add_argument("--segments", type=int, default=None, help="the spline family's segments M")
    ap.add_argument("--clearance", type=float, default=None,
                    help="the clearance held (m); default: the problem's (0.05 m on the default robot)")
    ap.add_argument("--least-final", action="store_true",
                    help="IPOPT's least final rotation beside the fallback's, on every default-robot plan "
                         "that fell back (needs --clearance 0: IPOPT's model has no geometry)")
    ap.add_argument("--quick", action="store_true", help="5 + 2 targets, no IPOPT")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.panda, args.ipopt = 5, 2, 0
    if args.least_final and args.clearance != 0:
        ap.error("--least-final needs --clearance 0 (IPOPT's model has no geometry)")
    modes = args.modes.split(",")
    report = {"args": vars(args), "rows": [], "summary": {}}
    cfg = fbconfig.default()
    theta0 = list(cfg.theta0)
    shape = {"family": args.family, "segments": args.segments, "clearance": args.clearance}
    base = {"problem": "cartesian", "theta0": theta0, "tf": cfg.tf, "objective": args.objective, **shape}
    robot = fb.Robot.default()
    tl = targets(robot, theta0, args.n, args.spread, args.seed)
    if args.n:
        run_robot("default", base, tl, modes, report)
    if args.panda:
        pc = fbconfig.load(ROOT / "examples" / "panda.toml")
        probe = fb.PlanningProblem.from_config(pc)
        pbase = {"problem": "cartesian", "robot": probe.robot, "theta0": list(pc.theta0), "tf": pc.tf,
                 "objective": args.objective, **shape}
        run_robot("panda", pbase, targets(probe.robot, pc.theta0, args.panda, args.spread, args.seed + 1),
                  modes, report)
    if args.ipopt:
        ipopt_subset(tl, theta0, args.ipopt, report, args.ipopt_objective)
    if args.least_final:
        least_final_check(base, tl, report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
