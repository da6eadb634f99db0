"""The whole-motion objectives (peak, integral), the rotation limits and nested families."""

import types

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import _core, config, planning
from fbswarm.optimize import OptimizeResult


def test_a_lifted_plan_has_the_same_rollout_bit_for_bit():
    small = fb.PlanningProblem("cartesian", shape_terms=2)
    big = fb.PlanningProblem("cartesian", shape_terms=4)
    rng = np.random.default_rng(3)
    lo, hi = small.bounds
    x = lo + (hi - lo) * rng.uniform(0.3, 0.7, size=small.dim)
    lifted = big.core.lift(x, 2)
    assert lifted.shape == (big.dim,)
    assert np.count_nonzero(lifted) == np.count_nonzero(x)
    a = fb.rollout(small.robot, small.trajectory(x), steps=64)
    b = fb.rollout(big.robot, big.trajectory(lifted), steps=64)
    for name in ("theta", "dtheta", "ddtheta", "base_quat", "base_pos", "ee_pos"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    with pytest.raises(fb.FbswarmError) as err:
        small.core.lift(x, 3)
    assert err.value.loc == ("k",)


def _result(prob, x):
    res = OptimizeResult(x=np.asarray(x), fun=float(prob(x)), nit=0, nfev=0, success=True, seed=0,
                         elapsed=0.0, history={}, message="given")
    return planning._result(prob, "local", res, [], None, None)


def test_a_peak_between_the_nodes_is_found_and_reported():
    # θ0 = θf and one (2τ − 1)-shaped term: every joint goes out, comes back through θ0 at
    # τ = ½ and goes out the other way, so with 2 steps the only interior node sits where the
    # base is (nearly) back at its start, and the peaks lie between the nodes.
    th0 = list(config.THETA0)
    prob = fb.PlanningProblem("joint", thetaf=th0, tf=30.0, shape_terms=2, steps=2, objective="peak")
    x = np.array([0.0, 0.4] * 7)
    res = _result(prob, x)
    node_peak = res.terms["peak_rotation_rad"]
    assert res.peak_rotation > 0.05 and res.between_nodes > 0.5 * res.peak_rotation, (node_peak, res.peak_rotation)
    assert "between the 2 rollout nodes" in res.text()
    assert res.summary()["base_peak_between_nodes_rad"] == pytest.approx(res.between_nodes)
    # With enough nodes the check is quiet: the recorded peak is the node peak within a hair.
    fine = fb.PlanningProblem("joint", thetaf=th0, tf=30.0, shape_terms=2, steps=400, objective="peak")
    assert _result(fine, x).between_nodes < 1e-5


def test_the_recorded_peak_is_refined_between_samples():
    prob = fb.PlanningProblem("joint", tf=30.0, shape_terms=2)
    traj = prob.trajectory(np.full(14, 0.2))
    coarse = fb.rollout(prob.robot, traj, steps=40)
    fine = fb.rollout(prob.robot, traj, steps=4000)
    sampled = planning_angles(coarse).max()
    assert abs(coarse.peak_rotation - fine.peak_rotation) < 0.1 * abs(sampled - fine.peak_rotation) + 1e-9


def planning_angles(roll):
    from fbswarm.plotting import rotation_angle_deg

    return np.radians(rotation_angle_deg(roll.base_quat))


@pytest.mark.parametrize("kwargs, loc", [
    ({"objective": "mean"}, ("objective",)),
    ({"objective": 3}, ("objective",)),
    ({"objective": "peak", "final_rotation": -1.0}, ("final_rotation",)),
    ({"objective": "peak", "final_rotation": True}, ("final_rotation",)),
    ({"max_rotation": -2.0}, ("max_rotation",)),
    ({"objective": "peak", "final_rotation": 2.0, "max_rotation": 1.0}, ("max_rotation",)),
    ({"problem": "paper", "objective": "peak"}, ("objective",)),
])
def test_bad_objectives_and_limits_name_their_key(kwargs, loc):
    with pytest.raises(fb.FbswarmError) as err:
        fb.PlanningProblem(**kwargs)
    assert err.value.loc == loc


@pytest.mark.parametrize("scenario, loc", [
    ({"objective": "mean"}, ("scenario", "objective")),
    ({"final_rotation": -1}, ("scenario", "final_rotation")),
    ({"max_rotation": 0}, ("scenario", "max_rotation")),
    ({"objective": "integral", "final_rotation": 5, "max_rotation": 4}, ("scenario", "max_rotation")),
])
def test_bad_config_objectives_name_their_key(scenario, loc):
    with pytest.raises(config.ConfigError) as err:
        config.from_dict({"scenario": scenario})
    assert err.value.loc == loc


def test_a_config_keeps_its_objective_and_limits():
    cfg = config.from_dict({"scenario": {"objective": "peak", "final_rotation": 0.01, "max_rotation": 25}})
    prob = fb.PlanningProblem.from_config(cfg)
    assert (prob.objective, prob.final_rotation, prob.max_rotation) == ("peak", 0.01, 25.0)
    assert prob.shape_terms == _core.PATH_SHAPE_TERMS
    again = config.from_dict(config.to_dict(cfg))
    assert (again.objective, again.final_rotation, again.max_rotation) == ("peak", 0.01, 25)
    assert fb.PlanningProblem().objective == "final" and config.default().objective == "peak"


@pytest.mark.slow
def test_the_peak_objective_lowers_the_peak_and_holds_the_final_rotation():
    # Without a clearance: what the objective alone does.
    peak = fb.plan(fb.PlanningProblem("cartesian", objective="peak", shape_terms=2, clearance=0),
                   method="local", seed=1, starts=6)
    final = fb.plan(fb.PlanningProblem("cartesian", shape_terms=2, clearance=0), method="local", seed=1,
                    starts=6)
    assert peak.feasible and final.feasible and peak.objective_case == "held"
    assert np.degrees(peak.final_rotation) <= 1e-4
    # Measured: 20.9° against 40.7° for the final objective (the straight path, which misses
    # the target by 0.9 m, peaks at 19.47°).
    assert peak.peak_rotation < 0.6 * final.peak_rotation
    s = peak.summary()
    assert s["objective"] == "peak" and s["objective_case"] == "held"
    assert s["base_peak_rotation_rad"] == pytest.approx(peak.peak_rotation)


@pytest.mark.slow
def test_an_unreachable_final_rotation_falls_back_to_the_least_one_and_says_so():
    # The tight joint move (t_f = 10 s, K = 1): no path of the family leaves less than about
    # 17.25° at t_f, so holding 1e-4° is impossible.
    prob = fb.PlanningProblem("joint", tf=10.0, shape_terms=1, objective="peak")
    res = fb.plan(prob, method="local", seed=1, starts=4)
    assert res.objective_case == "relaxed" and not res.feasible
    assert 17.0 < res.relaxed_final_rotation < 17.6
    assert np.degrees(res.final_rotation) <= res.relaxed_final_rotation + 1e-6
    assert "NOT held" in res.text() and "least found" in res.text()
    assert res.summary()["objective_case"] == "relaxed"


class _FallbackCore:
    """A problem's core whose least-final search returns one path of final rotation
    ``phi`` (degrees) and whose refine returns ``refined`` (feasible or not)."""

    def __init__(self, phi, feasible):
        self.least = {"x": np.array([1.0]), "attitude_error": np.sin(np.radians(phi) / 2),
                      "feasibility": {"feasible": True}, "evaluations": 3}
        self.refined = {"x": np.array([2.0]), "feasibility": {"feasible": feasible}, "evaluations": 5}
        self.bounds = []

    def least_final(self, given, seed):
        return [self.least], 0

    def refine(self, starts):
        assert len(starts) == 1 and starts[0] is self.least["x"]
        return [self.refined], 0

    def with_objective(self, final_rotation):
        self.bounds.append(final_rotation)
        return self


@pytest.mark.parametrize("phi, feasible, case", [(1e-9, True, "held"), (1e-9, False, "relaxed"),
                                                 (0.5, True, "relaxed")])
def test_a_fallback_whose_search_finds_the_final_held_plans_it_held(phi, feasible, case):
    """When the least-final search finds a path within the final rotation asked, the plan is
    the path objective's solve from it with that limit, not a limit relaxed to the least
    found (which would be tighter than asked); if that solve is not feasible, the fallback
    goes on as before."""
    prob = types.SimpleNamespace(core=_FallbackCore(phi, feasible), final_rotation=1e-4, max_rotation=None)
    done = [{"x": np.array([0.0]), "start": np.array([0.0])}]
    x, least, spent, bound = planning._relaxed(prob, done, done, seed=1)
    if case == "held":
        assert bound is None and least is None and x[0] == 2.0 and spent == 3 + 5
        assert prob.core.bounds == []
    else:
        assert bound == pytest.approx(phi * (1 + planning.RELAX_REL) + planning.RELAX_ABS)
        assert prob.core.bounds == [bound]


#: A pose-only target that K = 2 cannot reach holding the final rotation (the default robot's
#: end-effector pose at these angles, t_f = 30 s, no clearance): its least final rotation is
#: multimodal over the target's 64 final configurations and the shaping.
_POSE_ONLY_THETA = [-0.9757, 1.4713, 1.1754, -0.059, -0.3402, 1.0522, -0.4458]


@pytest.mark.slow
def test_the_fallback_finds_the_least_final_rotation_of_a_brute_force_multistart():
    k = fb.kinematics(fb.Robot.default(), _POSE_ONLY_THETA)
    prob = fb.PlanningProblem("cartesian", target=(k.ee_pos, k.ee_quat), shape_terms=2, objective="peak",
                              clearance=0)
    res = fb.plan(prob, seed=9)
    assert res.objective_case == "relaxed"
    least_found = (res.relaxed_final_rotation - planning.RELAX_ABS) / (1 + planning.RELAX_REL)
    # Brute force: full final-objective solves (same limits and box) from the straight path to
    # every final configuration of the target and from 48 uniform draws of another seed.
    fin = prob.core.with_objective("final")
    starts = [*fin.final_starts(len(prob.finals)), *fin.multistart_starts(48, 2027)]
    runs, _ = fin.refine(starts)
    brute = min(np.degrees(2 * np.arcsin(min(1.0, r["attitude_error"])))
                for r in runs if r["feasibility"]["feasible"])
    # Within the slack the fallback's second stage allows itself (measured: 14.081° against
    # 14.077°; from the paths that did the task only, the stage found 14.112°).
    assert least_found <= brute * (1 + planning.RELAX_REL), (least_found, brute)
    assert np.degrees(res.final_rotation) <= res.relaxed_final_rotation + 1e-6
