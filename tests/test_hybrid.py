"""Hybrid planning: exact derivatives of the local problem, constraints as constraints, the
constrained local solve, feasibility and the duration a path needs."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.optimize

import fbswarm as fb
from fbswarm import config


def _random_robot(rng, n, convention):
    """A random n-joint robot of either DH convention, with finite rate limits."""
    def inertia(scale):
        a, b = rng.uniform(0.5, 1.0, 2) * scale
        c = rng.uniform(abs(a - b) + 0.01 * scale, a + b)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        return (q @ np.diag([a, b, c]) @ q.T).tolist()

    joints = [{"alpha": float(rng.uniform(-3, 3)), "a": float(rng.uniform(-0.5, 0.5)),
               "d": float(rng.uniform(-0.8, 0.8)), "offset": float(rng.uniform(-1, 1)),
               "limits": [-2.5, 2.5], "max_velocity": 0.3, "max_acceleration": 0.2,
               "link": {"mass": float(rng.uniform(1, 30)), "com": rng.uniform(-0.4, 0.4, 3).tolist(),
                        "inertia": inertia(1.0)}} for _ in range(n)]
    return fb.Robot.from_dict({"convention": convention,
                               "base": {"mass": 300.0, "inertia": inertia(80.0)},
                               "mount": {"position": [0.2, -0.1, 0.6]}, "joints": joints,
                               "tool": {"position": [0.0, 0.0, 0.15]}})


def _problems():
    rng = np.random.default_rng(3)
    out = [("default cartesian", fb.PlanningProblem("cartesian", tf=20.0)),
           ("default joint", fb.PlanningProblem("joint", tf=10.0, shape_terms=2)),
           ("paper-family cartesian", fb.PlanningProblem("cartesian", family="paper", shape_terms=1))]
    for convention in ("standard", "modified"):
        robot = _random_robot(rng, 4, convention)
        th0 = rng.uniform(-1, 1, 4)
        thf = rng.uniform(-1, 1, 4)
        out.append((f"{convention} cartesian", fb.PlanningProblem("cartesian", robot=robot, theta0=th0,
                                                                  thetaf=thf, tf=8.0, shape_terms=2)))
        out.append((f"{convention} joint", fb.PlanningProblem("joint", robot=robot, theta0=th0, thetaf=thf,
                                                              tf=8.0, shape_terms=1)))
    return out


@pytest.mark.parametrize("name,problem", _problems(), ids=lambda v: v if isinstance(v, str) else "")
def test_local_problem_jacobians_match_central_differences(name, problem):
    """Objective residual, pose equalities and rate-peak inequalities against central
    differences (relative 1e-6 of each block's scale) at random points of the box."""
    rng = np.random.default_rng(7)
    lo, hi = problem.bounds
    for _ in range(3):
        x = lo + (hi - lo) * rng.uniform(0.2, 0.8, problem.dim)
        e = problem.core.nlp_eval(x)
        for value, jac in (("r", "jr"), ("ce", "je"), ("ci", "ji")):
            if e[value].size == 0:
                continue
            fd = np.empty_like(e[jac])
            for j in range(problem.dim):
                h = 1e-6 * (hi[j] - lo[j])
                xp, xm = x.copy(), x.copy()
                xp[j] += h
                xm[j] -= h
                fd[:, j] = (problem.core.nlp_eval(xp)[value] - problem.core.nlp_eval(xm)[value]) / (2 * h)
            scale = max(np.abs(fd).max(), 1e-8)
            np.testing.assert_allclose(e[jac], fd, rtol=0, atol=1e-6 * scale, err_msg=f"{name} {jac}")


@pytest.mark.parametrize("name,problem", _problems()[::2], ids=lambda v: v if isinstance(v, str) else "")
def test_every_output_jacobian_matches_central_differences(name, problem):
    """Base attitude error, base position, end-effector position and attitude error, rate peaks."""
    rng = np.random.default_rng(8)
    lo, hi = problem.bounds
    x = lo + (hi - lo) * rng.uniform(0.2, 0.8, problem.dim)
    out = problem.outputs(x)
    assert {"attitude_error", "base_position", "ee_position", "velocity_peaks",
            "acceleration_peaks"} <= set(out)
    assert ("ee_attitude_error" in out) == (problem.kind == "cartesian")
    for key, (value, jac) in out.items():
        fd = np.empty_like(jac)
        for j in range(problem.dim):
            h = 1e-6 * (hi[j] - lo[j])
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            fd[:, j] = (problem.outputs(xp)[key][0] - problem.outputs(xm)[key][0]) / (2 * h)
        scale = max(np.abs(fd).max(), 1e-8)
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-6 * scale, err_msg=f"{name} {key}")


def test_slsqp_through_scipy_keywords_solves_the_default_cartesian_task():
    # The task without its clearance rows (which SLSQP needs hundreds of iterations for).
    problem = fb.PlanningProblem("cartesian", clearance=0)
    kw = problem.scipy()
    assert {c["type"] for c in kw["constraints"]} == {"eq", "ineq"}
    x0 = problem.straight()
    res = scipy.optimize.minimize(x0=x0, method="SLSQP", options={"maxiter": 300, "ftol": 1e-20}, **kw)
    f = problem.feasibility(res.x)
    # Measured: the target to 1e-15 m, the limits kept, the base turned 1e-14 deg.
    assert f["feasible"], (res.message, f)
    assert np.degrees(problem.terms(res.x)["attitude_change_rad"]) < 1e-4
    # The exact gradient agrees with scipy's own finite differences of fun.
    x1 = np.asarray(problem.core.multistart_starts(2, 1)[1])
    g = kw["jac"](x1)
    fd = scipy.optimize.approx_fprime(x1, kw["fun"], 1e-8)
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-5 * np.abs(g).max())


def test_the_default_plan_is_feasible_reaches_its_target_and_keeps_the_base_almost_still():
    res = fb.plan()
    assert res.problem.kind == "cartesian" and res.problem.tf == 30.0
    assert res.problem.objective == "peak" and res.problem.dim == 7 * (1 + fb._core.PATH_SHAPE_TERMS)
    assert res.feasible and res.objective_case == "held"
    # The peak is the objective: well below what the final objective's plans turn (46-49°).
    assert math.degrees(res.peak_rotation) < 25.0
    f = res.feasibility
    assert f["ee_position_m"] <= 1e-6 and f["ee_attitude_rad"] <= 1e-6
    assert f["velocity"] <= 1e-9 and f["acceleration"] <= 1e-9
    assert math.degrees(res.terms["attitude_change_rad"]) <= 1e-4
    # The rate peaks are exact: dense sampling never exceeds the limits.
    v, a = res.trajectory.peak_rates(200000)
    assert np.all(v <= res.problem.robot.max_velocity * (1 + 1e-9))
    assert np.all(a <= res.problem.robot.max_acceleration * (1 + 1e-9))


def test_a_move_too_fast_for_the_limits_is_reported_infeasible_with_the_duration_it_needs():
    problem = fb.PlanningProblem("joint", thetaf=[2.0, -1.0, 1.5, -0.5, 1.2, -1.0, 1.0], tf=3.0,
                                 shape_terms=1)
    res = fb.plan(problem, seed=1, popsize=10, maxiter=10)
    assert not res.feasible
    assert res.tf_min > problem.tf
    assert "NO FEASIBLE PLAN" in res.text()
    # The same start and goal at that duration, rounded up: feasible.
    slower = fb.PlanningProblem("joint", thetaf=problem.thetaf, tf=math.ceil(res.tf_min), shape_terms=1)
    again = fb.plan(slower, seed=1, popsize=10, maxiter=10)
    assert again.feasible, again.text()


def test_tf_min_retimes_a_path_onto_its_binding_limit():
    problem = fb.PlanningProblem("joint", tf=10.0, shape_terms=1)
    x = np.array([0.3, -0.2, 0.1, 0.25, -0.15, 0.2, 0.05])
    tf_min = problem.feasibility(x)["tf_min"]
    retimed = fb.PlanningProblem("joint", tf=tf_min, shape_terms=1)
    f = retimed.feasibility(x)
    assert f["velocity"] <= 1e-9 and f["acceleration"] <= 1e-9
    # Any faster and a limit breaks.
    assert not fb.PlanningProblem("joint", tf=tf_min * (1 - 1e-6), shape_terms=1).feasibility(x)["feasible"]
    # The base rotation depends on the path's geometry only, not on its duration.
    a = problem.terms(x)["attitude_change_rad"]
    b = retimed.terms(x)["attitude_change_rad"]
    assert abs(a - b) < 1e-9 * a


def test_local_multistart_without_the_swarm():
    problem = fb.PlanningProblem("joint", tf=10.0, shape_terms=1)
    res = fb.plan(problem, method="local", seed=1, starts=3)
    assert res.result.nit == 0 and len(res.local) == 3
    assert res.feasible
    assert math.degrees(res.terms["attitude_change_rad"]) < 17.30


def test_refining_never_returns_worse_than_a_feasible_start():
    problem = fb.PlanningProblem("joint", tf=10.0, shape_terms=1)
    starts = problem.core.multistart_starts(4, 5)
    for start, r in zip(starts, problem.core.refine(starts)[0]):
        f0 = problem.feasibility(start)
        if f0["feasible"]:
            assert r["feasibility"]["feasible"]
            assert r["attitude_error"] <= problem.terms(start)["attitude_error"]


def test_two_local_stages_side_by_side_give_what_each_gives_alone():
    """``refine_beside`` runs two races at once on the shared threads, then solves the other
    race's best distinct plans fitted by the splines; each solve is deterministic, so every
    result is that of the calls one after the other."""
    a = fb.PlanningProblem("joint", tf=10.0, family="spline", segments=4, objective="peak")
    b = fb.PlanningProblem("joint", tf=10.0, shape_terms=2, objective="peak")
    sa, sb = a.core.multistart_starts(3, 3), b.core.multistart_starts(3, 4)
    (ra, ba), (rb, bb), lifted = a.core.refine_beside(sa, b.core, sb, 2, 4, lift=2)
    for (got, best), (alone, best_alone) in (((ra, ba), a.core.refine(sa, 2, 4)),
                                             ((rb, bb), b.core.refine(sb, 2, 4))):
        assert best == best_alone and len(got) == len(alone)
        for g, w in zip(got, alone):
            np.testing.assert_array_equal(g["x"], w["x"])
            assert (g["value"], g["iterations"]) == (w["value"], w["iterations"])
    chosen = fb.planning._best_distinct(rb, 2)
    alone, _ = a.core.refine([a.core.lift_monomials(rb[i]["x"], 2) for i in chosen], restore=True)
    assert len(lifted) == len(alone) == 2
    for g, w in zip(lifted, alone):
        np.testing.assert_array_equal(g["x"], w["x"])
        assert g["evaluations"] == w["evaluations"]
    (_, _), (_, _), none = a.core.refine_beside(sa, b.core, sb, 2, 4)
    assert none == []


def test_refine_false_is_the_pure_swarm_and_reproduces_the_previous_swarm_results():
    """Values recorded from the swarm-only planner before the local stage existed (to rounding:
    the general joint model composes the chain in another order)."""
    joint = fb.PlanningProblem("joint", tf=10.0, shape_terms=1)
    res = fb.plan(joint, seed=1, popsize=10, maxiter=8, refine=False)
    assert res.local == [] and res.fitness == pytest.approx(0.17450545721807073, rel=1e-13)
    direct = fb.minimize(joint.core.objective, joint.bounds, method="iqpso", popsize=10, maxiter=8,
                         seed=1, options={"w": 0.5})
    np.testing.assert_array_equal(res.x, direct.x)
    paper = fb.PlanningProblem("paper", tf=10.0)
    assert fb.plan(paper, seed=2, popsize=10, maxiter=8, refine=False).fitness == pytest.approx(
        0.04024048085137477, rel=1e-13)


def test_hybrid_plans_are_identical_on_one_and_two_threads():
    code = ("import fbswarm as fb, sys; r = fb.plan(seed=3, popsize=12, maxiter=15); "
            "sys.stdout.write(r.x.tobytes().hex())")
    outs = []
    for threads in ("1", "2"):
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr
        outs.append(proc.stdout)
    assert outs[0] == outs[1]


def test_config_takes_family_refine_and_starts():
    cfg = config.from_dict({"scenario": {"family": "paper", "shape_terms": 1},
                            "optimizer": {"refine": False, "starts": 2, "popsize": 6, "maxiter": 2}})
    res = fb.plan(cfg)
    assert res.problem.family == "paper" and res.local == []
    for data, field in (({"scenario": {"family": "splines"}}, "scenario.family"),
                        ({"optimizer": {"refine": "yes"}}, "optimizer.refine"),
                        ({"optimizer": {"starts": 0}}, "optimizer.starts"),
                        ({"optimizer": {"local_iter": 0}}, "optimizer.local_iter"),
                        ({"optimizer": {"local_iter": 2.5}}, "optimizer.local_iter"),
                        ({"optimizer": {"local_iter": 10**6}}, "optimizer.local_iter")):
        with pytest.raises(ValueError, match=field):
            config.from_dict(data)


def test_local_iter_caps_each_local_solve_from_the_config_or_the_call():
    # Without the clearance (whose rounds add short solves), a result's iterations are those
    # of at most three solves (a scout, the final objective's race, the path objective's),
    # each within the cap.
    data = {"scenario": {"problem": "joint", "shape_terms": 2, "objective": "peak", "clearance": 0.0},
            "optimizer": {"popsize": 6, "maxiter": 3, "starts": 4, "local_iter": 4}}
    capped = fb.plan(config.from_dict(data))
    assert capped.config.local_iter == 4 and config.to_dict(capped.config)["optimizer"]["local_iter"] == 4
    assert all(int(r["iterations"]) <= 3 * 4 for r in capped.local)
    free = fb.plan(config.from_dict(data), local_iter=300)
    assert max(int(r["iterations"]) for r in free.local) > 3 * 4
    assert free.peak_rotation < capped.peak_rotation
    prob = capped.problem
    (r,), _ = prob.core.refine([prob.straight()], max_iter=3)
    assert r["iterations"] == 3 and r["status"] == "max_iter"
    # A cap equal to the solver's own default is a cap too: the path objectives' longer
    # default (200, which this solve runs to) does not replace it.
    default = fb.PlanningProblem.from_config(config.default())
    default = fb.PlanningProblem(**{**default._args, "clearance": 0.0})
    (r,), _ = default.core.refine([default.straight()], max_iter=100)
    assert r["iterations"] == 100 and r["status"] == "max_iter"
    for bad in (0, True, 2.5, "4", 10**6):
        with pytest.raises(fb.FbswarmError) as info:
            fb.plan(prob, local_iter=bad, refine=True)
        assert info.value.loc == ("local_iter",)


def test_ctrl_c_in_the_local_stage_keeps_the_swarms_best():
    problem = fb.PlanningProblem("joint", tf=10.0, shape_terms=1)

    class Interrupting:
        """The problem's core, with a local stage that is interrupted."""

        def __init__(self, core):
            self._core = core

        def __getattr__(self, name):
            return getattr(self._core, name)

        def refine(self, *args, **kwargs):
            raise KeyboardInterrupt

    swarm = fb.plan(problem, seed=2, popsize=8, maxiter=4, refine=False)
    problem.core = Interrupting(problem.core)
    res = fb.plan(problem, seed=2, popsize=8, maxiter=4)
    assert res.local == [] and res.result.reason == "interrupted"
    assert "interrupted in the local stage" in res.result.message
    np.testing.assert_array_equal(res.x, swarm.x)


def _plan_x(problem):
    return fb.plan(problem, seed=4, popsize=6, maxiter=3).x


@pytest.mark.slow
def test_problems_trajectories_and_plans_pickle_and_plan_in_a_spawned_process():
    import copy
    import multiprocessing
    import pickle

    problem = fb.PlanningProblem("joint", tf=10.0, shape_terms=2, weights={"position": 0.0})
    x = problem.core.multistart_starts(2, 3)[1]
    again = pickle.loads(pickle.dumps(problem))
    assert again(x) == problem(x) and again.weights == problem.weights
    traj = problem.trajectory(x)
    for t in (pickle.loads(pickle.dumps(traj)), copy.deepcopy(traj)):
        assert type(t) is type(traj)
        np.testing.assert_array_equal(t.evaluate([0.0, 3.3, 10.0])[1], traj.evaluate([0.0, 3.3, 10.0])[1])
    paper = fb.PlanningProblem("cartesian", family="paper", shape_terms=0, tf=10.0).trajectory(np.full(7, 1e-5))
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(paper)).evaluate([5.0])[0], paper.evaluate([5.0])[0])
    res = fb.plan(problem, seed=4, popsize=6, maxiter=3)
    back = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(back.rollout.base_quat, res.rollout.base_quat)
    assert back.terms == res.terms and back.feasibility == res.feasibility
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        np.testing.assert_array_equal(pool.apply(_plan_x, (problem,)), res.x)
