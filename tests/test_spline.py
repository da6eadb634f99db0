"""The spline family from Python: the problem and config keys, refusals by name, and the
facts a plan signs off on (nesting, rest to rest, joint limits) through the bindings."""

import pickle
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import _core, config

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_a_spline_problem_has_m_minus_1_terms_per_joint_and_says_so():
    p = fb.PlanningProblem("cartesian", family="spline", segments=6, clearance=0)
    assert (p.family, p.segments, p.shape_terms, p.dim) == ("spline", 6, 5, 7 + 7 * 5)
    j = fb.PlanningProblem("joint", family="spline", segments=3, clearance=0)
    assert (j.family, j.segments, j.dim) == ("spline", 3, 14)
    # The default size when only the family is named; the other families have no segments.
    assert fb.PlanningProblem("cartesian", family="spline", clearance=0).segments == 8
    assert fb.PlanningProblem("cartesian", clearance=0).segments is None


@pytest.mark.parametrize(
    "problem, kwargs, loc",
    [
        ("cartesian", {"family": "splines"}, "family"),
        ("cartesian", {"family": "spline", "segments": 1}, "segments"),
        ("cartesian", {"family": "spline", "segments": 65}, "segments"),
        ("cartesian", {"family": "spline", "segments": 4.5}, "segments"),
        ("cartesian", {"segments": 4}, "segments"),
        ("cartesian", {"family": "paper", "segments": 4}, "segments"),
        ("cartesian", {"family": "spline", "shape_terms": 3}, "shape_terms"),
        ("paper", {"family": "spline"}, "family"),
        ("paper", {"family": "spline", "segments": 4}, "family"),
        ("joint", {"family": "paper"}, "family"),
    ],
)
def test_bad_family_input_is_refused_naming_the_key(problem, kwargs, loc):
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem(problem, clearance=0, **kwargs)
    assert info.value.loc == (loc,)


@pytest.mark.parametrize(
    "scenario, loc",
    [
        ({"family": "spline", "segments": 0}, ("scenario", "segments")),
        ({"family": "spline", "segments": 100}, ("scenario", "segments")),
        ({"family": "joint", "segments": 4}, ("scenario", "segments")),
        ({"segments": 4}, ("scenario", "segments")),
        ({"family": "bspline"}, ("scenario", "family")),
    ],
)
def test_bad_config_keys_are_refused_with_their_location(scenario, loc):
    with pytest.raises(fb.FbswarmError) as info:
        cfg = fb.config.from_dict({"scenario": {"problem": "cartesian", **scenario}})
        fb.PlanningProblem.from_config(cfg)
    assert info.value.loc == loc


def test_a_config_names_the_family_and_its_segments():
    cfg = fb.config.from_dict({"scenario": {"problem": "cartesian", "family": "spline", "segments": 4,
                                            "clearance": 0}})
    assert (cfg.family, cfg.segments) == ("spline", 4)
    assert fb.config.to_dict(cfg)["scenario"]["segments"] == 4
    p = fb.PlanningProblem.from_config(cfg)
    assert (p.family, p.segments, p.shape_terms) == ("spline", 4, 3)
    # Round trip and the example file.
    assert fb.config.from_dict(fb.config.to_dict(cfg)).segments == 4
    ex = fb.config.load("examples/spline.toml")
    assert (ex.family, ex.segments) == ("spline", 8)
    shape_terms_cfg = {"scenario": {"problem": "cartesian", "family": "spline", "shape_terms": 2}}
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem.from_config(fb.config.from_dict(shape_terms_cfg))
    assert info.value.loc == ("scenario", "shape_terms")


def test_a_coarse_plan_lifted_by_knot_insertion_is_the_same_plan():
    fine = fb.PlanningProblem("cartesian", family="spline", segments=8, objective="peak", clearance=0)
    coarse = fb.PlanningProblem("cartesian", family="spline", segments=4, objective="peak", clearance=0)
    rng = np.random.default_rng(3)
    lo, hi = coarse.bounds
    x = lo + (hi - lo) * rng.uniform(0.3, 0.7, coarse.dim)
    lifted = fine.core.lift(x, coarse.shape_terms)
    assert lifted.shape == (fine.dim,)
    np.testing.assert_array_equal(lifted[:7], x[:7])
    a, b = coarse.terms(x), fine.terms(lifted)
    for key in ("fitness", "attitude_change_rad", "peak_rotation_rad", "ee_position_error_m",
                "velocity_penalty", "rotation_integral_rad2"):
        assert b[key] == pytest.approx(a[key], rel=1e-10, abs=1e-13), key
    ta, tb = coarse.trajectory(x), fine.trajectory(lifted)
    t = np.linspace(0, 30, 301)
    for u, v in zip(ta.evaluate(t), tb.evaluate(t)):
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-13)
    # 3 segments' knots are not among 8's: refused, by name.
    with pytest.raises(fb.FbswarmError) as info:
        fine.core.lift(np.zeros(7 + 7 * 2), 2)
    assert info.value.loc == ("k",)


def test_spline_paths_rest_at_both_ends_and_keep_the_joint_limits():
    robot = _core.Robot.default()
    lo, hi = np.asarray(robot.lower_limits), np.asarray(robot.upper_limits)
    th0 = np.array([0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    thf = np.array([0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4])
    c = np.random.default_rng(4).uniform(-30, 30, (7, 9))  # many turns of the sine argument
    traj = _core.JointTrajectory(robot, th0, thf, c, 20.0, segments=10)
    q, dq, ddq = traj.evaluate(np.linspace(0, 20, 20001))
    assert np.all(q >= lo) and np.all(q <= hi)
    np.testing.assert_allclose(q[0], th0, atol=1e-12)
    np.testing.assert_allclose(q[-1], thf, atol=1e-12)
    assert np.all(dq[[0, -1]] == 0) and np.all(ddq[[0, -1]] == 0)
    # Pickling keeps the family: the same path.
    back = pickle.loads(pickle.dumps(traj))
    for u, v in zip(traj.evaluate([3.3, 11.0]), back.evaluate([3.3, 11.0])):
        np.testing.assert_array_equal(u, v)
    with pytest.raises(fb.FbswarmError) as info:
        _core.JointTrajectory(robot, th0, thf, c, 20.0, segments=8)
    assert info.value.loc == ("coeffs",)


def test_a_path_objective_spline_plan_starts_from_the_joint_familys_plans_lifted():
    prob = fb.PlanningProblem("joint", family="spline", segments=4, objective="peak", clearance=0)
    plan = fb.plan(prob, seed=2, maxiter=30)
    starts = plan.result["starts"]
    assert 1 <= starts["lifted"] <= 3
    assert "joint-family plan" in plan.result.message and "(K = 4) fitted by the splines" in plan.result.message
    assert plan.result["coarse_nfev"] > 0
    assert plan.feasible
    # The plan is of the spline problem and at least as good as its straight path.
    assert plan.x.shape == (prob.dim,)
    assert prob.terms(plan.x)["peak_rotation_rad"] <= prob.terms(prob.straight())["peak_rotation_rad"] + 1e-12
    # The final objective and an explicit box search the family itself.
    final = fb.plan(fb.PlanningProblem("joint", family="spline", segments=4, clearance=0), seed=2, maxiter=5)
    assert "lifted" not in final.result["starts"]


@pytest.mark.slow
def test_a_spline_plan_of_many_segments_refines_the_plans_of_half_as_many():
    """M = 16 is searched on 8 segments, whose best plans, lifted exactly, are solved on 16: the
    plan is never worse than the plan of 8 segments from the same search."""
    kw = dict(family="spline", objective="peak", clearance=0)
    p8, p16 = (fb.PlanningProblem("joint", segments=m, **kw) for m in (8, 16))
    a, b = (fb.plan(p, seed=2, maxiter=20) for p in (p8, p16))
    assert "levels" not in a.result["starts"] and b.result["starts"]["levels"] == [8, 16]
    assert "on 8 segments, then the best 3 lifted and solved on 16" in b.result.message
    assert a.feasible and b.feasible and b.x.shape == (p16.dim,)
    assert p16.terms(b.x)["peak_rotation_rad"] <= p8.terms(a.x)["peak_rotation_rad"] + 1e-12
    # The swarm ran on 8 segments; its best, lifted, is the same path of 16.
    assert b.result.swarm_fun == pytest.approx(a.result.swarm_fun, rel=1e-9)
    # A plan without the local stage searches the segments asked.
    c = fb.plan(p16, seed=2, maxiter=2, popsize=6, refine=False)
    assert c.x.shape == (p16.dim,) and "levels" not in c.result.get("starts", {})


@pytest.mark.slow
def test_a_solve_goes_on_from_a_better_point_that_only_dips_below_the_clearance():
    """The default task's plan of 8 segments (clearance 0.05 m), lifted to 16: the solve on 16
    reaches lower peaks that keep every row at the nodes but dip between them; with the dips
    as nodes it goes on from there, where it once returned its start unchanged (13.82° then,
    12.27° measured now)."""
    cfg = config.load(EXAMPLES / "spline.toml")
    args = fb.PlanningProblem.from_config(cfg)._args
    p8, p16 = (fb.PlanningProblem(**{**args, "segments": m}) for m in (8, 16))
    a = fb.plan(p8, seed=1, maxiter=20, starts=4)
    assert a.feasible and a.clearance["distance"] >= 0.05 - 1e-6
    start = p16.core.lift(a.x, p8.shape_terms)
    (r,), _ = p16.core.refine([start])
    assert r["feasibility"]["feasible"] and r["feasibility"]["clearance_m"] == 0.0
    assert r["value"] < 0.99 * p16.terms(start)["peak_rotation_rad"]


def test_lifting_a_monomial_plan_and_restoring_refuse_bad_input_by_name():
    spl = fb.PlanningProblem("cartesian", family="spline", segments=8, objective="peak", clearance=0)
    mono = fb.PlanningProblem("cartesian", objective="peak", clearance=0)
    x = mono.straight()
    assert spl.core.lift_monomials(x, mono.shape_terms).shape == (spl.dim,)
    with pytest.raises(fb.FbswarmError) as info:
        spl.core.lift_monomials(x[:-1], mono.shape_terms)
    assert info.value.loc == ("x",)
    with pytest.raises(fb.FbswarmError) as info:
        mono.core.lift_monomials(x, mono.shape_terms)
    assert info.value.loc == ("family",)
    with pytest.raises(fb.FbswarmError) as info:
        spl.core.refine([spl.straight()], 3, restore=True)
    assert info.value.loc == ("restore",)
