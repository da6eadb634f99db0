"""Animations of plans in the inertial frame (matplotlib 3D, Agg backend): a GIF through
Pillow, or an MP4 through ffmpeg.

``animate(plan_or_dir)`` draws the base as a box that turns and shifts with the recorded base
attitude and position, the arm as a chain through its frame origins, the end-effector path so
far, the target of a ``cartesian`` problem, the base frame's axes at the base's pose, and
beside it the base rotation angle against time with a moving cursor. With ``straight`` the
straight path is drawn beside the plan.

The figure is drawn once without its moving artists; each frame restores that picture and
draws only the artists that move (the arm, the box, the triad, the path, the cursor and the
panel titles), from the frames of ``fbswarm.frames`` (the HTML report draws the same ones).
The frames are encoded once: a GIF with one palette for all of them, an MP4 by ffmpeg from
the raw pixels.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.legend_handler import HandlerTuple  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from fbswarm.errors import FbswarmError  # noqa: E402
from fbswarm.frames import (  # noqa: E402,F401  (the former home of these names)
    BASE_SIDE,
    CORNERS,
    FACES,
    Frames,
    Motion,
    base_box,
    frame_times,
    frames,
    load_dir,
    motion_of,
    quat_matrix,
    rotation_angle_deg,
    straight_motion,
    triad_length,
)
from fbswarm.output import current_umask  # noqa: E402

#: Length (s) of an animation when no duration is given.
DURATION = 4.0
#: Frames of an animation at most (8 minutes at 20 fps), checked before any is drawn.
MAX_FRAMES = 10_000

# The motion, its frames and the geometry they are drawn from (``fbswarm.frames``), also
# under their former names here.
_motion = motion_of
_CORNERS, _FACES = CORNERS, FACES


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
    count = float(fps) * float(duration)
    if count > MAX_FRAMES:
        raise FbswarmError("fps" if given is None else "duration",
                           f"{fps:g} fps for {duration:g} s gives {count:.3g} frames; at most {MAX_FRAMES}")
    return float(fps), float(duration)


def frame_count(fps: float, duration: float | None = None) -> int:
    """Frames of an animation of ``duration`` seconds (default 4 s) at ``fps``: at least 2."""
    fps, duration = _check(fps, duration)
    return max(2, int(round(fps * duration)))


def _ffmpeg() -> str | None:
    """The ffmpeg program: imageio-ffmpeg's (``fbswarm[video]``), else matplotlib's setting
    (``animation.ffmpeg_path``, by default ffmpeg on PATH)."""
    try:
        import imageio_ffmpeg

        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        pass
    return shutil.which(str(matplotlib.rcParams["animation.ffmpeg_path"]))


def _format(path: Path) -> str:
    """``gif`` or ``mp4``, checked before any frame is drawn."""
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return "gif"
    if suffix == ".mp4":
        if _ffmpeg() is None:
            raise FbswarmError((), file=str(path), msg="an MP4 needs ffmpeg (pip install \"fbswarm[video]\", or ffmpeg "
                               "on PATH); write a .gif instead")
        return "mp4"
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
#: Colours of a GIF's one palette: 128 keep every line's colour and compress to half the size
#: of 256 (the antialiased edges take the nearest colour).
GIF_COLOURS = 128
#: The length of the base frame's axes on a base box (``fbswarm.frames.triad_length``).
triad = triad_length


@dataclass
class Scene:
    """An animation's figure before any frame is written: ``update(j)`` sets the moving
    artists to frame ``j`` of ``times``, ``draw(j)`` returns that frame's pixels. ``panels``
    holds, per motion, its 3D axes and the artists that move; ``frames`` the motions' frames
    (``fbswarm.frames.frames``) the artists are set from; ``moving`` every moving artist with
    its axes, in drawing order."""

    fig: Any
    times: np.ndarray
    panels: list[dict[str, Any]]
    side: Any
    cursor: Any
    update: Callable[[int], None]
    frames: list[Frames]
    moving: list[tuple[Any, Any]]
    _background: Any = None

    def draw(self, j: int) -> np.ndarray:
        """The pixels (height × width × 4, RGBA) of frame ``j``: the figure without its moving
        artists is drawn once, then each frame restores it and draws only those. The array
        is the canvas's own buffer, valid until the next call."""
        canvas = self.fig.canvas
        if self._background is None:
            for _, artist in self.moving:
                artist.set_animated(True)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        self.update(j)
        for ax, artist in self.moving:
            if isinstance(artist, Poly3DCollection):
                artist.do_3d_projection()  # its 2D faces from the axes' fixed projection
            ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())

    def pictures(self) -> Iterator[np.ndarray]:
        """Every frame's pixels in turn (``draw``)."""
        for j in range(len(self.times)):
            yield self.draw(j)


def scene(motions: list[Motion], fps: float = 20, duration: float | None = None,
          title: str | None = None) -> Scene:
    """The figure of an animation of one or more motions (one 3D panel each, side by side,
    with a common camera) and their base rotation angle against time with a cursor: per
    panel the base box, its frame's x, y, z axes (a triad at the base's pose), the arm, the
    end-effector path so far (in the legend) and a ``cartesian`` target."""
    fps, duration = _check(fps, duration)
    nframes = frame_count(fps, duration)
    tf = max(float(m.t[-1]) for m in motions)
    times = frame_times(tf, nframes)
    shown = [frames(m, times) for m in motions]
    lengths = [triad_length(base_box(m.robot)) for m in motions]
    # The path of the end effector as recorded (all rows), drawn up to the current time.
    every = [(m.t, m.ee_pos) for m in motions]
    pts = [f.chain.reshape(-1, 3) for f in shown] + [f.box.reshape(-1, 3) for f in shown]
    pts += [f.base_pos + s * f.base_rot[j, :, a] for f, s in zip(shown, lengths)
            for j in (0, -1) for a in range(3)]
    pts += [m.ee_pos for m in motions] + [m.target[None, :] for m in motions if m.target is not None]
    centre, half = _limits(np.vstack(pts))
    angles = [rotation_angle_deg(m.base_quat) for m in motions]

    k = len(motions)
    fig = plt.figure(figsize=(4.4 * k + 3.6, 4.2), dpi=DPI)
    grid = fig.add_gridspec(1, k + 1, width_ratios=[1.0] * k + [0.8], wspace=0.35,
                            left=0.03, right=0.97, bottom=0.19, top=0.86)
    panels = []
    moving: list[tuple[Any, Any]] = []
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
        f0 = shown[i]
        # Capsules as tubes (line width in points, about the radius at this figure's scale)
        # and the closest checked pair joined by a dashed line.
        tubes = [ax.plot([], [], [], "-", color="tab:blue", alpha=0.35, solid_capstyle="round",
                         lw=max(2.0, 60.0 * r), zorder=3, label="link capsules" if c == 0 else None)[0]
                 for c, r in enumerate(f0.radii if f0.radii is not None else [])]
        (near,) = ax.plot([], [], [], "--o", color="tab:red", lw=1.2, ms=2.5, zorder=7,
                          label="closest pair" if f0.closest is not None else None)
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
                       "length": lengths[i], "tubes": tubes, "near": near})
        moving += [(ax, box), *((ax, t) for t in tubes), (ax, arm), (ax, trail),
                   *((ax, line) for line in axes3), (ax, near), (ax, text)]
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
    moving += [(side, cursor), *((side, d) for d in dots)]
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
            f = shown[i]
            p["box"].set_verts([f.box[j][face] for face in FACES])
            origin, rot = f.base_pos[j], f.base_rot[j]
            for a, line in enumerate(p["triad"]):
                tip = origin + p["length"] * rot[:, a]
                line.set_data_3d([origin[0], tip[0]], [origin[1], tip[1]], [origin[2], tip[2]])
            c = f.chain[j]
            p["arm"].set_data_3d(c[:, 0], c[:, 1], c[:, 2])
            for k, tube in enumerate(p["tubes"]):
                e = f.capsules[j, k]
                tube.set_data_3d(e[:, 0], e[:, 1], e[:, 2])
            if f.closest is not None:
                w = f.closest[j]
                p["near"].set_data_3d(w[:, 0], w[:, 1], w[:, 2])
            rec_t, rec_ee = every[i]
            upto = rec_ee[rec_t <= t + 1e-12]
            upto = np.vstack([upto, f.ee[j]])
            p["trail"].set_data_3d(upto[:, 0], upto[:, 1], upto[:, 2])
            turned = float(f.angle_deg[j])
            gap = "" if f.closest_distance is None else f", closest pair {f.closest_distance[j] * 1e3:.0f} mm"
            p["text"].set_text(f"{motions[i].label}: t = {t:.2f} s, base turned {turned:.3g}°{gap}")
            dots[i].set_data([min(t, motions[i].t[-1])], [turned])
        cursor.set_xdata([t, t])

    return Scene(fig=fig, times=times, panels=panels, side=side, cursor=cursor, update=update,
                 frames=shown, moving=moving)


def _packed(pixels: np.ndarray) -> np.ndarray:
    """RGB pixels (… × 3, uint8) as one 24-bit integer each."""
    return (pixels[..., 0].astype(np.uint32) << 16) | (pixels[..., 1].astype(np.uint32) << 8) | pixels[..., 2]


class _Palette:
    """A GIF palette for pictures like the ones it was made from: their ``GIF_COLOURS`` most
    frequent colours, exactly (the white background stays white), each pixel mapped to the nearest of
    them through a table filled as new colours show up (no dithering)."""

    def __init__(self, pixels: np.ndarray) -> None:
        colours, counts = np.unique(_packed(pixels).ravel(), return_counts=True)
        top = colours[np.argsort(counts, kind="stable")[::-1][:GIF_COLOURS]]
        self.rgb = np.stack([(top >> 16) & 255, (top >> 8) & 255, top & 255], axis=1).astype(np.int32)
        self.table = np.full(1 << 24, -1, dtype=np.int16)

    @property
    def flat(self) -> list[int]:
        """The palette as Pillow takes it: 768 values."""
        rgb = np.zeros((256, 3), dtype=np.int32)  # Pillow's palette has 256 entries
        rgb[:len(self.rgb)] = self.rgb
        return [int(v) for v in rgb.ravel()]

    def indices(self, pixels: np.ndarray) -> np.ndarray:
        """The palette index (uint8) of each of ``pixels`` (… × 3)."""
        packed = _packed(pixels)
        idx = self.table[packed]
        if (idx < 0).any():
            new = np.unique(packed[idx < 0])
            rgb = np.stack([(new >> 16) & 255, (new >> 8) & 255, new & 255], axis=1).astype(np.int32)
            d = ((rgb[:, None, :] - self.rgb[None, :, :]) ** 2).sum(axis=2)
            self.table[new] = np.argmin(d, axis=1).astype(np.int16)
            idx = self.table[packed]
        return idx.astype(np.uint8)


def _write_gif(sc: Scene, tmp: str, fps: float) -> None:
    """The frames as a GIF: one palette, from a few frames across the motion, for all of them
    (``_Palette``), encoded by Pillow in one pass."""
    from PIL import Image

    n = len(sc.times)
    samples = sorted({0, n // 3, (2 * n) // 3, n - 1})
    palette = _Palette(np.concatenate([sc.draw(j)[..., :3] for j in samples], axis=0))
    images = []
    for px in sc.pictures():
        im = Image.fromarray(palette.indices(px[..., :3]), mode="P")
        im.putpalette(palette.flat)
        images.append(im)
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)


def _write_mp4(sc: Scene, tmp: str, fps: float, path: Path) -> None:
    """The frames as an H.264 MP4 (yuv420p): their raw pixels piped to ffmpeg."""
    exe = _ffmpeg()
    assert exe is not None  # _format checked it
    h, w = (int(v) // 2 * 2 for v in sc.fig.canvas.get_width_height()[::-1])  # yuv420p: even sides
    cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-framerate", repr(float(fps)), "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p",
           "-f", "mp4", tmp]
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
        try:
            assert proc.stdin is not None
            for px in sc.pictures():
                proc.stdin.write(np.ascontiguousarray(px[:h, :w, :3]).tobytes())
            proc.stdin.close()
            code = proc.wait()
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        if code != 0:
            err.seek(0)
            lines = err.read().decode(errors="replace").strip().splitlines()
            raise FbswarmError((), file=str(path), msg=f"ffmpeg failed ({lines[-1] if lines else f'exit code {code}'})")


def render(motions: list[Motion], path: str | os.PathLike[str], fps: float = 20,
           duration: float | None = None, title: str | None = None) -> Path:
    """Writes an animation of one or more motions (``scene``): one 3D panel each, side by
    side, with a common camera, and their base rotation angle against time."""
    path = Path(path)
    fps, duration = _check(fps, duration)
    kind = _format(path)
    if not path.parent.is_dir():
        raise FbswarmError((), file=str(path), msg=f"the folder {path.parent} does not exist")
    sc = scene(motions, fps, duration, title)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        if kind == "gif":
            _write_gif(sc, tmp, fps)
        else:
            _write_mp4(sc, tmp, fps, path)
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp made it 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(sc.fig)
    return path


def title_of(plan: Any) -> str | None:
    """The title of a plan's pictures: its problem and method (a plan or a folder's summary)."""
    kind = getattr(getattr(plan, "problem", None), "kind", None)
    if kind is None and isinstance(plan, dict):
        kind = plan.get("problem")
    method = getattr(plan, "method", None) or (plan.get("method") if isinstance(plan, dict) else None)
    if not kind:
        return None
    return f"{kind} problem" + (f", {str(method).upper()}" if method else "")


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
    motion, plan = motion_of(plan_or_dir, fastest=fastest)
    motions = [motion]
    if straight is True:
        motions.insert(0, straight_motion(plan_or_dir))
    elif straight is not None and straight is not False:
        other, _ = motion_of(straight, label="straight path")
        motions.insert(0, other)
    return render(motions, path, fps=fps, duration=duration, title=title_of(plan))
