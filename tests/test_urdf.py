"""URDF import on the Franka Panda (tests/data/panda.urdf): kinematics against Franka's
modified-DH table, and the whole free-floating system against a MuJoCo model built from the
URDF file itself, with MuJoCo merging the fixed links."""

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb

PANDA = Path(__file__).parent / "data" / "panda.urdf"
BASE = {"mass": 200.0, "inertia": [[20.0, 0, 0], [0, 25.0, 0], [0, 0, 30.0]]}
#: Franka's modified-DH table (tests/data/README.md): a, d, alpha per joint; flange d.
DH = [(0, 0.333, 0), (0, 0, -math.pi / 2), (0, 0.316, math.pi / 2), (0.0825, 0, math.pi / 2),
      (-0.0825, 0.384, -math.pi / 2), (0, 0, math.pi / 2), (0.088, 0, math.pi / 2)]
FLANGE = 0.107


def panda(**kw):
    if "max_acceleration" in kw:
        return fb.Robot.from_urdf(PANDA, base=BASE, **{"tip_link": "panda_link8", **kw})
    # The Panda's URDF (1.0) has no acceleration limits: the import says so.
    with pytest.warns(fb.FbswarmWarning, match="no joint has an acceleration limit") as caught:
        robot = fb.Robot.from_urdf(PANDA, base=BASE, **{"tip_link": "panda_link8", **kw})
    assert [w.message.loc for w in caught] == [("max_acceleration",)]
    return robot


def test_the_panda_imports_with_its_limits_and_names():
    r = panda()
    assert r.n == 7 and r.convention == "general"
    assert [j["name"] for j in r.to_dict()["joints"]] == [f"panda_joint{k}" for k in range(1, 8)]
    np.testing.assert_allclose(r.max_velocity, [2.175] * 4 + [2.61] * 3)
    assert np.all(np.isinf(r.max_acceleration))
    np.testing.assert_allclose(r.lower_limits[3], -3.0718)
    r = panda(max_velocity=0.5, max_acceleration=[0.1] * 7)
    np.testing.assert_allclose(r.max_velocity, [0.5] * 7)
    assert fb.Robot.from_dict(r.to_dict()) == r


# ------------------------------------------------------------------------------------------
# What the import leaves to a default: warnings (a light root link, unlimited rates) and the
# error of a joint without angle limits, on small URDFs written here.
# ------------------------------------------------------------------------------------------

def _link(name, mass):
    return (f'<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{mass}"/>'
            '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.05"/></inertial></link>')


def _arm(path, root_mass=5.0, limit1='<limit lower="-2" upper="2" velocity="1" effort="1"/>',
         limit2='<limit lower="-2" upper="2" velocity="0.5" effort="1"/>', version=""):
    """A two-joint arm on a root link of ``root_mass`` kg (the arm: 10 + 8 kg)."""
    path.write_text(
        f'<robot name="two"{version}>' + _link("root", root_mass) + _link("l1", 10.0) + _link("l2", 8.0)
        + '<joint name="Joint_1" type="revolute"><parent link="root"/><child link="l1"/>'
        f'<origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>{limit1}</joint>'
        + '<joint name="Joint_2" type="revolute"><parent link="l1"/><child link="l2"/>'
        f'<origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>{limit2}</joint></robot>')
    return path


def _import(path, **kw):
    """The robot and the import's warnings, by location."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = fb.Robot.from_urdf(path, **kw)
    assert all(issubclass(w.category, fb.FbswarmWarning) for w in caught)
    return robot, {w.message.loc: w.message for w in caught}


SAT = {"mass": 300.0, "inertia": [[30.0, 0, 0], [0, 30.0, 0], [0, 0, 30.0]]}


def test_a_root_link_lighter_than_the_arm_taken_for_the_base_is_a_warning(tmp_path):
    path = _arm(tmp_path / "arm.urdf")
    robot, caught = _import(path, max_acceleration=1.0)
    assert list(caught) == [("base",)]
    w = caught[("base",)]
    # It names the link, its mass and the arm's, and how to give the satellite.
    assert "root link 'root'" in w.msg and "5 kg" in w.msg and "18 kg" in w.msg, w.msg
    assert "base = {mass = ..., inertia" in w.msg and "Robot.from_urdf" in w.msg, w.msg
    assert w.file == str(path) and str(w).startswith(f"{path}: base: ")
    assert robot.to_dict()["base"]["mass"] == 5.0  # the plan is still made, on that base
    # A named base link says so; a base given, or a root link heavier than the arm, is silent.
    _, caught = _import(path, base_link="root", max_acceleration=1.0)
    assert "base link 'root'" in caught[("base",)].msg
    assert _import(path, base=SAT, max_acceleration=1.0)[1] == {}
    assert _import(_arm(tmp_path / "heavy.urdf", root_mass=50.0), max_acceleration=1.0)[1] == {}


def test_unlimited_rates_are_warnings_that_name_the_joints(tmp_path):
    # Joint_2 without <limit velocity> (0: none); no file before URDF 1.2 limits accelerations.
    path = _arm(tmp_path / "arm.urdf", limit2='<limit lower="-2" upper="2" velocity="0" effort="1"/>')
    robot, caught = _import(path, base=SAT)
    assert set(caught) == {("max_velocity",), ("max_acceleration",)}
    v, a = caught[("max_velocity",)].msg, caught[("max_acceleration",)].msg
    assert v.startswith("joint 'Joint_2' has no velocity limit") and "<limit velocity>" in v, v
    assert "max_velocity = ..." in v and "rad/s" in v, v
    assert a.startswith("no joint has an acceleration limit") and "max_acceleration = ..." in a, a
    np.testing.assert_array_equal(robot.max_velocity, [1.0, np.inf])
    assert np.all(np.isinf(robot.max_acceleration))
    # Stated: no warning (inf states "no limit" on purpose).
    assert _import(path, base=SAT, max_velocity=[1.0, 2.0], max_acceleration=0.5)[1] == {}
    assert _import(path, base=SAT, max_velocity=np.inf, max_acceleration=np.inf)[1] == {}
    # URDF 1.2 states accelerations in <limit acceleration>, which the import takes.
    v12 = _arm(tmp_path / "v12.urdf", version=' version="1.2"',
               limit1='<limit lower="-2" upper="2" velocity="1" acceleration="0.3" effort="1"/>',
               limit2='<limit lower="-2" upper="2" velocity="1" acceleration="0.4" effort="1"/>')
    robot, caught = _import(v12, base=SAT)
    assert caught == {}
    np.testing.assert_array_equal(robot.max_acceleration, [0.3, 0.4])


def test_a_revolute_joint_without_limit_element_says_so_and_how_to_give_limits(tmp_path):
    path = _arm(tmp_path / "arm.urdf", limit1="")
    with pytest.raises(fb.FbswarmError) as e:
        fb.Robot.from_urdf(path, base=SAT, max_acceleration=1.0)
    msg = e.value.msg
    assert e.value.loc == ("urdf",) and e.value.file == str(path)
    assert "joint 'Joint_1' is revolute but has no <limit> element" in msg, msg
    assert 'limits = {"Joint_1" = [min, max]}' in msg and "Robot.from_urdf" in msg, msg
    assert "min must be below max" not in msg
    # As it says: the limits given, the robot imports (its velocity and torque limits, which the
    # <limit> element would state, are then missing).
    robot, caught = _import(path, base=SAT, max_acceleration=1.0, limits={"Joint_1": (-1.5, 1.5)})
    assert robot.lower_limits[0] == -1.5 and list(caught) == [("max_velocity",), ("max_torque",)]
    assert np.isinf(robot.max_torque[0]) and np.isfinite(robot.max_torque[1:]).all()
    # A <limit> that leaves no motion (lower = upper) says that instead.
    path = _arm(tmp_path / "locked.urdf", limit1='<limit lower="0.3" upper="0.3" velocity="1" effort="1"/>')
    with pytest.raises(fb.FbswarmError, match=r'lower="0.3" upper="0.3".*no motion.*limits = \{"Joint_1"'):
        fb.Robot.from_urdf(path, base=SAT, max_acceleration=1.0)


def test_a_configs_urdf_warnings_are_kept_planned_with_and_saved(tmp_path):
    from fbswarm import config

    _arm(tmp_path / "arm.urdf")
    cfg_file = tmp_path / "plan.toml"
    cfg_file.write_text('[robot]\nurdf = "arm.urdf"\n[scenario]\nproblem = "joint"\ntheta0 = [0.0, 0.0]\n'
                        'thetaf = [0.5, 0.3]\ntf = 5.0\nshape_terms = 1\n'
                        '[optimizer]\npopsize = 5\nmaxiter = 3\nstarts = 2\n')
    with pytest.warns(fb.FbswarmWarning) as caught:
        cfg = config.load(cfg_file)
    # Located in the config, in the order the import gave them.
    assert [w.message.loc for w in caught] == [("robot", "base"), ("robot", "max_acceleration")]
    assert all(w.message.file == str(cfg_file) for w in caught)
    assert [w.split(":")[0] for w in cfg.warnings] == ["robot.base", "robot.max_acceleration"]
    res = fb.plan(cfg)
    assert res.warnings() == [f"  warning: {w}" for w in cfg.warnings]
    text = res.text()
    assert "warning: robot.base: the root link 'root'" in text
    assert "base 5 kg, arm 18 kg" in text
    assert "rate limits            velocity [1, 0.5] rad/s, acceleration none (unlimited)" in text
    res.save(tmp_path / "out", plots=False)
    saved = __import__("json").loads((tmp_path / "out" / "result.json").read_text())
    assert saved["warnings"] == [f"warning: {w}" for w in cfg.warnings]


def test_several_leaves_without_a_tip_are_listed():
    with pytest.raises(ValueError, match="several leaves") as e:
        fb.Robot.from_urdf(PANDA, base=BASE)
    for leaf in ("panda_leftfinger", "panda_rightfinger", "panda_hand_tcp"):
        assert leaf in str(e.value)


def test_forward_kinematics_match_the_dh_table():
    dh = {
        "convention": "modified",
        "base": BASE,
        "joints": [{"alpha": al, "a": a, "d": d, "limits": [-3.1, 3.8],
                    "link": {"mass": 1.0, "com": [0, 0, 0], "inertia": np.eye(3).tolist()}}
                   for a, d, al in DH],
        "tool": {"position": [0, 0, FLANGE]},
    }
    # Both share the arm's root frame; fbswarm's base origin is the base CoM, so move the DH
    # robot's mount there too.
    r = panda()
    dh["mount"] = r.to_dict()["mount"]
    ref = fb.Robot.from_dict(dh)
    rng = np.random.default_rng(4)
    for _ in range(20):
        th = rng.uniform(-2.5, 2.5, 7)
        np.testing.assert_allclose(fb.kinematics(r, th).ee_frame, fb.kinematics(ref, th).ee_frame,
                                   atol=1e-12)


def test_the_tool_centre_point_carries_the_hand():
    flange, tcp = panda(), panda(tip_link="panda_hand_tcp")
    # Everything below the tip rides on link 7: the hand and the fingers, whichever tip.
    masses = [float(m.get("value")) for m in ET.parse(PANDA).getroot().iter("mass")]
    assert flange.total_mass == pytest.approx(BASE["mass"] + sum(masses[1:]), rel=1e-14)
    assert tcp.total_mass == pytest.approx(flange.total_mass, rel=1e-14)
    th = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
    # Franka's reference pose of the TCP, in the root link frame (the base frame's origin is
    # the base CoM, where the mount puts the root link frame).
    root = np.asarray(tcp.to_dict()["mount"]["position"])
    np.testing.assert_allclose(fb.kinematics(tcp, th).ee_pos - root, [0.306891, 0, 0.486882],
                               atol=5e-7)


# ------------------------------------------------------------------------------------------
# MuJoCo, from the URDF file: one body per link, fixed joints welded by MuJoCo itself.
# ------------------------------------------------------------------------------------------

def _rpy(rpy):
    r, p, y = rpy
    cx, sx, cy, sy, cz, sz = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _origin(el):
    o = el.find("origin")
    xyz = [0.0] * 3 if o is None else [float(v) for v in o.get("xyz", "0 0 0").split()]
    rpy = [0.0] * 3 if o is None else [float(v) for v in o.get("rpy", "0 0 0").split()]
    return np.array(xyz), _rpy(rpy)


def mujoco_from_urdf(mj, path, tip):
    """A free-floating MujocoModel of the URDF: the root link with a free joint, every other
    link a body (revolute: a hinge named joint1..; anything else welded), the tip a site."""
    from fbswarm.validate import MujocoModel, _mat2quat, _full_inertia

    root = ET.parse(path).getroot()
    links = {l.get("name"): l for l in root.findall("link")}
    joints = root.findall("joint")
    children = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
    base = (set(links) - {j.find("child").get("link") for j in joints}).pop()
    spec = mj.MjSpec()
    spec.compiler.alignfree = False
    spec.compiler.fusestatic = False
    spec.compiler.boundmass = spec.compiler.boundinertia = 0.0
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONTACT)

    def inertial(body, link, override=None):
        el = links[link].find("inertial")
        if el is None:
            return
        p, R = _origin(el)
        if override is not None:
            body.mass, I = override["mass"], np.asarray(override["inertia"])
        else:
            body.mass = float(el.find("mass").get("value"))
            a = {k: float(v) for k, v in el.find("inertia").attrib.items()}
            I = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]],
                          [a["ixz"], a["iyz"], a["izz"]]])
            I = R @ I @ R.T
        body.ipos = p.tolist()
        body.fullinertia = _full_inertia(I)
        body.explicitinertial = 1

    base_body = spec.worldbody.add_body(name="base")
    inertial(base_body, base, BASE)
    base_body.add_freejoint(name="base")
    count = [0]

    def grow(body, link):
        if link == tip:
            body.add_site(name="ee")
        for j in children.get(link, []):
            child = j.find("child").get("link")
            p, R = _origin(j)
            b = body.add_body(name=child, pos=p.tolist(), quat=_mat2quat(mj, R).tolist())
            inertial(b, child)
            if j.get("type") == "revolute":
                count[0] += 1
                ax = [float(v) for v in j.find("axis").get("xyz").split()]
                h = b.add_joint(name=f"joint{count[0]}", type=mj.mjtJoint.mjJNT_HINGE, axis=ax)
                h.limited = mj.mjtLimited.mjLIMITED_FALSE
            grow(b, child)

    grow(base_body, base)
    model = spec.compile()
    name = lambda kind, s: mj.mj_name2id(model, kind, s)
    jid = [name(mj.mjtObj.mjOBJ_JOINT, f"joint{k}") for k in range(1, count[0] + 1)]
    bodies = [name(mj.mjtObj.mjOBJ_BODY, "base")] + [int(model.jnt_bodyid[j]) for j in jid]
    free = name(mj.mjtObj.mjOBJ_JOINT, "base")
    return MujocoModel(model=model, bodies=bodies, ee_site=name(mj.mjtObj.mjOBJ_SITE, "ee"),
                       free_qpos=int(model.jnt_qposadr[free]), free_qvel=int(model.jnt_dofadr[free]),
                       hinge_qpos=np.asarray(model.jnt_qposadr[jid], dtype=int),
                       hinge_qvel=np.asarray(model.jnt_dofadr[jid], dtype=int))


@pytest.mark.parametrize("tip", ["panda_link8", "panda_hand_tcp"])
def test_the_panda_agrees_with_mujoco_built_from_the_urdf(tip):
    mj = pytest.importorskip("mujoco")
    from fbswarm.validate import Simulator, _base_rk4, _angles

    robot = panda(tip_link=tip)
    sim = Simulator(mujoco_from_urdf(mj, PANDA, tip))
    mount = np.asarray(robot.to_dict()["mount"]["position"])  # root link origin, base frame
    rng = np.random.default_rng(8)
    lo, hi = np.asarray(robot.lower_limits), np.asarray(robot.upper_limits)
    # Kinematics at random configurations and base poses: axes, anchors, the tip, and the
    # system CoM (which checks the merged masses).
    for _ in range(5):
        th = rng.uniform(lo, hi)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        pb = rng.normal(size=3)
        kin = fb.kinematics(robot, th, base_quat=q, base_pos=pb)
        R = np.asarray(fb.kinematics(robot, th, base_quat=q).frames)[0, :3, :3]  # base attitude
        pose = sim.pose(pb + R @ mount, q, th)
        np.testing.assert_allclose(pose.axes, kin.axes, atol=1e-12)
        d = pose.anchors - np.asarray(kin.axis_points)  # both on the axis line
        np.testing.assert_allclose(np.cross(d, kin.axes), 0.0, atol=1e-12)
        np.testing.assert_allclose(pose.ee_pos, kin.ee_pos, atol=1e-12)
        np.testing.assert_allclose(pose.ee_rot, np.asarray(kin.ee_frame)[:3, :3], atol=1e-12)
        mj.mj_comPos(sim.mm.model, sim.data)
        np.testing.assert_allclose(sim.data.subtree_com[sim.mm.bodies[0]], kin.system_com,
                                   atol=1e-12)
    # A motion: fbswarm's rollout against MuJoCo's momentum-conserving replay.
    th0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.5])
    thf = np.array([1.0, 0.3, -0.8, -1.2, 0.9, 2.4, -0.6])
    traj = fb.JointTrajectory(robot, th0, thf, rng.uniform(-0.5, 0.5, (7, 1)), 4.0)
    ro = fb.rollout(robot, traj, tol=1e-12)
    t = np.linspace(0.0, 4.0, 9)

    def joint(s):
        th, dth, _ = traj.evaluate(s)
        return np.asarray(th), np.asarray(dth)

    pos, quat = _base_rk4(sim, joint, t, mount.copy(), np.array([1.0, 0, 0, 0]), 200)
    assert ro.attitude_change > 0.01  # the base does turn (0.03 rad)
    ours = np.asarray(ro.base_quat)[-1]
    assert _angles(quat[-1:], ours[None])[0] < 1e-9
    R = np.asarray(fb.kinematics(robot, thf, base_quat=quat[-1]).frames)[0, :3, :3]
    np.testing.assert_allclose(pos[-1] - R @ mount, np.asarray(ro.base_pos)[-1], atol=1e-9)


def test_configs_take_a_urdf_relative_to_the_config(tmp_path):
    from fbswarm import config

    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "panda.urdf").write_text(PANDA.read_text())
    cfg_file = tmp_path / "plan.toml"
    cfg_file.write_text('[robot]\nurdf = "arms/panda.urdf"\ntip_link = "panda_link8"\n'
                        'base = { mass = 200.0, inertia = [[20.0, 0, 0], [0, 25.0, 0], [0, 0, 30.0]] }\n'
                        'max_acceleration = 0.3\n')
    cfg = config.load(cfg_file)
    assert fb.Robot.from_dict(cfg.robot) == panda(max_acceleration=0.3)
    cfg_file.write_text('[robot]\nurdf = "arms/panda.urdf"\ncolour = "red"\n')
    with pytest.raises(ValueError, match=r"robot\.colour"):
        config.load(cfg_file)
    cfg_file.write_text('[robot]\nurdf = "arms/panda.urdf"\n')
    with pytest.raises(fb.FbswarmError, match=r"robot\.tip_link: .*several leaves") as e:
        config.load(cfg_file)
    assert e.value.loc == ("robot", "tip_link")
    cfg_file.write_text('[robot]\nurdf = "arms/panda.urdf"\ntip_link = "panda_link8"\n'
                        'limits = { "panda_joint9" = [-1, 1] }\n')
    with pytest.raises(fb.FbswarmError, match="panda_joint9") as e:
        config.load(cfg_file)
    assert e.value.loc == ("robot", "limits", "panda_joint9")
    cfg_file.write_text('[robot]\nurdf = "missing.urdf"\n')
    with pytest.raises(ValueError, match="robot.urdf.*missing.urdf"):
        config.load(cfg_file)


@pytest.mark.slow
def test_the_panda_example_plans_and_validates(tmp_path):
    pytest.importorskip("mujoco")
    import subprocess
    import sys

    example = Path(__file__).parent.parent / "examples" / "panda.toml"
    out = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(example), "--out",
                          str(tmp_path / "o"), "--validate", "--quiet"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "PASSED" in out.stdout


def _deep(path, depth):
    path.write_text('<robot name="r"><link name="a">' + "<x>" * depth + "</x>" * depth + "</link></robot>")
    return path


@pytest.mark.parametrize("depth", [5_000, 20_000, 200_000])
def test_deeply_nested_urdf_is_an_error_at_urdf_not_a_crash(tmp_path, depth):
    # In a subprocess: a stack overflow kills the process, which fails the test instead of pytest.
    import subprocess
    import sys

    path = _deep(tmp_path / "d.urdf", depth)
    code = ("import fbswarm as fb\ntry:\n    fb.Robot.from_urdf(%r)\nexcept fb.FbswarmError as e:\n"
            "    print('LOC', e.loc, e.msg)\n") % str(path)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "LOC ('urdf',)" in proc.stdout and "nest" in proc.stdout, proc.stdout


@pytest.mark.slow
def test_a_deep_urdf_through_a_config_and_run_is_one_line(tmp_path):
    import subprocess
    import sys

    _deep(tmp_path / "d.urdf", 20_000)
    cfg = tmp_path / "c.toml"
    cfg.write_text('[robot]\nurdf = "d.urdf"\n[robot.base]\nmass = 100.0\ninertia = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n')
    with pytest.raises(fb.FbswarmError) as info:
        fb.config.load(cfg)
    assert "urdf" in str(info.value) and "nest" in str(info.value)
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(cfg), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "nest" in lines[0], proc.stderr
