"""Collision geometry and clearance: distances against closed forms and against coal (through
Pinocchio, on a model built from a URDF written from the robot's numbers), gradients against
central differences, URDF <collision> import, bad input, the dense check between the NLP's
nodes, and a plan that keeps its margin everywhere."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb

TH0 = np.array([0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0])


def test_the_default_robot_starts_clear_of_its_base_by_the_shoulder_height():
    # Link 3's capsule starts at joint 2, 0.6 m above the mount on the cube's top face (z =
    # 0.75 m); its cap of 0.08 m leaves 0.6 − 0.08 = 0.52 m.
    c = fb.clearance(fb.Robot.default(), TH0)
    assert c["pair"] == ("base", "link3")
    assert c["distance"] == pytest.approx(0.52, abs=1e-12)
    assert np.allclose(c["points"][0], [0, 0, 0.75], atol=1e-9)
    assert np.allclose(c["normal"], [0, 0, 1], atol=1e-9)


def test_the_clearance_gradient_matches_central_differences():
    robot = fb.Robot.default()
    rng = np.random.default_rng(4)
    checked = 0
    while checked < 20:
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        c = fb.clearance(robot, q)
        h = 1e-6
        fd = np.empty(7)
        same = True
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            up, down = fb.clearance(robot, q + dq), fb.clearance(robot, q - dq)
            same &= up["pair"] == c["pair"] == down["pair"]
            fd[i] = (up["distance"] - down["distance"]) / (2 * h)
        if not same:  # a switch of the closest pair: not differentiable there
            continue
        np.testing.assert_allclose(c["gradient"], fd, atol=1e-6)
        checked += 1


def test_distances_agree_with_coal_on_1000_configurations(tmp_path):
    pytest.importorskip("pinocchio")
    from coal_model import CoalModel

    robot = fb.Robot.default()
    model = CoalModel(robot, tmp_path)
    rng = np.random.default_rng(1)
    apart, overlap = [], []
    for _ in range(1000):
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        theirs = model.distances(q)
        for d in fb.distances(robot, q):
            (apart if d["distance"] > 0 else overlap).append((d["distance"], theirs[d["pair"]]))
    apart, overlap = np.array(apart), np.array(overlap)
    # Measured: 1.1e-10 m apart (5974 distances).
    assert len(apart) > 5000 and np.abs(apart[:, 0] - apart[:, 1]).max() <= 1e-6
    # Overlaps agree on their sign; depths where capsule axes meet come from a polyhedron
    # within 3.4% of the radii (src/collision.rs).
    assert np.all(overlap[:, 1] < 1e-9) and np.abs(overlap[:, 0] - overlap[:, 1]).max() <= 0.01


def _shapes_robot():
    """The default robot with a sphere, a cylinder and a box among its shapes."""
    d = fb.Robot.default().to_dict()
    d["joints"][1]["link"]["shapes"] = [{"type": "sphere", "radius": 0.12}]
    d["joints"][3]["link"]["shapes"] = [{"type": "cylinder", "radius": 0.1, "length": 0.3}]
    d["joints"][5]["link"]["shapes"] = [{"type": "box", "size": [0.2, 0.15, 0.1],
                                          "origin": {"position": [0.0, 0.05, 0.0]}}]
    d["base_shape"].append({"type": "box", "size": [3.0, 1.0, 0.02], "origin": {"position": [0, 0, -0.5]}})
    return fb.Robot.from_dict(d)


def test_spheres_cylinders_and_boxes_agree_with_coal(tmp_path):
    pytest.importorskip("pinocchio")
    from coal_model import CoalModel

    robot = _shapes_robot()
    model = CoalModel(robot, tmp_path)
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(300):
        q = rng.uniform(robot.lower_limits, robot.upper_limits)
        theirs = model.distances(q)
        for d in fb.distances(robot, q):
            if d["distance"] > 0:  # penetration depths of curved shapes differ by method
                worst = max(worst, abs(d["distance"] - theirs[d["pair"]]))
            else:
                assert theirs[d["pair"]] < 1e-9, (d, theirs[d["pair"]])
    # Measured: 3.4e-6 m, where GJK on the cylinder (a curved support map) stops; spheres,
    # boxes and capsules agree to 1e-10.
    assert worst <= 1e-5, worst


def test_allowed_pairs_are_skipped_and_bodies_that_meet_at_a_joint_never_checked():
    robot = fb.Robot.default()
    assert ("base", "link1") not in robot.checked_pairs and ("link5", "link7") not in robot.checked_pairs
    d = robot.to_dict()
    d["allowed_pairs"] = [["link7", "base"]]
    fewer = fb.Robot.from_dict(d)
    assert set(robot.checked_pairs) - set(fewer.checked_pairs) == {("base", "link7")}
    q = TH0.copy()
    assert all(x["pair"] != ("base", "link7") for x in fb.distances(fewer, q))


@pytest.mark.parametrize("edit,loc", [
    (lambda d: d.update(allowed_pairs=[["base", "gripper"]]), ("allowed_pairs", 0, 1)),
    (lambda d: d["joints"][0]["link"]["shapes"].append({"type": "cone", "radius": 1}), ("joints", 0, "link", "shapes", 1)),
    (lambda d: d["joints"][0]["link"]["shapes"].append({"type": "sphere", "radius": -1}),
     ("joints", 0, "link", "shapes", 1, "radius")),
    (lambda d: d["base_shape"].append({"type": "box", "size": [1, 0, 1]}), ("base_shape", 1, "size", 1)),
    (lambda d: d["base_shape"].append({"type": "convex", "points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}),
     ("base_shape", 1, "points")),
])
def test_bad_geometry_is_an_error_naming_the_field(edit, loc):
    d = fb.Robot.default().to_dict()
    edit(d)
    with pytest.raises(fb.FbswarmError) as e:
        fb.Robot.from_dict(d)
    assert e.value.loc[:len(loc)] == loc, e.value


def test_a_negative_margin_is_an_error_at_clearance(tmp_path):
    with pytest.raises(fb.FbswarmError) as e:
        fb.PlanningProblem(clearance=-0.01)
    assert e.value.loc == ("clearance",)
    cfg = tmp_path / "plan.toml"
    cfg.write_text("[scenario]\nclearance = -1\n")
    with pytest.raises(fb.FbswarmError) as e:
        fb.plan(str(cfg))
    assert e.value.loc == ("scenario", "clearance")


def test_the_dense_check_catches_a_collision_between_the_nodes():
    # One rollout step: four clearance nodes. A path drawn from the box (fixed seed) that keeps
    # the margin at all four but passes link 7 through the base between them.
    p = fb.PlanningProblem("cartesian", steps=1, shape_terms=2)
    lo, hi = p.bounds
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = lo + (hi - lo) * rng.uniform(size=p.dim)
        rows = p.core.nlp_eval(p.core.nlp_start(x))["ci"][-len(p.core.clearance_taus):]
        f = p.feasibility(x)
        if rows.min() >= 0 and f["clearance_m"] > 0.1:
            break
    else:
        pytest.fail("no path between the nodes found")
    assert not f["feasible"]
    taus = p.core.clearance_taus
    t = f["clearance_time"] / p.tf
    assert np.all(np.abs(taus - t) > 0.01), (taus, t)
    dense = fb.path_clearance(p.trajectory(x))
    assert dense["distance"] == pytest.approx(f["clearance_distance_m"], abs=1e-6)
    assert dense["distance"] < 0.05


def test_a_robot_without_geometry_says_its_clearance_was_not_checked():
    d = fb.Robot.default().to_dict()
    d.pop("base_shape")
    for j in d["joints"]:
        j["link"].pop("shapes", None)
    robot = fb.Robot.from_dict(d)
    assert not robot.has_geometry and robot.checked_pairs == []
    res = fb.plan(fb.PlanningProblem("joint", robot=robot, shape_terms=1), method="local", starts=2)
    assert res.problem.clearance is None and res.clearance is None
    assert "clearance              not checked: the robot has no two bodies" in res.text()
    assert res.summary()["clearance"] is None


URDF = """<robot name="shapes">
  <link name="sat"><inertial><mass value="300"/><inertia ixx="50" iyy="50" izz="50" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.5"/><geometry><box size="1 1 1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="sat"/><child link="upper"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="0.5"/></joint>
  <link name="upper"><inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.3"/><geometry><cylinder radius="0.05" length="0.6"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.6"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="0.5"/></joint>
  <link name="fore"><inertial><mass value="3"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.25"/><geometry><capsule radius="0.04" length="0.5"/></geometry></collision></link>
  <joint name="j3" type="fixed"><parent link="fore"/><child link="hand"/><origin xyz="0 0 0.5"/></joint>
  <link name="hand"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><geometry><mesh filename="MESH"/></geometry></collision></link>
</robot>"""

STL = """solid tet
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 0.1 0 0
  vertex 0 0.1 0
 endloop
endfacet
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 0 0 0.1
  vertex 0.1 0 0
 endloop
endfacet
facet normal 1 1 1
 outer loop
  vertex 0.1 0 0
  vertex 0 0.1 0
  vertex 0 0 0.1
 endloop
endfacet
facet normal -1 0 0
 outer loop
  vertex 0 0 0
  vertex 0 0.1 0
  vertex 0 0 0.1
 endloop
endfacet
endsolid tet
"""


def _urdf(tmp_path, mesh):
    (tmp_path / "meshes").mkdir(exist_ok=True)
    (tmp_path / "meshes" / "tet.stl").write_text(STL)
    path = tmp_path / "arm.urdf"
    path.write_text(URDF.replace("MESH", mesh))
    return path


def test_urdf_collision_elements_become_the_links_shapes(tmp_path):
    path = _urdf(tmp_path, "meshes/tet.stl")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fb.FbswarmWarning)
        robot = fb.Robot.from_urdf(path, max_acceleration=0.1)
    assert robot.body_names == ["base", "upper", "fore"]
    shapes = fb.collision_shapes(robot, [0.0, 0.0])
    kinds = [(s["body"], s["type"]) for s in shapes]
    assert kinds == [("base", "box"), ("upper", "cylinder"), ("fore", "capsule"), ("fore", "sphere"),
                     ("fore", "convex")]
    # The fixed hand rides on the forearm: its sphere 0.5 m up the forearm, 0.7 m above the
    # mount, which is 0.1 m above the satellite link's frame.
    hand = shapes[3]["pose"]
    assert np.allclose(hand[:3, 3] - shapes[0]["pose"][:3, 3], [0, 0, 0.5 + 0.6 + 0.1 + 0.5], atol=1e-12)
    hull = shapes[4]["points"]
    assert len(hull) == 4 and np.allclose(sorted(map(tuple, hull)), sorted([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]))
    # The base and the forearm do not meet at a joint: they are checked.
    assert ("base", "fore") in robot.checked_pairs


def test_a_missing_mesh_is_an_error_naming_the_file_or_is_skipped_with_a_warning(tmp_path):
    path = _urdf(tmp_path, "package://arm_description/meshes/gone.stl")
    with pytest.raises(fb.FbswarmError, match="gone.stl") as e:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fb.FbswarmWarning)
            fb.Robot.from_urdf(path, max_acceleration=0.1)
    assert "missing_meshes" in str(e.value)
    with pytest.warns(fb.FbswarmWarning, match="'hand'") as caught:
        robot = fb.Robot.from_urdf(path, max_acceleration=0.1, missing_meshes="skip")
    assert any(w.message.loc == ("missing_meshes",) for w in caught)
    assert [s["type"] for s in fb.collision_shapes(robot, [0, 0]) if s["body"] == "fore"] == ["capsule", "sphere"]
    with pytest.raises(fb.FbswarmError) as e:
        fb.Robot.from_urdf(path, missing_meshes="ignore")
    assert e.value.loc == ("missing_meshes",)


@pytest.mark.slow
def test_the_default_plan_keeps_its_margin_at_every_node_and_at_10_khz(tmp_path):
    pytest.importorskip("pinocchio")
    from coal_model import CoalModel

    res = fb.plan(seed=1)
    assert res.feasible and res.problem.clearance == pytest.approx(0.05)
    assert np.degrees(res.final_rotation) <= 1e-4
    model = CoalModel(res.problem.robot, tmp_path)
    margin = res.problem.clearance - fb._core.CLEARANCE_TOLERANCE
    nodes = res.problem.core.clearance_taus * res.problem.tf
    dense = np.linspace(0.0, res.problem.tf, int(res.problem.tf * 10_000) + 1)
    least = np.inf
    for times in (nodes, dense):
        theta = res.trajectory.evaluate(times)[0]
        for q in theta:
            least = min(least, min(model.distances(q).values()))
    assert least >= margin, least
    assert "margin 50 mm kept" in res.text()


def test_the_frames_show_the_capsules_and_the_closest_pair():
    from fbswarm.frames import Motion, base_box, frames

    robot = fb.Robot.default()
    assert np.allclose(base_box(robot), [1.5, 1.5, 1.5])
    traj = fb.JointTrajectory(robot, TH0, [0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4], tf=10.0)
    roll = fb.rollout(robot, traj, steps=40)
    f = frames(Motion.from_rollout("plan", robot, roll), np.array([0.0, 5.0, 10.0]))
    # Links 1, 3, 5 and 7: four capsules, their radii, and the start's closest pair 0.52 m apart.
    assert f.capsules.shape == (3, 4, 2, 3) and np.allclose(f.radii, [0.08, 0.08, 0.08, 0.06])
    assert f.closest_distance[0] == pytest.approx(0.52)
    assert np.linalg.norm(f.closest[0, 1] - f.closest[0, 0]) == pytest.approx(0.52)
    # Link 1's axis starts on the mount, on the cube's top face, at the start.
    assert np.allclose(f.capsules[0, 0, 0], roll.base_pos[0] + [0, 0, 0.75], atol=1e-9)
