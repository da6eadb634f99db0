"""Animations of plans in the inertial frame (matplotlib 3D, Agg backend): a GIF through
Pillow, or an MP4 through ffmpeg.

``animate(plan_or_dir)`` draws the base as a box that turns and shifts with the recorded base
attitude and position, the arm as a chain through its frame origins, the end-effector path so
far, the target of a ``cartesian`` problem, the base frame's axes at the base's pose, and
beside it the base rotation angle against time with a moving cursor. With ``straight`` the
straight path is drawn beside the plan.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.legend_handler import HandlerTuple  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from fbswarm import _core, results  # noqa: E402
from fbswarm.errors import FbswarmError  # noqa: E402
from fbswarm.output import current_umask  # noqa: E402
from fbswarm.plotting import rotation_angle_deg  # noqa: E402

#: Length (s) of an animation when no duration is given.
DURATION = 4.0
#: Frames of an animation at most (8 minutes at 20 fps), checked before any is drawn.
MAX_FRAMES = 10_000
#: Side (m) of the base box when the base inertia does not give one.
BASE_SIDE = 1.5

# The 6 faces of a unit cube centred at the origin, as corner indices.
_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_FACES = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]


@dataclass
class Motion:
    """A recorded motion to draw: times, joint angles, base pose and end-effector position
    per row, the robot and the target position (``cartesian``) if there is one."""

    label: str
    robot: _core.Robot
    t: np.ndarray
    theta: np.ndarray
    base_quat: np.ndarray
    base_pos: np.ndarray
    ee_pos: np.ndarray
    target: np.ndarray | None = None

    @classmethod
    def from_rollout(cls, label: str, robot: _core.Robot, roll: _core.Rollout,
                     target: np.ndarray | None = None) -> Motion:
        return cls(label, robot, np.asarray(roll.t), np.asarray(roll.theta),
                   np.asarray(roll.base_quat), np.asarray(roll.base_pos), np.asarray(roll.ee_pos),
                   target)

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
                      lerp(self.base_pos), lerp(self.ee_pos), self.target)


def quat_matrix(q: Any) -> np.ndarray:
    """The rotation matrix of a unit quaternion (scalar first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def base_box(robot: _core.Robot) -> np.ndarray:
    """Sides (m) of the uniform box with the base's mass and principal inertias
    (a² = 6 (I_yy + I_zz − I_xx) / m, …; a cube of side s has I = m s²/6), or 1.5 m."""
    base = robot.to_dict()["base"]
    m = float(base["mass"])
    inertia = np.diag(np.asarray(base["inertia"], dtype=float))
    sq = 6.0 * (inertia.sum() - 2.0 * inertia) / m if m > 0 else np.zeros(3)
    if not np.all(np.isfinite(sq)) or np.any(sq <= 0):
        return np.full(3, BASE_SIDE)
    return np.sqrt(sq)


def _chains(m: Motion) -> np.ndarray:
    """Per row, the points of the arm's chain: the base CoM, the frame origins, the end effector."""
    pts = []
    for th, q, p, ee in zip(m.theta, m.base_quat, m.base_pos, m.ee_pos):
        k = _core.kinematics(m.robot, th, base_quat=q.tolist(), base_pos=p.tolist())
        pts.append(np.vstack([p, np.asarray(k.frames)[:, :3, 3], ee]))
    return np.asarray(pts)


def _boxes(m: Motion) -> np.ndarray:
    """Per row, the 8 corners of the base box in the inertial frame."""
    corners = _CORNERS * base_box(m.robot)
    return np.asarray([p + corners @ quat_matrix(q).T for q, p in zip(m.base_quat, m.base_pos)])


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
                    saved.cols("base_x", "base_y", "base_z"), saved.cols("ee_x", "ee_y", "ee_z"), target)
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


def _motion(plan_or_dir: Any, label: str = "plan", fastest: bool = False) -> tuple[Motion, Any]:
    """The motion of a PlanResult (or a RetimedPlan) or a result folder, and the plan (or its
    summary)."""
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


def straight_motion(plan_or_dir: Any, steps: int = 200) -> Motion:
    """The straight path of a plan's problem: no shaping, from θ0 to the plan's final angles
    (for ``joint`` the problem's own ``straight()``), over the same duration."""
    from fbswarm.planning import PlanningProblem, PlanResult

    if isinstance(plan_or_dir, PlanResult):
        prob, final = plan_or_dir.problem, np.asarray(plan_or_dir.rollout.theta[-1])
    else:
        motion, summary = load_dir(plan_or_dir)
        cfg = summary.get("config")
        if cfg is None:
            raise FbswarmError((), file=str(plan_or_dir), msg="result.json has no config to rebuild the problem from")
        prob, final = PlanningProblem.from_config(cfg), motion.theta[-1]
    if prob.kind == "joint":
        traj = prob.trajectory(prob.straight())
    else:
        traj = _core.JointTrajectory(prob.robot, prob.theta0, final, tf=prob.tf)
    roll = _core.rollout(prob.robot, traj, steps=max(prob.steps, steps))
    target = prob.target
    return Motion.from_rollout("straight path", prob.robot, roll,
                               None if target is None else np.asarray(target[0]))


# ------------------------------------------------------------------------------------------
# Drawing
# ------------------------------------------------------------------------------------------

def _check(fps: Any, duration: Any) -> tuple[float, float]:
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not np.isfinite(fps) or fps <= 0:
        raise FbswarmError("fps", f"must be a positive number, got {fps!r}")
    given = duration
    if duration is None:
        duration = DURATION
    if (isinstance(duration, bool) or not isinstance(duration, (int, float))
            or not np.isfinite(duration) or duration <= 0):
        raise FbswarmError("duration", f"must be a positive number of seconds, got {duration!r}")
    frames = float(fps) * float(duration)
    if frames > MAX_FRAMES:
        raise FbswarmError("fps" if given is None else "duration",
                           f"{fps:g} fps for {duration:g} s gives {frames:.3g} frames; at most {MAX_FRAMES}")
    return float(fps), float(duration)


def frame_count(fps: float, duration: float | None = None) -> int:
    """Frames of an animation of ``duration`` seconds (default 4 s) at ``fps``: at least 2."""
    fps, duration = _check(fps, duration)
    return max(2, int(round(fps * duration)))


def _writer(path: Path, fps: float) -> animation.AbstractMovieWriter:
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)  # type: ignore[arg-type]  # a float rate is fine
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg

            matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            pass
        if not animation.FFMpegWriter.isAvailable():
            raise FbswarmError((), file=str(path), msg=f"an MP4 needs ffmpeg (pip install \"fbswarm[video]\", or ffmpeg "
                             f"on PATH); write a .gif instead")
        return animation.FFMpegWriter(fps=fps, codec="libx264",  # type: ignore[arg-type]
                                      extra_args=["-pix_fmt", "yuv420p"])
    raise FbswarmError((), file=str(path), msg="an animation is a .gif or an .mp4")


def _limits(points: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.08, 0.5)


#: Resolution of the animation (dots per inch) and the font sizes (points) of its tick labels
#: and its other text: 8 pt at 100 dpi is 11 px, readable in the GIF at its own size.
DPI = 100
TICK_PT = 8
TEXT_PT = 8
#: Colours of the base frame's x, y and z axes.
TRIAD_COLORS = ("tab:red", "tab:green", "tab:blue")


def triad(box: np.ndarray) -> float:
    """The length (m) of the base frame's axes drawn on a base box of sides ``box``: they
    reach out of the box, whose half side is below it."""
    return 0.9 * float(np.max(box))


@dataclass
class Scene:
    """An animation's figure before any frame is written: ``update(j)`` draws frame ``j`` of
    ``times``. ``panels`` holds, per motion, its 3D axes and the artists that move."""

    fig: Any
    times: np.ndarray
    panels: list[dict[str, Any]]
    side: Any
    cursor: Any
    update: Any


def scene(motions: list[Motion], fps: float = 20, duration: float | None = None,
          title: str | None = None) -> Scene:
    """The figure of an animation of one or more motions (one 3D panel each, side by side,
    with a common camera) and their base rotation angle against time with a cursor: per
    panel the base box, its frame's x, y, z axes (a triad at the base's pose), the arm, the
    end-effector path so far (in the legend) and a ``cartesian`` target."""
    fps, duration = _check(fps, duration)
    nframes = frame_count(fps, duration)
    tf = max(float(m.t[-1]) for m in motions)
    times = np.linspace(0.0, tf, nframes)
    frames = [m.resample(np.clip(times, m.t[0], m.t[-1])) for m in motions]
    chains = [_chains(f) for f in frames]
    boxes = [_boxes(f) for f in frames]
    lengths = [triad(base_box(m.robot)) for m in motions]
    # The path of the end effector as recorded (all rows), drawn up to the current time.
    every = [(m.t, m.ee_pos) for m in motions]
    pts = [c.reshape(-1, 3) for c in chains] + [b.reshape(-1, 3) for b in boxes]
    pts += [f.base_pos + s * quat_matrix(q)[:, a] for f, s in zip(frames, lengths)
            for q in f.base_quat[[0, -1]] for a in range(3)]
    pts += [m.ee_pos for m in motions] + [m.target[None, :] for m in motions if m.target is not None]
    centre, half = _limits(np.vstack(pts))
    angles = [rotation_angle_deg(m.base_quat) for m in motions]

    k = len(motions)
    fig = plt.figure(figsize=(4.4 * k + 3.6, 4.2))
    grid = fig.add_gridspec(1, k + 1, width_ratios=[1.0] * k + [0.8], wspace=0.35,
                            left=0.03, right=0.97, bottom=0.19, top=0.86)
    panels = []
    for i, m in enumerate(motions):
        ax = fig.add_subplot(grid[0, i], projection="3d")
        for setlim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
            setlim(c - half, c + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=-55)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.set_xlabel("x (m)", fontsize=TEXT_PT, labelpad=-2)
        ax.set_ylabel("y (m)", fontsize=TEXT_PT, labelpad=-2)
        ax.set_zlabel("z (m)", fontsize=TEXT_PT, labelpad=-2)
        ax.tick_params(labelsize=TICK_PT, pad=0)
        # Drawn in a fixed order (the box is translucent): the triad shows inside the box and
        # over the arm's first segment.
        ax.computed_zorder = False
        box = Poly3DCollection([], facecolor="tab:gray", edgecolor="k", alpha=0.3, linewidths=0.6,
                               zorder=1)
        ax.add_collection3d(box)
        axes3 = [ax.plot([], [], [], "-", color=c, lw=2.4, zorder=6,
                         label=f"base {a} axis" if a == "x" else None)[0]
                 for c, a in zip(TRIAD_COLORS, "xyz")]
        (arm,) = ax.plot([], [], [], "-o", color="0.15", lw=2.2, ms=3, label="arm", zorder=4)
        (trail,) = ax.plot([], [], [], "-", color="tab:orange", lw=1.4, label="end-effector path",
                           zorder=4)
        if m.target is not None:
            ax.scatter(*m.target, marker="*", s=90, color="tab:red", label="target", zorder=5)
        handles, labels = ax.get_legend_handles_labels()
        # One entry for the triad: its three colours in a row.
        handles[labels.index("base x axis")] = tuple(
            plt.Line2D([], [], color=c, lw=2.0) for c in TRIAD_COLORS)
        labels[labels.index("base x axis")] = "base frame x, y, z"
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=2,
                  fontsize=TEXT_PT, frameon=False, handler_map={tuple: HandlerTuple(ndivide=None)})
        # The panel's title: the motion's name, the time and the base's rotation so far.
        text = ax.text2D(0.5, 1.02, "", transform=ax.transAxes, fontsize=TEXT_PT + 1, ha="center")
        panels.append({"ax": ax, "box": box, "triad": axes3, "arm": arm, "trail": trail, "text": text,
                       "length": lengths[i]})
    side = fig.add_subplot(grid[0, k])
    for j, (m, a) in enumerate(zip(motions, angles)):
        # Colours the 3D panels do not use (the triad's, the path's, the target's).
        color = ("tab:purple", "tab:brown", "tab:olive", "tab:cyan")[(j + 1 - k) % 4]
        side.plot(m.t, a, color=color, label=m.label if k > 1 else None)
        top = int(np.argmax(a))
        side.plot([m.t[top]], [a[top]], "v", color=color, ms=6)
        late = m.t[top] > 0.7 * tf  # the label goes left of a late peak, inside the axes
        side.annotate(f"peak {a[top]:.3g}°", (m.t[top], a[top]), textcoords="offset points",
                      xytext=(-4 if late else 4, 4 + 10 * j), ha="right" if late else "left",
                      fontsize=TEXT_PT, color=color)
    # The cursor: a red line with a dot on each curve, drawn above the spines and inside
    # the x limits, so that it shows at the last frame too (t = t_f).
    cursor = side.axvline(0.0, color="tab:red", lw=1.6, zorder=5)
    dots = [side.plot([], [], "o", color="tab:red", ms=5, zorder=6)[0] for _ in motions]
    pad = 0.04 * tf
    side.set_xlim(-pad, tf + pad)
    highest = max(float(np.max(a)) for a in angles)
    side.set_ylim(top=highest + 0.15 * max(highest, 1e-12))  # room for the peaks' labels
    side.set_xlabel("time t (s)", fontsize=TEXT_PT + 1)
    side.set_ylabel("base rotation from start (deg)", fontsize=TEXT_PT + 1)
    side.tick_params(labelsize=TICK_PT)
    side.ticklabel_format(axis="y", useOffset=False)
    side.grid(alpha=0.3)
    if k > 1:
        side.legend(fontsize=TEXT_PT)
    if title:
        fig.suptitle(title, fontsize=TEXT_PT + 2)

    def update(j: int) -> None:
        t = times[j]
        for i, p in enumerate(panels):
            p["box"].set_verts([boxes[i][j][face] for face in _FACES])
            origin, rot = frames[i].base_pos[j], quat_matrix(frames[i].base_quat[j])
            for a, line in enumerate(p["triad"]):
                tip = origin + p["length"] * rot[:, a]
                line.set_data_3d([origin[0], tip[0]], [origin[1], tip[1]], [origin[2], tip[2]])
            c = chains[i][j]
            p["arm"].set_data_3d(c[:, 0], c[:, 1], c[:, 2])
            rec_t, rec_ee = every[i]
            upto = rec_ee[rec_t <= t + 1e-12]
            upto = np.vstack([upto, frames[i].ee_pos[j]])
            p["trail"].set_data_3d(upto[:, 0], upto[:, 1], upto[:, 2])
            turned = float(np.interp(t, motions[i].t, angles[i]))
            p["text"].set_text(f"{motions[i].label}: t = {t:.2f} s, base turned {turned:.3g}°")
            dots[i].set_data([min(t, motions[i].t[-1])], [turned])
        cursor.set_xdata([t, t])

    return Scene(fig=fig, times=times, panels=panels, side=side, cursor=cursor, update=update)


def render(motions: list[Motion], path: str | os.PathLike[str], fps: float = 20,
           duration: float | None = None, title: str | None = None) -> Path:
    """Writes an animation of one or more motions (``scene``): one 3D panel each, side by
    side, with a common camera, and their base rotation angle against time."""
    path = Path(path)
    fps, duration = _check(fps, duration)
    writer = _writer(path, fps)
    if not path.parent.is_dir():
        raise FbswarmError((), file=str(path), msg=f"the folder {path.parent} does not exist")
    sc = scene(motions, fps, duration, title)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        with writer.saving(sc.fig, tmp, dpi=DPI):
            for j in range(len(sc.times)):
                sc.update(j)
                writer.grab_frame()
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp made it 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(sc.fig)
    return path


def animate(plan_or_dir: Any, path: str | os.PathLike[str] | None = None, fps: float = 20,
            duration: float | None = None, straight: Any = None, *, fastest: bool = False) -> Path:
    """Writes an animation of a plan (a ``PlanResult``, a ``RetimedPlan`` or a folder written
    by ``run``; with ``fastest`` the folder's retimed motion, by default as plan_fastest.gif)
    in the inertial frame and returns its path: a GIF, or an MP4 when ``path`` ends with
    ``.mp4`` and ffmpeg is available (``pip install "fbswarm[video]"``).

    ``path`` defaults to ``plan.gif`` in the plan's folder (``plan.gif`` here for a
    ``PlanResult``). ``fps`` frames per second over ``duration`` seconds (default about 4 s):
    the recorded rows are interpolated to the frames. ``straight=True`` draws the straight
    path of the plan's problem beside the plan (a ``PlanResult`` or folder draws that instead).
    The file is written to a temporary name in its folder and renamed into place.
    """
    _check(fps, duration)
    if path is None:
        folder = Path(plan_or_dir) if isinstance(plan_or_dir, (str, os.PathLike)) else Path(".")
        path = folder / ("plan_fastest.gif" if fastest else "plan.gif")
    motion, plan = _motion(plan_or_dir, fastest=fastest)
    motions = [motion]
    if straight is True:
        motions.insert(0, straight_motion(plan_or_dir))
    elif straight is not None and straight is not False:
        other, _ = _motion(straight, label="straight path")
        motions.insert(0, other)
    title = None
    kind = getattr(getattr(plan, "problem", None), "kind", None)
    if kind is None and isinstance(plan, dict):
        kind = plan.get("problem")
    method = getattr(plan, "method", None) or (plan.get("method") if isinstance(plan, dict) else None)
    if kind:
        title = f"{kind} problem" + (f", {str(method).upper()}" if method else "")
    return render(motions, path, fps=fps, duration=duration, title=title)
