"""The frames of a plan's motion in the inertial frame, one source for every picture of it.

A :class:`Motion` is a recorded motion (a rollout, or a result folder's trajectory table):
times, joint angles and rates, base attitude and position, end-effector position. ``frames``
samples it at the pictures' times and computes, per frame, what a drawing of the robot needs:
the arm's chain (the base CoM, every joint frame's origin, the end effector), the base's
rotation matrix, the corners of the base box and the base's rotation angle from its start.
The GIF (``fbswarm.animate``) and the HTML report (``fbswarm.report``) both draw these
arrays, so their frame k shows the same arm. This module imports no plotting library.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from fbswarm import _core, results
from fbswarm._rotation import angles
from fbswarm.errors import FbswarmError

#: Side (m) of the base box when the base inertia does not give one.
BASE_SIDE = 1.5

# The corners of a unit cube centred at the origin, and its 6 faces as corner indices.
CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
FACES = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]


def quat_matrix(q: Any) -> np.ndarray:
    """The rotation matrix of a unit quaternion (scalar first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def base_box(robot: _core.Robot) -> np.ndarray:
    """Sides (m) of the base's box: its collision box when it has one centred on its CoM,
    else the uniform box with the base's mass and principal inertias
    (a² = 6 (I_yy + I_zz − I_xx) / m, …; a cube of side s has I = m s²/6), or 1.5 m."""
    for s in _core.collision_shapes(robot, np.zeros(robot.n)):
        if s["body"] == "base" and s["type"] == "box" and np.allclose(s["pose"], np.eye(4)):
            return np.asarray(s["size"], dtype=float)
    base = robot.to_dict()["base"]
    m = float(base["mass"])
    inertia = np.diag(np.asarray(base["inertia"], dtype=float))
    sq = 6.0 * (inertia.sum() - 2.0 * inertia) / m if m > 0 else np.zeros(3)
    if not np.all(np.isfinite(sq)) or np.any(sq <= 0):
        return np.full(3, BASE_SIDE)
    return np.sqrt(sq)


def triad_length(box: np.ndarray) -> float:
    """The length (m) of the base frame's axes drawn on a base box of sides ``box``: they
    reach out of the box, whose half side is below it."""
    return 0.9 * float(np.max(box))


def rotation_angle_deg(quats: np.ndarray) -> np.ndarray:
    """Rotation angle (deg) of each attitude from the first (``_rotation.angles``)."""
    return np.degrees(angles(quats[:1], quats))


@dataclass
class Motion:
    """A recorded motion to draw: times, joint angles (and, when recorded, rates and
    accelerations), base pose and end-effector position per row, the robot and the target
    position (``cartesian``) if there is one."""

    label: str
    robot: _core.Robot
    t: np.ndarray
    theta: np.ndarray
    base_quat: np.ndarray
    base_pos: np.ndarray
    ee_pos: np.ndarray
    target: np.ndarray | None = None
    dtheta: np.ndarray | None = None
    ddtheta: np.ndarray | None = None

    @classmethod
    def from_rollout(cls, label: str, robot: _core.Robot, roll: _core.Rollout,
                     target: np.ndarray | None = None) -> Motion:
        return cls(label, robot, np.asarray(roll.t), np.asarray(roll.theta),
                   np.asarray(roll.base_quat), np.asarray(roll.base_pos), np.asarray(roll.ee_pos),
                   target, np.asarray(roll.dtheta), np.asarray(roll.ddtheta))

    def resample(self, times: np.ndarray) -> Motion:
        """The motion at ``times``: linear between rows, the attitude normalised."""
        def lerp(a: np.ndarray) -> np.ndarray:
            return np.column_stack([np.interp(times, self.t, a[:, i]) for i in range(a.shape[1])])

        q = self.base_quat.copy()
        for i in range(1, len(q)):  # one hemisphere, so that neighbours interpolate
            if q[i] @ q[i - 1] < 0:
                q[i] = -q[i]
        q = lerp(q)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return Motion(self.label, self.robot, np.asarray(times, dtype=float), lerp(self.theta), q,
                      lerp(self.base_pos), lerp(self.ee_pos), self.target,
                      None if self.dtheta is None else lerp(self.dtheta),
                      None if self.ddtheta is None else lerp(self.ddtheta))


@dataclass
class Frames:
    """A motion sampled at the pictures' ``times`` (F frames): per frame the arm's chain
    (F × (n + 2) × 3: the base CoM, the joint frames' origins, the end effector), the base
    position (F × 3) and rotation matrix (F × 3 × 3), the corners of the base box (F × 8 × 3),
    the end effector (F × 3) and the base's rotation angle from its start (deg, F)."""

    motion: Motion
    times: np.ndarray
    chain: np.ndarray
    base_pos: np.ndarray
    base_rot: np.ndarray
    box: np.ndarray
    ee: np.ndarray
    angle_deg: np.ndarray
    #: The links' capsules: their axes' ends (F × C × 2 × 3, inertial) and radii (C, m).
    capsules: np.ndarray | None = None
    radii: np.ndarray | None = None
    #: The closest checked pair's witness points (F × 2 × 3, inertial) and distance (F, m);
    #: None for a robot without pairs to check.
    closest: np.ndarray | None = None
    closest_distance: np.ndarray | None = None


def frame_times(tf: float, count: int) -> np.ndarray:
    """``count`` frame times evenly spaced over [0, tf]."""
    return np.linspace(0.0, float(tf), int(count))


def frames(motion: Motion, times: np.ndarray) -> Frames:
    """The frames of ``motion`` at ``times`` (clipped to its span; between rows linear in the
    joint angles and the base pose, the arm from the kinematics at each frame's pose)."""
    times = np.asarray(times, dtype=float)
    m = motion.resample(np.clip(times, motion.t[0], motion.t[-1]))
    chain = []
    for th, q, p, ee in zip(m.theta, m.base_quat, m.base_pos, m.ee_pos):
        k = _core.kinematics(m.robot, th, base_quat=q.tolist(), base_pos=p.tolist())
        chain.append(np.vstack([p, np.asarray(k.frames)[:, :3, 3], ee]))
    rot = np.asarray([quat_matrix(q) for q in m.base_quat])
    corners = CORNERS * base_box(motion.robot)
    box = m.base_pos[:, None, :] + np.einsum("fij,cj->fci", rot, corners)
    # The angle at a frame is the recorded angle interpolated, as the plots of it show.
    angle = np.interp(m.t, motion.t, rotation_angle_deg(motion.base_quat))
    # The capsules along the links and the closest pair, posed in the inertial frame.
    caps, radii, closest, gap = [], [], [], []
    for th, R, p in zip(m.theta, rot, m.base_pos):
        placed = [s for s in _core.collision_shapes(m.robot, th) if s["type"] == "capsule" and s["body"] != "base"]
        ends = []
        for s in placed:
            pose = np.asarray(s["pose"])
            half = 0.5 * float(s["length"]) * pose[:3, 2]
            ends.append([R @ (pose[:3, 3] - half) + p, R @ (pose[:3, 3] + half) + p])
        caps.append(ends)
        radii = [float(s["radius"]) for s in placed]
        c = _core.clearance(m.robot, th)
        if c is not None:
            closest.append(np.asarray(c["points"]) @ R.T + p)
            gap.append(float(c["distance"]))
    return Frames(motion=motion, times=times, chain=np.asarray(chain), base_pos=m.base_pos,
                  base_rot=rot, box=box, ee=m.ee_pos, angle_deg=angle,
                  capsules=np.asarray(caps, dtype=float).reshape(len(times), len(radii), 2, 3) if radii else None,
                  radii=np.asarray(radii) if radii else None,
                  closest=np.asarray(closest) if closest else None,
                  closest_distance=np.asarray(gap) if gap else None)


# ------------------------------------------------------------------------------------------
# Reading a plan
# ------------------------------------------------------------------------------------------

def load_dir(out_dir: str | os.PathLike[str], label: str = "plan",
             fastest: bool = False) -> tuple[Motion, dict[str, Any]]:
    """The motion saved in a result folder (result.json + trajectory.csv, or with ``fastest``
    the retimed motion of trajectory_fastest.csv; read and checked by ``fbswarm.results.read``)
    and its summary."""
    from fbswarm.planning import FASTEST_CSV

    saved = results.read(out_dir, FASTEST_CSV if fastest else "trajectory.csv")
    robot, target = _robot_and_target(saved)
    if robot.n != saved.n:
        raise FbswarmError((), file=str(saved.trajectory_file),
                           msg=f"{saved.n} joints, but the robot in {saved.result_file} has {robot.n}")
    motion = Motion(label, robot, saved.t, saved.joints("theta"),
                    saved.cols("base_qw", "base_qx", "base_qy", "base_qz"),
                    saved.cols("base_x", "base_y", "base_z"), saved.cols("ee_x", "ee_y", "ee_z"), target,
                    saved.joints("dtheta"), saved.joints("ddtheta"))
    return motion, saved.summary


def _robot_and_target(saved: results.SavedPlan) -> tuple[_core.Robot, np.ndarray | None]:
    prob = saved.problem()
    if prob is not None:
        target = prob.target
        return prob.robot, None if target is None else np.asarray(target[0])
    robot = saved.robot()
    target = saved.summary.get("target")
    if not target:
        return robot, None
    try:
        position = np.asarray(target["position"], dtype=float).reshape(3)
    except (KeyError, TypeError, ValueError):
        raise FbswarmError(("target", "position"), "expected 3 numbers", file=str(saved.result_file)) from None
    if not np.all(np.abs(position) <= results.MAX_VALUE):
        raise FbswarmError(("target", "position"), f"must be finite and within {results.MAX_VALUE:g} m",
                           file=str(saved.result_file))
    return robot, position


def motion_of(plan_or_dir: Any, label: str = "plan", fastest: bool = False) -> tuple[Motion, Any]:
    """The motion of a PlanResult (or a RetimedPlan), a Motion or a result folder, and the
    plan (or the folder's summary; None for a Motion)."""
    from fbswarm.planning import PlanResult, RetimedPlan

    if isinstance(plan_or_dir, (PlanResult, RetimedPlan)):
        target = plan_or_dir.problem.target
        return Motion.from_rollout(label, plan_or_dir.problem.robot, plan_or_dir.rollout,
                                   None if target is None else np.asarray(target[0])), plan_or_dir
    if isinstance(plan_or_dir, Motion):
        return plan_or_dir, None
    if isinstance(plan_or_dir, (str, os.PathLike)):
        return load_dir(plan_or_dir, label, fastest=fastest)
    raise FbswarmError("plan_or_dir", f"expected a PlanResult, a RetimedPlan or a result folder, got "
                     f"{type(plan_or_dir).__name__}")


def straight_of(prob: Any, final: np.ndarray, steps: int = 200) -> Motion:
    """The straight path of the problem ``prob``: no shaping, from θ0 to the final angles
    ``final`` (for ``joint`` the problem's own ``straight()``), over the same duration."""
    if prob.kind == "joint":
        traj = prob.trajectory(prob.straight())
    else:
        traj = _core.JointTrajectory(prob.robot, prob.theta0, np.asarray(final, dtype=float), tf=prob.tf)
    roll = _core.rollout(prob.robot, traj, steps=max(prob.steps, steps))
    target = prob.target
    return Motion.from_rollout("straight path", prob.robot, roll,
                               None if target is None else np.asarray(target[0]))


def straight_motion(plan_or_dir: Any, steps: int = 200) -> Motion:
    """The straight path of a plan's problem (``straight_of``) to the plan's final angles: a
    ``PlanResult`` or a result folder whose result.json records the config."""
    from fbswarm.planning import PlanningProblem, PlanResult

    if isinstance(plan_or_dir, PlanResult):
        prob, final = plan_or_dir.problem, np.asarray(plan_or_dir.rollout.theta[-1])
    else:
        motion, summary = load_dir(plan_or_dir)
        cfg = summary.get("config")
        if cfg is None:
            raise FbswarmError((), file=str(plan_or_dir), msg="result.json has no config to rebuild the problem from")
        prob, final = PlanningProblem.from_config(cfg), motion.theta[-1]
    return straight_of(prob, final, steps)


__all__ = ["BASE_SIDE", "Frames", "Motion", "base_box", "frame_times", "frames", "load_dir", "motion_of",
           "quat_matrix", "rotation_angle_deg", "straight_motion", "straight_of", "triad_length"]
