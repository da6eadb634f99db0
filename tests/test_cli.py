"""The command line: run, compare, reproduce, help, user errors and Ctrl-C."""

import json
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

import fbswarm as fb

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_cli_run_writes_results_and_plots(tmp_path):
    cfg_path = tmp_path / "plan.toml"
    cfg_path.write_text((EXAMPLES / "joint.toml").read_text().replace("maxiter = 100", "maxiter = 4")
                        .replace("popsize = 30", "popsize = 6"))
    out = tmp_path / "result"
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(cfg_path), "--out", str(out),
                           "--seed", "7", "--quiet"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "base rotation          final" in proc.stdout and "straight path" in proc.stdout
    result = json.loads((out / "result.json").read_text())
    for key in ("problem", "method", "seed", "x", "fitness", "terms", "nfev", "elapsed_s", "final_theta",
                "base_attitude_change_rad", "base_position_change_m", "ee_position_error_m",
                "ee_attitude_error_rad"):
        assert key in result
    local = sum(r["evaluations"] for r in result["local_solves"])
    assert result["seed"] == 7 and result["nfev"] == 6 + 6 * 4 + local and local > 0
    assert result["feasible"] is True and result["tf_min_s"] <= 10.0 + 1e-9
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert table.shape[1] == len(header) == 1 + 3 * 7 + 7 + 7 + 7
    # The last columns: the joint torques of the recorded states.
    assert header[-7:] == [f"tau{i}" for i in range(1, 8)]
    robot = fb.Robot.default()
    np.testing.assert_allclose(table[:, -7:], fb.joint_torques(robot, table[:, 1:8], table[:, 8:15],
                                                               table[:, 15:22]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(table[-1, 1:8], result["final_theta"])
    for png in ("joints.png", "base_attitude.png", "base_position.png", "convergence.png"):
        img = matplotlib.image.imread(out / png)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert not list(out.glob("*.tmp"))


def test_cli_user_errors_exit_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nproblem = "joint"\ntheta0 = [0, 5, 0, 1, 0, 0.5, 0]\n')
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(bad), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "scenario.theta0[1]" in lines[0] and "bad.toml" in lines[0], proc.stderr
    # Rounded, with units (rad, and degrees beside): not [-2.0943951023931953, 2.0943951023931953].
    assert lines[0].endswith("scenario.theta0[1]: 5 rad (286.5°) is outside joint 2's limits "
                             "[-2.094, 2.094] rad ([-120°, 120°])"), lines[0]
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(tmp_path / "none.toml")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    # --debug shows the traceback, before the command or after it (as people type it).
    for argv in (["--debug", "run", str(bad)], ["run", str(bad), "--debug"], ["run", "--debug", str(bad)]):
        proc = subprocess.run([sys.executable, "-m", "fbswarm", *argv, "--quiet"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode != 0 and "Traceback" in proc.stderr, (argv, proc.stderr)
        assert "outside joint 2's limits" in proc.stderr


def test_debug_is_taken_after_every_command():
    from fbswarm.cli import build_parser

    parser = build_parser()
    for argv in (["run"], ["compare"], ["reproduce"], ["functions"], ["validate", "d"], ["animate", "d"],
                 ["sweep", "s.toml"], ["front"]):
        assert parser.parse_args(argv).debug is False
        assert parser.parse_args(["--debug", *argv]).debug is True
        assert parser.parse_args([*argv, "--debug"]).debug is True, argv
        assert "--debug" in parser._subparsers._group_actions[0].choices[argv[0]].format_help()


@pytest.mark.slow
def test_run_prints_the_urdf_imports_warnings_and_saves_them(tmp_path):
    (tmp_path / "arm.urdf").write_text(
        '<robot name="two">'
        + "".join(f'<link name="{n}"><inertial><mass value="{m}"/><inertia ixx="0.1" ixy="0" ixz="0" '
                  'iyy="0.1" iyz="0" izz="0.1"/></inertial></link>' for n, m in (("root", 2), ("a", 5), ("b", 4)))
        + '<joint name="j1" type="revolute"><parent link="root"/><child link="a"/><origin xyz="0 0 0.5"/>'
          '<axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint>'
          '<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.4"/>'
          '<axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="1" effort="1"/></joint></robot>')
    cfg = tmp_path / "plan.toml"
    cfg.write_text('[robot]\nurdf = "arm.urdf"\n[scenario]\nproblem = "joint"\ntheta0 = [0.0, 0.0]\n'
                   'thetaf = [0.5, 0.3]\ntf = 5.0\nshape_terms = 1\n[optimizer]\npopsize = 5\nmaxiter = 3\n'
                   '[output]\nplots = false\n')
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(cfg), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # As they arise, one line each on stderr; again in the summary; and in result.json.
    err = proc.stderr.strip().splitlines()
    assert [line.split(": ")[:3] for line in err] == [["warning", str(cfg), "robot.base"],
                                                       ["warning", str(cfg), "robot.max_acceleration"]]
    assert "root link 'root'" in err[0] and "2 kg" in err[0] and "9 kg" in err[0]
    assert "  warning: robot.base: the root link 'root' becomes the satellite base" in proc.stdout
    assert "  warning: robot.max_acceleration: no joint has an acceleration limit" in proc.stdout
    saved = json.loads((out / "result.json").read_text())["warnings"]
    assert [w.split(": ")[1] for w in saved] == ["robot.base", "robot.max_acceleration"]


@pytest.mark.slow
def test_cli_compare_and_reproduce_write_their_reports(tmp_path):
    cfg_path = tmp_path / "plan.toml"
    cfg_path.write_text((EXAMPLES / "joint.toml").read_text().replace("maxiter = 100", "maxiter = 3")
                        .replace("popsize = 30", "popsize = 5"))
    out = tmp_path / "cmp"
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "compare", str(cfg_path), "--runs", "2",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "compare.json").read_text())
    assert [r["method"] for r in rows] == ["QPSO", "PSO", "SAPSO", "IQPSO", "IQPSO (continuous eq 33)",
                                           "IQPSO + SQP (hybrid)", "SQP multi-start"]
    assert all(0 <= r["feasible_runs"] <= 2 for r in rows)
    assert all(r["runs"] == 2 and r["fitness_best"] <= r["fitness_worst"] for r in rows)
    for png in ("compare_attitude.png", "compare_position.png", "compare_convergence.png"):
        assert matplotlib.image.imread(out / png).ndim == 3

    rep = tmp_path / "rep"
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "reproduce", "--out", str(rep), "--runs", "1",
                           "--runs-functions", "2"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = (rep / "report.md").read_text()
    for needle in ("Tables 3 and 4", "Table 5", "eq 36", "degenerate", "joint problem", "cartesian problem"):
        assert needle in report
    for link in [line.split("](")[1].rstrip(")") for line in report.splitlines() if line.startswith("![")]:
        assert (rep / link).is_file(), link


def test_cli_help_for_every_command():
    for cmd in ([], ["run"], ["compare"], ["reproduce"], ["functions"]):
        proc = subprocess.run([sys.executable, "-m", "fbswarm", *cmd, "--help"], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 0 and "usage" in proc.stdout
        assert "--debug" in proc.stdout, cmd


def test_cli_version_is_the_crate_version(capsys):
    """``--version`` prints the one version: Cargo.toml's, compiled into the core."""
    import tomllib

    import fbswarm as fb
    from fbswarm import cli

    crate = tomllib.loads((Path(__file__).parent.parent / "Cargo.toml").read_text())["package"]["version"]
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"fbswarm {crate}"
    assert fb.__version__ == crate


def _read_pty(fd, until=None, timeout=120.0):
    """What the program on the pseudo-terminal ``fd`` writes, read until ``until`` has appeared
    (else to the end); fails after ``timeout`` seconds."""
    import os
    import select
    import time

    deadline = time.monotonic() + timeout
    text = ""
    while until is None or until not in text:
        left = deadline - time.monotonic()
        assert left > 0, f"waited {timeout} s for {until!r}; got {text!r}"
        if select.select([fd], [], [], left)[0]:
            try:
                chunk = os.read(fd, 4096)
            except OSError:  # EIO: the program closed the terminal
                chunk = b""
            if not chunk:
                assert until is None, f"ended before {until!r}: {text!r}"
                return text
            text += chunk.decode(errors="replace")
    return text


@pytest.mark.slow
def test_cli_run_interrupted_saves_the_best_so_far(tmp_path):
    import fcntl
    import os
    import pty
    import signal
    import struct
    import termios

    cfg_path = tmp_path / "long.toml"
    out = tmp_path / "out"
    cfg_path.write_text(f'[optimizer]\nmaxiter = 1000000\n[output]\ndir = "{out}"\n')
    # stderr on a pseudo-terminal, so that the progress bar shows; its "best ..." appears once the
    # first iteration is done.
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # else tqdm draws nothing
    with open(tmp_path / "stdout", "w") as stdout:
        proc = subprocess.Popen(
            [sys.executable, "-m", "fbswarm", "run", str(cfg_path)],
            stdin=subprocess.DEVNULL, stdout=stdout, stderr=slave,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
    os.close(slave)
    try:
        stderr = _read_pty(master, until="best ", timeout=120)
        proc.send_signal(signal.SIGINT)
        stderr += _read_pty(master, timeout=120)
        proc.wait(timeout=120)
    finally:
        proc.kill()
        os.close(master)
    # 130: interrupted, with the best plan so far saved, and saying so.
    assert proc.returncode == 130, stderr
    assert "saved" in stderr and "Traceback" not in stderr
    result = json.loads((out / "result.json").read_text())
    assert "interrupted" in result["message"] and 0 < result["nit"] < 1000000
    assert np.isfinite(result["fitness"])


# Every mode of run saves its plan (a small joint problem: seconds each).

TINY = """\
[scenario]
problem = "joint"
shape_terms = 1

[optimizer]
popsize = 6
maxiter = 4
starts = 2

[output]
plots = false
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.mark.parametrize("mode", [["--method", "pso"], ["--method", "qpso"], ["--method", "iqpso"],
                                  ["--method", "sapso"], ["--method", "local"], ["--no-refine"],
                                  ["--fastest"], ["--method", "local", "--fastest"], ["--animate"],
                                  ["--validate"]])
def test_every_run_mode_saves_its_plan(tiny, tmp_path, mode, capsys):
    from fbswarm import cli

    if "--validate" in mode:
        pytest.importorskip("mujoco")
    out = tmp_path / "o"
    code = cli.main(["run", str(tiny), "--quiet", "--out", str(out), *mode])
    err = capsys.readouterr().err
    assert code in (0, 3), (code, err)
    assert "Traceback" not in err and "error" not in err, err
    result = json.loads((out / "result.json").read_text())
    assert result["method"] == (mode[1] if mode[0] == "--method" else "iqpso")
    assert (out / "trajectory.csv").exists()
    if "--fastest" in mode:
        assert result["fastest"]["law"] in ("topp-ra", "uniform")
        assert result["fastest"]["duration_s"] <= result["tf_min_s"] * (1 + 1e-9)
    if "--animate" in mode:
        assert (out / "plan.gif").exists()


def test_run_local_iter_is_recorded_and_checked(tiny, tmp_path, capsys):
    import fbswarm as fb
    from fbswarm import cli, config

    out = tmp_path / "o"
    assert cli.main(["run", str(tiny), "--quiet", "--out", str(out), "--local-iter", "3"]) in (0, 3)
    result = json.loads((out / "result.json").read_text())
    assert result["config"]["optimizer"]["local_iter"] == 3
    # The recorded config plans the same again.
    again = fb.plan(config.from_dict(result["config"]))
    assert again.x.tolist() == result["x"]
    capsys.readouterr()
    assert cli.main(["run", str(tiny), "--quiet", "--out", str(tmp_path / "p"), "--local-iter", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "local_iter" in err[0], err
    assert not (tmp_path / "p" / "result.json").exists()


def test_run_method_local_ends_with_its_reason(tiny, tmp_path):
    import fbswarm as fb

    res = fb.plan(str(tiny), method="local")
    assert res.result.reason == "local" and res.result.success
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(EXAMPLES / "joint.toml"), "--method",
                           "local", "--quiet", "--out", str(tmp_path / "l")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode in (0, 3), proc.stderr
    assert json.loads((tmp_path / "l" / "result.json").read_text())["method"] == "local"


def test_compare_checks_its_output_place_before_the_runs(tmp_path, capsys, monkeypatch):
    from fbswarm import cli, experiments

    def no_runs(*args, **kwargs):
        raise AssertionError("the runs started")

    monkeypatch.setattr(experiments, "compare", no_runs)
    cfg = tmp_path / "c.toml"
    cfg.write_text("[optimizer]\nmaxiter = 2\n")
    where = tmp_path / "a_file"
    where.write_text("")
    assert cli.main(["compare", str(cfg), "--runs", "1", "--out", str(where)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(where) in err[0], err
