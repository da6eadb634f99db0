"""A plan as one self-contained HTML page that opens offline in any browser (plotly).

``report(plan_or_dir)`` writes ``report.html``: a 3-D view of the robot in the inertial frame
(the arm's links and joints, the tool, the end-effector path so far and the whole path, the
base body or, until its shape is known, the base frame's axes, the target), beside it the
base rotation against time (its peak, the straight path, the bounds) and each joint's angle,
rate and acceleration with its limits. A time slider and a play button move one cursor
through the 3-D view and every plot. Below: the summary's figures as a table and the config
that produced the plan (TOML, ready to run again).

Every script is inside the file (plotly.js, about 4.8 MB of it): it needs no network. The
frames are ``fbswarm.frames.frames`` of the motion, the same ones the GIF draws.

Why plotly: its figures are JSON with a documented typed-array form, ``to_html`` embeds the
library in one file, a figure has animation frames, a slider and buttons of its own (no
server, no custom widget code), and its WebGL 3-D scene turns and zooms with the mouse. It is
MIT-licensed and widely kept. Bokeh has no 3-D scene; matplotlib's HTML output is a movie of
fixed views; three.js or meshcat would need a page and a viewer written here.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fbswarm import _core
from fbswarm.errors import FbswarmError
from fbswarm.frames import Motion, frame_times, frames, load_dir, motion_of, rotation_angle_deg
from fbswarm.output import atomic_write

#: The report's file in a result folder, and the one of the retimed motion.
REPORT_FILE = "report.html"
FASTEST_REPORT_FILE = "report_fastest.html"
#: Frames of the slider by default: the animation's (20 fps over 4 s).
FRAMES = 80
#: Frames at most.
MAX_FRAMES = 1000
#: The base frame's axes' colours, as the animation draws them.
TRIAD_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                "#7f7f7f", "#bcbd22", "#17becf")
#: A limit further than this many times the curve's largest value is named, not drawn to scale.
FAR = 100.0


def _body_shapes(robot: _core.Robot) -> list[dict[str, Any]]:
    """The base body's collision shapes, each in the base frame (``fb.collision_shapes``):
    ``{"type": "box", "size": [x, y, z] (m), "pose": 4 × 4 transform in the base frame}`` (a
    ``"sphere"`` has a ``"radius"``); the report draws each at the base's pose, frame by frame.
    The base's other shapes (cylinders, capsules, hulls) are drawn by their bounding boxes in
    their own frames. Empty for a robot without base shapes: the report then draws the base
    frame's axes."""
    out = []
    for s in _core.collision_shapes(robot, np.zeros(robot.n)):
        if s["body"] != "base":
            continue
        if s["type"] in ("box", "sphere"):
            out.append(s)
        elif s["type"] in ("capsule", "cylinder"):
            r, length = float(s["radius"]), float(s["length"])
            extra = 2 * r if s["type"] == "capsule" else 0.0
            out.append({"type": "box", "size": [2 * r, 2 * r, length + extra], "pose": s["pose"]})
        else:
            pts = np.asarray(s["points"], dtype=float)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            pose = np.asarray(s["pose"], dtype=float).copy()
            pose[:3, 3] = pose[:3, 3] + pose[:3, :3] @ ((lo + hi) / 2)
            out.append({"type": "box", "size": (hi - lo).tolist(), "pose": pose})
    return out


# ------------------------------------------------------------------------------------------
# What the report shows
# ------------------------------------------------------------------------------------------

@dataclass
class Shown:
    """What one report draws: the motion, its summary (result.json's fields), the config, the
    straight path, the target pose and the page's title."""

    motion: Motion
    summary: dict[str, Any]
    title: str
    straight: Motion | None = None
    target_quat: np.ndarray | None = None
    fastest: bool = False
    front: dict[str, Any] | None = None  # front.json of a front folder, and the point shown


def _title(summary: dict[str, Any], fastest: bool) -> str:
    kind, method, seed = summary.get("problem"), summary.get("method"), summary.get("seed")
    text = f"{kind or 'a'} problem"
    if method:
        text += f", {str(method).upper()}" + (f" (seed {seed})" if seed is not None else "")
    return text + (", retimed to its minimum time" if fastest else "")


def _problem(summary: dict[str, Any], where: str) -> Any:
    cfg = summary.get("config")
    if not isinstance(cfg, dict):
        return None
    from fbswarm.planning import PlanningProblem

    try:
        return PlanningProblem.from_config(cfg)
    except (ValueError, TypeError) as exc:
        raise FbswarmError((), f"its config does not rebuild the problem ({exc})", file=where) from None


def _straight(prob: Any) -> Motion | None:
    """The straight path of ``prob`` (``prob.straight()``, for a ``cartesian`` problem the
    straight joint path to the goal reached with the base held fixed), rolled out as the
    summary's ``straight`` figures are (``planning.straight_baseline``)."""
    if prob is None:
        return None
    from fbswarm.planning import RECORD_STEPS, RECORD_TOL

    roll = _core.rollout(prob.robot, prob.trajectory(prob.straight()), steps=max(prob.steps, RECORD_STEPS),
                         tol=RECORD_TOL)
    return Motion.from_rollout("straight path", prob.robot, roll)


def _target_quat(prob: Any, summary: dict[str, Any]) -> np.ndarray | None:
    if prob is not None and prob.target is not None:
        return np.asarray(prob.target[1], dtype=float)
    quat = (summary.get("target") or {}).get("quat") if isinstance(summary.get("target"), dict) else None
    try:
        return None if quat is None else np.asarray(quat, dtype=float).reshape(4)
    except ValueError:
        return None


def shown(plan_or_dir: Any, *, fastest: bool = False, point: float | None = None) -> Shown:
    """What the report of ``plan_or_dir`` draws: a ``PlanResult``, a ``RetimedPlan``, a result
    folder written by ``run`` (with ``fastest`` its retimed motion) or a folder written by
    ``front`` (the point at t_f ``point``, by default the shortest feasible one)."""
    from fbswarm.planning import PlanResult, RetimedPlan

    if isinstance(plan_or_dir, (PlanResult, RetimedPlan)):
        plan = plan_or_dir.plan if isinstance(plan_or_dir, RetimedPlan) else plan_or_dir
        summary = plan.summary()
        if isinstance(plan_or_dir, RetimedPlan):
            summary["fastest"] = plan_or_dir.summary()
        motion, _ = motion_of(plan_or_dir)
        prob = plan.problem
        return Shown(motion, summary, _title(summary, plan is not plan_or_dir),
                     _straight(prob), _target_quat(prob, summary),
                     fastest=plan is not plan_or_dir)
    if not isinstance(plan_or_dir, (str, os.PathLike)):
        raise FbswarmError("plan_or_dir", f"expected a PlanResult, a RetimedPlan or a result folder, got "
                           f"{type(plan_or_dir).__name__}")
    folder = Path(plan_or_dir)
    if (folder / "front.json").is_file() and not (folder / "result.json").exists():
        return _front_point(folder, point)
    motion, summary = load_dir(folder, fastest=fastest)
    prob = _problem(summary, str(folder / "result.json"))
    return Shown(motion, summary, _title(summary, fastest), _straight(prob),
                 _target_quat(prob, summary), fastest=fastest)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FbswarmError((), "missing (not a folder written by front?)", file=str(path)) from None
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise FbswarmError((), f"not valid JSON ({str(exc).splitlines()[0] if str(exc) else exc})",
                           file=str(path)) from None


def _front_point(folder: Path, point: float | None) -> Shown:
    """A front folder's point at t_f ``point`` (the nearest; by default the shortest feasible
    duration, else the shortest), its plan rolled out again from its item's x and config as
    ``run`` records it."""
    from fbswarm.planning import RECORD_STEPS, RECORD_TOL

    where = folder / "front.json"
    data = _read_json(where)
    rows = data.get("rows") if isinstance(data, dict) else None
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) and "tf_s" in r for r in rows):
        raise FbswarmError(("rows",), "expected a list of the front's points", file=str(where))
    done = [r for r in rows if not r.get("error") and r.get("key")]
    if not done:
        raise FbswarmError(("rows",), "no point of the front has a plan", file=str(where))
    if point is not None:
        row = min(done, key=lambda r: abs(float(r["tf_s"]) - float(point)))
    else:
        feasible = [r for r in done if r.get("feasible")]
        row = min(feasible or done, key=lambda r: float(r["tf_s"]))
    # The plan's record: its own search's, or the warm start's that took its place.
    record_name = row.get("record")
    item_file = folder / (record_name if isinstance(record_name, str) and record_name.startswith(("items/", "warm/"))
                          else f"items/{row['key']}.json")
    record = _read_json(item_file)
    if not isinstance(record, dict) or not isinstance(record.get("x"), list):
        raise FbswarmError(("x",), "expected the plan's x", file=str(item_file))
    prob = _problem(record, str(item_file))
    if prob is None:
        raise FbswarmError(("config",), "the item records no config", file=str(item_file))
    traj = prob.trajectory(np.asarray(record["x"], dtype=float))
    roll = _core.rollout(prob.robot, traj, steps=max(prob.steps, RECORD_STEPS), tol=RECORD_TOL)
    target = prob.target
    motion = Motion.from_rollout("plan", prob.robot, roll, None if target is None else np.asarray(target[0]))
    title = _title(record, False) + f", the front's point at t_f = {float(row['tf_s']):g} s"
    return Shown(motion, record, title, _straight(prob), _target_quat(prob, record),
                 front={"rows": rows, "config": data.get("config"), "shown": row})


# ------------------------------------------------------------------------------------------
# The figure
# ------------------------------------------------------------------------------------------

def _arr(values: Any) -> dict[str, str]:
    """A plotly.js typed array (float32, base64): a quarter of the JSON text's size, and 1e-7
    relative precision, far below a pixel."""
    a = np.ascontiguousarray(np.asarray(values, dtype="<f4").ravel())
    return {"dtype": "f4", "bdata": base64.b64encode(a.tobytes()).decode("ascii")}


def _arr_values(v: Any) -> np.ndarray:
    """The numbers of a trace's array as the figure holds them (a list, or ``_arr``'s typed
    array), gaps as NaN."""
    if isinstance(v, dict) and "bdata" in v:
        return np.frombuffer(base64.b64decode(v["bdata"]), dtype="<f4").astype(float)
    return np.array([np.nan if x is None else x for x in v], dtype=float)


def _limits(robot: _core.Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint plot (angle, rate, acceleration), the lower and upper limit of each joint."""
    vmax = np.asarray(robot.max_velocity, dtype=float)
    amax = np.asarray(robot.max_acceleration, dtype=float)
    return [(np.asarray(robot.lower_limits, dtype=float), np.asarray(robot.upper_limits, dtype=float)),
            (-vmax, vmax), (-amax, amax)]


def _view(y: np.ndarray, bounds: list[float]) -> tuple[list[float], list[float]]:
    """The y range of a plot of ``y`` with the limit lines ``bounds``: the curve and the limits
    near it (a limit beyond ``FAR`` times the curve's largest value is left out of view)."""
    scale = float(np.max(np.abs(y))) if y.size else 0.0
    near = [b for b in bounds if scale == 0 or abs(b) <= FAR * scale]
    span = np.concatenate([y.ravel(), near]) if near else y.ravel()
    lo, hi = float(np.min(span)), float(np.max(span))
    pad = 0.06 * max(hi - lo, 1e-9)
    return [lo - pad, hi + pad], near


def _box_lines(corners: np.ndarray) -> np.ndarray:
    """The 12 edges of a box (8 corners, ``frames.CORNERS`` order) as one polyline with gaps:
    the two end faces' loops joined by one edge, then the other three edges (19 points)."""
    gap = [np.nan] * 3
    order = [0, 1, 3, 2, 0, 4, 5, 7, 6, 4, None, 1, 5, None, 3, 7, None, 2, 6]
    return np.asarray([gap if k is None else corners[k] for k in order], dtype=float)


def _shape_points(shape: dict[str, Any], pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The outline of one base shape (``_body_shapes``) at the base pose (``pos``, ``rot``)."""
    from fbswarm.frames import CORNERS

    pose = np.asarray(shape.get("pose", np.eye(4)), dtype=float)
    if shape.get("type") == "sphere":
        r = float(shape["radius"])
        u = np.linspace(0, 2 * np.pi, 25)
        circles = []
        for axes in ((0, 1), (1, 2), (0, 2)):
            c = np.zeros((len(u), 3))
            c[:, axes[0]], c[:, axes[1]] = r * np.cos(u), r * np.sin(u)
            circles += [c, np.full((1, 3), np.nan)]
        local = np.vstack(circles)
    else:
        local = _box_lines(CORNERS * np.asarray(shape["size"], dtype=float))
    in_base = local @ pose[:3, :3].T + pose[:3, 3]
    return in_base @ rot.T + pos


def _cube(points: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
    return (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.08, 0.5)


def _short(values: Any, digits: int = 6) -> Any:
    """A short array as a JSON list of numbers to ``digits`` significant digits (NaN as a
    gap, null), else a typed array (``_arr``): for a dozen numbers or fewer the list is the
    smaller."""
    a = np.asarray(values, dtype=float).ravel()
    if a.size > 12:
        return _arr(a)
    return [None if not math.isfinite(v) else float(f"{v:.{digits}g}") for v in a]


#: Points of a curve against time at most, as many as run records (a motion recorded at more
#: rows, such as a retimed one, is interpolated).
PLOT_POINTS = 201


def _series(t: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """A curve against time as evenly spaced points, ``x0`` and ``dx`` (two numbers instead of
    an array of times): a motion recorded at uneven times (a retimed one) or at more than
    ``PLOT_POINTS`` rows is interpolated linearly onto even ones."""
    dt = np.diff(t)
    if len(t) > PLOT_POINTS or not np.allclose(dt, dt[0], rtol=1e-9, atol=0):
        even = np.linspace(float(t[0]), float(t[-1]), min(len(t), PLOT_POINTS))
        y, t = np.interp(even, t, y), even
    return {"x0": float(t[0]), "dx": float(t[1] - t[0]), "y": _arr(y)}


def figure(what: Shown, count: int = FRAMES) -> dict[str, Any]:
    """The report's plotly figure as a dict (data, layout, frames): frame k of ``count`` over
    the motion is ``fbswarm.frames.frames`` at ``frame_times(t_f, count)[k]``; its arm trace
    (uid ``arm``) runs through that frame's chain."""
    from fbswarm.frames import base_box, quat_matrix, triad_length

    if isinstance(count, bool) or not isinstance(count, int) or not 2 <= count <= MAX_FRAMES:
        raise FbswarmError("frames", f"must be an integer from 2 to {MAX_FRAMES}, got {count!r}")
    m = what.motion
    robot = m.robot
    tf = float(m.t[-1])
    fr = frames(m, frame_times(tf, count))
    n = m.theta.shape[1]
    shapes = _body_shapes(robot)
    length = triad_length(base_box(robot))
    data: list[dict[str, Any]] = []
    moving: dict[str, int] = {}  # trace uid -> index, for the frames

    def add(trace: dict[str, Any], move: bool = False) -> None:
        if move:
            moving[trace["uid"]] = len(data)
        data.append(trace)

    # ---- the 3-D view -------------------------------------------------------------------
    s3 = {"type": "scatter3d", "scene": "scene"}
    hover3 = "%{text}<br>%{x:.3f}, %{y:.3f}, %{z:.3f} m<extra></extra>"
    path = m.ee_pos if len(m.t) <= PLOT_POINTS else m.resample(np.linspace(0.0, tf, PLOT_POINTS)).ee_pos
    add({**s3, "uid": "path", "name": "end-effector path", "mode": "lines",
         "x": _arr(path[:, 0]), "y": _arr(path[:, 1]), "z": _arr(path[:, 2]),
         "line": {"color": "#ff7f0e", "width": 3}, "hoverinfo": "skip"})
    if m.target is not None:
        add({**s3, "uid": "target", "name": "target", "mode": "markers",
             "x": _short(m.target[:1]), "y": _short(m.target[1:2]), "z": _short(m.target[2:]),
             "marker": {"symbol": "diamond-open", "size": 9, "color": "#d62728"}, "text": ["target"],
             "hovertemplate": hover3})
        if what.target_quat is not None:
            rot = quat_matrix(what.target_quat)
            pts = np.vstack([np.vstack([m.target, m.target + 0.4 * length * rot[:, a], [np.nan] * 3])
                             for a in range(3)])
            add({**s3, "uid": "target_frame", "name": "target attitude x, y, z", "mode": "lines",
                 "x": _arr(pts[:, 0]), "y": _arr(pts[:, 1]), "z": _arr(pts[:, 2]),
                 "line": {"color": [c for c in TRIAD_COLORS for _ in range(3)], "width": 3},
                 "opacity": 0.7, "hoverinfo": "skip"})

    def body(j: int) -> dict[str, Any]:
        """The base at frame j: its shapes' outlines, or its frame's three axes, as one line."""
        pos, rot = fr.base_pos[j], fr.base_rot[j]
        if shapes:
            pts = np.vstack([np.vstack([_shape_points(s, pos, rot), [[np.nan] * 3]]) for s in shapes])
        else:
            pts = np.vstack([np.vstack([pos, pos + length * rot[:, a], [np.nan] * 3]) for a in range(3)])
        return {"uid": "base", "x": _short(pts[:, 0]), "y": _short(pts[:, 1]), "z": _short(pts[:, 2])}

    def arm(j: int) -> dict[str, Any]:
        """The arm at frame j: the base CoM, the joints, the flange and the tool, joined."""
        c = fr.chain[j]
        return {"uid": "arm", "x": _short(c[:, 0]), "y": _short(c[:, 1]), "z": _short(c[:, 2])}

    base = body(0)
    if shapes:
        base.update(name="base body", mode="lines", line={"color": "#555555", "width": 4})
    else:
        base.update(name="base frame x, y, z", mode="lines", hoverinfo="skip",
                    line={"color": [c for c in TRIAD_COLORS for _ in range(3)], "width": 7})
    add({**s3, **base}, move=True)
    points = len(fr.chain[0])  # the base CoM, n joints, the flange (and more frames), the tool
    labels = (["base CoM"] + [f"joint {i + 1}" for i in range(n)]
              + ["flange"] * (points - n - 2) + ["tool (end effector)"])
    add({**s3, **arm(0), "name": "arm: links, joints ○, tool ◆", "mode": "lines+markers",
         "line": {"color": "#262626", "width": 7}, "text": labels, "hovertemplate": hover3,
         "marker": {"size": [3] + [7] * n + [3] * (points - n - 2) + [8],
                    "symbol": ["circle"] * (points - 1) + ["diamond"],
                    "color": ["#262626"] + ["#f5f5f5"] * n + ["#262626"] * (points - n - 2) + ["#ff7f0e"],
                    "line": {"color": "#262626", "width": 2}}}, move=True)

    # ---- the plots against time ---------------------------------------------------------
    angle = rotation_angle_deg(m.base_quat)
    summary = what.summary
    panels = [("base rotation from start (deg)", "x", "y")] + [
        (f"joint {q} ({u})", f"x{i + 2}", f"y{i + 2}")
        for i, (q, u) in enumerate((("angle", "rad"), ("rate", "rad/s"), ("acceleration", "rad/s²")))]
    ranges = []
    xy = {"type": "scatter", "xaxis": "x", "yaxis": "y"}
    add({**xy, "uid": "rotation", "name": "base rotation of the plan", **_series(m.t, angle),
         "line": {"color": "#9467bd", "width": 2},
         "hovertemplate": "t = %{x:.2f} s: %{y:.4g}°<extra>plan</extra>"})
    lines_y = [angle]
    if what.straight is not None:
        sa = rotation_angle_deg(what.straight.base_quat)
        lines_y.append(sa)
        add({**xy, "uid": "straight", **_series(what.straight.t, sa),
             "name": f"straight path (peak {float(np.max(sa)):.3g}°" + (", uniform timing)" if what.fastest else ")"),
             "line": {"color": "#7f7f7f", "width": 1.3, "dash": "dash"},
             "hovertemplate": "t = %{x:.2f} s: %{y:.4g}°<extra>straight path</extra>"})
    top = int(np.argmax(angle))
    add({**xy, "uid": "peak", "name": f"peak {angle[top]:.4g}° at {m.t[top]:.3g} s",
         "x": [float(m.t[top])], "y": [float(angle[top])], "mode": "markers+text",
         "marker": {"symbol": "triangle-down", "size": 11, "color": "#9467bd"},
         "text": [f"peak {angle[top]:.3g}°"], "textposition": "top center",
         "hovertemplate": "peak %{y:.4g}° at t = %{x:.3g} s<extra></extra>"})
    bounds = []
    held = summary.get("final_rotation_held_deg")
    if isinstance(held, (int, float)) and not isinstance(held, bool):
        bounds.append(("final-rotation bound (held at t_f)", float(held), "dot"))
    most = summary.get("max_rotation_deg")
    if isinstance(most, (int, float)) and not isinstance(most, bool):
        bounds.append(("bound on the rotation over the motion", float(most), "dashdot"))
    for label, value, dash in bounds:
        add({**xy, "uid": f"bound_{dash}", "name": f"{label}: {value:.3g}°", "mode": "lines",
             "x": [0.0, tf], "y": [value, value], "line": {"color": "#262626", "width": 1, "dash": dash},
             "hovertemplate": f"{label}: {value:.3g}°<extra></extra>"})
    # Zero is in view, and the peak's label above the curve.
    view, _ = _view(np.concatenate(lines_y + [np.zeros(1)]), [b for _, b, _ in bounds])
    view[1] += 0.15 * (view[1] - view[0])
    ranges.append(view)
    # Joints: one colour per joint in all three plots, its own limits dashed.
    series = [m.theta, m.dtheta, m.ddtheta]
    units = ("rad", "rad/s", "rad/s²")
    words = ("angle", "rate", "acceleration")
    for c, ((lo, hi), y) in enumerate(zip(_limits(robot), series)):
        axes = {"type": "scatter", "xaxis": panels[c + 1][1], "yaxis": panels[c + 1][2]}
        if y is None:
            ranges.append([-1.0, 1.0])
            continue
        for i in range(n):
            add({**axes, "uid": f"{words[c]}_{i + 1}", "name": f"joint {i + 1}", **_series(m.t, y[:, i]),
                 "line": {"color": JOINT_COLORS[i % len(JOINT_COLORS)], "width": 1.6},
                 "legendgroup": f"joint{i + 1}", "showlegend": c == 0,
                 "hovertemplate": f"joint {i + 1}: %{{y:.4g}} {units[c]} at t = %{{x:.2f}} s<extra></extra>"})
        view, _ = _view(y, [float(b) for b in np.concatenate([lo, hi]) if np.isfinite(b)])
        ranges.append(view)
        for side, values in (("lower", lo), ("upper", hi)):
            same = bool(np.all(np.isfinite(values)) and np.all(values == values[0]))
            for i in range(1 if same else n):
                b = float(values[i])
                if not math.isfinite(b):
                    continue
                who = "every joint's" if same else f"joint {i + 1}'s"
                add({**axes, "uid": f"limit_{words[c]}_{side}_{i + 1}", "mode": "lines",
                     "name": f"{who} {side} {words[c]} limit", "x": [0.0, tf], "y": [b, b], "showlegend": False,
                     "legendgroup": "limits" if same else f"joint{i + 1}",
                     "line": {"color": "#262626" if same else JOINT_COLORS[i % len(JOINT_COLORS)], "width": 1,
                              "dash": "dash"},
                     "hovertemplate": f"{who} {side} {words[c]} limit {b:.4g} {units[c]}<extra></extra>"})
    # The cursor: a line across each plot, and a dot on each curve.
    at = m.resample(fr.times)
    values = [None, at.theta, at.dtheta, at.ddtheta]
    for p, (_, xa, ya) in enumerate(panels):
        add({"type": "scatter", "uid": f"cursor_{p}", "mode": "lines", "x": [0.0, 0.0], "y": ranges[p],
             "xaxis": xa, "yaxis": ya, "line": {"color": "#d62728", "width": 1.5}, "showlegend": False,
             "hoverinfo": "skip", "name": "cursor"}, move=True)
        add({"type": "scatter", "uid": f"dots_{p}", "mode": "markers", "x": [0.0], "y": [0.0],
             "xaxis": xa, "yaxis": ya, "showlegend": False, "name": "at the cursor",
             "marker": {"size": 7, "color": ["#d62728"] if p == 0 else list(JOINT_COLORS[:n]),
                        "line": {"color": "white", "width": 1}},
             "hovertemplate": "%{y:.4g}<extra>at the cursor</extra>"}, move=True)

    def cursor(j: int) -> list[dict[str, Any]]:
        t = float(fr.times[j])
        out = []
        for p in range(len(panels)):
            out.append({"uid": f"cursor_{p}", "x": _short([t, t])})  # its y, the plot's range, stays
            ys = [fr.angle_deg[j]] if p == 0 else ([] if values[p] is None else values[p][j])
            out.append({"uid": f"dots_{p}", "x": _short(np.full(len(ys), t)), "y": _short(ys)})
        return out

    def frame_data(j: int) -> list[dict[str, Any]]:
        return [body(j), arm(j)] + cursor(j)

    # Frame 0's values in the traces themselves, so that the page opens at t = 0.
    first = {t["uid"]: t for t in frame_data(0)}
    for trace in data:
        if trace["uid"] in first:
            trace.update(first[trace["uid"]])
    plot_frames = []
    for j in range(count):
        fd = frame_data(j)
        index = [moving[t.pop("uid")] for t in fd]  # a frame names its traces by index
        plot_frames.append({"name": str(j), "data": fd, "traces": index})

    # ---- the layout ---------------------------------------------------------------------
    pts = np.vstack([fr.chain.reshape(-1, 3), m.ee_pos, fr.base_pos + length,
                     fr.base_pos - length] + ([m.target[None, :]] if m.target is not None else []))
    centre, half = _cube(pts)
    axis3 = {"showbackground": True, "backgroundcolor": "#f4f4f4", "gridcolor": "#d0d0d0",
             "zerolinecolor": "#a0a0a0"}
    layout: dict[str, Any] = {
        "height": 960, "margin": {"l": 10, "r": 20, "t": 70, "b": 40},
        "paper_bgcolor": "white", "plot_bgcolor": "white", "hovermode": "closest",
        "legend": {"orientation": "h", "x": 0.0, "y": 1.03, "xanchor": "left", "yanchor": "bottom",
                   "font": {"size": 11}},
        "scene": {"domain": {"x": [0.0, 0.5], "y": [0.1, 1.0]}, "aspectmode": "cube",
                  "xaxis": {**axis3, "title": {"text": "x (m)"}, "range": [centre[0] - half, centre[0] + half]},
                  "yaxis": {**axis3, "title": {"text": "y (m)"}, "range": [centre[1] - half, centre[1] + half]},
                  "zaxis": {**axis3, "title": {"text": "z (m)"}, "range": [centre[2] - half, centre[2] + half]},
                  "camera": {"eye": {"x": 1.25, "y": -1.55, "z": 0.85}}},
        "uirevision": "keep",
    }
    heights = 0.9 / len(panels)
    for p, (label, xa, ya) in enumerate(panels):
        top_ = 1.0 - p * heights
        layout["yaxis" + ya[1:]] = {"domain": [top_ - heights + 0.05, top_], "anchor": xa, "range": ranges[p],
                                    "title": {"text": label, "font": {"size": 12}}, "gridcolor": "#e5e5e5",
                                    "zeroline": False}
        layout["xaxis" + xa[1:]] = {"domain": [0.58, 1.0], "anchor": ya, "range": [-0.02 * tf, 1.02 * tf],
                                    "gridcolor": "#e5e5e5", **({"matches": "x"} if p else {}),
                                    **({"title": {"text": "time t (s)"}} if p == len(panels) - 1 else {})}
    step = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}
    layout["sliders"] = [{"active": 0, "x": 0.1, "len": 0.9, "y": 0.0, "yanchor": "top", "pad": {"t": 30},
                          "currentvalue": {"prefix": "t = ", "suffix": " s", "xanchor": "right"},
                          "steps": [{"method": "animate", "label": f"{fr.times[j]:.2f}", "args": [[str(j)], step]}
                                    for j in range(count)]}]
    layout["updatemenus"] = [{
        "type": "buttons", "direction": "left", "showactive": False, "x": 0.0, "y": 0.0, "xanchor": "left",
        "yanchor": "top", "pad": {"t": 45, "r": 10},
        "buttons": [
            {"label": "▶ play", "method": "animate",
             "args": [None, {"frame": {"duration": 1000 * DURATION_S / count, "redraw": True},
                             "fromcurrent": True, "transition": {"duration": 0}, "mode": "immediate"}]},
            {"label": "❚❚ pause", "method": "animate",
             "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate",
                               "transition": {"duration": 0}}]},
        ]}]
    return {"data": data, "layout": layout, "frames": plot_frames}


#: The play button's time through the whole motion (s), as the animation's.
DURATION_S = 4.0


# ------------------------------------------------------------------------------------------
# The page
# ------------------------------------------------------------------------------------------

def _fmt(value: Any, unit: str = "", scale: float = 1.0, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, (int, float)):
        v = float(value) * scale
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{digits}g}" + (f" {unit}" if unit else "")
    return html.escape(str(value))


def summary_rows(what: Shown) -> list[tuple[str, str]]:
    """The table of the page: the motion shown, then result.json's figures, with units."""
    m, s = what.motion, what.summary
    angle = rotation_angle_deg(m.base_quat)
    top = int(np.argmax(angle))
    deg = 180.0 / math.pi
    rows = [
        ("motion shown", "the plan retimed to its minimum time (trajectory_fastest.csv)" if what.fastest
         else "the plan (trajectory.csv)"),
        ("duration of the motion shown", _fmt(float(m.t[-1]), "s")),
        ("base rotation: peak (motion shown)", f"{angle[top]:.4g} deg at t = {m.t[top]:.3g} s"),
        ("base rotation: final (motion shown)", _fmt(float(angle[-1]), "deg", digits=3)),
        ("base position change (motion shown)",
         _fmt(float(np.linalg.norm(m.base_pos[-1] - m.base_pos[0])), "mm", 1e3)),
    ]
    if m.target is not None:
        rows.append(("end-effector distance from the target at the end",
                     _fmt(float(np.linalg.norm(m.ee_pos[-1] - m.target)), "mm", 1e3, 3)))
    fields = [
        ("problem", "problem", "", 1.0), ("objective", "objective", "", 1.0),
        ("objective case", "objective_case", "", 1.0), ("method", "method", "", 1.0), ("seed", "seed", "", 1.0),
        ("feasible", "feasible", "", 1.0), ("duration t_f", "tf", "s", 1.0),
        ("shortest uniform duration of the path t_f,min", "tf_min_s", "s", 1.0),
        ("the path retimed to its minimum time", "retimed_duration_s", "s", 1.0),
        ("base rotation: peak (plan)", "base_peak_rotation_rad", "deg", deg),
        ("time of the peak (plan)", "base_peak_time_s", "s", 1.0),
        ("base rotation: final (plan)", "base_final_rotation_rad", "deg", deg),
        ("final rotation held within", "final_rotation_held_deg", "deg", 1.0),
        ("bound on the rotation over the motion", "max_rotation_deg", "deg", 1.0),
        ("base position change (plan)", "base_position_change_m", "mm", 1e3),
        ("end-effector position error (plan)", "ee_position_error_recorded_m", "mm", 1e3),
        ("end-effector attitude error (plan)", "ee_attitude_error_recorded_rad", "deg", deg),
        ("penalty fitness", "fitness", "", 1.0), ("evaluations", "nfev", "", 1.0),
        ("planning time", "elapsed_s", "s", 1.0), ("shape terms per joint K", "shape_terms", "", 1.0),
        ("recorded rollout steps", "recorded_steps", "", 1.0),
        ("recorded rollout's error estimate", "recorded_error_estimate_rad", "rad", 1.0),
    ]
    for label, key, unit, scale in fields:
        if key in s and s[key] is not None:
            rows.append((label, _fmt(s[key], unit, scale)))
    straight = s.get("straight")
    if isinstance(straight, dict):
        rows.append(("straight path: peak, final base rotation",
                     f"{_fmt(straight.get('peak_rotation_rad'), 'deg', deg)}, "
                     f"{_fmt(straight.get('final_rotation_rad'), 'deg', deg, 3)}"))
    viol = s.get("violation")
    if isinstance(viol, dict):
        rows.append(("rate-limit excess (relative): velocity, acceleration",
                     f"{_fmt(viol.get('velocity'), digits=3)}, {_fmt(viol.get('acceleration'), digits=3)}"))
    fast = s.get("fastest")
    if isinstance(fast, dict):
        rows.append(("retimed: duration, largest rate excess",
                     f"{_fmt(fast.get('duration_s'), 's')}, {_fmt(fast.get('max_excess'), digits=2)}"))
    if s.get("message"):
        rows.append(("optimizer's message", _fmt(s["message"])))
    for w in s.get("warnings") or []:
        rows.append(("warning", _fmt(w)))
    return rows


def toml_text(data: dict[str, Any]) -> str:
    """A config dict (``config.to_dict``) as TOML that ``config.load`` reads back."""
    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items() if x is not None) + "}"
        raise TypeError(f"no TOML for {type(v).__name__}")

    lines: list[str] = []

    def table(name: str, d: dict[str, Any], array: bool = False) -> None:
        plain = {k: v for k, v in d.items() if v is not None and not isinstance(v, dict)
                 and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        lines.append(f"[[{name}]]" if array else f"[{name}]")
        lines.extend(f"{json.dumps(k) if not k.isidentifier() else k} = {value(v)}" for k, v in plain.items())
        lines.append("")
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{name}.{k}", v)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for x in v:
                    table(f"{name}.{k}", x, array=True)

    for name, d in data.items():
        if isinstance(d, dict):
            table(name, d)
    return "\n".join(lines).rstrip() + "\n"


_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 1.2em 2em;
       color: #222; }
h1 { font-size: 1.3em; margin: 0.8em 0 0.2em; } h2 { font-size: 1.1em; margin: 1.4em 0 0.4em; }
p.note { color: #555; margin: 0.2em 0 0.6em; font-size: 0.92em; }
table { border-collapse: collapse; font-size: 0.92em; }
td, th { border-bottom: 1px solid #e3e3e3; padding: 0.25em 0.9em 0.25em 0; text-align: left;
         vertical-align: top; }
th { font-weight: 600; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.88em; }
.cols { display: flex; flex-wrap: wrap; gap: 2.5em; } .cols > div { flex: 1 1 28em; }
"""


def page(what: Shown, count: int = FRAMES) -> str:
    """The report's HTML text: one file, every script inside."""
    import plotly.io as pio

    fig = figure(what, count)
    plot = pio.to_html(fig, include_plotlyjs=True, full_html=False, validate=False, auto_play=False,
                       div_id="plan", config={"responsive": True, "displaylogo": False})
    rows = "\n".join(f"<tr><td>{html.escape(k)}</td><td>{v}</td></tr>" for k, v in summary_rows(what))
    cfg = what.summary.get("config")
    if isinstance(cfg, dict):
        config_html = (f"<p class='note'>Save as plan.toml and run <code>python -m fbswarm run plan.toml</code> "
                       f"to plan it again.</p><pre id='config'>{html.escape(toml_text(cfg))}</pre>")
    elif isinstance(what.summary.get("robot"), dict):
        config_html = ("<p class='note'>The plan was made from Python without a config; its robot:</p>"
                       f"<pre id='config'>{html.escape(json.dumps(what.summary['robot'], indent=1))}</pre>")
    else:
        config_html = "<p class='note'>The plan records no config.</p>"
    front_html = _front_html(what) if what.front else ""
    shapes = "its collision shapes" if _body_shapes(what.motion.robot) else "its frame's x, y and z axes"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(what.title)} — fbswarm report</title>
<style>{_STYLE}</style>
<script>
// plotly rejects an animation's promise, without a reason, when the slider or the play
// button interrupts it: that is not an error of the page.
window.addEventListener("unhandledrejection", function (e) {{ if (e.reason === undefined) e.preventDefault(); }});
</script>
</head>
<body>
<h1>{html.escape(what.title)}</h1>
<p class="note">The robot in the inertial frame: the base moves and turns as the rollout says
(drawn as {shapes}). Drag to turn the view, scroll to zoom; the slider and the play button
move one cursor through the 3-D view and every plot. Limits are dashed: black where every
joint has the same one, else in the joint's colour.</p>
{plot}
{front_html}
<div class="cols">
<div><h2>Summary</h2><table id="summary"><tbody>
{rows}
</tbody></table></div>
<div><h2>Config</h2>{config_html}</div>
</div>
<p class="note" id="made-by">Written by fbswarm {html.escape(_core.__version__)}.</p>
</body>
</html>
"""


def _front_html(what: Shown) -> str:
    """A front folder's section: the front's table (and its figure), the point shown marked."""
    import plotly.io as pio

    front = what.front or {}
    rows = sorted(front["rows"], key=lambda r: float(r["tf_s"]))
    shown_key = front["shown"].get("key")

    def num(r: dict[str, Any], k: str) -> float | None:
        v = r.get(k)
        return None if v is None else float(v)  # a gap in the curve

    tf = [float(r["tf_s"]) for r in rows]
    fig = {"data": [
        {"type": "scatter", "name": "peak rotation", "x": tf, "y": [num(r, "peak_rotation_deg") for r in rows],
         "mode": "lines+markers", "marker": {"symbol": ["circle" if r.get("feasible") else "x" for r in rows],
                                             "size": 9}, "line": {"color": "#d62728"}},
        {"type": "scatter", "name": "final rotation", "x": tf, "y": [num(r, "final_rotation_deg") for r in rows],
         "mode": "lines+markers", "marker": {"symbol": ["circle" if r.get("feasible") else "x" for r in rows],
                                             "size": 9}, "line": {"color": "#1f77b4"}},
        {"type": "scatter", "name": "the point shown above", "x": [float(front["shown"]["tf_s"])],
         "y": [num(front["shown"], "peak_rotation_deg")], "mode": "markers",
         "marker": {"size": 16, "color": "rgba(0,0,0,0)", "line": {"color": "black", "width": 2}}}],
        "layout": {"height": 380, "margin": {"t": 40, "l": 60, "r": 20, "b": 50},
                   "title": {"text": "the disturbance–duration front (crosses: infeasible)"},
                   "xaxis": {"title": {"text": "duration t_f (s)"}},
                   "yaxis": {"title": {"text": "base rotation (deg)"}, "type": "log"}}}
    plot = pio.to_html(fig, include_plotlyjs=False, full_html=False, validate=False, div_id="front",
                       config={"displaylogo": False})
    head = "".join(f"<th>{h}</th>" for h in ("t_f (s)", "feasible", "case", "peak (deg)", "final (deg)",
                                              "t_f,min (s)", "retimed (s)"))
    body = []
    for r in rows:
        mark = " style='font-weight:600'" if r.get("key") == shown_key else ""
        cells = [_fmt(r["tf_s"]), _fmt(bool(r.get("feasible"))), _fmt(r.get("objective_case")),
                 _fmt(r.get("peak_rotation_deg")), _fmt(r.get("final_rotation_deg"), digits=3),
                 _fmt(r.get("tf_min_s")), _fmt(r.get("retimed_duration_s"))]
        body.append(f"<tr{mark}>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return (f"<h2>The front</h2><p class='note'>The plan above is the point at t_f = "
            f"{float(front['shown']['tf_s']):g} s (bold; <code>python -m fbswarm report DIR --tf T</code> "
            f"shows another).</p>{plot}<table id='front-table'><thead><tr>{head}</tr></thead><tbody>"
            + "\n".join(body) + "</tbody></table>")


def report(plan_or_dir: Any, path: str | os.PathLike[str] | None = None, *, fastest: bool = False,
           frames: int = FRAMES, point: float | None = None) -> Path:
    """Writes the HTML report of a plan and returns its path: a ``PlanResult``, a
    ``RetimedPlan``, a folder written by ``run`` (with ``fastest`` its retimed motion, by
    default as report_fastest.html) or by ``front`` (the point at t_f ``point``, by default
    the shortest feasible duration). ``path`` defaults to report.html in the folder (here for
    a plan). ``frames``: the slider's steps over the motion. Needs plotly
    (``pip install "fbswarm[report]"``). The file is written atomically."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        raise FbswarmError((), 'the report needs plotly: pip install "fbswarm[report]"') from None
    if isinstance(frames, bool) or not isinstance(frames, int) or not 2 <= frames <= MAX_FRAMES:
        raise FbswarmError("frames", f"must be an integer from 2 to {MAX_FRAMES}, got {frames!r}")
    if path is None:
        folder = Path(plan_or_dir) if isinstance(plan_or_dir, (str, os.PathLike)) else Path(".")
        path = folder / (FASTEST_REPORT_FILE if fastest else REPORT_FILE)
    path = Path(path)
    if not path.parent.is_dir():
        raise FbswarmError((), file=str(path), msg=f"the folder {path.parent} does not exist")
    what = shown(plan_or_dir, fastest=fastest, point=point)
    atomic_write(path, page(what, frames))
    return path


__all__ = ["FASTEST_REPORT_FILE", "FRAMES", "REPORT_FILE", "Shown", "figure", "page", "report", "shown",
           "summary_rows", "toml_text"]
