"""Planning end to end: problems, optimizer runs and their results."""

import os
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import config
from fbswarm.planning import atomic_write

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_joint_plan_ends_exactly_at_the_goal_at_rest():
    res = fb.plan(fb.PlanningProblem("joint", tf=10.0, shape_terms=2), seed=4, popsize=10, maxiter=10)
    th, dth, ddth = res.trajectory.evaluate([0.0, res.problem.tf])
    np.testing.assert_allclose(th[1], config.THETAF, atol=1e-12)
    np.testing.assert_allclose(th[0], config.THETA0, atol=1e-12)
    assert np.abs(dth).max() < 1e-12 and np.abs(ddth).max() < 1e-12
    assert np.abs(res.rollout.theta[-1] - config.THETAF).max() < 1e-12


def _attitude_factor(problem, seeds, **kw):
    straight = problem.terms(problem.straight())["attitude_change_rad"]
    out = []
    for seed in seeds:
        res = fb.plan(problem, seed=seed, **kw)
        assert res.terms["velocity_penalty"] < 1e-9 and res.terms["acceleration_penalty"] < 1e-9
        out.append(straight / res.terms["attitude_change_rad"])
    return np.array(out)


def test_swarm_alone_reduces_base_rotation_on_the_tight_joint_scenario():
    # The pure swarm (the paper's method). Measured: 19.47° straight, 17.25° planned (factor
    # 1.13) for seeds 1–3; at t_f = 10 s the joint-rate limits leave little room.
    factors = _attitude_factor(fb.PlanningProblem("joint", tf=10.0, shape_terms=1), seeds=[1, 2, 3],
                               refine=False)
    assert np.all(factors > 1.08), factors


def test_swarm_alone_nearly_cancels_base_rotation_when_the_motion_may_be_slow():
    # examples/joint_slow.toml: t_f = 30 s, K = 2, without its clearance (the paper's
    # setting: the swarm's cancellation folds the arm through the base). Measured 19.47° ->
    # 0.003° (factor ~6000).
    cfg = config.load(EXAMPLES / "joint_slow.toml")
    cfg.clearance = 0.0
    problem = fb.PlanningProblem.from_config(cfg)
    factors = _attitude_factor(problem, seeds=[1, 2, 3], maxiter=200, refine=False)
    assert np.median(factors) > 100, factors


def test_paper_problem_converges_to_no_motion():
    """Eq 25 as printed is minimised by β = 0 (F = 0): the swarm's fitness falls toward 0 and
    the joints that move the base most (1-4) go to β ≈ 0. The wrist joints (5-7) disturb the
    base far less and are left less resolved (measured: |β|/bound up to 0.5 at 300 iterations)."""
    problem = fb.PlanningProblem("paper", tf=10.0)
    lo, hi = problem.bounds
    assert problem(np.zeros(problem.dim)) == 0.0
    fits, arms = [], []
    for maxiter in (20, 300):
        runs = [fb.plan(problem, seed=s, maxiter=maxiter, refine=False) for s in range(3)]
        fits.append(np.median([r.fitness for r in runs]))
        arms.append(np.median([np.max(np.abs(r.x[:4]) / hi[:4]) for r in runs]))
    # Measured medians: F 6.4e-3 -> 4.7e-4; joints 1-4 at 0.11 -> 0.048 of the bound.
    assert fits[1] < 0.2 * fits[0] and fits[1] < 2e-3, fits
    assert arms[1] < 0.1, arms


def test_atomic_write_leaves_nothing_half_written(tmp_path, monkeypatch):
    target = tmp_path / "result.json"
    target.write_text("old")

    def boom(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, "new")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


@pytest.mark.parametrize("k,tol", [(1, 1e-4), (3, 1e-3)])
def test_rate_penalties_match_dense_sampling(k, tol):
    """The fitness's L_θ̇, L_θ̈ (Gauss-node samples refined by a parabola at each peak) agree
    with the peaks of a dense sampling of the closed-form rates. Measured worst over 40 random
    points of the box: 2.3e-5 (K = 1), 2.1e-4 (K = 3)."""
    problem = fb.PlanningProblem("joint", tf=10.0, shape_terms=k)
    vmax, amax = problem.robot.max_velocity, problem.robot.max_acceleration
    lo, hi = problem.bounds
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(40):
        x = rng.uniform(lo, hi)
        t = problem.terms(x)
        v, a = problem.trajectory(x).peak_rates(20000)
        exact_v = np.maximum(v - vmax, 0).sum()
        exact_a = np.maximum(a - amax, 0).sum()
        worst = max(worst, abs(t["velocity_penalty"] - exact_v), abs(t["acceleration_penalty"] - exact_a))
    assert worst < tol, worst


def test_planned_paths_respect_the_rate_limits_between_samples():
    res = fb.plan(fb.PlanningProblem("joint", tf=10.0, shape_terms=1), seed=1)
    assert res.feasible
    v, a = res.trajectory.peak_rates(200000)
    assert np.all(v <= res.problem.robot.max_velocity * (1 + 1e-9))
    assert np.all(a <= res.problem.robot.max_acceleration * (1 + 1e-9))


def test_shape_coefficient_box_reaches_twice_the_velocity_limit():
    """At the edge of the default box a bump alone drives its joint to about twice the limit."""
    problem = fb.PlanningProblem("joint", theta0=np.zeros(7), thetaf=np.zeros(7), tf=10.0, shape_terms=1)
    lo, hi = problem.bounds
    traj = fb.JointTrajectory(problem.robot, np.zeros(7), np.zeros(7), hi, 10.0)
    v, _ = traj.peak_rates(20000)
    ratio = v / problem.robot.max_velocity
    assert np.all((ratio > 1.9) & (ratio <= 2.0 + 1e-9)), ratio


def test_extreme_inputs_raise_instead_of_hanging_or_aborting():
    robot = fb.Robot.default()
    traj = fb.JointTrajectory(robot, config.THETA0, config.THETAF)
    with pytest.raises(ValueError, match="steps"):
        fb.rollout(robot, traj, steps=10**8)
    with pytest.raises(ValueError, match="steps"):
        fb.PlanningProblem("joint", steps=2**62)
    with pytest.raises(ValueError, match="shape_terms"):
        fb.PlanningProblem("joint", shape_terms=10**9)
    with pytest.raises(ValueError, match="samples"):
        traj.peak_rates(2**62)
    with pytest.raises(ValueError, match="tf"):
        fb.PlanningProblem("paper", tf=1e70)
    d = robot.to_dict()
    d["joints"][0]["limits"] = [-1.7e308, 1.7e308]
    with pytest.raises(ValueError, match=r"joints\[0\]\.limits"):
        fb.Robot.from_dict(d)


def test_cartesian_without_shape_terms_is_the_plain_paper_family():
    problem = fb.PlanningProblem("cartesian", shape_terms=0, family="paper", tf=10.0)
    assert problem.dim == 7
    x = np.full(7, 1e-5)
    th = problem.trajectory(x).evaluate([3.0])[0]
    want = fb.PaperTrajectory(problem.robot, config.THETA0, x, 10.0).evaluate([3.0])[0]
    np.testing.assert_array_equal(th, want)


def test_summary_warns_when_a_plan_breaks_the_limits_or_misses_the_target():
    bad = fb.plan(fb.PlanningProblem("cartesian"), seed=1, popsize=10, maxiter=5, refine=False)
    assert not bad.feasible
    text = bad.text()
    assert "NO FEASIBLE PLAN" in text and f"{bad.tf_min:.4g}" in text
    good = fb.plan(fb.PlanningProblem("joint", tf=10.0, shape_terms=1), seed=1)
    assert good.feasible and good.warnings() == []


def _headline(text):
    """The summary's headline base rotation: (final, peak) in degrees, as printed."""
    import re

    m = re.search(r"^  base rotation +final (\S+) deg, peak (\S+) deg", text, re.M)
    assert m, text
    return float(m.group(1)), float(m.group(2))


def test_the_summary_leads_with_the_refined_rollout_and_a_joint_move_has_no_end_effector_line():
    # On 1 step the optimizer's own rollout is far off (16.1° against 18.8°): the headline
    # must not be it.
    res = fb.plan(fb.PlanningProblem("joint", tf=10.0, shape_terms=1, steps=1), seed=1, popsize=6,
                  maxiter=3, starts=2)
    text = res.text()
    final, peak = _headline(text)
    fine = fb.rollout(res.problem.robot, res.trajectory, steps=4000)
    assert final == float(f"{np.degrees(fine.attitude_change):.3g}")
    assert peak == float(f"{np.degrees(fine.peak_rotation):.4g}")
    optimised = np.degrees(res.terms["attitude_change_rad"])
    assert abs(final - optimised) > 1.0, (final, optimised)
    # The optimizer's figure is the detail, with its integration error.
    assert f"optimised rollout      base final {optimised:.3g} deg" in text
    assert "the optimizer's own 1 step, integration error" in text
    # A joint move has no target: no end-effector error.
    assert "end-effector" not in text
    # The fitness says which it is; the robot and the rate limits it planned with.
    assert f"fitness                {res.fitness:.6e}, the penalty fitness at the plan" in text
    assert "swarm_fitness" in text
    assert "base 400 kg, arm 120 kg, 7 joints" in text
    assert "rate limits            velocity 0.2 rad/s, acceleration 0.1 rad/s²" in text
    # Counts take their number: a single start is "1 swarm point", not "1 swarm points".
    assert "from 1 swarm point and the straight path" in res.result.message, res.result.message
    one = fb.plan(fb.PlanningProblem("joint", tf=10.0, shape_terms=1), method="local", starts=1)
    assert one.result.message.endswith("1 start") and "local solve" in one.text()


def test_a_cartesian_summary_gives_the_refined_end_effector_error():
    res = fb.plan(fb.PlanningProblem("cartesian", tf=30.0, shape_terms=1, steps=8), seed=1,
                  popsize=6, maxiter=3, starts=3)
    pos, ang = res.ee_error
    tp = np.asarray(res.problem.target[0])
    assert pos == pytest.approx(np.linalg.norm(res.rollout.ee_pos[-1] - tp), rel=1e-12)
    assert f"end-effector error     {pos * 1e3:.3g} mm" in res.text()
    summary = res.summary()
    assert summary["ee_position_error_recorded_m"] == pos and summary["ee_attitude_error_recorded_rad"] == ang


def test_rate_limits_per_joint_show_each_and_none_for_unlimited():
    from fbswarm.planning import _rates

    assert _rates([0.2] * 7, "rad/s") == "0.2 rad/s"
    assert _rates([np.inf] * 3, "rad/s") == "none (unlimited)"
    assert _rates([2.175, 2.175, 2.61, np.inf], "rad/s") == "[2.175, 2.175, 2.61, none] rad/s"
