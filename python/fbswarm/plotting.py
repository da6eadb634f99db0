"""Figures of plans and comparisons (matplotlib, Agg backend, PNG written atomically)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fbswarm.output import atomic_write  # noqa: E402

if TYPE_CHECKING:
    from fbswarm.planning import PlanResult


def save_png(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    atomic_write(Path(path), buf.getvalue())
    return Path(path)


def rotation_angle_deg(quats: np.ndarray) -> np.ndarray:
    """Rotation angle (deg) of each attitude from the first: 2 atan2(‖v‖, |w|) of q0⁻¹ ⊗ q,
    exact for small angles too (an arccos of the scalar part loses them below ~1e-6°)."""
    q0 = quats[0]
    w = quats @ q0
    v = q0[0] * quats[:, 1:] - quats[:, :1] * q0[1:] - np.cross(q0[1:], quats[:, 1:])
    return np.degrees(2 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w)))


def plan_figures(res: PlanResult, out: Path) -> list[Path]:
    """joints.png, base_attitude.png, base_position.png, convergence.png."""
    r = res.rollout
    title = f"{res.problem.kind} problem, {res.method.upper()} (seed {res.seed})"
    paths = []

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for data, ax, label in zip((r.theta, r.dtheta, r.ddtheta), axes,
                               ("θ (rad)", "θ̇ (rad/s)", "θ̈ (rad/s²)")):
        for i in range(data.shape[1]):
            ax.plot(r.t, data[:, i], label=f"joint {i + 1}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    vmax = res.problem.robot.max_velocity
    amax = res.problem.robot.max_acceleration
    for ax, lim in ((axes[1], vmax), (axes[2], amax)):
        finite = np.isfinite(lim)
        if finite.any():
            m = float(np.min(lim[finite]))
            ax.axhline(m, color="k", ls=":", lw=0.8)
            ax.axhline(-m, color="k", ls=":", lw=0.8)
    axes[0].legend(ncol=4, fontsize=7)
    axes[0].set_title(title + ": joint trajectories")
    axes[-1].set_xlabel("t (s)")
    paths.append(save_png(fig, out / "joints.png"))

    from fbswarm import _core

    straight = _core.rollout(res.problem.robot, res.problem.trajectory(res.problem.straight()),
                             steps=len(r.t) - 1)
    paths.append(attitude_figure([(res.method.upper(), r)], out / "base_attitude.png", title,
                                 baseline=straight))
    paths.append(position_figure([(res.method.upper(), r)], out / "base_position.png", title))

    if "best" not in res.result.history:  # a multi-start local solve: no swarm to show
        return paths
    fig, ax = plt.subplots(figsize=(7, 4))
    best = np.asarray(res.result.history["best"])
    mean = np.asarray(res.result.history["mean"])
    it = np.arange(len(best))
    ax.semilogy(it, np.maximum(best, 1e-300), label="best so far")
    finite = np.isfinite(mean)
    ax.semilogy(it[finite], np.maximum(mean[finite], 1e-300), alpha=0.6, label="swarm mean")
    if res.local:
        ax.axhline(max(res.fitness, 1e-300), color="k", ls="--", lw=1,
                   label=f"after SQP from {len(res.local)} swarm points")
    ax.set_xlabel("iteration")
    ax.set_ylabel("fitness")
    ax.set_title(title + ": convergence")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    paths.append(save_png(fig, out / "convergence.png"))
    return paths


def attitude_figure(runs: Sequence[tuple[str, Any]], path: Path, title: str = "",
                    baseline: Any = None) -> Path:
    """Base quaternion components and rotation angle vs time, one column per run, the peak
    rotation marked; with ``baseline`` (a rollout: the straight path) its rotation too."""
    k = len(runs)
    fig, axes = plt.subplots(2, k, figsize=(4.5 * k, 6), squeeze=False, sharex=True)
    for j, (name, r) in enumerate(runs):
        ax = axes[0, j]
        for c, lab in enumerate(("η", "q1", "q2", "q3")):
            ax.plot(r.t, r.base_quat[:, c] - (1.0 if c == 0 else 0.0),
                    label=lab + (" − 1" if c == 0 else ""))
        ax.set_title(f"{name}: base quaternion")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax = axes[1, j]
        ax.plot(r.t, rotation_angle_deg(r.base_quat), color="C3", label="plan")
        peak, at = np.degrees(r.peak_rotation), r.peak_time
        ax.plot([at], [peak], "v", color="C3", ms=7, label=f"peak {peak:.3g}° at {at:.3g} s")
        if baseline is not None:
            ax.plot(baseline.t, rotation_angle_deg(baseline.base_quat), color="0.5", ls="--",
                    lw=1, label=f"straight path (peak {np.degrees(baseline.peak_rotation):.3g}°)")
        ax.set_ylabel("base rotation (deg)")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"final {np.degrees(r.attitude_change):.3g}°, peak {peak:.3g}°", fontsize=9)
    if title:
        fig.suptitle(title)
    return save_png(fig, path)


def position_figure(runs: Sequence[tuple[str, Any]], path: Path, title: str = "") -> Path:
    """Base CoM position components vs time, one panel per run."""
    k = len(runs)
    fig, axes = plt.subplots(1, k, figsize=(4.5 * k, 3.8), squeeze=False)
    for j, (name, r) in enumerate(runs):
        ax = axes[0, j]
        for c, lab in enumerate("xyz"):
            ax.plot(r.t, r.base_pos[:, c] * 1e3, label=lab)
        ax.set_title(f"{name}: base position, final |Δp| {r.position_change * 1e3:.3g} mm", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("mm")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return save_png(fig, path)


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def sweep_figures(rows: list[dict[str, Any]], axes: list[str], out: Path) -> list[Path]:
    """``axis_<name>.png`` per swept axis (the base rotation of each item and the feasible
    share per value; numeric axes on a scale, the others as strips) and ``summary.png`` (the
    success rate and the runtime distribution)."""
    paths = []
    done = [r for r in rows if not r.get("error")]
    for name in axes:
        values = [r[name] for r in rows]
        numeric = _numeric(values)
        levels = sorted(set(values)) if numeric else sorted(set(values), key=str)
        pos = {v: (v if numeric else i) for i, v in enumerate(levels)}
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        rng = np.random.default_rng(0)
        for feasible, color, label in ((True, "tab:blue", "feasible"), (False, "tab:red", "infeasible")):
            pts = [r for r in done if bool(r["feasible"]) == feasible]
            x = np.array([pos[r[name]] for r in pts], dtype=float)
            if not numeric:
                x = x + rng.uniform(-0.15, 0.15, size=len(x))
            y = np.degrees([float(r["base_attitude_change_rad"]) for r in pts])
            ax1.scatter(x, y, s=14, color=color, alpha=0.7, label=label)
        ax1.ticklabel_format(axis="y", useOffset=False)
        ax1.set_ylabel("base rotation (deg)")
        ax1.legend(loc="best", fontsize=8)
        ax1.set_title(f"sweep over {name}")
        share = [np.mean([bool(r["feasible"]) for r in rows if r[name] == v]) for v in levels]
        xs = [pos[v] for v in levels]
        ax2.plot(xs, share, "o-" if numeric else "o", color="tab:green")
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_ylabel("feasible share")
        ax2.set_xlabel(name)
        if not numeric:
            ax2.set_xticks(range(len(levels)), [str(v) for v in levels], rotation=30)
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in name)
        paths.append(save_png(fig, out / f"axis_{safe}.png"))

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    counts = [sum(1 for r in done if r["feasible"]), sum(1 for r in done if not r["feasible"]),
              len(rows) - len(done)]
    ax1.bar(["feasible", "infeasible", "failed"], counts, color=["tab:blue", "tab:red", "tab:gray"])
    ax1.set_title(f"success rate {counts[0] / max(1, len(rows)):.0%} of {len(rows)} items")
    times = [float(r["elapsed_s"]) for r in done]
    ax2.hist(times, bins=min(30, max(5, len(times) // 3)), color="tab:purple")
    ax2.set_xlabel("planning time per item (s)")
    ax2.set_ylabel("items")
    ax2.set_title("runtime distribution")
    paths.append(save_png(fig, out / "summary.png"))
    return paths


def front_figure(rows: list[dict[str, Any]], path: Path, title: str = "") -> Path:
    """The disturbance–duration front: peak and final base rotation against t_f (log scale),
    feasible points filled, infeasible ones as crosses; below, the duration each point's
    path needs (t_f,min) and its duration retimed to the minimum time, against the line
    t_f,min = t_f."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    tf = np.array([r["tf_s"] for r in rows], dtype=float)
    ok = np.array([bool(r["feasible"]) for r in rows])
    for key, color, label in (("peak_rotation_deg", "C3", "peak rotation"),
                              ("final_rotation_deg", "C0", "final rotation")):
        y = np.array([np.nan if r[key] is None else max(r[key], 1e-12) for r in rows], dtype=float)
        ax1.plot(tf, y, "-", color=color, lw=1, alpha=0.6)
        ax1.plot(tf[ok], y[ok], "o", color=color, label=f"{label} (feasible)")
        if (~ok).any():
            ax1.plot(tf[~ok], y[~ok], "x", color=color, ms=8, label=f"{label} (infeasible)")
    ax1.set_yscale("log")
    ax1.set_ylabel("base rotation (deg)")
    ax1.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=8, loc="best")
    ax1.set_title(f"disturbance–duration front{': ' + title if title else ''}", fontsize=10)
    tmin = np.array([np.nan if r["tf_min_s"] is None else r["tf_min_s"] for r in rows], dtype=float)
    ax2.plot(tf, tmin, "o-", color="C2", label="t_f,min of the path, uniform timing (s)")
    fast = np.array([np.nan if r.get("retimed_duration_s") is None else r["retimed_duration_s"]
                     for r in rows], dtype=float)
    if np.isfinite(fast).any():
        ax2.plot(tf, fast, "s-", color="C4", label="the path retimed to its minimum time (s)")
    ax2.plot(tf, tf, ":", color="k", lw=0.8, label="t_f,min = t_f")
    ax2.set_xlabel("duration t_f (s)")
    ax2.set_ylabel("shortest duration (s)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8, loc="best")
    return save_png(fig, path)
