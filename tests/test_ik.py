"""Inverse kinematics and pose-only targets: solutions checked by forward kinematics, the
straight paths to other final configurations as starts, and bad poses named."""

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import config

THETA0 = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0]
THETAF = [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4]


def quat_to_matrix(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def pose_error(robot, q, pos, quat):
    """Position error (m) and attitude error angle (rad) of configuration q, by forward
    kinematics: the angle of conj(quat) ⊗ ee_quat, 2 atan2(|vec|, |w|)."""
    k = fb.kinematics(robot, q)
    w0, v0 = quat[0], -np.asarray(quat[1:])
    w1, v1 = k.ee_quat[0], np.asarray(k.ee_quat[1:])
    w = w0 * w1 - v0 @ v1
    v = w0 * v1 + w1 * v0 + np.cross(v0, v1)
    return float(np.linalg.norm(k.ee_pos - pos)), 2 * np.arctan2(np.linalg.norm(v), abs(w))


@pytest.fixture(scope="module")
def robot():
    return fb.Robot.default()


def test_solutions_reach_the_pose_by_forward_kinematics_and_keep_the_limits(robot):
    rng = np.random.default_rng(3)
    lo, hi = robot.lower_limits, robot.upper_limits
    for _ in range(5):
        q = rng.uniform(lo, hi)
        k = fb.kinematics(robot, q)
        sols = fb.inverse_kinematics(robot, (k.ee_pos, k.ee_quat), near=THETA0)
        assert len(sols) >= 3
        for s in sols:
            assert s.reached
            ep, ea = pose_error(robot, s.angles, k.ee_pos, k.ee_quat)
            assert ep <= 1e-10 and ea <= 1e-10
            assert abs(ep - s.position_error) < 1e-13
            assert np.all(s.angles >= lo) and np.all(s.angles <= hi)
        gaps = [np.max(np.abs(a.angles - b.angles)) for i, a in enumerate(sols) for b in sols[i + 1:]]
        assert min(gaps) > 0.1
        # Nearest to `near` first.
        d = [np.max(np.abs(s.angles - THETA0)) for s in sols]
        assert d == sorted(d)


def test_a_rotation_matrix_and_its_quaternion_give_the_same_solutions(robot):
    k = fb.kinematics(robot, THETAF)
    by_quat = fb.inverse_kinematics(robot, (k.ee_pos, k.ee_quat), near=THETA0)
    by_matrix = fb.inverse_kinematics(robot, (k.ee_pos, quat_to_matrix(k.ee_quat)), near=THETA0)
    assert len(by_quat) == len(by_matrix)
    for a, b in zip(by_quat, by_matrix):
        assert np.max(np.abs(a.angles - b.angles)) < 1e-8


def test_an_unreachable_pose_gives_the_best_attempt_with_its_residual(robot):
    sols = fb.inverse_kinematics(robot, ([30.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
    assert len(sols) == 1 and not sols[0].reached and sols[0].position_error > 20


@pytest.mark.parametrize("rotation, loc", [
    ([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]], "target.rotation"),  # not orthonormal
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]], "target.rotation"),  # a reflection
    ([0.0, 0.0, 0.0, 0.0], "target.rotation"),  # zero quaternion
    ([float("nan"), 0.0, 0.0, 1.0], "target.rotation"),
    ([1.0, 0.0, 0.0], "target.rotation"),  # neither shape
])
def test_malformed_rotations_name_the_field(robot, rotation, loc):
    for call in (lambda: fb.inverse_kinematics(robot, ([0.5, 0.0, 1.0], rotation)),
                 lambda: fb.PlanningProblem("cartesian", target=([0.5, 0.0, 1.0], rotation))):
        with pytest.raises(fb.FbswarmError) as e:
            call()
        assert ".".join(map(str, e.value.loc)) == loc, e.value


def test_malformed_positions_and_options_name_the_field(robot):
    q = [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(fb.FbswarmError) as e:
        fb.PlanningProblem("cartesian", target=([float("nan"), 0.0, 1.0], q))
    assert e.value.loc == ("target", "position")
    with pytest.raises(fb.FbswarmError) as e:
        fb.inverse_kinematics(robot, ([0.5, 0.0, 1.0], q), near=[0.0] * 6)
    assert e.value.loc == ("near",)
    with pytest.raises(fb.FbswarmError) as e:
        fb.inverse_kinematics(robot, ([0.5, 0.0, 1.0], q), max_solutions=0)
    assert e.value.loc == ("max_solutions",)
    with pytest.raises(fb.FbswarmError) as e:
        fb.inverse_kinematics(robot, "pose")
    assert e.value.loc == ("target",)


def test_a_pose_only_target_starts_from_the_nearest_configuration_that_reaches_it(robot):
    k = fb.kinematics(robot, THETAF)
    pose_only = fb.PlanningProblem("cartesian", target=(k.ee_pos, k.ee_quat))
    assert pose_only.core.thetaf is None and pose_only.reach is None
    finals = pose_only.finals
    assert finals.shape[0] >= 3 and finals.shape[1] == 7
    straight = pose_only.straight()[:7]
    assert np.array_equal(straight, finals[0])
    assert pose_error(robot, straight, k.ee_pos, k.ee_quat)[0] < 1e-10
    # Its other final configurations are straight-path starts of the local stage, after the
    # straight path and before the uniform draws.
    starts = pose_only.core.multistart_starts(8, 1)
    extra = pose_only.core.final_starts(fb._core.FINAL_STARTS)
    assert len(extra) == fb._core.FINAL_STARTS
    assert [list(s) for s in starts[1:1 + len(extra)]] == [list(s) for s in extra]
    for s in extra:
        assert np.all(np.asarray(s)[7:] == 0)
        assert pose_error(robot, np.asarray(s)[:7], k.ee_pos, k.ee_quat)[0] < 1e-10
    given = fb.PlanningProblem("cartesian", thetaf=THETAF)
    assert np.array_equal(given.straight()[:7], THETAF)


def test_the_local_box_is_wider_than_the_swarm_box_unless_bounds_are_given():
    p = fb.PlanningProblem("cartesian", thetaf=THETAF)
    lo, hi = p.bounds
    nlo, nhi = p.core.nlp_bounds
    assert np.array_equal(nlo[:7], lo[:7]) and np.array_equal(nhi[:7], hi[:7])
    assert np.allclose(nhi[7:], 4 * hi[7:]) and np.allclose(nlo[7:], 4 * lo[7:])
    given = np.column_stack([lo, hi])
    q = fb.PlanningProblem("cartesian", thetaf=THETAF, bounds=given)
    assert np.array_equal(q.core.nlp_bounds[1], hi)


def test_a_pose_only_config_target_with_a_rotation_matrix(tmp_path, robot):
    k = fb.kinematics(robot, THETAF)
    m = quat_to_matrix(k.ee_quat)
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]" for r in m)
    text = (f'[scenario]\nproblem = "cartesian"\ntf = 30.0\n[scenario.target]\n'
            f'position = [{", ".join(repr(float(v)) for v in k.ee_pos)}]\nrotation = [{rows}]\n')
    path = tmp_path / "pose.toml"
    path.write_text(text)
    cfg = config.load(path)
    assert cfg.thetaf is None
    p = fb.PlanningProblem.from_config(cfg)
    assert p.core.thetaf is None
    assert np.allclose(p.target[1], k.ee_quat, atol=1e-12) or np.allclose(p.target[1], -k.ee_quat, atol=1e-12)
    # The config round-trips through its dict form.
    again = config.from_dict(config.to_dict(cfg))
    assert again.target_quat == cfg.target_quat
    path.write_text(text.replace("rotation = ", "quat = [1.0, 0.0, 0.0, 0.0]\nrotation = "))
    with pytest.raises(fb.FbswarmError) as e:
        config.load(path)
    assert "target" in ".".join(map(str, e.value.loc))


@pytest.mark.slow
def test_a_pose_only_target_plans_as_well_as_the_same_target_with_thetaf():
    k = fb.kinematics(fb.Robot.default(), THETAF)
    given = fb.plan(fb.PlanningProblem("cartesian", thetaf=THETAF), seed=3)
    pose = fb.plan(fb.PlanningProblem("cartesian", target=(k.ee_pos, k.ee_quat)), seed=3)
    for r in (given, pose):
        assert r.feasible
        assert np.degrees(r.final_rotation) < 1e-4
    assert "other final configurations" in pose.result.message


@pytest.mark.slow
def test_an_unreachable_target_plans_infeasibly_and_says_why():
    p = fb.PlanningProblem("cartesian", target=([30.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
    assert p.reach is not None and p.reach[0] > 20 and len(p.finals) == 0
    r = fb.plan(p, seed=1, popsize=10, maxiter=10, starts=4)
    assert not r.feasible
    text = r.text()
    assert "out of reach" in text
    assert r.summary()["target_reach"]["position_m"] > 20
