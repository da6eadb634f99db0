"""``validate``: the MuJoCo model matches fbswarm's kinematics, a plan's replay in MuJoCo agrees
with fbswarm's rollout, a wrong robot is caught, and the command line reports it."""

import json
import shutil
import sys

import numpy as np
import pytest

import fbswarm as fb
import reference as ref
from fbswarm import cli


@pytest.fixture(scope="module")
def mj():
    return pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def run_dir(mj, tmp_path_factory, small_config):
    """A folder written by ``run --validate`` for a small joint plan on the default robot."""
    tmp = tmp_path_factory.mktemp("validate")
    cfg, out = small_config(tmp, problem="joint", tf=30.0)
    assert cli.main(["run", str(cfg), "--quiet", "--validate"]) in (0, 3)
    return out


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _box_inertia(rng, mass):
    a, b, c = rng.uniform(0.2, 1.5, 3)
    R = _rotation(rng)
    return R @ np.diag([mass * (b * b + c * c), mass * (a * a + c * c), mass * (a * a + b * b)]) @ R.T / 12


def random_robot(seed, n=5, convention="modified"):
    """A robot with random DH rows, offsets, mount, tool and full (rotated) inertias."""
    rng = np.random.default_rng(seed)
    joints = [{"alpha": float(rng.uniform(-3, 3)), "a": float(rng.uniform(-1, 1)),
               "d": float(rng.uniform(-1, 1)), "offset": float(rng.uniform(-1, 1)),
               "limits": [-2.5, 2.5],
               "link": {"mass": float(rng.uniform(1, 10)), "com": rng.uniform(-0.5, 0.5, 3).tolist(),
                        "inertia": _box_inertia(rng, 2.0).tolist()}} for _ in range(n)]
    return fb.Robot.from_dict({
        "convention": convention, "base": {"mass": 100.0, "inertia": _box_inertia(rng, 100.0).tolist()},
        "mount": {"position": rng.uniform(-1, 1, 3).tolist(), "rotation": _rotation(rng).tolist()},
        "joints": joints,
        "tool": {"position": rng.uniform(-0.3, 0.3, 3).tolist(), "rotation": _rotation(rng).tolist()}})


ROBOTS = [("default", fb.Robot.default), ("modified", lambda: random_robot(1)),
          ("standard", lambda: random_robot(2, n=4, convention="standard")),
          ("general", lambda: fb.Robot.from_dict(
              ref.random_robot_dict(np.random.default_rng(3), 5, "general")))]


@pytest.mark.parametrize("name,make", ROBOTS, ids=[r[0] for r in ROBOTS])
def test_the_mujoco_model_has_fbswarm_kinematics(mj, name, make):
    from fbswarm.validate import Simulator, check_link_frames, mujoco_model

    robot = make()
    assert check_link_frames(robot) < 1e-12  # link mass properties live in kinematics' frames
    sim = Simulator(mujoco_model(robot))
    rng = np.random.default_rng(5)
    for _ in range(5):
        theta = rng.uniform(robot.lower_limits, robot.upper_limits)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        pos = rng.normal(size=3)
        k = fb.kinematics(robot, theta, base_quat=quat.tolist(), base_pos=pos.tolist())
        frames = np.asarray(k.frames)
        pose = sim.pose(pos, quat, theta)
        np.testing.assert_allclose(pose.body_pos[0], pos, atol=1e-12)
        np.testing.assert_allclose(pose.body_pos[1:], frames[1:, :3, 3], atol=1e-12)
        np.testing.assert_allclose(pose.body_rot[1:], frames[1:, :3, :3], atol=1e-12)
        np.testing.assert_allclose(pose.com, np.asarray(k.com), atol=1e-12)
        np.testing.assert_allclose(pose.axes, np.asarray(k.axes), atol=1e-12)
        np.testing.assert_allclose(pose.anchors, np.asarray(k.axis_points), atol=1e-12)
        np.testing.assert_allclose(pose.ee_pos, np.asarray(k.ee_pos), atol=1e-12)
        np.testing.assert_allclose(pose.ee_rot, np.asarray(k.ee_frame)[:3, :3], atol=1e-12)


@pytest.mark.parametrize("name,make", ROBOTS[:2], ids=[r[0] for r in ROBOTS[:2]])
def test_the_zero_momentum_base_velocity_is_fbswarms_base_twist(mj, name, make):
    """MuJoCo's free joint: linear velocity in the world frame, angular in the body frame."""
    from fbswarm.animate import quat_matrix
    from fbswarm.validate import Simulator, mujoco_model

    robot = make()
    mm = mujoco_model(robot)
    assert np.all(mm.model.opt.gravity == 0) and mm.model.ngeom == 0
    assert np.all(mm.model.dof_armature == 0)
    assert mm.model.body_subtreemass[mm.bodies[0]] == pytest.approx(robot.total_mass, rel=1e-14)
    sim = Simulator(mm)
    rng = np.random.default_rng(7)
    for _ in range(3):
        theta = rng.uniform(robot.lower_limits, robot.upper_limits)
        dtheta = rng.uniform(-0.2, 0.2, robot.n)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        v = sim.base_velocity(rng.normal(size=3), quat, theta, dtheta)
        twist = np.concatenate([v[:3], quat_matrix(quat) @ v[3:]])
        ref = fb.base_twist(robot, theta, dtheta, base_quat=quat.tolist())
        np.testing.assert_allclose(twist, ref, atol=1e-13 * np.abs(ref).max())


def test_a_plan_and_mujoco_agree(run_dir):
    """The folder of ``run --validate``: validate.json written there, agreement far below 1e-8."""
    saved = json.loads((run_dir / "validate.json").read_text())
    assert saved["passed"] and saved["failures"] == []
    v = fb.validate(run_dir)
    assert v.passed() and v.passed(1e-8)
    assert v.joint_source.startswith("the trajectory rebuilt")
    assert v.base_attitude_max <= 1e-10 and v.base_attitude_final <= v.base_attitude_max
    assert v.ee_attitude_max <= 1e-10
    assert v.base_position_max <= 1e-10 and v.ee_position_max <= 1e-9
    assert v.theta_max == 0.0
    assert v.replay_attitude_error <= 1e-12
    assert not v.passed(1e-20)
    assert saved["base_attitude_max"] == pytest.approx(v.base_attitude_max, rel=1e-6, abs=1e-15)


def test_a_plan_result_and_a_folder_without_config(mj, tmp_path):
    """A ``PlanResult`` replays its own trajectory; its folder (no config in result.json) is
    replayed from trajectory.csv by quintic Hermite interpolation."""
    res = fb.plan(fb.PlanningProblem(problem="joint", tf=10.0), popsize=6, maxiter=2, seed=1,
                  refine=False, record_steps=100)
    v = fb.validate(res)
    assert v.passed() and v.base_attitude_max <= 1e-10
    assert v.joint_source == "the plan's trajectory"
    res.save(tmp_path, plots=False)
    assert json.loads((tmp_path / "result.json").read_text())["config"] is None
    w = fb.validate(tmp_path)
    assert w.joint_source.startswith("quintic Hermite")
    assert w.passed() and w.base_attitude_max <= 1e-10
    assert (tmp_path / "validate.json").is_file()


def test_the_replay_error_estimate_is_honest(mj):
    """A coarse replay's estimated errors (attitude and position) are within a factor 1.5 of
    its true errors (against a fine replay; measured: within 1%)."""
    from fbswarm.validate import _angles, _trajectory_joint, replay

    robot = fb.Robot.default()
    traj = fb.JointTrajectory(robot, [0, 0.5, 0, 1.0, 0, 0.5, 0], [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4],
                              coeffs=np.array([[0.2], [-0.1], [0.15], [0.05], [-0.2], [0.1], [0.0]]), tf=10.0)
    t = np.linspace(0.0, 10.0, 21)
    q0, p0 = np.array([1.0, 0, 0, 0]), np.zeros(3)
    coarse = replay(robot, _trajectory_joint(traj), t, p0, q0, replay_tol=1e-3, min_steps=40, max_doublings=1)
    fine = replay(robot, _trajectory_joint(traj), t, p0, q0, min_steps=640)
    true = float(np.max(_angles(coarse.base_quat, fine.base_quat)))
    true_pos = float(np.max(np.linalg.norm(coarse.base_pos - fine.base_pos, axis=1)))
    assert coarse.steps == 80 and fine.attitude_error < 1e-3 * true
    assert coarse.attitude_error / 1.5 <= true <= 1.5 * coarse.attitude_error
    assert coarse.position_error / 1.5 <= true_pos <= 1.5 * coarse.position_error


@pytest.mark.slow
def test_a_wrong_robot_is_caught(run_dir, tmp_path, capsys):
    """The base mass changed (400 -> 401 kg) in the robot recorded in result.json."""
    bad = tmp_path / "bad"
    shutil.copytree(run_dir, bad)
    summary = json.loads((bad / "result.json").read_text())
    robot = fb.Robot.default().to_dict()
    robot["base"]["mass"] = 401.0
    summary["config"]["robot"] = robot
    (bad / "result.json").write_text(json.dumps(summary))
    v = fb.validate(bad, save=False)
    assert not v.passed()
    assert v.base_attitude_max > 1e3 * v.tol and v.base_position_max > 1e3 * v.tol
    assert any("base attitude" in f for f in v.failures())
    assert json.loads((bad / "validate.json").read_text())["passed"] is True  # save=False: the copy's
    assert cli.main(["validate", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "FAILED" in out
    assert json.loads((bad / "validate.json").read_text())["passed"] is False


@pytest.mark.slow
def test_cli_validate_prints_the_table(run_dir, capsys):
    assert cli.main(["validate", str(run_dir)]) == 0
    out = capsys.readouterr().out
    for label in ("base attitude (rad)", "base position (m)", "end-effector position (m)",
                  "end-effector attitude (rad)", "PASSED"):
        assert label in out
    assert cli.main(["validate", str(run_dir), "--tol", "1e-30"]) == 1
    capsys.readouterr()


def test_cli_validate_user_errors_are_one_line_and_exit_2(run_dir, tmp_path, capsys):
    garbled = tmp_path / "garbled"
    shutil.copytree(run_dir, garbled)
    (garbled / "result.json").write_text("{not json")
    bad_csv = tmp_path / "bad_csv"
    shutil.copytree(run_dir, bad_csv)
    (bad_csv / "trajectory.csv").write_text("t,theta1\n0.0,zero\n")
    empty = tmp_path / "empty"
    empty.mkdir()
    for folder in (tmp_path / "nowhere", empty, garbled, bad_csv):
        assert cli.main(["validate", str(folder)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, err
        assert str(folder) in err
    with pytest.raises(SystemExit) as exc:
        cli.main(["validate", str(run_dir), "--tol", "-1"])
    assert exc.value.code == 2
    assert "--tol" in capsys.readouterr().err


def test_without_mujoco_the_error_says_how_to_install(monkeypatch, tmp_path, capsys):
    from fbswarm.validate import _mujoco

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    with pytest.raises(ImportError, match=r'pip install "fbswarm\[verify\]"'):
        _mujoco()
    assert cli.main(["validate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "fbswarm[verify]" in err and err.count("\n") == 1
    assert cli.main(["run", "--validate", "--quiet"]) == 2  # before planning
    assert "fbswarm[verify]" in capsys.readouterr().err


@pytest.mark.slow
def test_the_retimed_plan_and_mujoco_agree(mj, tmp_path, small_config, capsys):
    # run --fastest --validate checks both motions; validate DIR --fastest rebuilds the retimed
    # trajectory from result.json and replays it again.
    cfg, out = small_config(tmp_path, problem="joint", tf=30.0)
    assert cli.main(["run", str(cfg), "--quiet", "--fastest", "--validate"]) in (0, 3)
    rep = json.loads((out / "validate_fastest.json").read_text())
    assert rep["passed"], rep["failures"]
    # The retimed motion is no longer than the shortest uniform timing of the same path (the
    # small search's plan need not keep the limits at t_f = 30 s).
    tf_min = json.loads((out / "result.json").read_text())["tf_min_s"]
    assert rep["tf"] < tf_min and "retimed" in rep["joint_source"]
    assert cli.main(["validate", str(out), "--fastest"]) == 0
    assert "the retimed trajectory rebuilt from result.json" in capsys.readouterr().out


@pytest.fixture(scope="module")
def fastest_dir(tmp_path_factory, small_config):
    """A folder written by ``run --fastest`` (no MuJoCo needed to write it)."""
    tmp = tmp_path_factory.mktemp("fastest")
    cfg, out = small_config(tmp, problem="joint", tf=30.0)
    assert cli.main(["run", str(cfg), "--quiet", "--fastest"]) in (0, 3)
    return out


@pytest.mark.parametrize("block, field", [
    ([1], "fastest"), ("fast", "fastest"), (5, "fastest"),
    ({"grid": 500}, "fastest.grid"), ({"grid": 1000000}, "fastest.grid"), ({"grid": True}, "fastest.grid"),
    ({"grid": "1000"}, "fastest.grid"), ({"grid": 2}, "fastest.grid"), ({}, "fastest.grid"),
])
def test_a_damaged_fastest_block_is_one_line_before_any_rebuild(mj, fastest_dir, tmp_path, capsys, block, field):
    import time

    folder = tmp_path / "d"
    shutil.copytree(fastest_dir, folder)
    res = json.loads((folder / "result.json").read_text())
    res["fastest"] = block
    (folder / "result.json").write_text(json.dumps(res))
    t0 = time.perf_counter()
    assert cli.main(["validate", str(folder), "--fastest"]) == 2
    assert time.perf_counter() - t0 < 20  # not a rebuild at a wrong grid and a long replay
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"result.json: {field}" in err, err


def test_a_fastest_block_that_does_not_rebuild_its_table_is_refused(mj, fastest_dir, tmp_path, capsys):
    folder = tmp_path / "d"
    shutil.copytree(fastest_dir, folder)
    res = json.loads((folder / "result.json").read_text())
    res["fastest"]["duration_s"] *= 1.5
    (folder / "result.json").write_text(json.dumps(res))
    assert cli.main(["validate", str(folder), "--fastest"]) == 2
    assert "fastest.duration_s" in capsys.readouterr().err
    res["fastest"]["duration_s"] /= 1.5
    res["x"][0] += 0.1  # another path: its law lasts otherwise
    (folder / "result.json").write_text(json.dumps(res))
    assert cli.main(["validate", str(folder), "--fastest"]) == 2
    assert "does not rebuild" in capsys.readouterr().err


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_VALUES = st.none() | st.booleans() | st.integers(-10, 10**7) | st.floats() | st.text(max_size=4) | st.lists(
    st.integers(), max_size=2)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_damage_to_the_fastest_block_is_an_error_or_a_check(fastest_dir, tmp_path_factory, data):
    from fbswarm import results
    from fbswarm.planning import FASTEST_CSV

    folder = tmp_path_factory.mktemp("fz")
    shutil.copytree(fastest_dir, folder, dirs_exist_ok=True)
    res = json.loads((folder / "result.json").read_text())
    block = res["fastest"]
    if data.draw(st.booleans()):
        res["fastest"] = data.draw(_VALUES | st.dictionaries(st.sampled_from(sorted(block)), _VALUES, max_size=3))
    else:
        key = data.draw(st.sampled_from(["grid", "duration_s"]))
        block[key] = data.draw(_VALUES)
    (folder / "result.json").write_text(json.dumps(res))
    try:
        saved = results.read(folder, FASTEST_CSV)
        grid = saved.fastest_grid()
    except fb.FbswarmError as exc:
        assert exc.file == str(folder / "result.json") and exc.loc[0] == "fastest", exc
        return
    # What passes the check is the table's own grid and duration.
    table = np.loadtxt(folder / FASTEST_CSV, delimiter=",", skiprows=1)
    assert 3 <= grid and (len(table) - 1) % (grid - 1) == 0
