"""An independent check of a plan: its replay in MuJoCo.

``validate(plan_or_dir)`` rebuilds the plan's robot as a MuJoCo model and replays the plan's
joint motion in it, then compares MuJoCo's base attitude, base position and end-effector pose
with fbswarm's recorded rollout at every recorded time (the final time and the largest
difference over time).

**The model** (``mujoco_model``) is built with ``mujoco.MjSpec`` (not MuJoCo's URDF import,
which fuses the root link into the world): the base is a body with a free joint whose frame is
the base frame, its origin at the base CoM (inertial position 0, full inertia); each link is a
child body with one hinge joint and the link's mass, CoM and full inertia in its own frame
{k}. The bodies are placed from fbswarm's kinematics at θ = 0 (body k relative to its parent =
inverse(parent frame) · frame k, hinge axis and anchor in body k's frame), so the model does
not depend on the robot's convention (standard or modified DH, joint offsets) and MuJoCo's
``qpos`` = θ is fbswarm's configuration θ. Zero gravity, no geometry (so no contacts), no joint
limits, springs, damping or armature. The end effector is a site on the last link.

**The replay.** Setting the arm's ``qpos`` alone would not move the base. With zero momentum,
the generalized momentum of the free joint (the system's linear momentum and its angular
momentum about the base origin) is zero: M_ff v_b + M_fa θ̇ = 0, with M = ``mj_fullM`` at the
current configuration. So at each time θ(t), θ̇(t) come from the plan's trajectory (the analytic
trajectory when it can be rebuilt, otherwise a quintic Hermite interpolation of θ, θ̇, θ̈ in
trajectory.csv), M_ff v_b = −M_fa θ̇ gives the free joint's velocity (MuJoCo's convention:
linear velocity of the body origin in the world frame, angular velocity in the body frame), and
the base pose (position, unit quaternion w, x, y, z) obeys ṗ = v, q̇ = ½ q ⊗ (0, ω). It is
integrated by classical fourth-order Runge–Kutta on (p, q), the quaternion renormalised after
each step, with m substeps between recorded times. **The replay's own error** is estimated by
step doubling: m doubles (from at least ``MIN_STEPS`` steps in all) until the replays with m and
2m substeps differ by at most 15 · ``replay_tol`` in attitude at every recorded time; the 2m
replay is kept, and its error estimate is that difference / 15 (Richardson, 2⁴ − 1; within 1%
of the true error in the tests). Both the attitude (rad) and position (m) estimates are
reported.

MuJoCo is an optional dependency: ``pip install "fbswarm[verify]"``.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fbswarm import _core, results
from fbswarm._rotation import angles as _angles
from fbswarm.errors import FbswarmError

#: Default tolerance (rad) of the attitude differences; positions get TOL × the robot's length
#: scale (m), the distance a TOL rotation moves a point at the arm's reach.
TOL = 1e-8
#: Target (rad) of the replay's own estimated attitude error.
REPLAY_TOL = 1e-12
#: Fewest Runge–Kutta steps of a replay, and the most doublings of the substeps.
MIN_STEPS = 400
MAX_DOUBLINGS = 8
#: Tolerance of the build-time check that fbswarm's link frames carry the link CoMs (m).
FRAME_CHECK_TOL = 1e-9

_INSTALL = 'validate needs MuJoCo: pip install "fbswarm[verify]" (mujoco>=4,<5)'


def _mujoco() -> Any:
    """The mujoco module, or an ImportError telling how to install it."""
    try:
        import mujoco  # type: ignore[import-untyped,import-not-found,unused-ignore]
    except ImportError as exc:
        raise ImportError(f"{_INSTALL}; {exc}") from None
    major = int(str(mujoco.__version__).split(".")[0])
    if major < 4:
        raise ImportError(f"{_INSTALL}; found mujoco {mujoco.__version__}")
    return mujoco


# ------------------------------------------------------------------------------------------
# Rigid transforms and quaternions (scalar first, Hamilton product)
# ------------------------------------------------------------------------------------------

def _inverse(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ p
    return out


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _mat2quat(mj: Any, R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mj.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


# ------------------------------------------------------------------------------------------
# The MuJoCo model
# ------------------------------------------------------------------------------------------

@dataclass
class MujocoModel:
    """A robot as a MuJoCo model: the compiled model, the ids of its bodies (base first) and
    of the end-effector site, and the qpos/qvel addresses of the free joint and the hinges."""

    model: Any
    bodies: list[int]
    ee_site: int
    free_qpos: int
    free_qvel: int
    hinge_qpos: np.ndarray
    hinge_qvel: np.ndarray

    @property
    def n(self) -> int:
        return len(self.bodies) - 1


def _full_inertia(inertia: Any) -> list[float]:
    """MuJoCo's ``fullinertia`` order: (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)."""
    I = np.asarray(inertia, dtype=float)
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


def check_link_frames(robot: _core.Robot) -> float:
    """Largest distance (m), over random configurations, between the link CoMs of
    ``fb.kinematics`` and each link's frame {k} applied to its ``com`` from ``to_dict()``: the
    check that the link mass properties are given in the frames ``kinematics`` returns.
    Raises FbswarmError when it exceeds ``FRAME_CHECK_TOL``."""
    d = robot.to_dict()
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(robot.lower_limits), np.asarray(robot.upper_limits)
    worst = 0.0
    for theta in (np.zeros(robot.n), *(rng.uniform(lo, hi) for _ in range(3))):
        kin = _core.kinematics(robot, theta)
        frames, com = np.asarray(kin.frames), np.asarray(kin.com)
        for k, joint in enumerate(d["joints"], start=1):
            c = frames[k, :3, :3] @ np.asarray(joint["link"]["com"], dtype=float) + frames[k, :3, 3]
            worst = max(worst, float(np.linalg.norm(c - com[k])))
        worst = max(worst, float(np.linalg.norm(com[0])))  # the base CoM is the base origin
    if worst > FRAME_CHECK_TOL:
        raise FbswarmError(("robot",), f"the link frames of fbswarm's kinematics do not carry the link CoMs "
                         f"(off by {worst:.3e} m): the MuJoCo model cannot be built from them")
    return worst


def mujoco_model(robot: _core.Robot) -> MujocoModel:
    """The robot as a free-floating MuJoCo model (see the module docstring), built with
    ``mujoco.MjSpec`` from fbswarm's kinematics at θ = 0."""
    mj = _mujoco()
    check_link_frames(robot)
    d = robot.to_dict()
    n = robot.n
    kin = _core.kinematics(robot, np.zeros(n))
    frames = np.asarray(kin.frames)  # {0} the mount, then the n link frames; base frame
    axes, points = np.asarray(kin.axes), np.asarray(kin.axis_points)

    spec = mj.MjSpec()
    spec.modelname = d.get("name") or "fbswarm"
    spec.compiler.alignfree = False  # keep the base body's frame the base frame
    spec.compiler.fusestatic = False
    spec.compiler.boundmass = 0.0
    spec.compiler.boundinertia = 0.0
    spec.compiler.balanceinertia = False
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_GRAVITY) | int(mj.mjtDisableBit.mjDSBL_CONTACT)

    base = d["base"]
    parent = spec.worldbody.add_body(name="base", mass=float(base["mass"]), ipos=[0.0, 0.0, 0.0],
                                     fullinertia=_full_inertia(base["inertia"]), explicitinertial=1)
    parent.add_freejoint(name="base")
    parent_frame = np.eye(4)
    for k, joint in enumerate(d["joints"], start=1):
        frame = frames[k]
        rel = _inverse(parent_frame) @ frame
        link = joint["link"]
        body = parent.add_body(name=f"link{k}", pos=rel[:3, 3].tolist(),
                               quat=_mat2quat(mj, rel[:3, :3]).tolist(), mass=float(link["mass"]),
                               ipos=[float(v) for v in link["com"]],
                               fullinertia=_full_inertia(link["inertia"]), explicitinertial=1)
        inv = _inverse(frame)
        axis = inv[:3, :3] @ axes[k - 1]
        anchor = inv[:3, :3] @ points[k - 1] + inv[:3, 3]
        hinge = body.add_joint(name=f"joint{k}", type=mj.mjtJoint.mjJNT_HINGE,
                               axis=(axis / np.linalg.norm(axis)).tolist(), pos=anchor.tolist())
        hinge.limited = mj.mjtLimited.mjLIMITED_FALSE
        hinge.armature = 0.0  # rotor inertia would enter M; springs, damping: 0 by default
        hinge.ref = 0.0  # qpos = 0 is the configuration built, θ = 0
        parent, parent_frame = body, frame
    tool = _inverse(parent_frame) @ np.asarray(kin.ee_frame)
    parent.add_site(name="ee", pos=tool[:3, 3].tolist(), quat=_mat2quat(mj, tool[:3, :3]).tolist())
    model = spec.compile()

    bodies = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, "base")]
    bodies += [mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, f"link{k}") for k in range(1, n + 1)]
    jid = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, f"joint{k}") for k in range(1, n + 1)]
    free = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, "base")
    return MujocoModel(model=model, bodies=bodies,
                       ee_site=mj.mj_name2id(model, mj.mjtObj.mjOBJ_SITE, "ee"),
                       free_qpos=int(model.jnt_qposadr[free]), free_qvel=int(model.jnt_dofadr[free]),
                       hinge_qpos=np.asarray(model.jnt_qposadr[jid], dtype=int),
                       hinge_qvel=np.asarray(model.jnt_dofadr[jid], dtype=int))


@dataclass
class Pose:
    """MuJoCo's kinematics at one configuration, in the world frame: body origins and
    rotations (base first), link CoMs, hinge axes and anchors, end-effector pose."""

    body_pos: np.ndarray
    body_rot: np.ndarray
    com: np.ndarray
    axes: np.ndarray
    anchors: np.ndarray
    ee_pos: np.ndarray
    ee_rot: np.ndarray


class Simulator:
    """A ``MujocoModel`` with its data: kinematics at a configuration, and the base velocity
    that keeps the momentum zero."""

    def __init__(self, mm: MujocoModel) -> None:
        self.mj = _mujoco()
        self.mm = mm
        self.data = self.mj.MjData(mm.model)
        nv = mm.model.nv
        self._M = np.zeros((nv, nv))
        f = mm.free_qvel
        self._free = np.arange(f, f + 6)
        self._joints = [self.mj.mj_name2id(mm.model, self.mj.mjtObj.mjOBJ_JOINT, f"joint{k}")
                        for k in range(1, mm.n + 1)]

    def set(self, base_pos: Any, base_quat: Any, theta: Any) -> None:
        q = self.data.qpos
        a = self.mm.free_qpos
        q[a:a + 3] = base_pos
        q[a + 3:a + 7] = base_quat
        q[self.mm.hinge_qpos] = theta

    def pose(self, base_pos: Any, base_quat: Any, theta: Any) -> Pose:
        self.set(base_pos, base_quat, theta)
        self.mj.mj_kinematics(self.mm.model, self.data)
        d, b, jid = self.data, self.mm.bodies, self._joints
        return Pose(body_pos=d.xpos[b].copy(), body_rot=d.xmat[b].reshape(-1, 3, 3).copy(),
                    com=d.xipos[b].copy(), axes=d.xaxis[jid].copy(), anchors=d.xanchor[jid].copy(),
                    ee_pos=d.site_xpos[self.mm.ee_site].copy(),
                    ee_rot=d.site_xmat[self.mm.ee_site].reshape(3, 3).copy())

    def base_velocity(self, base_pos: Any, base_quat: Any, theta: Any, dtheta: Any) -> np.ndarray:
        """The free joint's velocity (linear, world frame; angular, body frame) with zero
        momentum: the solution of M_ff v_b = −M_fa θ̇."""
        self.set(base_pos, base_quat, theta)
        m, d = self.mm.model, self.data
        self.mj.mj_fwdPosition(m, d)
        self.mj.mj_fullM(m, d, self._M)
        fa = self._M[np.ix_(self._free, self.mm.hinge_qvel)]
        ff = self._M[np.ix_(self._free, self._free)]
        return np.linalg.solve(ff, -fa @ np.asarray(dtheta, dtype=float))

    def torques(self, theta: Any, dtheta: Any, ddtheta: Any) -> np.ndarray:
        """MuJoCo's joint torques for the arm's (θ, θ̇, θ̈) with the base free: the base
        velocity from zero momentum, its acceleration from zero base force (M_ff a_b = −M_fa θ̈
        − c_f, c = ``qfrc_bias``), then ``mj_inverse``'s hinge forces."""
        m, d = self.mm.model, self.data
        unit = np.array([1.0, 0.0, 0.0, 0.0])
        vb = self.base_velocity(np.zeros(3), unit, theta, dtheta)  # also forms M
        d.qvel[self._free] = vb
        d.qvel[self.mm.hinge_qvel] = dtheta
        self.mj.mj_fwdVelocity(m, d)
        ff = self._M[np.ix_(self._free, self._free)]
        fa = self._M[np.ix_(self._free, self.mm.hinge_qvel)]
        ddtheta = np.asarray(ddtheta, dtype=float)
        d.qacc[self._free] = np.linalg.solve(ff, -fa @ ddtheta - d.qfrc_bias[self._free])
        d.qacc[self.mm.hinge_qvel] = ddtheta
        self.mj.mj_inverse(m, d)
        return d.qfrc_inverse[self.mm.hinge_qvel].copy()


# ------------------------------------------------------------------------------------------
# The replay
# ------------------------------------------------------------------------------------------

def _base_rk4(sim: Simulator, joint: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
              t: np.ndarray, pos0: np.ndarray, quat0: np.ndarray,
              substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Base position and quaternion at the times ``t``: classical RK4 on (p, q) with
    ``substeps`` steps per interval, the quaternion renormalised after each step."""
    h = np.diff(t) / substeps
    # Every stage time: the step starts, midpoints and ends (nodes at multiples of h/2).
    frac = np.arange(2 * substeps) / (2 * substeps)
    nodes = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    th, dth = joint(nodes)

    def f(i: int, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = sim.base_velocity(p, q, th[i], dth[i])
        return v[:3], 0.5 * _qmul(q, np.array([0.0, v[3], v[4], v[5]]))

    pos, quat = [pos0.copy()], [quat0 / np.linalg.norm(quat0)]
    p, q = pos[0], quat[0]
    node = 0
    for k in range(len(t) - 1):
        for _ in range(substeps):
            dt = h[k]
            kp1, kq1 = f(node, p, q)
            kp2, kq2 = f(node + 1, p + 0.5 * dt * kp1, q + 0.5 * dt * kq1)
            kp3, kq3 = f(node + 1, p + 0.5 * dt * kp2, q + 0.5 * dt * kq2)
            kp4, kq4 = f(node + 2, p + dt * kp3, q + dt * kq3)
            p = p + dt / 6.0 * (kp1 + 2.0 * kp2 + 2.0 * kp3 + kp4)
            q = q + dt / 6.0 * (kq1 + 2.0 * kq2 + 2.0 * kq3 + kq4)
            q = q / np.linalg.norm(q)
            node += 2
        pos.append(p)
        quat.append(q)
    return np.asarray(pos), np.asarray(quat)


def hermite_joint(t: np.ndarray, theta: np.ndarray, dtheta: np.ndarray,
                  ddtheta: np.ndarray) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """θ(t), θ̇(t) by quintic Hermite interpolation of recorded θ, θ̇, θ̈ (error O(h⁶) in θ,
    O(h⁵) in θ̇ for a row spacing h); held at the ends outside the rows."""
    t = np.asarray(t, dtype=float)

    def joint(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(np.asarray(s, dtype=float), t[0], t[-1])
        i = np.clip(np.searchsorted(t, s, side="right") - 1, 0, len(t) - 2)
        h = (t[i + 1] - t[i])[:, None]
        u = ((s - t[i])[:, None]) / h
        p0, p1 = theta[i], theta[i + 1]
        v0, v1 = dtheta[i] * h, dtheta[i + 1] * h
        a0, a1 = ddtheta[i] * h * h, ddtheta[i + 1] * h * h
        u2, u3, u4, u5 = u * u, u ** 3, u ** 4, u ** 5
        h00 = 1 - 10 * u3 + 15 * u4 - 6 * u5
        h10 = u - 6 * u3 + 8 * u4 - 3 * u5
        h20 = 0.5 * u2 - 1.5 * u3 + 1.5 * u4 - 0.5 * u5
        h01 = 10 * u3 - 15 * u4 + 6 * u5
        h11 = -4 * u3 + 7 * u4 - 3 * u5
        h21 = 0.5 * u3 - u4 + 0.5 * u5
        d00 = -30 * u2 + 60 * u3 - 30 * u4
        d10 = 1 - 18 * u2 + 32 * u3 - 15 * u4
        d20 = u - 4.5 * u2 + 6 * u3 - 2.5 * u4
        d01 = -d00
        d11 = -12 * u2 + 28 * u3 - 15 * u4
        d21 = 1.5 * u2 - 4 * u3 + 2.5 * u4
        th = h00 * p0 + h10 * v0 + h20 * a0 + h01 * p1 + h11 * v1 + h21 * a1
        dth = (d00 * p0 + d10 * v0 + d20 * a0 + d01 * p1 + d11 * v1 + d21 * a1) / h
        return th, dth

    return joint


def _trajectory_joint(traj: Any) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    def joint(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        th, dth, _ = traj.evaluate(np.asarray(s, dtype=float))
        return np.asarray(th), np.asarray(dth)

    return joint


@dataclass
class Replay:
    """A MuJoCo replay at the recorded times: base position and quaternion, end-effector
    position and quaternion, the RK4 substeps per interval and steps in all, and the
    estimated errors of the base attitude (rad) and position (m)."""

    t: np.ndarray
    theta: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    ee_pos: np.ndarray
    ee_quat: np.ndarray
    substeps: int
    steps: int
    attitude_error: float
    position_error: float


def replay(robot: _core.Robot, joint: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
           t: Any, base_pos0: Any, base_quat0: Any, replay_tol: float = REPLAY_TOL,
           min_steps: int = MIN_STEPS, max_doublings: int = MAX_DOUBLINGS) -> Replay:
    """Replays the joint motion ``joint(t) -> (θ, θ̇)`` in MuJoCo from the base pose
    (``base_pos0``, ``base_quat0``, scalar first) at ``t[0]`` and returns the base and
    end-effector poses at the times ``t`` (see the module docstring for the scheme and its
    error estimate)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.diff(t) > 0):
        raise FbswarmError(("t",), "needs at least 2 increasing times")
    sim = Simulator(mujoco_model(robot))
    p0, q0 = np.asarray(base_pos0, dtype=float), np.asarray(base_quat0, dtype=float)
    m = max(1, -(-int(min_steps) // (len(t) - 1)))
    prev = _base_rk4(sim, joint, t, p0, q0, m)
    for _ in range(max(1, max_doublings)):  # at least one doubling: the error estimate
        cur = _base_rk4(sim, joint, t, p0, q0, 2 * m)
        m *= 2
        att = float(np.max(_angles(prev[1], cur[1]))) / 15.0
        pos = float(np.max(np.linalg.norm(prev[0] - cur[0], axis=1))) / 15.0
        if att <= replay_tol:
            break
        prev = cur
    theta = joint(t)[0]
    ee_pos, ee_quat = [], []
    for p, q, th in zip(cur[0], cur[1], theta):
        pose = sim.pose(p, q, th)
        ee_pos.append(pose.ee_pos)
        ee_quat.append(_mat2quat(sim.mj, pose.ee_rot))
    return Replay(t=t, theta=theta, base_pos=cur[0], base_quat=cur[1], ee_pos=np.asarray(ee_pos),
                  ee_quat=np.asarray(ee_quat), substeps=m, steps=m * (len(t) - 1),
                  attitude_error=att, position_error=pos)


# ------------------------------------------------------------------------------------------
# The plan to check
# ------------------------------------------------------------------------------------------

@dataclass
class _Record:
    """What is checked: the robot, the joint motion, and fbswarm's recorded rollout."""

    source: str
    folder: Path | None
    robot: _core.Robot
    joint: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    joint_source: str
    t: np.ndarray
    theta: np.ndarray
    base_quat: np.ndarray
    base_pos: np.ndarray
    ee_pos: np.ndarray
    ee_quat: np.ndarray
    #: The recorded joint rates and fbswarm's torques at the recorded times.
    dtheta: np.ndarray | None = None
    ddtheta: np.ndarray | None = None
    torques: np.ndarray | None = None


def _from_plan(plan: Any) -> _Record:
    roll = plan.rollout
    return _Record(source="plan", folder=None, robot=plan.problem.robot,
                   joint=_trajectory_joint(plan.trajectory),
                   joint_source=("the plan's retimed trajectory"
                                 if isinstance(plan.trajectory, _core.RetimedTrajectory)
                                 else "the plan's trajectory"),
                   t=np.asarray(roll.t), theta=np.asarray(roll.theta),
                   base_quat=np.asarray(roll.base_quat), base_pos=np.asarray(roll.base_pos),
                   ee_pos=np.asarray(roll.ee_pos), ee_quat=np.asarray(roll.ee_quat),
                   dtheta=np.asarray(roll.dtheta), ddtheta=np.asarray(roll.ddtheta),
                   torques=np.asarray(roll.torques))


def _from_dir(folder: Path, fastest: bool = False) -> _Record:
    from fbswarm.planning import FASTEST_CSV

    # Checked: files, JSON object, finite increasing table.
    saved = results.read(folder, FASTEST_CSV if fastest else "trajectory.csv")
    res, csv, n = saved.result_file, saved.trajectory_file, saved.n
    t, theta = saved.t, saved.joints("theta")
    dtheta, ddtheta = saved.joints("dtheta"), saved.joints("ddtheta")
    prob = saved.problem()
    robot = saved.robot(prob)
    traj = None
    # Checked against the table before the retimed motion is rebuilt: a grid that cannot be
    # the table's would cost a long rebuild and a replay of the wrong motion.
    grid = saved.fastest_grid() if fastest else None
    if prob is not None and "x" in saved.summary:
        try:
            traj = prob.trajectory(np.asarray(saved.summary["x"], dtype=float))
            if fastest:
                traj = _core.retime(traj, grid=grid)
        except (ValueError, TypeError) as exc:
            raise FbswarmError((), f"does not rebuild the robot and plan ({exc})", file=str(res)) from None
        if fastest and not abs(traj.duration - t[-1]) <= 1e-9 * max(1.0, abs(t[-1])):
            raise FbswarmError(("fastest",), f"does not rebuild the motion of {csv.name}: the rebuilt one "
                               f"lasts {traj.duration!r} s, the table {t[-1]!r} s", file=str(res))
    if robot.n != n:
        raise FbswarmError((), f"{n} joints, but the robot in {res} has {robot.n}", file=str(csv))
    if traj is not None:
        joint = _trajectory_joint(traj)
        source = ("the retimed trajectory rebuilt from result.json" if fastest
                  else "the trajectory rebuilt from result.json")
    else:
        joint = hermite_joint(t, theta, dtheta, ddtheta)
        source = "quintic Hermite interpolation of trajectory.csv"
    return _Record(source=str(folder), folder=folder, robot=robot, joint=joint, joint_source=source,
                   t=t, theta=theta, base_quat=saved.cols("base_qw", "base_qx", "base_qy", "base_qz"),
                   base_pos=saved.cols("base_x", "base_y", "base_z"), ee_pos=saved.cols("ee_x", "ee_y", "ee_z"),
                   ee_quat=saved.cols("ee_qw", "ee_qx", "ee_qy", "ee_qz"), dtheta=dtheta, ddtheta=ddtheta,
                   torques=(saved.joints("tau") if f"tau{n}" in saved.header
                            else _core.joint_torques(robot, theta, dtheta, ddtheta)))


def length_scale(robot: _core.Robot) -> float:
    """The robot's reach (m) at θ = 0, at least 1 m: the length of the chain from the base CoM
    through the frame origins to the end effector."""
    kin = _core.kinematics(robot, np.zeros(robot.n))
    pts = np.vstack([np.zeros(3), np.asarray(kin.frames)[:, :3, 3], np.asarray(kin.ee_pos)])
    return max(1.0, float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))


# ------------------------------------------------------------------------------------------
# The check
# ------------------------------------------------------------------------------------------

#: The compared quantities: (field prefix, label, unit).
QUANTITIES = [
    ("base_attitude", "base attitude", "rad"),
    ("base_position", "base position", "m"),
    ("ee_position", "end-effector position", "m"),
    ("ee_attitude", "end-effector attitude", "rad"),
]


@dataclass
class Validation:
    """The differences between fbswarm's recorded rollout and its MuJoCo replay, at the final
    time and the largest over the recorded times: base attitude (rad), base position (m),
    end-effector position (m) and attitude (rad); ``theta_max`` is the largest difference
    between the recorded joint angles and the replayed trajectory (rad). ``passed()`` compares
    them with the tolerances: ``tol`` rad for attitudes, ``tol · length_scale`` m for positions."""

    source: str
    mujoco_version: str
    rows: int
    tf: float
    joint_source: str
    substeps: int
    steps: int
    replay_attitude_error: float
    replay_position_error: float
    base_attitude_final: float
    base_attitude_max: float
    base_position_final: float
    base_position_max: float
    ee_position_final: float
    ee_position_max: float
    ee_attitude_final: float
    ee_attitude_max: float
    theta_max: float
    length_scale: float
    tol: float = TOL
    #: The largest difference between fbswarm's joint torques and MuJoCo's inverse dynamics
    #: at the recorded joint states, relative to the largest torque of the plan (N·m).
    torque_max: float = 0.0
    torque_scale: float = 0.0
    torque_tol: float = 1e-8
    scheme: str = field(default=(
        "classical RK4 on the base position and quaternion (renormalised each step), base "
        "velocity from M_ff v_b = -M_fa dtheta (mj_fullM); error estimated by step doubling"))

    def tolerance(self, unit: str, tol: float | None = None) -> float:
        tol = self.tol if tol is None else tol
        return tol * self.length_scale if unit == "m" else tol

    def failures(self, tol: float | None = None) -> list[str]:
        """What exceeds its tolerance, one phrase each (empty when the check passes)."""
        out = []
        for key, label, unit in QUANTITIES:
            worst = getattr(self, f"{key}_max")
            lim = self.tolerance(unit, tol)
            if not worst <= lim:  # NaN fails
                out.append(f"{label} differs by {worst:.3e} {unit} (tolerance {lim:.1e})")
        lim = self.tol if tol is None else tol
        if not self.theta_max <= lim:
            out.append(f"the joint angles of trajectory.csv differ from the plan's trajectory by "
                       f"{self.theta_max:.3e} rad")
        if not self.torque_max <= self.torque_tol:
            out.append(f"the joint torques differ from MuJoCo's inverse dynamics by {self.torque_max:.3e} "
                       f"of the largest (tolerance {self.torque_tol:.0e})")
        if not self.replay_attitude_error <= lim:
            out.append(f"the replay's own error {self.replay_attitude_error:.1e} rad exceeds the tolerance")
        return out

    def passed(self, tol: float | None = None) -> bool:
        """Whether every difference is within its tolerance (``tol`` rad, default the
        validation's; ``tol · length_scale`` m for positions) and the replay is that accurate."""
        return not self.failures(tol)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["passed"] = self.passed()
        d["failures"] = self.failures()
        d["tolerances"] = {key: self.tolerance(unit) for key, _, unit in QUANTITIES}
        return d

    def table(self) -> str:
        """A human report: one row per quantity, and the verdict."""
        lines = [
            f"MuJoCo {self.mujoco_version} replay of {self.source}: {self.rows} recorded times, "
            f"t_f = {self.tf:g} s",
            f"  joint motion from {self.joint_source}",
            f"  RK4, {self.steps} steps ({self.substeps} per recorded interval); the replay's own "
            f"error ~{self.replay_attitude_error:.1e} rad, ~{self.replay_position_error:.1e} m",
            "",
            f"  {'difference fbswarm - MuJoCo':<32}{'final':>11}{'max over t':>12}{'tolerance':>11}",
        ]
        for key, label, unit in QUANTITIES:
            final, worst = getattr(self, f"{key}_final"), getattr(self, f"{key}_max")
            lim = self.tolerance(unit)
            mark = "ok" if worst <= lim else "FAIL"
            lines.append(f"  {label + ' (' + unit + ')':<32}{final:>11.2e}{worst:>12.2e}{lim:>11.1e}  {mark}")
        mark = "ok" if self.theta_max <= self.tol else "FAIL"
        lines.append(f"  {'joint angles, csv vs plan (rad)':<32}{'':>11}{self.theta_max:>12.2e}{self.tol:>11.1e}  {mark}")
        mark = "ok" if self.torque_max <= self.torque_tol else "FAIL"
        label = f"joint torques (of {self.torque_scale:.3g} N·m)"
        lines.append(f"  {label:<32}{'':>11}{self.torque_max:>12.2e}{self.torque_tol:>11.1e}  {mark}")
        lines.append("")
        fails = self.failures()
        if fails:
            lines.append("FAILED: " + "; ".join(fails))
        else:
            lines.append("PASSED: fbswarm's rollout and MuJoCo agree")
        return "\n".join(lines)

    def save(self, out_dir: str | os.PathLike[str], name: str = "validate.json") -> Path:
        """Writes validate.json (or ``name``) into ``out_dir`` (through a temporary file)."""
        from fbswarm.output import write_json

        path = Path(out_dir) / name
        write_json(path, self.to_dict())
        return path


def _torque_check(rec: _Record) -> dict[str, float]:
    """fbswarm's torques against MuJoCo's at every recorded joint state (relative to the
    largest torque of the plan)."""
    if rec.torques is None or rec.dtheta is None or rec.ddtheta is None:
        return {}
    sim = Simulator(mujoco_model(rec.robot))
    theirs = np.array([sim.torques(q, dq, ddq) for q, dq, ddq in zip(rec.theta, rec.dtheta, rec.ddtheta)])
    scale = float(np.max(np.abs(rec.torques)))
    diff = float(np.max(np.abs(theirs - rec.torques)))
    return {"torque_max": diff / scale if scale > 0 else diff, "torque_scale": scale}


def validate(plan_or_dir: Any, tol: float = TOL, replay_tol: float = REPLAY_TOL,
             save: bool | str | os.PathLike[str] | None = None, *, fastest: bool = False) -> Validation:
    """Replays a plan (a ``PlanResult``, a retimed one from ``PlanResult.retimed()``, or a
    folder written by ``run``: result.json, trajectory.csv and the robot recorded in
    result.json) in MuJoCo and returns the differences from fbswarm's recorded rollout (see
    the module docstring for the model, the replay scheme and its error estimate). With
    ``fastest``, a folder's retimed motion (trajectory_fastest.csv, written by
    ``run --fastest``) is checked, and the result saved as validate_fastest.json.

    ``tol`` (rad) is the tolerance of ``Validation.passed()`` (positions: ``tol`` times the
    robot's reach); ``replay_tol`` the target of the replay's own attitude error. ``save``:
    the folder validate.json is written to; by default (None or True) the folder checked, and
    nothing for a ``PlanResult``; False writes nothing. Needs ``pip install "fbswarm[verify]"``.
    """
    from fbswarm.planning import PlanResult, RetimedPlan

    for name, value in (("tol", tol), ("replay_tol", replay_tol)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 \
                or not np.isfinite(value):
            raise FbswarmError((name,), f"must be a positive number, got {value!r}")
    mj = _mujoco()
    if isinstance(plan_or_dir, (PlanResult, RetimedPlan)):
        rec = _from_plan(plan_or_dir)
        fastest = isinstance(plan_or_dir, RetimedPlan)
    elif isinstance(plan_or_dir, (str, os.PathLike)):
        rec = _from_dir(Path(plan_or_dir), fastest=fastest)
    else:
        raise FbswarmError(("plan_or_dir",), f"expected a PlanResult, a RetimedPlan or a result "
                           f"folder, got {type(plan_or_dir).__name__}")
    rep = replay(rec.robot, rec.joint, rec.t, rec.base_pos[0], rec.base_quat[0], replay_tol=replay_tol)
    att = _angles(rec.base_quat, rep.base_quat)
    pos = np.linalg.norm(rec.base_pos - rep.base_pos, axis=1)
    ee_pos = np.linalg.norm(rec.ee_pos - rep.ee_pos, axis=1)
    ee_att = _angles(rec.ee_quat, rep.ee_quat)
    result = Validation(
        source=rec.source, mujoco_version=str(mj.__version__), rows=len(rec.t),
        tf=float(rec.t[-1]), joint_source=rec.joint_source, substeps=rep.substeps, steps=rep.steps,
        replay_attitude_error=rep.attitude_error, replay_position_error=rep.position_error,
        base_attitude_final=float(att[-1]), base_attitude_max=float(att.max()),
        base_position_final=float(pos[-1]), base_position_max=float(pos.max()),
        ee_position_final=float(ee_pos[-1]), ee_position_max=float(ee_pos.max()),
        ee_attitude_final=float(ee_att[-1]), ee_attitude_max=float(ee_att.max()),
        theta_max=float(np.max(np.abs(rec.theta - rep.theta))),
        length_scale=length_scale(rec.robot), tol=float(tol),
        **_torque_check(rec),
    )
    if save is None or save is True:
        target = rec.folder
        if target is None and save is True:
            raise FbswarmError(("save",), "a PlanResult has no folder; give one")
    else:
        target = None if save is False else Path(save)
    if target is not None:
        if rec.folder is None:
            result.source = f"the plan saved in {target}"
        result.save(target, "validate_fastest.json" if fastest else "validate.json")
    return result
