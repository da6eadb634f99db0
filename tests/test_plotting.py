"""The figures a new user reads first: limits drawn per joint and labelled, axis labels with
units, legends off the curves, sweeps showing their spread, the animation's frame. The
tests inspect the artists, not pixels."""

import re

import matplotlib.pyplot as plt
import numpy as np
import pytest

import fbswarm as fb
from fbswarm import plotting
from fbswarm.planning import starts_text

#: An axis label with a unit: "quantity (unit)".
UNIT = re.compile(r"\S.*\((rad|rad/s|rad/s²|N·m|deg|mm|s|m|unitless)\)")


def robot_with_own_limits():
    """The default arm with seven different velocity limits, joint 1's acceleration
    unlimited, and torque limits on every joint but joint 2."""
    d = fb.Robot.default().to_dict()
    for i, j in enumerate(d["joints"]):
        j["max_velocity"] = 0.2 + 0.05 * i
        if i != 1:
            j["max_torque"] = (10.0, None, 8.0, 5.0, 0.4, 0.8, 0.04)[i]
    del d["joints"][0]["max_acceleration"]
    return fb.Robot.from_dict(d)


@pytest.fixture(scope="module")
def joint_plan():
    robot = robot_with_own_limits()
    return fb.plan(fb.PlanningProblem(problem="joint", robot=robot, tf=10.0), popsize=6, maxiter=2,
                   seed=1, refine=False, record_steps=40)


@pytest.fixture(scope="module")
def hybrid_plan():
    return fb.plan(fb.PlanningProblem(problem="cartesian", tf=10.0), popsize=6, maxiter=2, seed=2,
                   starts=4, record_steps=40)


def limit_lines(ax):
    return [line for line in ax.get_lines() if line.get_gid() == "limit"]


def test_the_joint_plot_draws_each_joints_own_limits_labelled(joint_plan):
    robot = joint_plan.problem.robot
    fig = plotting.draw_joints(joint_plan)
    try:
        axes = np.array(fig.axes).reshape(robot.n, 4)
        expect = plotting.joint_limits(robot)
        assert len(set(np.round(robot.max_velocity, 9))) == robot.n  # seven different limits
        for i in range(robot.n):
            for c, (unit, (lo, hi)) in enumerate(zip(("rad", "rad/s", "rad/s²", "N·m"), expect)):
                ax = axes[i, c]
                lines = limit_lines(ax)
                want = [b for b in (lo[i], hi[i]) if np.isfinite(b)]
                got = sorted(float(line.get_ydata()[0]) for line in lines)
                np.testing.assert_allclose(got, sorted(want), rtol=1e-12)
                for line in lines:
                    label = line.get_label()
                    assert f"joint {i + 1} " in label and "limit" in label and label.endswith(unit), label
                    # The limit is within the axes, and its value is a tick.
                    y = float(line.get_ydata()[0])
                    lo_y, hi_y = ax.get_ylim()
                    assert lo_y < y < hi_y
                    assert np.any(np.isclose(ax.get_yticks(), y))
                assert ax.get_ylabel().endswith(f"({unit})"), ax.get_ylabel()
                texts = [t.get_text() for t in ax.texts]
                # An unlimited joint among limited ones says so; a column of them, atop.
                column = np.isfinite(lo).any() or np.isfinite(hi).any()
                assert ("no limit" in texts) == (column and not want), (i, c, texts)
                if i == 0:
                    assert axes[0, c].get_title().endswith("(no limits)") == (not column)
        # Joint 1's acceleration is unlimited: no line; the others have theirs.
        assert not limit_lines(axes[0, 2]) and len(limit_lines(axes[1, 2])) == 2
        for ax in axes[-1]:
            assert ax.get_xlabel() == "time t (s)"
        assert_legends_below_the_axes(fig)
    finally:
        plt.close(fig)


def test_a_limit_far_beyond_the_motion_is_named_not_drawn_to_scale():
    d = fb.Robot.default().to_dict()
    d["joints"] = d["joints"][:2]
    d["joints"][0]["max_velocity"] = 1e6
    res = fb.plan(fb.PlanningProblem(problem="joint", robot=fb.Robot.from_dict(d), theta0=[0.0, 0.5],
                                     thetaf=[0.5, 1.0], tf=10.0), popsize=6, maxiter=2, seed=1,
                  refine=False, record_steps=40)
    fig = plotting.draw_joints(res)
    try:
        ax = np.array(fig.axes).reshape(2, 4)[0, 1]
        assert len(limit_lines(ax)) == 2  # drawn, labelled, out of view
        assert "limit ±1e+06 rad/s, off the scale" in [t.get_text() for t in ax.texts]
        lo, hi = ax.get_ylim()
        assert hi - lo < 10 * np.max(np.abs(res.rollout.dtheta[:, 0]))
    finally:
        plt.close(fig)


def assert_legends_below_the_axes(fig):
    """Every legend of the figure is a figure legend, below all of its axes: none on a curve."""
    fig.canvas.draw()
    assert fig.legends and not [ax for ax in fig.axes if ax.get_legend() is not None]
    bottom = min(ax.get_window_extent().y0 for ax in fig.axes)
    for legend in fig.legends:
        assert legend.get_window_extent().y1 <= bottom + 1e-6


def titles(fig):
    out = [ax.get_title() for ax in fig.axes if ax.get_title()]
    if fig._suptitle is not None:
        out.append(fig._suptitle.get_text())
    return out


def test_the_plan_plots_label_quantities_with_units_and_do_not_repeat_titles(hybrid_plan):
    res = hybrid_plan
    straight = fb.rollout(res.problem.robot, res.problem.trajectory(res.problem.straight()), steps=40)
    figs = {"attitude": plotting.draw_attitude([(res.method.upper(), res.rollout)],
                                               plotting.plan_title(res), baseline=straight),
            "position": plotting.draw_position([(res.method.upper(), res.rollout)], plotting.plan_title(res)),
            "joints": plotting.draw_joints(res)}
    try:
        for name, fig in figs.items():
            for ax in fig.axes:
                if ax.get_ylabel():
                    assert UNIT.fullmatch(ax.get_ylabel().replace("$", "")), (name, ax.get_ylabel())
                if ax.get_xlabel():
                    assert ax.get_xlabel() == "time t (s)", (name, ax.get_xlabel())
            assert all(ax.get_ylabel() for ax in fig.axes[:1])
            ts = titles(fig)
            assert len(ts) == len(set(ts)), ts
            # The run's name is said once, in the figure's title.
            assert sum(t.count(res.method.upper()) for t in ts) == 1, (name, ts)
            assert_legends_below_the_axes(fig)
        pos = figs["position"].axes[0]
        assert pos.get_ylabel() == "base CoM position (mm)"
        labels = [t.get_text() for t in figs["attitude"].legends[0].get_texts()]
        assert any(label.startswith("straight path") for label in labels)
    finally:
        for fig in figs.values():
            plt.close(fig)


def test_the_convergence_legend_names_the_starts_as_the_run_message_does(hybrid_plan):
    res = hybrid_plan
    starts = res.result["starts"]
    assert sum(starts.values()) == len(res.local) == 4
    said = res.result.message.split("refined by SQP from ", 1)[1]
    assert said == starts_text(starts)
    fig = plotting.draw_convergence(res)
    try:
        ax = fig.axes[0]
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert f"the plan, after SQP from {said}" in labels
        assert ax.get_xlabel() == "swarm iteration" and "fitness" in ax.get_ylabel()
        fig.canvas.draw()  # the legend is below the axes
        assert ax.get_legend().get_window_extent().y1 <= ax.get_window_extent().y0
    finally:
        plt.close(fig)


def test_starts_in_words():
    assert starts_text({"swarm": 8, "straight": 1, "finals": 0, "uniform": 7}) == (
        "8 swarm points, the straight path and 7 uniform draws")
    assert starts_text({"swarm": 1, "straight": 1, "finals": 1, "uniform": 1}) == (
        "1 swarm point, the straight path, 1 other final configuration of the target and 1 uniform draw")
    assert starts_text({"swarm": 1, "straight": 0, "finals": 0, "uniform": 0}) == "1 swarm point"


# Sweeps.

def sweep_rows(feasible=lambda tf, seed: True):
    rows = []
    for tf in (10.0, 15.0, 20.0):
        for seed in range(1, 6):
            rows.append({"scenario.tf": tf, "optimizer.seed": seed, "error": None,
                         "feasible": feasible(tf, seed), "objective": "final",
                         "base_final_rotation_rad": np.radians(20.0 - tf / 2 + 0.01 * seed),
                         "base_peak_rotation_rad": np.radians(25.0), "elapsed_s": 1.0 + seed})
    return rows


def scatter_points(ax):
    return {c.get_label(): c.get_offsets() for c in ax.collections if len(c.get_offsets())}


def test_a_sweep_axis_shows_the_seeds_as_a_spread_and_no_empty_class():
    rows = sweep_rows()
    fig = plotting.draw_sweep_axis(rows, "scenario.tf", ["scenario.tf", "optimizer.seed"])
    try:
        top, bottom = fig.axes
        points = scatter_points(top)
        assert list(points) == ["feasible (15)"]  # no "infeasible" class drawn or listed
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert not any("infeasible" in label for label in labels)
        assert any(label.startswith("box: quartiles") for label in labels)
        xy = points["feasible (15)"]
        for tf in (10.0, 15.0, 20.0):
            near = xy[np.abs(xy[:, 0] - tf) < 2.5]
            assert len(near) == 5 and len(np.unique(near[:, 0])) == 5  # five seeds, spread apart
        # A box (its median line) per value, and the spread in numbers above it.
        medians = [line for line in top.get_lines() if len(line.get_xdata()) == 2
                   and line.get_ydata()[0] == line.get_ydata()[1]]
        assert len(medians) >= 3
        assert sum("n = 5, range" in t.get_text() for t in top.texts) == 3
        assert bottom.get_xlabel() == "duration t_f (s)  [scenario.tf]"
        assert top.get_ylabel() == "final base rotation (deg)"
        assert_legends_below_the_axes(fig)
    finally:
        plt.close(fig)
    # An infeasible item appears, and is listed, once there is one.
    fig = plotting.draw_sweep_axis(sweep_rows(lambda tf, s: s != 3), "scenario.tf", ["scenario.tf"])
    try:
        assert set(scatter_points(fig.axes[0])) == {"feasible (12)", "infeasible (3)"}
    finally:
        plt.close(fig)


def test_a_seed_axis_and_the_summary_have_units():
    rows = sweep_rows()
    fig = plotting.draw_sweep_axis(rows, "optimizer.seed", ["scenario.tf", "optimizer.seed"])
    try:
        assert fig.axes[1].get_xlabel() == "random seed (integer)  [optimizer.seed]"
        assert all(float(t).is_integer() for t in fig.axes[1].get_xticks())
    finally:
        plt.close(fig)
    fig = plotting.draw_sweep_summary(rows)
    try:
        assert [ax.get_ylabel() for ax in fig.axes] == ["items", "items"]
        assert fig.axes[1].get_xlabel() == "planning time per item (s)"
    finally:
        plt.close(fig)
    assert plotting.axis_label("scenario.weights.velocity") == "penalty weight (unitless)  [scenario.weights.velocity]"
    assert plotting.axis_label("scenario.family") == "scenario.family"


def test_the_front_lists_only_the_classes_it_draws():
    rows = [{"tf_s": tf, "feasible": False, "peak_rotation_deg": 30.0 + tf, "final_rotation_deg": 20.0 - tf / 3,
             "tf_min_s": tf, "retimed_duration_s": 0.8 * tf} for tf in (10.0, 20.0, 30.0)]
    fig = plotting.draw_front(rows, "joint problem")
    try:
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert labels == ["peak rotation (infeasible)", "final rotation (infeasible)"]
        assert fig.axes[0].get_ylabel() == "base rotation (deg)"
        assert fig.axes[1].get_xlabel() == "duration t_f (s)"
        # Log-axis tick labels are plain numbers.
        fig.canvas.draw()
        shown = [t.get_text() for t in fig.axes[0].get_yticklabels(minor=True) if t.get_text()]
        assert shown and all(re.fullmatch(r"[0-9.]+", s) for s in shown), shown
        # The legends sit right of the axes.
        for ax in fig.axes:
            assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    finally:
        plt.close(fig)


# The animation.

def test_the_animation_frame_is_readable_and_shows_path_triad_and_cursor(hybrid_plan):
    from fbswarm import animate

    motion, _ = animate._motion(hybrid_plan)
    sc = animate.scene([motion], fps=4, duration=1)
    try:
        ax = sc.panels[0]["ax"]
        # Tick labels of at least 8 pt, 11 px at the GIF's resolution.
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis, sc.side.xaxis, sc.side.yaxis):
            sizes = {t.get_fontsize() for t in axis.get_ticklabels()}
            assert sizes and min(sizes) >= 8, sizes
        assert animate.TICK_PT * animate.DPI / 72 >= 10
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "end-effector path" in labels and "base frame x, y, z" in labels and "target" in labels
        last = len(sc.times) - 1
        sc.update(last)
        # The triad: the base's x, y, z axes from its CoM, along its rotated axes.
        rot = animate.quat_matrix(motion.base_quat[-1])
        origin = motion.base_pos[-1]
        length = animate.triad(animate.base_box(motion.robot))
        assert len(sc.panels[0]["triad"]) == 3
        for a, line in enumerate(sc.panels[0]["triad"]):
            xs, ys, zs = line.get_data_3d()
            np.testing.assert_allclose([xs[0], ys[0], zs[0]], origin, atol=1e-9)
            np.testing.assert_allclose([xs[1], ys[1], zs[1]], origin + length * rot[:, a], atol=1e-9)
            assert line.get_visible() and line.get_color() == animate.TRIAD_COLORS[a]
        # The trail reaches the end effector; the cursor stands at t_f inside the axes.
        xs, ys, zs = sc.panels[0]["trail"].get_data_3d()
        np.testing.assert_allclose([xs[-1], ys[-1], zs[-1]], motion.ee_pos[-1], atol=1e-9)
        t_end = float(sc.cursor.get_xdata()[0])
        assert t_end == pytest.approx(motion.t[-1])
        lo, hi = sc.side.get_xlim()
        assert lo < t_end < hi - 0.02 * (hi - lo)
        assert sc.cursor.get_visible() and sc.cursor.get_color() != "k" and sc.cursor.get_zorder() > 2.5
    finally:
        plt.close(sc.fig)


needs_fork = pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="no os.fork here")


@needs_fork
def test_the_figure_drawn_beside_is_written_and_its_error_raised_here(tmp_path, monkeypatch):
    import os

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    done = []
    plotting._beside(lambda: (tmp_path / "child").write_text(str(os.getpid())), [lambda: done.append(1)])
    assert done == [1]
    assert int((tmp_path / "child").read_text()) != os.getpid()  # drawn by another process

    def broken() -> None:
        raise ValueError("panel 3 has no data")

    with pytest.raises(RuntimeError, match="ValueError: panel 3 has no data"):
        plotting._beside(broken, [])


@needs_fork
def test_an_error_here_kills_the_figure_drawn_beside(tmp_path, monkeypatch):
    import os
    import time

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    pid_file = tmp_path / "pid"

    def slow() -> None:
        pid_file.write_text(str(os.getpid()))
        time.sleep(120)
        (tmp_path / "late").write_text("drawn")

    def failing() -> None:
        for _ in range(3000):  # until the child has started
            if pid_file.exists() and pid_file.read_text():
                break
            time.sleep(0.01)
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        plotting._beside(slow, [failing])
    pid = int(pid_file.read_text())
    with pytest.raises(ProcessLookupError):  # killed and reaped, not left running
        os.kill(pid, 0)
    assert not (tmp_path / "late").exists()


def test_without_a_second_core_the_figures_are_drawn_in_turn(monkeypatch):
    import os

    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    order = []
    plotting._beside(lambda: order.append(("first", os.getpid())), [lambda: order.append(("rest", os.getpid()))])
    assert order == [("first", os.getpid()), ("rest", os.getpid())]
