"""The HTML report: one file with every script inside, the same frames as the GIF, the retimed
motion's own times, a front's point, and the one-line errors of a damaged folder."""

import json
import re
import shutil
import tomllib

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import cli

pytest.importorskip("plotly")

from fbswarm import report as rp  # noqa: E402
from fbswarm.animate import frame_count, scene  # noqa: E402
from fbswarm.frames import load_dir  # noqa: E402


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, small_config):
    """A tiny cartesian plan at t_f = 30 s written by ``run --fastest`` with ``[output] report =
    true`` in its config."""
    tmp = tmp_path_factory.mktemp("report")
    cfg, out = small_config(tmp, tf=30.0)
    cfg.write_text(cfg.read_text() + "report = true\n")
    assert cli.main(["run", str(cfg), "--quiet", "--fastest"]) in (0, 3)
    return out


def arm_trace(fig):
    return next(i for i, t in enumerate(fig["data"]) if t["uid"] == "arm")


def test_the_config_key_writes_one_file_with_every_script_inside(run_dir):
    for name in ("report.html", "report_fastest.html"):
        text = (run_dir / name).read_text()
        assert len(text.encode()) < 5_000_000
        # No script, style or image is fetched: every script is inline.
        assert not re.search(r"<(script|link|img)[^>]+(src|href)=", text), name
        assert "Plotly.newPlot" in text and 'id="summary"' in text
        assert f"Written by fbswarm {fb.__version__}." in text
    summary = json.loads((run_dir / "result.json").read_text())
    assert summary["config"]["output"]["report"] is True


def test_the_page_shows_the_config_as_toml_that_reads_back(run_dir):
    summary = json.loads((run_dir / "result.json").read_text())
    text = rp.toml_text(summary["config"])
    assert tomllib.loads(text) == summary["config"]
    html = (run_dir / "report.html").read_text()
    assert "[scenario]" in html and "[optimizer]" in html


def test_the_gif_and_the_report_draw_the_same_arm_at_frame_k(run_dir):
    """The frame data is shared: the animation's frame k and the report's frame k put every
    joint at the same place (to the report's 6 significant digits)."""
    motion, _ = load_dir(run_dir)
    sc = scene([motion], fps=20)
    fig = rp.figure(rp.shown(run_dir), count=frame_count(20))
    try:
        gif = sc.frames[0]
        i = arm_trace(fig)
        assert len(fig["frames"]) == len(sc.times) == 80
        for k in (0, 17, 40, 79):
            frame = fig["frames"][k]
            trace = frame["data"][frame["traces"].index(i)]
            drawn = np.column_stack([trace["x"], trace["y"], trace["z"]])
            np.testing.assert_allclose(drawn, gif.chain[k], rtol=1e-5, atol=1e-6)
            # and the GIF's arm artist is set from the same array
            sc.update(k)
            x, y, z = sc.panels[0]["arm"].get_data_3d()
            np.testing.assert_array_equal(np.column_stack([x, y, z]), gif.chain[k])
    finally:
        import matplotlib.pyplot as plt

        plt.close(sc.fig)


def test_the_last_frame_is_the_final_configuration(run_dir):
    """Frame 79 of 80 is the arm at t_f: the kinematics of trajectory.csv's last row."""
    motion, _ = load_dir(run_dir)
    fig = rp.figure(rp.shown(run_dir))
    last = fig["frames"][-1]
    trace = last["data"][last["traces"].index(arm_trace(fig))]
    k = fb.kinematics(motion.robot, motion.theta[-1], base_quat=motion.base_quat[-1].tolist(),
                      base_pos=motion.base_pos[-1].tolist())
    want = np.vstack([motion.base_pos[-1], np.asarray(k.frames)[:, :3, 3], k.ee_pos])
    np.testing.assert_allclose(np.column_stack([trace["x"], trace["y"], trace["z"]]), want, rtol=1e-5, atol=1e-6)
    assert fig["layout"]["sliders"][0]["steps"][-1]["label"] == f"{motion.t[-1]:.2f}"


def test_the_report_of_the_retimed_motion_runs_on_its_own_times(run_dir):
    summary = json.loads((run_dir / "result.json").read_text())
    duration = summary["fastest"]["duration_s"]
    assert abs(duration - summary["tf"]) > 0.5
    what = rp.shown(run_dir, fastest=True)
    fig = rp.figure(what)
    assert what.fastest and what.motion.t[-1] == pytest.approx(duration, rel=1e-9)
    assert fig["layout"]["sliders"][0]["steps"][-1]["label"] == f"{duration:.2f}"
    rotation = next(t for t in fig["data"] if t["uid"] == "rotation")
    points = len(rp._arr_values(rotation["y"]))
    assert rotation["x0"] + rotation["dx"] * (points - 1) == pytest.approx(duration, rel=1e-9)
    rows = dict(rp.summary_rows(what))
    assert rows["duration of the motion shown"] == f"{duration:.4g} s"
    # The CLI writes it beside the plan's.
    assert cli.main(["report", str(run_dir), "--fastest", "--frames", "10"]) == 0
    assert "retimed to its minimum time" in (run_dir / "report_fastest.html").read_text()


def test_a_plan_result_reports_without_a_folder(tmp_path):
    res = fb.plan(fb.PlanningProblem(problem="joint", tf=10.0), popsize=6, maxiter=2, seed=1,
                  refine=False, record_steps=40)
    path = rp.report(res, tmp_path / "r.html", frames=5)
    fig = rp.figure(rp.shown(res), count=5)
    assert path.stat().st_size > 4_000_000 and len(fig["frames"]) == 5
    # No target for a joint problem, and the straight path beside the plan.
    uids = [t["uid"] for t in fig["data"]]
    assert "target" not in uids and "straight" in uids


def test_a_base_with_shapes_is_drawn_as_its_shapes(run_dir, monkeypatch):
    """The hook for the base body: shapes returned by ``_body_shapes`` replace the triad."""
    box = {"type": "box", "size": [1.0, 1.0, 1.0], "pose": np.eye(4).tolist()}
    monkeypatch.setattr(rp, "_body_shapes", lambda robot: [box])
    fig = rp.figure(rp.shown(run_dir), count=3)
    base = next(t for t in fig["data"] if t["uid"] == "base")
    assert base["name"] == "base body"
    pts = np.column_stack([rp._arr_values(base[a]) for a in "xyz"])
    pts = pts[np.isfinite(pts).all(axis=1)]
    motion, _ = load_dir(run_dir)
    assert np.allclose(np.abs(pts - motion.base_pos[0]).max(axis=0), 0.5, atol=1e-5)


@pytest.mark.parametrize("damage", [
    lambda f: (f / "result.json").write_text("[]"),
    lambda f: (f / "result.json").write_text('{"config": 5}'),
    lambda f: (f / "trajectory.csv").write_text("t,theta1\n0,0\n"),
    lambda f: (f / "trajectory.csv").unlink(),
])
def test_a_damaged_folder_gives_the_line_animate_gives(run_dir, tmp_path, capsys, damage):
    folder = tmp_path / "copy"
    shutil.copytree(run_dir, folder)
    damage(folder)
    lines = []
    for command in ("animate", "report"):
        out = tmp_path / ("x.gif" if command == "animate" else "x.html")
        assert cli.main([command, str(folder), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, err
        lines.append(err)
    assert lines[0] == lines[1]
    assert not (tmp_path / "x.html").exists()


def test_report_user_errors_are_one_line(tmp_path, run_dir, capsys):
    for args in ([str(tmp_path / "nowhere")], [str(run_dir), "--frames", "1"],
                 [str(run_dir), "--out", str(tmp_path / "no" / "r.html")]):
        assert cli.main(["report", *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, err


def test_the_report_of_a_front_shows_its_points_and_one_plan(tmp_path, small_config):
    from fbswarm.front import front

    cfg, _ = small_config(tmp_path, problem="joint", tf=10.0)
    res = front(cfg, tf=(8.0, 12.0), points=2, workers=0, out=tmp_path / "front", progress=False)
    assert cli.main(["report", str(res.out), "--frames", "4", "--tf", "12"]) == 0
    html = (res.out / "report.html").read_text()
    assert "id='front-table'" in html and "point at t_f = 12 s" in html
    what = rp.shown(res.out, point=8.0)
    assert what.motion.t[-1] == pytest.approx(8.0)
    # The point is rolled out again from its item: the plan run makes at that t_f.
    row = next(r for r in res.rows if r["tf_s"] == 8.0)
    if row["peak_rotation_deg"] is not None:
        angle = np.degrees(fb.rollout(what.motion.robot, fb.PlanningProblem.from_config(
            what.summary["config"]).trajectory(what.summary["x"]), steps=200, tol=1e-10).peak_rotation)
        assert angle == pytest.approx(row["peak_rotation_deg"], rel=1e-9)


def test_the_straight_path_drawn_is_the_one_the_summary_reads_against(run_dir):
    from fbswarm.frames import rotation_angle_deg

    what = rp.shown(run_dir)
    straight = what.summary["straight"]
    angle = rotation_angle_deg(what.straight.base_quat)
    assert np.max(angle) == pytest.approx(np.degrees(straight["peak_rotation_rad"]), rel=1e-9)
    assert angle[-1] == pytest.approx(np.degrees(straight["final_rotation_rad"]), rel=1e-9)


def test_run_report_writes_the_page_of_the_plan_it_saved(tmp_path, small_config, capsys):
    cfg, out = small_config(tmp_path, problem="joint", tf=10.0)
    assert cli.main(["run", str(cfg), "--quiet", "--report"]) in (0, 3)
    assert f"wrote {out / 'report.html'}" in capsys.readouterr().out
    summary = json.loads((out / "result.json").read_text())
    fig = rp.figure(rp.shown(out), count=3)
    final = fig["frames"][-1]
    trace = final["data"][final["traces"].index(arm_trace(fig))]
    assert np.asarray(trace["x"]).shape == (len(summary["final_theta"]) + 3,)
    assert "report = true" not in (out / "report.html").read_text()  # the flag, not the config


def test_without_plotly_the_report_says_what_to_install_before_any_work(run_dir, tmp_path, small_config,
                                                                        monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "plotly", None)  # import plotly raises ImportError
    cfg, out = small_config(tmp_path, problem="joint")
    for argv in (["report", str(run_dir)], ["run", str(cfg), "--quiet", "--report"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err == 'error: the report needs plotly: pip install "fbswarm[report]"\n', err
    assert not out.exists()  # run stopped before planning
