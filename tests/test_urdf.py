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
    return fb.Robot.from_urdf(PANDA, base=BASE, **{"tip_link": "panda_link8", **kw})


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
