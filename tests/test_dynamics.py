"""Joint torques of the free-floating system against MuJoCo's and Pinocchio's dynamics of the
same model, their scaling with the duration, and the torque limits' input checks."""

import math
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb
import reference as ref
from test_validate import random_robot

PANDA = Path(__file__).parent / "data" / "panda.urdf"
BASE = {"mass": 200.0, "inertia": [[20.0, 0, 0], [0, 25.0, 0], [0, 0, 30.0]]}


def _panda(**kw):
    with pytest.warns(fb.FbswarmWarning):
        return fb.Robot.from_urdf(PANDA, base=BASE, tip_link="panda_link8", **kw)


ROBOTS = [("default", fb.Robot.default),
          ("modified", lambda: random_robot(1)),
          ("general", lambda: fb.Robot.from_dict(ref.random_robot_dict(np.random.default_rng(3), 5, "general"))),
          ("panda", _panda)]


def _states(robot, rng, count=20):
    n = robot.n
    lo, hi = np.asarray(robot.lower_limits), np.asarray(robot.upper_limits)
    for _ in range(count):
        yield rng.uniform(lo, hi), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)


@pytest.mark.parametrize("name,make", ROBOTS, ids=[r[0] for r in ROBOTS])
def test_torques_equal_mujoco_inverse_dynamics(name, make):
    """``mj_inverse`` on the same model (free joint, base velocity and acceleration from
    fbswarm): its arm forces are fbswarm's torques and its base forces are zero."""
    mj = pytest.importorskip("mujoco")
    from fbswarm.validate import mujoco_model

    robot = make()
    mm = mujoco_model(robot)
    m, d = mm.model, mj.MjData(mm.model)
    f = mm.free_qvel
    rng = np.random.default_rng(7)
    worst_arm = worst_base = 0.0
    for q, dq, ddq in _states(robot, rng):
        tw = fb.base_twist(robot, q, dq)
        acc = fb.base_acceleration(robot, q, dq, ddq)
        d.qpos[mm.free_qpos:mm.free_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[mm.hinge_qpos] = q
        # Free joint: linear velocity and acceleration of the body origin (the base CoM) in the
        # world frame, angular ones in the body frame; both are the base frame here.
        d.qvel[f:f + 6] = tw
        d.qvel[mm.hinge_qvel] = dq
        d.qacc[f:f + 6] = acc
        d.qacc[mm.hinge_qvel] = ddq
        mj.mj_inverse(m, d)
        tau = fb.joint_torques(robot, q, dq, ddq)
        scale = np.abs(tau).max()
        worst_arm = max(worst_arm, np.abs(d.qfrc_inverse[mm.hinge_qvel] - tau).max() / scale)
        worst_base = max(worst_base, np.abs(d.qfrc_inverse[f:f + 6]).max() / scale)
    assert worst_arm <= 1e-9, worst_arm
    assert worst_base <= 1e-9, worst_base


@pytest.mark.parametrize("name,make", ROBOTS[:3], ids=[r[0] for r in ROBOTS[:3]])
def test_pinocchio_forward_dynamics_gives_back_the_accelerations(name, make, tmp_path):
    """Pinocchio's ``aba`` with a free-flyer root, fbswarm's torques and no base wrench gives
    back θ̈ and the base acceleration."""
    pin = pytest.importorskip("pinocchio")
    from coal_model import urdf

    robot = make()
    path = tmp_path / "check.urdf"
    path.write_text(urdf(robot))
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion.Zero()
    data = model.createData()
    # Pinocchio's joint angle is θ + offset (the URDF's joints are the general form's at 0).
    offsets = np.array([j.get("offset", 0.0) for j in robot.to_general().to_dict()["joints"]])
    rng = np.random.default_rng(11)
    for q, dq, ddq in _states(robot, rng, 10):
        tw = fb.base_twist(robot, q, dq)
        acc = fb.base_acceleration(robot, q, dq, ddq)
        qq = np.concatenate([[0, 0, 0, 0, 0, 0, 1], q + offsets])
        v = np.concatenate([tw, dq])
        tau = fb.joint_torques(robot, q, dq, ddq)
        a = pin.aba(model, data, qq, v, np.concatenate([np.zeros(6), tau]))
        assert np.abs(a[6:] - ddq).max() <= 1e-9 * max(1.0, np.abs(ddq).max())
        # Pinocchio's free-flyer acceleration is spatial: the classical one adds ω × v.
        classical = a[:3] + np.cross(tw[3:], tw[:3])
        assert np.abs(classical - acc[:3]).max() <= 1e-9 * max(1e-3, np.abs(acc).max())
        assert np.abs(a[3:6] - acc[3:]).max() <= 1e-9 * max(1e-3, np.abs(acc).max())


def test_torques_scale_with_the_inverse_square_of_the_duration():
    """The same geometric path at duration T: θ̇ ∝ 1/T, θ̈ ∝ 1/T², so τ ∝ 1/T² exactly (the
    torques are H* θ̈ + c* θ̇, quadratic in the rates)."""
    robot = fb.Robot.default()
    theta0 = np.array([0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    thetaf = np.array([0.8, 0.9, -0.5, 1.6, 0.4, 0.1, 0.3])
    coeffs = np.full((7, 2), 0.1)
    a = fb.JointTrajectory(robot, theta0, thetaf, coeffs, tf=10.0)
    b = fb.JointTrajectory(robot, theta0, thetaf, coeffs, tf=25.0)
    s = np.linspace(0.0, 1.0, 41)
    ta = fb.joint_torques(robot, *a.evaluate(s * 10.0))
    tb = fb.joint_torques(robot, *b.evaluate(s * 25.0))
    assert np.abs(ta).max() > 0
    assert np.allclose(tb * 25.0**2, ta * 10.0**2, rtol=1e-12, atol=1e-12 * np.abs(ta).max() * 100)


def test_a_rollout_records_the_torques():
    robot = fb.Robot.default()
    traj = fb.JointTrajectory(robot, np.zeros(7), np.full(7, 0.4), tf=10.0)
    ro = fb.rollout(robot, traj, steps=50)
    assert ro.torques.shape == (51, 7)
    expected = fb.joint_torques(robot, ro.theta, ro.dtheta, ro.ddtheta)
    assert np.array_equal(ro.torques, expected)
    assert np.array_equal(ro.peak_torques, np.abs(expected).max(axis=0))
    # Rest to rest: no torque at either end.
    assert np.abs(ro.torques[[0, -1]]).max() <= 1e-12 * np.abs(expected).max()


def test_joint_torques_takes_one_state_or_arrays():
    robot = fb.Robot.default()
    q = np.zeros((3, 7))
    assert fb.joint_torques(robot, q[0], q[0], q[0]).shape == (7,)
    assert fb.joint_torques(robot, q, q, q).shape == (3, 7)
    with pytest.raises(fb.FbswarmError, match="theta") as e:
        fb.joint_torques(robot, np.zeros(6), np.zeros(6), np.zeros(6))
    assert e.value.loc == ("theta",)
    with pytest.raises(fb.FbswarmError, match="same shape"):
        fb.joint_torques(robot, q, q[:2], q)
    bad = q.copy()
    bad[1, 2] = math.nan
    with pytest.raises(fb.FbswarmError, match="finite") as e:
        fb.joint_torques(robot, q, bad, q)
    assert e.value.loc == ("dtheta", 1, 2)


def test_torque_limits_from_files_dicts_and_urdf():
    robot = fb.Robot.default()
    assert np.all(np.isinf(robot.max_torque))
    limited = robot.with_max_torque([2.0, 5.0, 3.0, 4.0, 0.2, 0.3, 0.01])
    assert limited.max_torque.tolist() == [2.0, 5.0, 3.0, 4.0, 0.2, 0.3, 0.01]
    again = fb.Robot.from_dict(limited.to_dict())
    assert again == limited
    assert robot.with_max_torque(7.0).max_torque.tolist() == [7.0] * 7
    assert np.isinf(robot.with_max_torque(math.inf).max_torque).all()
    # The Panda's <limit effort>, and max_torque= in place of it.
    panda = _panda()
    assert panda.max_torque.tolist() == [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    assert _panda(max_torque=5.0).max_torque.tolist() == [5.0] * 7


@pytest.mark.parametrize("value,where", [(-1.0, ("max_torque",)), (math.nan, ("max_torque",)),
                                         (0.0, ("max_torque",)), ([1.0, 2.0], ("max_torque",)), ([1.0] * 6 + [-2.0], ("max_torque", 6))])
def test_bad_torque_limits_name_the_field(value, where):
    with pytest.raises(fb.FbswarmError) as e:
        fb.Robot.default().with_max_torque(value)
    assert e.value.loc == where


def test_a_bad_torque_limit_in_a_robot_dict_names_the_joint():
    d = fb.Robot.default().to_dict()
    d["joints"][3]["max_torque"] = -4.0
    with pytest.raises(fb.FbswarmError, match="max_torque") as e:
        fb.Robot.from_dict(d)
    assert "joints" in str(e.value.loc) and "3" in str(e.value.loc)


def test_a_urdf_joint_without_effort_warns(tmp_path):
    text = PANDA.read_text().replace('effort="12.0"', 'effort="0"')
    path = tmp_path / "panda.urdf"
    path.write_text(text)
    with pytest.warns(fb.FbswarmWarning) as caught:
        robot = fb.Robot.from_urdf(path, base=BASE, tip_link="panda_link8")
    torque = [w.message for w in caught if w.message.loc == ("max_torque",)]
    assert len(torque) == 1
    assert "panda_joint5" in torque[0].msg and "torque" in torque[0].msg
    assert np.isinf(robot.max_torque[4:]).all() and robot.max_torque[0] == 87.0


@pytest.fixture(scope="module")
def limited_plans():
    """A joint plan on the default robot, and the same task with torque limits at 70% of the
    peaks that plan asks."""
    kw = dict(popsize=8, maxiter=5, seed=3, starts=4, record_steps=100)
    free = fb.plan(fb.PlanningProblem(problem="joint", tf=20.0, clearance=0.0), **kw)
    limits = 0.7 * np.asarray(free.torque["peak_nm"])
    robot = fb.Robot.default().with_max_torque(limits)
    held = fb.plan(fb.PlanningProblem(problem="joint", robot=robot, tf=20.0, clearance=0.0), **kw)
    return free, held, limits


def test_a_plan_keeps_its_torque_limits(limited_plans):
    free, held, limits = limited_plans
    assert free.torque["ratio"] is None and free.torque["energy_j"] > 0
    assert held.feasible, held.feasibility
    f = held.feasibility
    assert f["torque"] <= 1e-9 and f["torque_ratio"] > 0.9  # a limit binds
    traj = held.trajectory
    t = np.linspace(0.0, traj.tf, 200_001)
    tau = fb.joint_torques(held.problem.robot, *traj.evaluate(t))
    assert (np.abs(tau) / limits).max() <= 1.0 + 1e-6
    assert held.torque["ratio"] == pytest.approx(f["torque_ratio"])
    # The summary says so; without limits it gives the peaks.
    assert "torque                 peak |τ|/limit" in held.text() and "limits kept" in held.text()
    assert "(no limits)" in free.text()
    rec = held.summary()
    assert rec["peak_torque_ratio"] == pytest.approx(f["torque_ratio"])
    assert len(rec["torque"]["peak_nm"]) == 7 and rec["torque"]["limit_nm"] == pytest.approx(limits.tolist())


def test_torque_limits_raise_the_duration_a_path_needs(limited_plans):
    free, _, limits = limited_plans
    # The free plan's path on the limited robot: its torques exceed the limits by 1/0.7, so
    # t_f,min grows by √(1/0.7) at least.
    robot = fb.Robot.default().with_max_torque(limits)
    prob = fb.PlanningProblem(problem="joint", robot=robot, tf=20.0, clearance=0.0)
    f = prob.feasibility(free.x)
    assert f["torque"] == pytest.approx(1 / 0.7 - 1, rel=1e-3)
    assert f["tf_min"] >= 20.0 * math.sqrt(1 / 0.7) * (1 - 1e-3)
    # The same path at that duration keeps them.
    longer = fb.PlanningProblem(problem="joint", robot=robot, tf=f["tf_min"] * (1 + 1e-9), clearance=0.0)
    assert longer.feasibility(free.x)["torque"] <= 1e-9


def test_the_iiwa_urdf_brings_its_torque_limits(tmp_path):
    """tests/data/iiwa14.urdf: the data sheet's efforts and velocities; no acceleration limits
    (a warning); a torque-limited retiming of a path keeps every limit at 10 kHz."""
    path = Path(__file__).parent / "data" / "iiwa14.urdf"
    with pytest.warns(fb.FbswarmWarning, match="acceleration") as caught:
        robot = fb.Robot.from_urdf(path, base=BASE)
    assert [w.message.loc for w in caught] == [("max_acceleration",)]
    assert robot.max_torque.tolist() == [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]
    assert np.degrees(robot.max_velocity) == pytest.approx([85, 85, 100, 75, 130, 135, 135])
    # With low torque limits the law is torque-bound; it keeps them between grid points.
    robot = fb.Robot.from_urdf(path, base=BASE, max_acceleration=10.0, max_torque=[8, 8, 4, 4, 1, 0.5, 0.5])
    traj = fb.JointTrajectory(robot, [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], [1.2, -0.3, 0.6, -0.4, 1.0, -0.6, 1.5],
                              tf=4.0)
    fast = fb.retime(traj, torque=False)
    held = fb.retime(traj)
    assert held.torque_limited and held.duration > 1.05 * fast.duration
    t = np.arange(0.0, held.duration, 1e-4)
    q, dq, ddq = held.evaluate(t)
    ratio = (np.abs(fb.joint_torques(robot, q, dq, ddq)) / robot.max_torque).max()
    assert 0.99 < ratio <= 1.0 + 1e-9
    assert (np.abs(dq) / robot.max_velocity).max() <= 1.0 + 1e-9
