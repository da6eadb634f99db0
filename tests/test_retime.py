"""Retiming a plan's path to its minimum-time law: closed-form profiles, the limits on a
10 kHz resampling, the base motion's independence of the time law, toppra's durations on the
same grid, bad input, and ``run --fastest``."""

import json
import math
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb
from fbswarm.errors import FbswarmError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
THETA0 = np.array([0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
THETAF = np.array([0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4])
SHAPED = np.array([[0.2, -0.1], [-0.1, 0.3], [0.15, 0.0], [0.05, -0.2], [-0.2, 0.1], [0.1, 0.05],
                   [0.0, 0.2]])


@pytest.fixture(scope="module")
def robot():
    return fb.Robot.default()


def bang_bang(d, v, a):
    """Rest-to-rest minimum time over distance d: trapezoid d/V + V/A when d >= V²/A, else the
    triangle 2 sqrt(d/A)."""
    return d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)


@pytest.mark.parametrize("d", [1.0, 0.3])
def test_one_moving_joint_gives_the_trapezoid_or_the_triangle(robot, d):
    # Only joint 1 moves (the others' path velocity is 0, so no limit of theirs binds): its
    # fastest rest-to-rest motion is bang-bang, a trapezoid for d = 1 rad (V²/A = 0.4 rad) and
    # a triangle for d = 0.3 rad.
    thetaf = THETA0.copy()
    thetaf[0] += d
    path = fb.JointTrajectory(robot, THETA0, thetaf, tf=30.0)
    exact = bang_bang(d, 0.2, 0.1)
    errs = [(fb.retime(path, grid=g).duration - exact) / exact for g in (250, 1000, 4000)]
    assert all(e > -1e-9 for e in errs), errs
    assert errs[1] < 2e-3 and errs[2] < errs[0] / 8, errs  # first order in the grid spacing
    rt = fb.retime(path, grid=4000)
    v, a = rt.peak_velocity, rt.peak_acceleration
    assert v[0] == pytest.approx(0.2 if d >= 0.4 else math.sqrt(0.1 * d), rel=1e-3)
    assert a[0] == pytest.approx(0.1, rel=1e-9) and np.all(v[1:] == 0)


def rates_on(rt, rate=10_000.0):
    t = np.linspace(0.0, rt.duration, int(math.ceil(rt.duration * rate)) + 1)
    _, dq, ddq = rt.evaluate(t)
    return (np.max(np.abs(dq) / rt.max_velocity), np.max(np.abs(ddq) / rt.max_acceleration))


@pytest.mark.parametrize("coeffs", [None, SHAPED[:, :1], SHAPED])
def test_limits_hold_on_a_10_khz_resampling(robot, coeffs):
    path = fb.JointTrajectory(robot, THETA0, THETAF, coeffs, tf=30.0)
    rt = fb.retime(path)
    rv, ra = rates_on(rt)
    assert rv <= 1 + 1e-9 and ra <= 1 + 1e-9, (rv, ra)
    assert max(rv, ra) > 0.999  # a limit binds
    assert rt.max_excess <= 1e-9
    assert rt.duration <= rt.tf_min * (1 + 1e-9)  # never slower than the uniform law
    # evaluate: at rest at the ends, on the path throughout.
    q, dq, ddq = rt.evaluate(np.array([-1.0, 0.0, rt.duration, rt.duration + 1.0]))
    np.testing.assert_allclose(q[0], THETA0, atol=1e-12)
    np.testing.assert_allclose(q[-1], path.thetaf, atol=1e-12)
    assert np.all(dq[[0, 3]] == 0) and np.all(ddq[[0, 3]] == 0)
    assert np.max(np.abs(dq[[1, 2]])) < 1e-12


def test_the_base_motion_is_the_uniform_plans(robot):
    # With zero momentum the base rate is linear in θ̇, so the base rotation along the path is
    # the same under any time law: final and peak rotation of the retimed rollout (integrated
    # in time) agree with the uniform one's at converged accuracy.
    path = fb.JointTrajectory(robot, THETA0, THETAF, SHAPED, tf=30.0)
    rt = fb.retime(path, grid=500)
    uni = fb.rollout(robot, path, steps=4096)
    ret = fb.rollout(robot, rt, tol=1e-11)
    assert ret.steps % 499 == 0 and ret.error_estimate <= 1e-11
    assert uni.attitude_change > 1e-3
    assert abs(ret.attitude_change - uni.attitude_change) <= 1e-9
    assert abs(ret.peak_rotation - uni.peak_rotation) <= 1e-9
    assert np.linalg.norm(ret.base_pos[-1] - uni.base_pos[-1]) <= 1e-9
    assert ret.t[-1] == pytest.approx(rt.duration) and rt.duration < 0.9 * rt.tf_min


def toppra_duration(path, grid, robot=None, torque=None):
    """toppra's minimum time of the same path (exact derivatives) on the same grid; with
    ``torque`` (limits, N·m), also under toppra's joint torque constraint fed by fbswarm's
    free-floating inverse dynamics."""
    import toppra as ta  # the test extra has it
    import toppra.algorithm
    import toppra.constraint
    from toppra.interpolator import AbstractGeometricPath

    class Path(AbstractGeometricPath):
        def __call__(self, s, order=0):
            s = np.atleast_1d(np.asarray(s, dtype=float))
            q, d1, d2 = path.evaluate(s * path.tf)
            out = [q, d1 * path.tf, d2 * path.tf ** 2][order]
            return out

        @property
        def dof(self):
            return path.n

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

    robot = robot or fb.Robot.default()
    v, a = np.asarray(robot.max_velocity), np.asarray(robot.max_acceleration)
    ss = np.linspace(0.0, 1.0, grid)
    cons = [ta.constraint.JointVelocityConstraint(np.column_stack([-v, v])),
            ta.constraint.JointAccelerationConstraint(np.column_stack([-a, a]))]
    if torque is not None:
        t = np.asarray(torque, dtype=float)
        cons.append(ta.constraint.JointTorqueConstraint(
            lambda q, qd, qdd: fb.joint_torques(robot, q, qd, qdd), np.column_stack([-t, t]),
            np.zeros(path.n), discretization_scheme=ta.constraint.DiscretizationType.Interpolation))
    inst = ta.algorithm.TOPPRA(cons, Path(), gridpoints=ss)
    sdd, sd, _ = inst.compute_parameterization(0, 0)
    assert sd is not None
    return float(np.sum(2 * np.diff(ss) / (sd[:-1] + sd[1:])))


@pytest.mark.parametrize("k", [0, 1, 2])
def test_durations_agree_with_toppra(robot, k):
    rng = np.random.default_rng(k)
    coeffs = None if k == 0 else rng.uniform(-0.5, 0.5, (7, k))
    path = fb.JointTrajectory(robot, THETA0, THETAF, coeffs, tf=30.0)
    ours = fb.retime(path, grid=1000).duration
    theirs = toppra_duration(path, 1000)
    assert abs(ours - theirs) <= 0.01 * theirs, (ours, theirs)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_torque_limited_durations_agree_with_toppra(robot, k):
    """Torque limits at half of what the rate-limited fastest motion asks: toppra's
    JointTorqueConstraint on fbswarm's inverse dynamics gives the same duration within 1%."""
    rng = np.random.default_rng(10 + k)
    coeffs = None if k == 0 else rng.uniform(-0.5, 0.5, (7, k))
    path = fb.JointTrajectory(robot, THETA0, THETAF, coeffs, tf=30.0)
    fast = fb.retime(path, grid=1000)
    assert not fast.torque_limited
    t = np.linspace(0.0, fast.duration, 4001)
    limits = 0.5 * np.abs(fb.joint_torques(robot, *fast.evaluate(t))).max(axis=0)
    limited = robot.with_max_torque(limits)
    lpath = fb.JointTrajectory(limited, THETA0, THETAF, coeffs, tf=30.0)
    ours = fb.retime(lpath, grid=1000)
    assert ours.torque_limited and ours.duration > 1.1 * fast.duration
    theirs = toppra_duration(lpath, 1000, robot=limited, torque=limits)
    assert abs(ours.duration - theirs) <= 0.01 * theirs, (ours.duration, theirs)
    # The rates alone, asked for on the limited robot, give back the fast law.
    assert fb.retime(lpath, grid=1000, torque=False).duration == pytest.approx(fast.duration, rel=1e-12)


def test_bad_input_is_an_fbswarm_error_naming_the_field(robot):
    d = robot.to_dict()
    d["joints"][2]["max_acceleration"] = float("inf")
    free = fb.Robot.from_dict(d)
    path = fb.JointTrajectory(free, THETA0, THETAF)
    with pytest.raises(FbswarmError) as e:
        fb.retime(path)
    assert e.value.loc == ("robot", "joints", 2, "max_acceleration") and "finite" in e.value.msg
    still = fb.JointTrajectory(robot, THETA0, THETA0)
    with pytest.raises(FbswarmError) as e:
        fb.retime(still)
    assert e.value.loc == ("trajectory",) and "does not move" in e.value.msg
    for grid in (2, -1, 0.5):
        with pytest.raises((FbswarmError, TypeError)) as e:
            fb.retime(fb.JointTrajectory(robot, THETA0, THETAF), grid=grid)
        assert not isinstance(e.value, FbswarmError) or e.value.loc == ("grid",)
    with pytest.raises(FbswarmError) as e:
        fb.retime("plan")
    assert e.value.loc == ("plan",)
    with pytest.raises(FbswarmError) as e:
        fb.rollout(robot, "traj")
    assert e.value.loc == ("traj",)


def test_a_path_that_stops_inside_is_two_rest_to_rest_motions(robot):
    # Joint 1 goes out and back (θ0 = θf, one shape term): its path velocity vanishes at
    # s = 1/2 and it must stop there, so the fastest law is two bang-bang profiles.
    coeffs = np.zeros((7, 1))
    coeffs[0, 0] = 0.3
    path = fb.JointTrajectory(robot, THETA0, THETA0, coeffs, tf=30.0)
    q, dq, _ = path.evaluate(15.0)
    assert abs(dq[0]) < 1e-12
    exact = 2 * bang_bang(abs(q[0] - THETA0[0]), 0.2, 0.1)
    rt = fb.retime(path, grid=2000)
    assert -1e-9 < (rt.duration - exact) / exact < 1.5e-3


def test_a_retimed_trajectory_pickles_and_reports(robot):
    path = fb.JointTrajectory(robot, THETA0, THETAF, SHAPED[:, :1], tf=30.0)
    rt = fb.retime(path, grid=300)
    back = pickle.loads(pickle.dumps(rt))
    assert back.duration == rt.duration and len(back.grid) == 300
    np.testing.assert_array_equal(back.evaluate(1.0)[1], rt.evaluate(1.0)[1])
    assert rt.times[0] == 0 and rt.times[-1] == rt.duration and np.all(np.diff(rt.times) > 0)
    assert rt.grid[0] == 0 and rt.grid[-1] == 1 and len(rt.sdot) == 300
    assert "RetimedTrajectory(n=7" in repr(rt) and rt.path.tf == 30.0 and rt.robot == robot
    v, a = rt.peak_rates(20000)
    np.testing.assert_allclose(v, rt.peak_velocity, rtol=1e-4)


@pytest.mark.slow
def test_run_fastest_saves_the_retimed_motion_beside_the_plan(tmp_path):
    cfg_path = tmp_path / "plan.toml"
    # [output] fastest = true (the config's switch; run --fastest is the same)
    cfg_path.write_text((EXAMPLES / "joint.toml").read_text().replace("maxiter = 100", "maxiter = 4")
                        .replace("popsize = 30", "popsize = 6")
                        .replace('dir = "out/joint"', 'dir = "out/joint"\nfastest = true\nplots = false'))
    out = tmp_path / "result"
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(cfg_path), "--out", str(out),
                           "--seed", "7", "--quiet"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "fastest (retimed)" in proc.stdout
    res = json.loads((out / "result.json").read_text())
    fast = res["fastest"]
    assert fast["duration_s"] <= fast["tf_min_s"] * (1 + 1e-9) and fast["tf_s"] == res["tf"]
    assert res["retimed_duration_s"] == pytest.approx(fast["duration_s"], rel=1e-12)
    assert fast["max_excess"] <= 1e-9
    assert abs(fast["base_final_rotation_rad"] - res["base_final_rotation_rad"]) <= 1e-9
    # The recorded peaks are read off different samples (200 uniform steps against 999 in
    # time), each refined by a parabola; the converged comparison is
    # test_the_base_motion_is_the_uniform_plans.
    assert abs(fast["base_peak_rotation_rad"] - res["base_peak_rotation_rad"]) <= 1e-6
    table = np.loadtxt(out / "trajectory_fastest.csv", delimiter=",", skiprows=1)
    assert table[-1, 0] == pytest.approx(fast["duration_s"])
    np.testing.assert_allclose(table[-1, 1:8], res["final_theta"], atol=1e-12)
    v = np.max(np.abs(table[:, 8:15]), axis=0)
    assert np.all(v <= 0.2 * (1 + 1e-9))


# The uniform law at t_f,min is a law within the limits: the fastest one is never longer.

PLAN_X = np.array([-0.49045078, -0.37265736, -0.55841748, 1.07323554, -0.51325517, 0.45506693,
                   -0.54955135])


@pytest.fixture(scope="module")
def small_plan():
    return fb.PlanningProblem("joint", shape_terms=1)


@pytest.mark.parametrize("grid", [3, 4, 5, 6, 8, 20, 1000])
def test_the_retimed_motion_is_never_longer_than_the_uniform_law(small_plan, grid):
    # The joint plan that gave 47.1, 47.3, 95.0, 44.1 and 31.8 s at grids 3..8 against a
    # uniform t_f,min of 30 s.
    path = small_plan.trajectory(PLAN_X)
    rt = fb.retime(path, grid=grid)
    assert rt.duration <= rt.tf_min * (1 + 1e-12), (grid, rt.duration, rt.tf_min)
    assert rt.law in ("topp-ra", "uniform") and rt.max_excess <= 1e-9
    rv, ra = rates_on(rt, rate=2000.0)
    assert rv <= 1 + 1e-9 and ra <= 1 + 1e-9
    if grid <= 8:
        assert rt.law == "uniform" and rt.duration == pytest.approx(rt.tf_min, rel=1e-12)
    if grid == 1000:
        assert rt.law == "topp-ra" and rt.duration < 0.9 * rt.tf_min
    back = pickle.loads(pickle.dumps(rt))
    assert back.law == rt.law and back.duration == rt.duration


def test_a_coarse_grid_on_the_default_plan_takes_the_uniform_law():
    # The default scenario's straight path (its plan is alike): grid 3 gave 56.1 s, grid 20
    # 30.9 s against t_f,min = 30 s.
    prob = fb.PlanningProblem.from_config(fb.config.default())
    path = prob.trajectory(prob.straight())
    for grid in (3, 20):
        rt = fb.retime(path, grid=grid)
        assert rt.duration <= rt.tf_min * (1 + 1e-12), (grid, rt.duration, rt.tf_min)


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None)
@given(grid=st.integers(3, 400), seed=st.integers(0, 2**32 - 1), k=st.integers(0, 2))
def test_any_grid_gives_a_law_no_longer_than_the_uniform_one(grid, seed, k):
    robot = fb.Robot.default()
    rng = np.random.default_rng(seed)
    thetaf = THETA0 + rng.uniform(-0.8, 0.8, 7)
    coeffs = rng.uniform(-0.4, 0.4, (7, k)) if k else None
    path = fb.JointTrajectory(robot, THETA0, thetaf, coeffs, tf=30.0)
    rt = fb.retime(path, grid=grid)
    # Where the uniform law wins, its duration is t_f,min computed another way: equal to
    # round-off (seen 1.4e-12 relative), so the bound allows 1e-10.
    assert rt.duration <= rt.tf_min * (1 + 1e-10), (grid, rt.duration, rt.tf_min, rt.law)
    assert rt.max_excess <= 1e-9


@pytest.mark.parametrize("bad", [None, "path", 5, fb.Robot.default()])
def test_retime_of_no_trajectory_is_an_fbswarm_error_at_traj(bad):
    with pytest.raises(FbswarmError) as e:
        fb._core.retime(bad)
    assert e.value.loc == ("traj",)
    # A RetimedTrajectory's pickle whose path was tampered with rebuilds through the same check.
    f, args = fb.retime(fb.JointTrajectory(fb.Robot.default(), THETA0, THETAF), grid=50).__reduce__()

    class Tampered:
        def __reduce__(self):
            return f, (bad, *args[1:])

    with pytest.raises(FbswarmError) as e:
        pickle.loads(pickle.dumps(Tampered()))
    assert e.value.loc == ("traj",)
