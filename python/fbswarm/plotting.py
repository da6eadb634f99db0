"""Figures of plans and comparisons (matplotlib, Agg backend, PNG written atomically)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter  # noqa: E402

from fbswarm._rotation import angles  # noqa: E402
from fbswarm.output import atomic_write  # noqa: E402

if TYPE_CHECKING:
    from fbswarm.planning import PlanResult


def save_png(fig: Any, path: Path, tight: bool = True) -> Path:
    """Writes ``fig`` as a PNG and closes it; ``tight=False`` keeps the figure's own margins
    (one drawing instead of two, for a figure of many panels laid out by hand)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, **({"bbox_inches": "tight"} if tight else {}))
    plt.close(fig)
    atomic_write(Path(path), buf.getvalue())
    return Path(path)


def rotation_angle_deg(quats: np.ndarray) -> np.ndarray:
    """Rotation angle (deg) of each attitude from the first (``_rotation.angles``)."""
    return np.degrees(angles(quats[:1], quats))


#: The style of the limit lines in the plots.
LIMIT_STYLE: dict[str, Any] = {"color": "0.15", "ls": "--", "lw": 0.9}
#: The joint plot's columns: the recorded quantity, its symbol, unit and column title.
_JOINT_COLUMNS = (("theta", "θ{}", "rad", "joint angle"),
                  ("dtheta", "dθ{}/dt", "rad/s", "joint velocity"),
                  ("ddtheta", "d²θ{}/dt²", "rad/s²", "joint acceleration"),
                  ("torques", "τ{}", "N·m", "joint torque"))
_SUBSCRIPTS = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def plan_title(res: PlanResult) -> str:
    return f"{res.problem.kind} problem, {res.method.upper()} (seed {res.seed})"


def joint_limits(robot: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per column of the joint plot (angle, velocity, acceleration, torque), the lower and
    upper limit of each joint (rad, rad/s, rad/s², N·m); ±inf where a joint has none."""
    vmax = np.asarray(robot.max_velocity, dtype=float)
    amax = np.asarray(robot.max_acceleration, dtype=float)
    tmax = np.asarray(robot.max_torque, dtype=float)
    return [(np.asarray(robot.lower_limits, dtype=float), np.asarray(robot.upper_limits, dtype=float)),
            (-vmax, vmax), (-amax, amax), (-tmax, tmax)]


def _tick(v: float) -> str:
    return f"{v:.3g}"


def _limit_ticks(limits: list[float], lo: float, hi: float) -> tuple[list[float], list[str]]:
    """The y ticks of a panel showing ``limits`` over the view ``lo``..``hi``: the limits,
    zero between them, and where the curve leaves them, the usual ticks out there (none
    closer to another tick than an eighth of the view)."""
    ticks = sorted(set(limits))
    gap = (hi - lo) / 8
    extra = [0.0] + [float(v) for v in MaxNLocator(5).tick_values(lo, hi)
                     if lo <= v <= hi and not min(ticks) <= v <= max(ticks)]
    for v in extra:
        if all(abs(v - u) > gap for u in ticks):
            ticks.append(v)
    ticks.sort()
    return ticks, [_tick(v) for v in ticks]


def draw_joints(res: PlanResult) -> Any:
    """The joint trajectories, one row per joint (angle, velocity, acceleration, and the
    torque the motor delivers, ``Rollout.torques``), each panel
    with that joint's own limits as dashed lines whose values are its y ticks; a rate without
    a limit draws none and says so. The legend sits below the panels."""
    r = res.rollout
    data = [np.asarray(getattr(r, key)) for key, *_ in _JOINT_COLUMNS]
    n = data[0].shape[1]
    limits = joint_limits(res.problem.robot)
    cols = len(_JOINT_COLUMNS)
    fig, axes = plt.subplots(n, cols, figsize=(14, 1.25 * n + 1.6), sharex=True, squeeze=False)
    t = np.asarray(r.t)
    for i in range(n):
        color = f"C{i % 10}"
        for c, ((_, sym, unit, head), (lo, hi)) in enumerate(zip(_JOINT_COLUMNS, limits)):
            ax = axes[i, c]
            y = data[c][:, i]
            ax.plot(t, y, color=color, lw=1.4, label=f"joint {i + 1}")
            ax.set_ylabel(f"{sym.format(str(i + 1).translate(_SUBSCRIPTS))} ({unit})", fontsize=9)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            bounds = [float(b) for b in (lo[i], hi[i]) if np.isfinite(b)]
            what = ("angle", "velocity", "acceleration", "torque")[c]
            for b, side in ((lo[i], "lower"), (hi[i], "upper")):
                if np.isfinite(b):
                    ax.axhline(b, **LIMIT_STYLE, label=f"joint {i + 1} {side} {what} limit {_tick(b)} {unit}",
                               gid="limit")
            # A limit far beyond the motion (100 times its largest value) is named, not drawn
            # to scale: it would flatten the curve.
            scale = float(np.max(np.abs(y)))
            far = [b for b in bounds if scale > 0 and abs(b) > 100 * scale]
            near = [b for b in bounds if b not in far]
            if bounds:
                span = np.concatenate([y, near])
                y0, y1 = float(np.min(span)), float(np.max(span))
                pad = 0.08 * max(y1 - y0, 1e-12)
                ax.set_ylim(y0 - pad, y1 + pad)
                if near:
                    ax.set_yticks(*_limit_ticks(near, y0 - pad, y1 + pad))
            note = ""
            if far:
                both = len(far) == 2 and far[0] == -far[1]
                note = (f"limit {'±' + _tick(far[1]) if both else ', '.join(_tick(b) for b in far)} "
                        f"{unit}, off the scale")
            elif not bounds and (np.isfinite(lo).any() or np.isfinite(hi).any()):
                note = "no limit"  # only this joint is unlimited; a column of them says so atop
            if note:
                ax.text(0.01, 0.95, note, transform=ax.transAxes, fontsize=7, va="top",
                        color="0.3", bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})
            if i == 0:
                none = not (np.isfinite(lo).any() or np.isfinite(hi).any())
                ax.set_title(head + (" (no limits)" if none else ""), fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    fig.suptitle(plan_title(res) + ": joint trajectories, row i is joint i", fontsize=11)
    # Margins by hand (inches), the legend in the bottom one: tight_layout and a tight
    # bounding box would each draw the many panels once more (save with tight=False).
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.075, right=0.985, top=1 - 0.75 / h, bottom=0.85 / h, wspace=0.3,
                        hspace=0.25)
    fig.legend([plt.Line2D([], [], **LIMIT_STYLE)], ["the joint's own limit (its value is the y tick)"],
               loc="lower center", bbox_to_anchor=(0.5, 0.05 / h), fontsize=8, frameon=False)
    return fig


def draw_convergence(res: PlanResult) -> Any:
    """The swarm's best and mean fitness against the iteration and, after the local stage,
    the plan's fitness, its legend naming the starts as the run message does."""
    from fbswarm.planning import starts_text

    fig, ax = plt.subplots(figsize=(7, 4))
    best = np.asarray(res.result.history["best"])
    mean = np.asarray(res.result.history["mean"])
    it = np.arange(len(best))
    ax.semilogy(it, np.maximum(best, 1e-300), label="swarm: best so far")
    finite = np.isfinite(mean)
    ax.semilogy(it[finite], np.maximum(mean[finite], 1e-300), alpha=0.6, label="swarm: mean")
    if res.local:
        starts = res.result.get("starts")
        where = starts_text(starts) if starts else f"{len(res.local)} starts"
        ax.axhline(max(res.fitness, 1e-300), color="k", ls="--", lw=1,
                   label=f"the plan, after SQP from {where}")
    ax.set_xlabel("swarm iteration")
    ax.set_ylabel("penalty fitness (objective + penalties)")
    ax.set_title(plan_title(res) + ": convergence", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8, frameon=False)
    return fig


def plan_figures(res: PlanResult, out: Path) -> list[Path]:
    """joints.png, base_attitude.png, base_position.png, convergence.png; where the machine
    has a second core and ``os.fork``, joints.png (the many panels, about half the drawing) is
    drawn in a child process meanwhile (``_beside``)."""
    from fbswarm import _core

    r = res.rollout
    title = plan_title(res)
    straight = _core.rollout(res.problem.robot, res.problem.trajectory(res.problem.straight()),
                             steps=len(r.t) - 1)
    run = [(res.method.upper(), r)]
    joints, attitude, position, convergence = (
        out / name for name in ("joints.png", "base_attitude.png", "base_position.png", "convergence.png"))
    rest = [(attitude, lambda: attitude_figure(run, attitude, title, baseline=straight)),
            (position, lambda: position_figure(run, position, title))]
    if "best" in res.result.history:  # a multi-start local solve has no swarm to show
        rest.append((convergence, lambda: save_png(draw_convergence(res), convergence)))
    _beside(lambda: save_png(draw_joints(res), joints, tight=False), [draw for _, draw in rest])
    return [joints, *(path for path, _ in rest)]


def _beside(first: Any, rest: Sequence[Any]) -> None:
    """Runs ``first()`` in a forked child while this process runs ``rest`` (matplotlib holds
    the GIL, so threads would not overlap), then waits for it; without a second core or
    ``os.fork``, one after the other. Whatever ends this process's part early (an error, a
    Ctrl-C) kills the child and waits for it first; the child ignores Ctrl-C and reports its
    own error, which is raised here."""
    import os
    import signal

    if not hasattr(os, "fork") or (os.cpu_count() or 1) < 2:
        first()
        for job in rest:
            job()
        return
    import traceback
    import warnings

    read, write = os.pipe()
    with warnings.catch_warnings():
        # Python 3.12+ warns of fork() beside threads (the planner's idle pool): the child uses
        # nothing of theirs, it only draws with matplotlib and numpy and leaves by os._exit.
        warnings.filterwarnings("ignore", r"This process .* is multi-threaded", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: draw, report, and leave without running the parent's exit code
        code = 1
        try:
            os.close(read)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            first()
            code = 0
        except BaseException:
            with contextlib.suppress(Exception):
                os.write(write, traceback.format_exc()[-2000:].encode())
        finally:
            os._exit(code)
    os.close(write)
    try:
        for job in rest:
            job()
    except BaseException:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
        raise
    finally:
        with os.fdopen(read, "rb") as fh:
            report = fh.read().decode(errors="replace").strip()
        _, status = os.waitpid(pid, 0)
    if status != 0:
        raise RuntimeError("the figure drawn beside the others failed"
                           + (f": {report.splitlines()[-1]}" if report else f" (status {status})"))


def _legend_below(fig: Any, handles: list[Any], labels: list[str], ncol: int) -> None:
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
               fontsize=8, frameon=False)


def draw_attitude(runs: Sequence[tuple[str, Any]], title: str = "", baseline: Any = None) -> Any:
    """Base quaternion components and rotation angle vs time, one column per run, the peak
    rotation marked; with ``baseline`` (a rollout: the straight path) its rotation too. The
    run's name heads its column when there are several; the legend sits below."""
    k = len(runs)
    fig, axes = plt.subplots(2, k, figsize=(4.8 * k, 6), squeeze=False, sharex=True)
    for j, (name, r) in enumerate(runs):
        ax = axes[0, j]
        for c, lab in enumerate(("η − 1", "q1", "q2", "q3")):
            ax.plot(r.t, r.base_quat[:, c] - (1.0 if c == 0 else 0.0), color=f"C{c}", label=lab)
        if k > 1:
            ax.set_title(name, fontsize=10)
        ax.set_ylabel("base quaternion component (unitless)" if j == 0 else "")
        ax.grid(alpha=0.3)
        ax = axes[1, j]
        ax.plot(r.t, rotation_angle_deg(r.base_quat), color="C4", label="base rotation of the plan")
        peak, at = np.degrees(r.peak_rotation), r.peak_time
        ax.plot([at], [peak], "v", color="C4", ms=7, label="its peak")
        if baseline is not None:
            ax.plot(baseline.t, rotation_angle_deg(baseline.base_quat), color="0.5", ls="--",
                    lw=1, label=f"straight path (peak {np.degrees(baseline.peak_rotation):.3g}°)")
        ax.set_ylabel("base rotation from start (deg)" if j == 0 else "")
        ax.set_xlabel("time t (s)")
        ax.grid(alpha=0.3)
        ax.set_title(f"final {np.degrees(r.attitude_change):.3g}°, peak {peak:.3g}° at {at:.3g} s",
                     fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    h0, l0 = axes[0, 0].get_legend_handles_labels()
    h1, l1 = axes[1, 0].get_legend_handles_labels()
    _legend_below(fig, h0 + h1, l0 + l1, ncol=4)
    return fig


def attitude_figure(runs: Sequence[tuple[str, Any]], path: Path, title: str = "",
                    baseline: Any = None) -> Path:
    """``draw_attitude`` written to ``path``."""
    return save_png(draw_attitude(runs, title, baseline), path)


def draw_position(runs: Sequence[tuple[str, Any]], title: str = "") -> Any:
    """Base CoM position components vs time, one panel per run, the legend below."""
    k = len(runs)
    fig, axes = plt.subplots(1, k, figsize=(4.8 * k, 3.8), squeeze=False, sharey=True)
    for j, (name, r) in enumerate(runs):
        ax = axes[0, j]
        for c, lab in enumerate("xyz"):
            ax.plot(r.t, r.base_pos[:, c] * 1e3, color=f"C{c}", label=lab)
        change = f"final |Δp| {r.position_change * 1e3:.3g} mm"
        ax.set_title(f"{name}: {change}" if k > 1 else change, fontsize=9)
        ax.set_xlabel("time t (s)")
        if j == 0:
            ax.set_ylabel("base CoM position (mm)")
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    h, lab = axes[0, 0].get_legend_handles_labels()
    _legend_below(fig, h, lab, ncol=3)
    return fig


def position_figure(runs: Sequence[tuple[str, Any]], path: Path, title: str = "") -> Path:
    """``draw_position`` written to ``path``."""
    return save_png(draw_position(runs, title), path)


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


#: What a swept config field is, for the x label of its plot: quantity and unit.
AXIS_QUANTITIES = {
    "scenario.tf": "duration t_f (s)",
    "scenario.shape_terms": "shape terms per joint K (count)",
    "scenario.steps": "rollout steps (count)",
    "scenario.final_rotation": "final rotation held (deg)",
    "scenario.max_rotation": "bound on the base rotation (deg)",
    "optimizer.seed": "random seed (integer)",
    "optimizer.popsize": "swarm size (particles)",
    "optimizer.maxiter": "swarm iterations (count)",
    "optimizer.starts": "local starts (count)",
    "robot.max_velocity": "joint velocity limit (rad/s)",
    "robot.max_acceleration": "joint acceleration limit (rad/s²)",
    "targets": "sampled target (index)",
}


def axis_label(name: str) -> str:
    """The x label of a swept axis: its quantity and unit when known, and its name."""
    what = AXIS_QUANTITIES.get(name)
    if what is None and name.startswith("scenario.weights."):
        what = "penalty weight (unitless)"
    return f"{what}  [{name}]" if what else name


def _is_seed(name: str) -> bool:
    return name == "seed" or name.endswith(".seed")


def _rotation_measure(rows: list[dict[str, Any]]) -> tuple[str, str]:
    """The base rotation a sweep's plans minimise, as a row column and a y label: the final
    rotation when every item's objective is ``final``, else the peak."""
    if rows and all(r.get("objective") == "final" for r in rows):
        key = "base_final_rotation_rad" if all(r.get("base_final_rotation_rad") not in (None, "")
                                               for r in rows) else "base_attitude_change_rad"
        return key, "final base rotation (deg)"
    return "base_peak_rotation_rad", "peak base rotation over the motion (deg)"


def draw_sweep_axis(rows: list[dict[str, Any]], name: str, axes: Sequence[str] = ()) -> Any:
    """One swept axis: above, the base rotation of each item done (a strip of points, feasible
    and infeasible apart, with a box of the quartiles where a value has 3 items or more, i.e.
    the spread over the other axes, such as the seeds); below, the feasible share per value.
    A seed axis draws its points without boxes (its spread is over the other axes' values,
    not repeats). The legend, below, names only the classes that have points."""
    done = [r for r in rows if not r.get("error")]
    values = [r[name] for r in rows]
    numeric = _numeric(values)
    levels = sorted(set(values)) if numeric else sorted(set(values), key=str)
    pos = {v: (float(v) if numeric else float(i)) for i, v in enumerate(levels)}
    xs = np.array(sorted(pos.values()))
    gap = float(np.min(np.diff(xs))) if len(xs) > 1 else 1.0
    width = 0.5 * gap
    key, ylabel = _rotation_measure(done)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    rng = np.random.default_rng(0)
    boxes = not _is_seed(name)
    drawn_box = False
    if boxes:
        groups = [[np.degrees(float(r[key])) for r in done if r[name] == v and r.get(key) not in (None, "")]
                  for v in levels]
        at = [pos[v] for v, g in zip(levels, groups) if len(g) >= 3]
        data = [g for g in groups if len(g) >= 3]
        if data:
            ax1.boxplot(data, positions=at, widths=width, showfliers=False, manage_ticks=False,
                        medianprops={"color": "0.2"}, boxprops={"color": "0.45"},
                        whiskerprops={"color": "0.45"}, capprops={"color": "0.45"})
            drawn_box = True
            for xb, g in zip(at, data):  # the spread in numbers: boxes of equal results are flat
                ax1.annotate(f"n = {len(g)}, range {max(g) - min(g):.2g}°", (xb, max(g)),
                             textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7,
                             color="0.25")
    for feasible, color, label in ((True, "tab:blue", "feasible"), (False, "tab:red", "infeasible")):
        pts = [r for r in done if bool(r["feasible"]) == feasible and r.get(key) not in (None, "")]
        if not pts:
            continue  # no legend entry for a class with no points
        x = np.array([pos[r[name]] for r in pts], dtype=float)
        if boxes:  # a seed's points are one per combination of the other axes: no jitter
            x = x + rng.uniform(-0.35, 0.35, len(pts)) * width
        y = np.degrees([float(r[key]) for r in pts])
        ax1.scatter(x, y, s=14, color=color, alpha=0.7, label=f"{label} ({len(pts)})", zorder=3)
    ys = np.degrees([float(r[key]) for r in done if r.get(key) not in (None, "")])
    if len(ys) and np.all(ys > 0) and ys.max() / ys.min() > 1e3:
        ax1.set_yscale("log")
    else:
        ax1.ticklabel_format(axis="y", useOffset=False)
    ax1.set_ylabel(ylabel)
    ax1.grid(alpha=0.3)
    others = [a for a in axes if a != name]
    spread = ""
    if others:
        spread = (f"; the points at each value are its items over {', '.join(others)}" if not boxes
                  else f"; the spread at each value is over {', '.join(others)}")
    failed = len(rows) - len(done)
    ax1.set_title(f"sweep over {name}: {len(rows)} items{spread}"
                  + (f"; {failed} failed, not shown" if failed else ""), fontsize=9)
    counts = [sum(1 for r in rows if r[name] == v) for v in levels]
    feas = [sum(1 for r in rows if r[name] == v and bool(r["feasible"])) for v in levels]
    share = [f / max(1, c) for f, c in zip(feas, counts)]
    ax2.plot([pos[v] for v in levels], share, "o-" if numeric else "o", color="tab:green")
    for v, f, c, sh in zip(levels, feas, counts, share):
        ax2.annotate(f"{f}/{c}", (pos[v], sh), textcoords="offset points", xytext=(0, -12 if sh > 0.5 else 6),
                     ha="center", fontsize=7, color="0.25")
    ax2.set_ylim(-0.1, 1.1)
    ax2.set_ylabel("feasible share of items")
    ax2.set_xlabel(axis_label(name))
    ax2.grid(alpha=0.3)
    if not numeric:
        ax2.set_xticks(range(len(levels)), [str(v) for v in levels], rotation=30)
    elif all(isinstance(v, int) for v in levels):
        ax2.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    handles, labels = ax1.get_legend_handles_labels()
    if drawn_box:
        handles.append(plt.Line2D([], [], color="0.45", marker="s", mfc="none", ls="none", ms=9))
        labels.append("box: quartiles of the items at a value")
    if handles:
        _legend_below(fig, handles, labels, ncol=len(handles))
    return fig


def draw_sweep_summary(rows: list[dict[str, Any]]) -> Any:
    """The items' outcomes (feasible, infeasible, failed) and their planning times."""
    done = [r for r in rows if not r.get("error")]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    counts = [sum(1 for r in done if r["feasible"]), sum(1 for r in done if not r["feasible"]),
              len(rows) - len(done)]
    ax1.bar(["feasible", "infeasible", "failed"], counts, color=["tab:blue", "tab:red", "tab:gray"])
    ax1.set_ylabel("items")
    ax1.set_xlabel("outcome of the item")
    ax1.set_title(f"{counts[0] / max(1, len(rows)):.0%} of {len(rows)} items feasible", fontsize=10)
    times = [float(r["elapsed_s"]) for r in done]
    ax2.hist(times, bins=min(30, max(5, len(times) // 3)), color="tab:purple")
    ax2.set_xlabel("planning time per item (s)")
    ax2.set_ylabel("items")
    ax2.set_title("planning times", fontsize=10)
    fig.tight_layout()
    return fig


def sweep_figures(rows: list[dict[str, Any]], axes: list[str], out: Path) -> list[Path]:
    """``axis_<name>.png`` per swept axis (``draw_sweep_axis``) and ``summary.png`` (the
    success rate and the runtime distribution)."""
    paths = []
    for name in axes:
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in name)
        paths.append(save_png(draw_sweep_axis(rows, name, axes), out / f"axis_{safe}.png"))
    paths.append(save_png(draw_sweep_summary(rows), out / "summary.png"))
    return paths


def _plain_log_labels(ax: Any, values: np.ndarray) -> None:
    """Tick labels of a log y axis as plain numbers (20, not 2×10¹), the minor ticks labelled
    too when the values span less than two decades."""
    plain = FuncFormatter(lambda v, _: f"{v:.3g}")
    ax.yaxis.set_major_formatter(plain)
    v = values[np.isfinite(values) & (values > 0)]
    if len(v) and v.max() / v.min() < 100:
        ax.yaxis.set_minor_formatter(plain)
        ax.tick_params(axis="y", which="minor", labelsize=8)
    else:
        ax.yaxis.set_minor_formatter(NullFormatter())


def draw_front(rows: list[dict[str, Any]], title: str = "") -> Any:
    """The disturbance–duration front: peak and final base rotation against t_f (log scale),
    feasible points filled, infeasible ones as crosses; below, the duration each point's
    path needs (t_f,min) and its duration retimed to the minimum time, against the line
    t_f,min = t_f. The legends sit right of the axes and name only the classes drawn."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9.5, 6.5), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    tf = np.array([r["tf_s"] for r in rows], dtype=float)
    ok = np.array([bool(r["feasible"]) for r in rows])
    drawn = []
    for key, color, label in (("peak_rotation_deg", "C3", "peak rotation"),
                              ("final_rotation_deg", "C0", "final rotation")):
        y = np.array([np.nan if r[key] is None else max(r[key], 1e-12) for r in rows], dtype=float)
        drawn.append(y)
        ax1.plot(tf, y, "-", color=color, lw=1, alpha=0.6)
        if ok.any():
            ax1.plot(tf[ok], y[ok], "o", color=color, label=f"{label} (feasible)")
        if (~ok).any():
            ax1.plot(tf[~ok], y[~ok], "x", color=color, ms=8, label=f"{label} (infeasible)")
    ax1.set_yscale("log")
    _plain_log_labels(ax1, np.concatenate(drawn))
    ax1.set_ylabel("base rotation (deg)")
    ax1.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax1.set_title(f"disturbance–duration front{': ' + title if title else ''}", fontsize=10)
    tmin = np.array([np.nan if r["tf_min_s"] is None else r["tf_min_s"] for r in rows], dtype=float)
    ax2.plot(tf, tmin, "o-", color="C2", label="t_f,min of the path,\nuniform timing")
    fast = np.array([np.nan if r.get("retimed_duration_s") is None else r["retimed_duration_s"]
                     for r in rows], dtype=float)
    if np.isfinite(fast).any():
        ax2.plot(tf, fast, "s-", color="C4", label="the path retimed to\nits minimum time")
    ax2.plot(tf, tf, ":", color="k", lw=0.8, label="t_f,min = t_f")
    ax2.set_xlabel("duration t_f (s)")
    ax2.set_ylabel("shortest duration (s)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def front_figure(rows: list[dict[str, Any]], path: Path, title: str = "") -> Path:
    """``draw_front`` written to ``path``."""
    return save_png(draw_front(rows, title), path)
