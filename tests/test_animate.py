"""Animations of plans: GIFs written headless, the command line, the side-by-side comparison."""

import json

import numpy as np
import pytest
from PIL import Image

import fbswarm as fb
from fbswarm import cli
from fbswarm.animate import animate, base_box, frame_count, quat_matrix


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, small_config):
    """A folder written by ``run`` for a tiny cartesian plan, with ``--animate``."""
    tmp = tmp_path_factory.mktemp("animate")
    cfg, out = small_config(tmp)
    assert cli.main(["run", str(cfg), "--quiet", "--animate"]) in (0, 3)
    return out


def frames(path):
    with Image.open(path) as im:
        n = im.n_frames
        im.seek(0)
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(n - 1)
        last = np.asarray(im.convert("RGB")).copy()
        return n, im.size, first, last


@pytest.mark.slow
def test_gif_has_the_frames_asked_for_and_the_motion_shows(run_dir, tmp_path):
    path = animate(run_dir, tmp_path / "a.gif", fps=4, duration=2)
    n, _, first, last = frames(path)
    assert n == frame_count(4, 2) == 8
    assert first.shape == last.shape and np.any(first != last)
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_default_duration_is_about_4_s_and_a_plan_result_animates(tmp_path):
    res = fb.plan(fb.PlanningProblem(problem="joint", tf=10.0), popsize=6, maxiter=2, seed=1,
                  refine=False, record_steps=40)
    assert frame_count(3) == 12
    n, _, first, last = frames(animate(res, tmp_path / "p.gif", fps=3))
    assert n == 12 and np.any(first != last)


@pytest.mark.slow
def test_run_animate_writes_plan_gif(run_dir):
    n, _, _, _ = frames(run_dir / "plan.gif")
    assert n == frame_count(20)


@pytest.mark.slow
def test_cli_animate_on_a_run_folder(run_dir, tmp_path, capsys):
    out = tmp_path / "cli.gif"
    assert cli.main(["animate", str(run_dir), "--out", str(out), "--fps", "3", "--duration", "1"]) == 0
    assert frames(out)[0] == 3
    assert str(out) in capsys.readouterr().out


@pytest.mark.slow
def test_cli_animate_user_errors_are_one_line_and_exit_2(tmp_path, capsys, run_dir):
    cases = [
        [str(tmp_path / "nowhere")],
        [str(tmp_path)],  # a folder without trajectory.csv
        [str(run_dir), "--fps", "0"],
        [str(run_dir), "--duration", "-1"],
        [str(run_dir), "--out", str(tmp_path / "a.avi")],
    ]
    for args in cases:
        assert cli.main(["animate", *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, err


@pytest.mark.slow
def test_mp4_needs_ffmpeg_or_says_so(run_dir, tmp_path):
    from matplotlib import animation

    try:
        import imageio_ffmpeg  # noqa: F401
        have = True
    except ImportError:
        have = animation.FFMpegWriter.isAvailable()
    path = tmp_path / "a.mp4"
    if have:
        assert animate(run_dir, path, fps=4, duration=2).stat().st_size > 0
        try:
            import imageio_ffmpeg
        except ImportError:
            return
        # CI installs the [video] extra: the MP4 holds the frames asked for.
        assert imageio_ffmpeg.count_frames_and_secs(str(path)) == (8, 2.0)
    else:
        with pytest.raises(ValueError, match="a.mp4.*ffmpeg"):
            animate(run_dir, path, fps=2, duration=1)
        assert not path.exists()


@pytest.mark.slow
def test_side_by_side_with_the_straight_path(run_dir, tmp_path):
    single = frames(animate(run_dir, tmp_path / "one.gif", fps=2, duration=1))
    both = frames(animate(run_dir, tmp_path / "two.gif", fps=2, duration=1, straight=True))
    assert both[0] == single[0] == 2
    assert both[1][0] > 1.4 * single[1][0]  # one more 3D panel
    assert both[1][1] == single[1][1]


@pytest.mark.slow
def test_compare_animate_writes_the_comparison(tmp_path, monkeypatch, small_config):
    from fbswarm import experiments

    cfg_path, _ = small_config(tmp_path, problem="joint")
    real = experiments.compare
    monkeypatch.setattr(experiments, "compare",
                        lambda cfg, runs, **kw: real(cfg, runs, progress=False, methods=("iqpso",)))
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(cfg_path), "--runs", "1", "--out", str(out), "--animate"]) == 0
    n, size, first, last = frames(out / "compare.gif")
    assert n == frame_count(20) and np.any(first != last)


def test_result_json_without_config_keeps_robot_and_target(tmp_path):
    robot = fb.Robot.default()
    res = fb.plan(fb.PlanningProblem(problem="cartesian", robot=robot, tf=10.0), popsize=6,
                  maxiter=2, seed=2, refine=False, record_steps=40)
    res.save(tmp_path / "r", plots=False)
    summary = json.loads((tmp_path / "r" / "result.json").read_text())
    assert summary["config"] is None
    assert fb.Robot.from_dict(summary["robot"]).to_dict() == robot.to_dict()
    assert np.allclose(summary["target"]["position"], res.problem.target[0])
    n, _, first, last = frames(animate(tmp_path / "r", fps=2, duration=1))
    assert n == 2 and (tmp_path / "r" / "plan.gif").is_file()


def test_geometry_helpers_agree_with_the_kinematics():
    robot = fb.Robot.default()
    assert np.allclose(base_box(robot), 1.5)
    q = np.array([0.9, 0.1, -0.3, 0.2])
    q /= np.linalg.norm(q)
    k = fb.kinematics(robot, np.zeros(robot.n), base_quat=q.tolist(), base_pos=[0.0, 0.0, 0.0])
    assert np.allclose(k.frames[0][:3, :3], quat_matrix(q), atol=1e-12)


@pytest.mark.slow
def test_bad_arguments_raise_value_error(run_dir, tmp_path):
    for kw in ({"fps": 0}, {"fps": float("nan")}, {"duration": 0}, {"fps": True}):
        with pytest.raises(ValueError):
            animate(run_dir, tmp_path / "x.gif", **kw)
    with pytest.raises(ValueError, match="no such folder"):
        animate(tmp_path / "missing")


def test_rotation_angles_for_the_plots_hold_small_angles():
    from fbswarm.plotting import rotation_angle_deg

    half = np.radians([0.0, 1e-9, 1e-3, 40.0]) / 2
    quats = np.column_stack([np.cos(half), np.sin(half), np.zeros(4), np.zeros(4)])
    np.testing.assert_allclose(rotation_angle_deg(quats), [0.0, 1e-9, 1e-3, 40.0], rtol=1e-9, atol=0)


# Hostile sizes and damaged folders: one line, exit code 2, before any frame is drawn.

def test_frame_counts_are_bounded_before_drawing():
    from fbswarm.animate import MAX_FRAMES

    with pytest.raises(fb.FbswarmError) as info:
        frame_count(1e7)
    assert info.value.loc == ("fps",) and str(MAX_FRAMES) in info.value.msg
    with pytest.raises(fb.FbswarmError) as info:
        frame_count(20, 1e9)
    assert info.value.loc == ("duration",)
    assert frame_count(20, MAX_FRAMES / 20) == MAX_FRAMES


def _copy_run(run_dir, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(run_dir, out)
    return out


def _damage_csv(folder, change):
    path = folder / "trajectory.csv"
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    change(header, rows)
    path.write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")


@pytest.mark.slow
@pytest.mark.parametrize("damage, words", [
    (lambda f: (f / "result.json").write_text("[]"), "JSON object"),
    (lambda f: (f / "result.json").write_text('{"config": 5}'), "config"),
    (lambda f: _damage_csv(f, lambda h, rows: rows.reverse()), "not increasing"),
    (lambda f: _damage_csv(f, lambda h, rows: rows[3].__setitem__(h.index("base_x"), "1e308")), "base_x"),
    (lambda f: _damage_csv(f, lambda h, rows: [r.pop() for r in rows]), "header"),
])
def test_animate_and_validate_refuse_a_damaged_folder_in_one_line(run_dir, tmp_path, capsys, damage, words):
    from fbswarm import results

    folder = _copy_run(run_dir, tmp_path)
    damage(folder)
    with pytest.raises(fb.FbswarmError, match=words):
        results.read(folder)
    for command in ("animate", "validate"):
        assert cli.main([command, str(folder), *(["--out", str(tmp_path / "a.gif")] if command == "animate" else [])]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and words in err, (command, err)
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.slow
def test_run_fastest_animates_the_retimed_motion(tmp_path, small_config):
    cfg, out = small_config(tmp_path, problem="joint", tf=30.0)
    assert cli.main(["run", str(cfg), "--quiet", "--fastest", "--animate"]) in (0, 3)
    assert (out / "plan.gif").exists() and (out / "plan_fastest.gif").exists()
    path = tmp_path / "again.gif"
    assert cli.main(["animate", str(out), "--fastest", "--out", str(path), "--fps", "5",
                     "--duration", "1"]) == 0
    assert Image.open(path).n_frames == 5
