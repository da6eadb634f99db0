"""Bad input and faults at the seam between Python and Rust: no crash, hang or lost result.

Sizes and aborts run in a subprocess under an address-space limit, so a failed allocation
(which aborts the process) fails the test instead of the machine.
"""

import json
import os
import resource
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb

LIMIT = 3 * 2**30  # bytes of address space for the subprocesses


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))


def run_python(code, env=None, timeout=120, limit=True):
    """Runs ``code`` in a fresh interpreter (under the address-space limit)."""
    full = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, env=full, preexec_fn=_limit if limit else None)


def run_cli(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "fbswarm", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, **kw)


def _expect_field(code, field, **kw):
    """``code`` raises an FbswarmError naming ``field`` (and does not abort)."""
    proc = run_python(f"""
        import numpy as np, fbswarm as fb
        try:
{textwrap.indent(textwrap.dedent(code), ' ' * 12)}
        except fb.FbswarmError as e:
            print("LOC", e.loc[0] if e.loc else "")
        else:
            print("NO ERROR")
        """, **kw)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"LOC {field}" in proc.stdout, proc.stdout + proc.stderr[-2000:]


@pytest.mark.parametrize("code, field", [
    ("fb.minimize(fb.functions.sphere, [(0, 1)] * 2, popsize=10**12, maxiter=1)", "popsize"),
    ("fb.functions.sphere.bounds(10**12)", "dim"),
    ("fb.minimize(fb.functions.sphere, [(0, 1)] * 100, popsize=1000, maxiter=10**6, keep_positions=True)",
     "keep_positions"),
    ("fb.plan({'optimizer': {'popsize': 10**9}})", "optimizer"),
    ("""
     r = fb.Robot.default()
     fb.JointTrajectory(r, np.zeros(7), np.zeros(7), tf=10).evaluate(np.zeros(2 * 10**7))
     """, "t"),
    ("""
     d = fb.Robot.default().to_dict()
     d["joints"] = d["joints"] * 29
     r = fb.Robot.from_dict(d)
     t = fb.JointTrajectory(r, np.zeros(r.n), np.zeros(r.n), tf=10)
     fb.rollout(r, t, steps=10**6)
     """, "steps"),
    ("fb.plan(popsize=4, maxiter=1, record_steps=10**7)", "record_steps"),
])
def test_sizes_are_bounded_before_allocating(code, field):
    _expect_field(code, field)


@pytest.mark.parametrize("code, field", [
    ("print(fb.minimize(fb.functions.sphere, [(0, 1)], max_time=1e20, maxiter=3).reason); raise fb.FbswarmError('ok', '')", "ok"),
    ("fb.minimize(fb.functions.sphere, [(0, 1)] * 4, popsize=2**62)", "popsize"),
    ("fb.minimize(fb.functions.sphere, [(0, 1)] * 4, popsize=2**70)", "popsize"),
])
def test_no_panic_crosses_into_python(code, field):
    _expect_field(code, field)


def test_a_thread_count_the_machine_cannot_start_is_a_clear_error():
    _expect_field("fb.minimize(fb.functions.sphere, [(0, 1)] * 4, maxiter=2)", "RAYON_NUM_THREADS",
                  env={"RAYON_NUM_THREADS": "20000"})
    _expect_field("fb.minimize(fb.functions.sphere, [(0, 1)] * 4, maxiter=2); raise fb.FbswarmError('ok', '')",
                  "ok", env={"RAYON_NUM_THREADS": "3"})


def test_a_forked_child_plans_with_a_pool_of_its_own():
    # A small joint problem: the swarm and the local stage both use the pool, in seconds even
    # on a loaded machine.
    proc = run_python("""
        import os, fbswarm as fb
        prob = fb.PlanningProblem("joint")
        fb.plan(prob, popsize=10, maxiter=3, starts=4)
        pid = os.fork()
        if pid == 0:
            fb.plan(prob, popsize=10, maxiter=3, starts=4)
            os._exit(7)
        print("child", os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
        fb.plan(prob, popsize=10, maxiter=3, starts=4)
        print("parent ok")
        """, timeout=120, limit=False)
    assert "child 7" in proc.stdout and "parent ok" in proc.stdout, proc.stdout + proc.stderr


def test_bounds_whose_width_overflows_are_rejected():
    with pytest.raises(fb.FbswarmError) as info:
        fb.minimize(lambda x: abs(x[0]) / 1e300, [(-1e308, 1e308)], seed=1)
    assert info.value.loc == ("bounds", 0)


def test_inputs_that_would_give_nan_are_rejected_naming_the_field():
    r = fb.Robot.default()
    th0 = [0, 0.5, 0, 1.0, 0, 0.5, 0]
    with pytest.raises(fb.FbswarmError) as info:
        fb.PaperTrajectory(r, th0, np.full(7, 1e-3), 1e62)
    assert info.value.loc[0] == "tf"
    with pytest.raises(fb.FbswarmError) as info:
        fb.PaperTrajectory(r, th0, np.full(7, 1e305), 30.0)
    assert info.value.loc == ("beta", 0)
    with pytest.raises(fb.FbswarmError) as info:
        fb.JointTrajectory(r, th0, th0, tf=1e-300)
    assert info.value.loc == ("tf",)
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem("cartesian", thetaf=[np.nan] * 7)
    assert info.value.loc[0] == "thetaf"


def test_types_are_checked_as_the_schema_says():
    d = fb.Robot.default().to_dict()
    d["base"]["mass"] = True
    with pytest.raises(fb.FbswarmError) as info:
        fb.Robot.from_dict(d)
    assert info.value.loc == ("base", "mass")
    d = fb.Robot.default().to_dict()
    d["joints"][2]["link"]["inertia"] = np.asarray(d["joints"][2]["link"]["inertia"])
    d["base"]["mass"] = np.float64(d["base"]["mass"])
    assert fb.Robot.from_dict(d) == fb.Robot.default()
    r = fb.Robot.default()
    traj = fb.JointTrajectory(r, np.zeros(7), np.full(7, 0.1), tf=10)
    with pytest.raises(fb.FbswarmError, match="steps"):
        fb.rollout(r, traj, steps=True)
    with pytest.raises(fb.FbswarmError, match="steps"):
        fb.rollout(r, traj, steps=10**30)
    q, dq, ddq = traj.evaluate(5.0)
    assert q.shape == dq.shape == ddq.shape == (7,)
    np.testing.assert_array_equal(q, traj.evaluate([5.0])[0][0])
    with pytest.raises(fb.FbswarmError) as info:
        fb.plan(method=5)
    assert info.value.loc == ("method",)
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem("cartesian", target=([0, 0, 2],))
    assert info.value.loc == ("target",)
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem("paper", shape_terms=1000)
    assert info.value.loc == ("shape_terms",)
    # The paper problem has no shape terms: giving some is an error, not silently ignored.
    assert fb.PlanningProblem("paper").core.shape_terms == 0
    assert fb.PlanningProblem("joint").core.shape_terms == fb.config.SHAPE_TERMS == 2
    with pytest.raises(fb.FbswarmError, match="paper problem has none") as info:
        fb.PlanningProblem("paper", shape_terms=1)
    assert info.value.loc == ("shape_terms",)
    cfg = fb.config.from_dict({"scenario": {"problem": "paper", "shape_terms": 2}})
    with pytest.raises(fb.FbswarmError) as info:
        fb.plan(cfg, popsize=4, maxiter=1)
    assert info.value.loc == ("scenario", "shape_terms")


def test_a_bad_callback_fails_before_the_search():
    t0 = time.perf_counter()
    with pytest.raises(fb.FbswarmError) as info:
        fb.plan(callback=5, maxiter=10**6)
    assert info.value.loc == ("callback",) and time.perf_counter() - t0 < 5
    with pytest.raises(fb.FbswarmError) as info:
        fb.minimize(fb.functions.sphere, [(0, 1)], callback="no")
    assert info.value.loc == ("callback",)


def _modes(folder):
    return {p.name: stat.S_IMODE(p.stat().st_mode) for p in Path(folder).iterdir()}


def test_outputs_honour_the_umask(tmp_path):
    res = fb.plan(popsize=4, maxiter=1, refine=False)
    old = os.umask(0o002)
    try:
        res.save(tmp_path / "o")
    finally:
        os.umask(old)
    modes = _modes(tmp_path / "o")
    assert "result.json" in modes and "joints.png" in modes
    assert set(modes.values()) == {0o664}, modes


def test_concurrent_saves_into_one_folder_do_not_mix(tmp_path):
    plans = [fb.plan(popsize=4, maxiter=1, refine=False, seed=s) for s in (1, 2)]
    out = tmp_path / "o"

    def save(p):
        for _ in range(15):
            p.save(out, plots=False)

    threads = [threading.Thread(target=save, args=(p,)) for p in plans]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    result = json.loads((out / "result.json").read_text())
    last = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)[-1, 1:8]
    np.testing.assert_allclose(last, result["final_theta"])
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.csv"]


def test_robot_save_cleans_up_and_keeps_non_utf8_paths(tmp_path):
    r = fb.Robot.default()
    name = os.fsdecode(b"robot-\xff.json")
    r.save(tmp_path / name)
    assert os.listdir(os.fsencode(tmp_path)) == [b"robot-\xff.json"]
    assert fb.Robot.load(tmp_path / name) == r
    (tmp_path / "d.json").mkdir()  # the rename onto a folder fails
    with pytest.raises(OSError):
        r.save(tmp_path / "d.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", name]


def test_ctrl_c_in_the_local_solve_is_heeded_at_once():
    prob = fb.PlanningProblem("cartesian")
    starts = prob.core.multistart_starts(64, 1)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        prob.core.refine(starts, None, 15, 300)
    assert time.perf_counter() - t0 < 1.5


# The command line: every user error is one line and exit code 2.

def _one_line_error(proc):
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]


def test_cli_user_errors_are_one_line(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    _one_line_error(run_cli("run", deep))
    _one_line_error(run_cli("functions", "--dim", "99999999999999999999999"))
    _one_line_error(run_cli("run", "--bogus"))
    _one_line_error(run_cli("run", "--seed", "x"))
    _one_line_error(run_cli("reproduce", "--runs", "0", "--out", tmp_path / "rep", timeout=30))
    assert not (tmp_path / "rep").exists()


def test_cli_run_checks_its_output_place_first(tmp_path):
    cfg = tmp_path / "slow.toml"
    cfg.write_text("[optimizer]\nmaxiter = 100000\n")
    f = tmp_path / "a_file"
    f.write_text("")
    t0 = time.perf_counter()
    _one_line_error(run_cli("run", cfg, "--out", f, "--quiet"))
    _one_line_error(run_cli("run", cfg, "--out", "/dev/null", "--quiet"))
    assert time.perf_counter() - t0 < 20


@pytest.mark.slow
def test_cli_run_saves_before_printing_so_a_closed_pipe_loses_nothing(tmp_path):
    out = tmp_path / "o"
    r, w = os.pipe()
    os.close(r)  # nobody reads stdout
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", "--out", str(out), "--quiet",
                           "--no-refine"], stdout=w, stderr=subprocess.PIPE, text=True, timeout=120)
    os.close(w)
    assert (out / "result.json").exists(), proc.stderr
    assert "Traceback" not in proc.stderr


def test_bools_are_not_numbers_anywhere_at_the_seam():
    r = fb.Robot.default()
    th = [0, 0.5, 0, 1.0, 0, 0.5, 0]
    for make, loc in [
        (lambda: fb.JointTrajectory(r, th, th, tf=True), ("tf",)),
        (lambda: fb.PaperTrajectory(r, th, np.zeros(7), True), ("tf",)),
        (lambda: fb.rollout(r, fb.JointTrajectory(r, th, th), tol=True), ("tol",)),
        (lambda: fb.minimize(fb.functions.sphere, [(0, 1)], target=True), ("target",)),
        (lambda: fb.minimize(fb.functions.sphere, [(0, 1)], max_time=False), ("max_time",)),
        (lambda: fb.minimize(fb.functions.sphere, [(0, 1)], popsize=True), ("popsize",)),
        (lambda: fb.PlanningProblem("joint", tf=True), ("tf",)),
        (lambda: fb.lambda_schedule(1.0, True, 0.5), ("N",)),
        (lambda: fb.lambda_schedule(1.0, 10, None), ("w",)),
    ]:
        with pytest.raises(fb.FbswarmError) as info:
            make()
        assert info.value.loc == loc


@pytest.mark.slow
def test_ctrl_c_while_the_cli_starts_exits_130_without_a_traceback(tmp_path):
    cfg = tmp_path / "slow.toml"
    cfg.write_text("[optimizer]\nmaxiter = 1000000\n")
    # From Python's start-up through the imports to the search, on an idle or a loaded machine.
    for delay in (0.02, 0.06, 0.1, 0.15, 0.25, 0.4, 0.7, 1.0):
        proc = subprocess.Popen([sys.executable, "-m", "fbswarm", "run", str(cfg), "--quiet", "--out",
                                 str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            time.sleep(delay)
            proc.send_signal(signal.SIGINT)
            # Exiting takes a save of the best plan at most (seconds, on a loaded machine); a
            # run that went on (the signal lost) fails here, and is killed below.
            _, stderr = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.communicate()
        if "Traceback" in stderr or "Fatal Python error" in stderr:
            # Python's own start-up (site and its .pth files), before any of fbswarm runs, is
            # out of reach.
            assert "fbswarm/" not in stderr, (delay, stderr)
            continue
        # -SIGINT: before Python set up its handler (the default action, no output)
        assert proc.returncode in (130, -signal.SIGINT), (delay, proc.returncode, stderr)
        assert len(stderr.splitlines()) <= 1, (delay, stderr)


def test_local_starts_are_bounded_before_allocating():
    prob = fb.PlanningProblem("joint")
    with pytest.raises(fb.FbswarmError) as info:
        prob.core.multistart_starts(10**12, 1)
    assert info.value.loc == ("count",)
    with pytest.raises(fb.FbswarmError) as info:
        fb.plan(prob, method="local", starts=10**12)
    assert info.value.loc == ("starts",)


def test_ctrl_c_while_an_output_set_is_moved_into_place_comes_after_it(tmp_path, monkeypatch):
    from fbswarm import output

    out = tmp_path / "o"
    out.mkdir()
    (out / "a.txt").write_text("old a")
    (out / "b.txt").write_text("old b")
    real_replace = os.replace
    moved = []

    def replace_then_interrupt(src, dst):
        real_replace(src, dst)
        moved.append(dst)
        if len(moved) == 1:  # Ctrl-C between the two moves
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)

    with pytest.raises(KeyboardInterrupt):
        with output.output_set(out) as stage:
            (stage / "a.txt").write_text("new a")
            (stage / "b.txt").write_text("new b")
            monkeypatch.setattr(os, "replace", replace_then_interrupt)
    assert (out / "a.txt").read_text() == "new a" and (out / "b.txt").read_text() == "new b"
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]


def test_integer_arguments_of_the_local_solver_are_named_when_bad():
    prob = fb.PlanningProblem("joint")
    starts = [prob.straight().tolist()]
    for kw, loc in [(dict(finalists=2**70), "finalists"), (dict(scout_iter=True), "scout_iter"),
                    (dict(max_iter=-1), "max_iter"), (dict(scout_iter=2.5), "scout_iter")]:
        with pytest.raises(fb.FbswarmError) as info:
            prob.core.refine(starts, **kw)
        assert info.value.loc == (loc,)
    with pytest.raises(fb.FbswarmError) as info:
        prob.core.distinct_starts(np.zeros((2, prob.dim)), [1.0, 2.0], 2**70)
    assert info.value.loc == ("count",)


# The save: the plan first, durable on its own, then the plots.

def _tiny_plan():
    return fb.plan(popsize=4, maxiter=1, refine=False)


def _interrupt_self(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # the handler runs at the next bytecode, inside this call's caller
    raise AssertionError("Ctrl-C did not arrive")


def test_ctrl_c_during_the_plots_keeps_the_plan_and_names_the_missing_plots(tmp_path, monkeypatch):
    from fbswarm import output, plotting

    res = _tiny_plan()
    out = tmp_path / "o"
    monkeypatch.setattr(plotting, "plan_figures", _interrupt_self)
    with pytest.raises(output.SaveInterrupted) as info:
        res.save(out)
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.csv"]
    assert json.loads((out / "result.json").read_text())["fitness"] == pytest.approx(res.result.fun)
    assert info.value.missing == res.plot_names() and "joints.png" in str(info.value)


def test_ctrl_c_while_the_plan_is_written_comes_after_it_is_in_place(tmp_path, monkeypatch):
    from fbswarm import output, plotting

    res = _tiny_plan()
    out = tmp_path / "o"
    res.save(out)  # a previous plan with its plots
    real = output.atomic_write

    def write_then_interrupt(path, data, durable=False):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        return real(path, data, durable)

    monkeypatch.setattr(output, "atomic_write", write_then_interrupt)
    drawn = []
    monkeypatch.setattr(plotting, "plan_figures", lambda *a: drawn.append(1))
    with pytest.raises(output.SaveInterrupted) as info:
        res.save(out)
    # The new plan is in place; the previous plan's plots went with the previous plan.
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.csv"]
    assert info.value.missing == res.plot_names() and not drawn


@pytest.mark.parametrize("signals", [1, 2])
def test_ctrl_c_during_the_cli_save_exits_130_with_the_plan_saved(tmp_path, signals):
    out = tmp_path / "o"
    cfg = tmp_path / "c.toml"
    cfg.write_text('[optimizer]\npopsize = 6\nmaxiter = 3\n')
    proc = subprocess.Popen([sys.executable, "-m", "fbswarm", "run", str(cfg), "--quiet", "--no-refine",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not list(out.glob(".staging-*")) and proc.poll() is None:
            assert time.monotonic() < deadline, "no save began"
            time.sleep(0.005)
        for _ in range(signals):
            proc.send_signal(signal.SIGINT)
            time.sleep(0.05)
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    assert "Traceback" not in stderr, stderr
    if proc.returncode == 0:  # the save was over before the signal came: nothing to test
        pytest.skip("the run ended before Ctrl-C")
    assert proc.returncode == 130, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    names = sorted(p.name for p in out.iterdir())
    assert names[:2] == ["base_attitude.png", "base_position.png"] or names == ["result.json", "trajectory.csv"]
    json.loads((out / "result.json").read_text())


def test_a_folder_named_like_an_output_fails_before_the_search(tmp_path):
    out = tmp_path / "q"
    (out / "result.json").mkdir(parents=True)
    cfg = tmp_path / "slow.toml"
    cfg.write_text("[optimizer]\nmaxiter = 1000000\n")
    proc = run_cli("run", cfg, "--out", out, "--quiet", timeout=300)
    _one_line_error(proc)
    assert "result.json" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]


def test_the_move_of_an_output_set_is_all_or_nothing(tmp_path, monkeypatch):
    from fbswarm import output

    res = _tiny_plan()
    out = tmp_path / "o"
    res.save(out, plots=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    other = fb.plan(popsize=4, maxiter=1, refine=False, seed=7)
    real = os.replace
    calls = []

    def fail_second_placement(src, dst):
        if ".staging-" in str(src):
            calls.append(dst)
            if len(calls) == 2:
                raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", fail_second_placement)
    with pytest.raises(OSError):
        other.save(out, plots=False)
    monkeypatch.undo()
    assert len(calls) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # A folder that appears under an output's name after the check: nothing is moved.
    (out / "trajectory.csv").unlink()
    (out / "trajectory.csv").mkdir()
    with pytest.raises(fb.FbswarmError, match="trajectory.csv"):
        other.save(out, plots=False)
    assert (out / "result.json").read_bytes() == before["result.json"]


def test_a_closed_pipe_is_exit_141_without_a_message(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[optimizer]\npopsize = 4\nmaxiter = 1\n')
    out = tmp_path / "o"
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the first line (``run | head -1`` at its worst)
    try:
        proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(cfg), "--out", str(out), "--quiet",
                               "--no-refine"], stdout=w, stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(w)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == "", proc.stderr
    assert (out / "result.json").exists() and (out / "joints.png").exists()


# One exception type: every bad argument is an FbswarmError located at its name.

_R = fb.Robot.default()
_TH = [0, 0.5, 0, 1.0, 0, 0.5, 0]
_JOINT = fb.PlanningProblem("joint")


@pytest.mark.parametrize("make, loc", [
    (lambda: fb.JointTrajectory(_R, "abc", _TH), ("theta0",)),
    (lambda: fb.JointTrajectory(_R, ["a"] * 7, _TH), ("theta0",)),
    (lambda: fb.JointTrajectory(_R, _TH, _TH, coeffs="x"), ("coeffs",)),
    (lambda: fb.JointTrajectory(_R, _TH, _TH, coeffs=[[1, 2], [1]]), ("coeffs",)),
    (lambda: fb.JointTrajectory(_R, np.zeros((7, 1)), _TH), ("theta0",)),
    (lambda: fb.JointTrajectory(_R, None, _TH), ("theta0",)),
    (lambda: fb.JointTrajectory(_R, [True] * 7, _TH), ("theta0",)),
    (lambda: fb.JointTrajectory(None, _TH, _TH), ("robot",)),
    (lambda: fb.JointTrajectory(_R.to_dict(), _TH, _TH), ("robot",)),
    (lambda: fb.PaperTrajectory(_R, _TH, None, 10.0), ("beta",)),
    (lambda: fb.JointTrajectory(_R, _TH, _TH).evaluate("x"), ("t",)),
    (lambda: fb.functions.sphere("x"), ("x",)),
    (lambda: fb.plan(options="x", popsize=4, maxiter=1), ("options",)),
    (lambda: fb.plan(problem=5, popsize=4, maxiter=1), ("config",)),
    (lambda: fb.rollout(None, fb.JointTrajectory(_R, _TH, _TH)), ("robot",)),
    (lambda: fb.rollout(_R, None), ("traj",)),
    (lambda: fb.rollout(_R, fb.JointTrajectory(_R, _TH, _TH), method=None), ("method",)),
    (lambda: fb.kinematics(_R, _TH, base_quat="x"), ("base_quat",)),
    (lambda: fb.kinematics(_R, None), ("theta",)),
    (lambda: fb.base_twist(_R, _TH, None), ("dtheta",)),
    (lambda: fb.generalized_jacobian(5, _TH), ("robot",)),
    (lambda: fb.PlanningProblem("joint", weights={1: 2}), ("weights",)),
    (lambda: fb.Robot.from_urdf("tests/data/panda.urdf", base_link=5), ("base_link",)),
    (lambda: fb.Robot.load(5), ("path",)),
    (lambda: fb.PlanningProblem("joint").core("x"), ("x",)),
    (lambda: fb.PlanningProblem("joint").core.refine("x"), ("starts",)),
    (lambda: _JOINT.core.refine_beside([_JOINT.straight()], 5, [_JOINT.straight()], 3), ("other",)),
    (lambda: _JOINT.core.refine_beside([_JOINT.straight()], _JOINT.core, [[0.0] * 3], 3), ("other_starts", 0)),
    (lambda: _JOINT.core.refine_beside([_JOINT.straight()], _JOINT.core, [], 3), ("other_starts",)),
    (lambda: _JOINT.core.refine_beside([_JOINT.straight()], _JOINT.core, [_JOINT.straight()], 3, lift=2),
     ("lift",)),
    (lambda: fb.PlanningProblem("joint").core.multistart_starts(2, "x"), ("seed",)),
    (lambda: fb.PlanningProblem("joint").core.with_objective(5), ("objective",)),
    (lambda: fb.lambda_schedule(1.0, 10, 0.5, kind=5), ("kind",)),
])
def test_a_bad_argument_is_an_fbswarm_error_at_its_name(make, loc):
    with pytest.raises(fb.FbswarmError) as info:
        make()
    assert info.value.loc[:len(loc)] == loc, info.value
    assert "\n" not in str(info.value) and "ShapeError" not in str(info.value)
    # A TypeError too, for code that caught pyo3's.
    assert isinstance(info.value, TypeError) and isinstance(info.value, ValueError)


def test_bytes_paths_are_paths(tmp_path):
    path = os.fsencode(tmp_path / "r.json")
    _R.save(path)
    assert fb.Robot.load(path) == _R


def test_rows_of_no_coordinates_give_one_value_each():
    np.testing.assert_array_equal(fb.functions.sphere(np.zeros((3, 0))), np.zeros(3))


# Non-finite results from accepted input: bounded or refused.

def test_what_the_physics_carries_is_bounded():
    with pytest.raises(fb.FbswarmError) as info:
        fb.base_twist(_R, _TH, [1e308] * 7)
    assert info.value.loc == ("dtheta", 0)
    with pytest.raises(fb.FbswarmError) as info:
        fb.kinematics(_R, [1e308] * 7)
    assert info.value.loc == ("theta", 0)
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem("cartesian", target=([1e308] * 3, [1, 0, 0, 0]))
    assert info.value.loc[:2] == ("target", "position")
    with pytest.raises(fb.FbswarmError) as info:
        fb.kinematics(_R, _TH, base_pos=[1e300, 0, 0])
    assert info.value.loc == ("base_pos",)
    assert np.all(np.isfinite(fb.base_twist(_R, _TH, [1e6] * 7)))


@pytest.mark.parametrize("fun, vectorized", [
    (lambda x: True, False),
    (lambda x: None, False),
    (lambda x: np.bool_(True), False),
    (lambda x: "1.0", False),
    (lambda X: [None] * len(X), True),
    (lambda X: [True] * len(X), True),
])
def test_an_objective_that_returns_no_number_is_refused(fun, vectorized):
    with pytest.raises(fb.FbswarmError) as info:
        fb.minimize(fun, [(0, 1)] * 2, popsize=4, maxiter=2, vectorized=vectorized)
    assert info.value.loc == ("fun",)
    # Numbers of every kind are numbers.
    assert fb.minimize(lambda x: np.float32(x[0]), [(0, 1)], popsize=4, maxiter=2).fun >= 0
    assert fb.minimize(lambda X: np.arange(len(X)), [(0, 1)], popsize=4, maxiter=2, vectorized=True).fun == 0


def test_a_family_is_only_for_the_cartesian_problem():
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem("joint", family="paper")
    assert info.value.loc == ("family",)
    assert fb.PlanningProblem("cartesian", family="paper").family == "paper"


def test_a_json_robot_file_may_start_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "r.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(_R.to_dict()).encode())
    assert fb.Robot.load(path) == _R
    toml_path = tmp_path / "r.toml"
    _R.save(toml_path)
    toml_path.write_bytes(b"\xef\xbb\xbf" + toml_path.read_bytes())
    assert fb.Robot.load(toml_path) == _R


# From the moment the search ends, the plan is saved, whatever fails or is interrupted later.

TINY = """\
[scenario]
problem = "joint"
shape_terms = 1
{extra}
[optimizer]
popsize = 6
maxiter = {maxiter}
starts = 2
{robot}
[output]
plots = {plots}
"""


def _tiny(tmp_path, extra="", maxiter=4, robot="", plots="false"):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(extra=extra, maxiter=maxiter, robot=robot, plots=plots))
    return path


def test_fastest_without_finite_limits_is_refused_before_the_search(tmp_path, capsys, monkeypatch):
    from fbswarm import cli

    urdf = Path(__file__).parent / "data" / "panda.urdf"
    cfg = tmp_path / "panda.toml"
    # No acceleration limit in the URDF and none given; a search that would take minutes.
    cfg.write_text(f'[robot]\nurdf = "{urdf}"\ntip_link = "panda_hand_tcp"\n[scenario]\nproblem = "joint"\n'
                   'theta0 = [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.5]\nthetaf = [1.0, 0.3, -0.8, -1.2, 0.9, 2.4, -0.6]\n'
                   '[optimizer]\nmaxiter = 1000000\n')
    out = tmp_path / "o"

    def no_search(*args, **kwargs):
        raise AssertionError("the search started")

    monkeypatch.setattr(fb.planning, "plan", no_search)
    code = cli.main(["run", str(cfg), "--fastest", "--quiet", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "robot.joints[0].max_acceleration" in err and "panda.toml" in err, err
    assert not (out / "result.json").exists()
    d = fb.Robot.default().to_dict()
    d["joints"][3]["max_velocity"] = float("inf")
    with pytest.raises(fb.FbswarmError) as info:
        fb.planning.check_retimable(fb.config.from_dict({"robot": d}))
    assert info.value.loc == ("robot", "joints", 3, "max_velocity")


def test_a_motionless_path_keeps_its_plan_when_it_cannot_be_retimed(tmp_path, capsys):
    from fbswarm import cli

    cfg = _tiny(tmp_path, extra="thetaf = [0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0]\n")
    out = tmp_path / "o"
    code = cli.main(["run", str(cfg), "--fastest", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    result = json.loads((out / "result.json").read_text())
    if (out / "trajectory_fastest.csv").exists():  # the path moves a little: retimed
        assert code in (0, 3) and result["fastest"]["duration_s"] <= result["tf_min_s"] * (1 + 1e-9)
    else:  # it does not move at all: refused in one line, the plan saved
        assert code == cli.LATER_STEP_FAILED, err
        assert len(err) == 1 and err[0].startswith("error: trajectory_fastest.csv not written: "), err
        assert "does not move" in err[0]
    assert (out / "trajectory.csv").exists()


def test_a_still_path_is_refused_by_retime_in_words():
    r = fb.Robot.default()
    path = fb.JointTrajectory(r, _TH, _TH, tf=10.0)
    with pytest.raises(fb.FbswarmError, match="does not move") as info:
        fb.retime(path)
    assert info.value.loc == ("trajectory",)


def _sigint_then(real):
    def wrapper(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # the handler runs at the next bytecode
        return real(*args, **kwargs)

    return wrapper


@pytest.mark.parametrize("where, fastest", [("retimed", True), ("summary", True), ("summary", False),
                                            ("retimed_duration", False)])
def test_ctrl_c_right_after_the_search_keeps_the_plan(tmp_path, monkeypatch, capsys, where, fastest):
    from fbswarm import cli, planning

    cfg = _tiny(tmp_path)
    out = tmp_path / "o"
    real = getattr(planning.PlanResult, where)
    if isinstance(real, property):
        monkeypatch.setattr(planning.PlanResult, where, property(_sigint_then(real.fget)))
    else:
        monkeypatch.setattr(planning.PlanResult, where, _sigint_then(real))
    code = cli.main(["run", str(cfg), "--quiet", "--out", str(out), *(["--fastest"] if fastest else [])])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "saved in" in err and "Traceback" not in err, err
    result = json.loads((out / "result.json").read_text())
    assert np.isfinite(result["fitness"])
    assert (out / "trajectory.csv").exists()
    if fastest and where == "retimed":  # the retiming came to its end, and is saved with the plan
        assert (out / "trajectory_fastest.csv").exists() and "fastest" in result


def test_later_steps_that_fail_say_what_was_not_written(tmp_path, monkeypatch, capsys):
    import fbswarm.animate
    from fbswarm import cli, plotting

    def boom(*args, **kwargs):
        raise RuntimeError("the drawing failed")

    monkeypatch.setattr(plotting, "plan_figures", boom)
    monkeypatch.setattr(fbswarm.animate, "animate", lambda *a, **k: (_ for _ in ()).throw(OSError(28, "No space left")))
    cfg = _tiny(tmp_path, plots="true")
    out = tmp_path / "o"
    code = cli.main(["run", str(cfg), "--quiet", "--out", str(out), "--animate"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == cli.LATER_STEP_FAILED, err
    assert len(err) == 2, err
    assert err[0].startswith("error: joints.png, ") and "not written: the drawing failed" in err[0], err
    assert err[1].startswith("error: plan.gif not written: ") and "No space left" in err[1], err
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.csv"]


def test_a_closed_stdout_loses_nothing(tmp_path):
    cfg = _tiny(tmp_path)
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-m", "fbswarm", "run", str(cfg), "--quiet", "--out", str(out)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=300,
                          close_fds=True, preexec_fn=lambda: os.close(1))
    assert "Traceback" not in proc.stderr and proc.stderr == "", proc.stderr
    assert proc.returncode == 141
    assert (out / "result.json").exists()


def test_version_to_a_full_device_is_an_error():
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "fbswarm", "--version"], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "stdout" in lines[0], proc.stderr


# What is given and not used is said, not dropped.

def test_a_target_outside_the_cartesian_problem_is_refused_at_target():
    pose = ([1.0, 0.0, 1.5], [1.0, 0.0, 0.0, 0.0])
    for kw in (dict(problem="joint", thetaf=_TH), dict(problem="joint"), dict(problem="paper")):
        with pytest.raises(fb.FbswarmError) as info:
            fb.PlanningProblem(target=pose, **kw)
        assert info.value.loc == ("target",), info.value
    with pytest.raises(fb.FbswarmError) as info:
        fb.plan({"scenario": {"problem": "joint", "target": {"position": pose[0], "quat": pose[1]}}},
                popsize=4, maxiter=1)
    assert info.value.loc == ("scenario", "target")


def test_final_rotation_with_the_final_objective_is_said_to_be_unused(tmp_path):
    with pytest.warns(fb.FbswarmWarning, match="path objectives") as caught:
        prob = fb.PlanningProblem("joint", final_rotation=5)
    assert caught[0].message.loc == ("final_rotation",)
    assert prob.notes and prob.notes[0].startswith("final_rotation: ")
    cfg = fb.config.from_dict({"scenario": {"problem": "joint", "final_rotation": 5.0, "shape_terms": 1},
                               "optimizer": {"popsize": 4, "maxiter": 1, "refine": False}})
    with pytest.warns(fb.FbswarmWarning) as caught:
        res = fb.plan(cfg)
    assert caught[0].message.loc == ("scenario", "final_rotation")
    assert any("scenario.final_rotation" in w for w in res.summary()["warnings"])
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", fb.FbswarmWarning)
        fb.PlanningProblem("joint", objective="peak", final_rotation=5)  # used: no word


def test_a_peak_bound_below_the_least_final_rotation_is_an_infeasible_plan_not_an_error():
    # max_rotation 1e-3 deg cannot hold when no path found keeps the final rotation that low;
    # the fallback's own bound is not the user's error.
    cfg = {"scenario": {"problem": "joint", "shape_terms": 1, "objective": "peak", "max_rotation": 1e-3},
           "optimizer": {"popsize": 6, "maxiter": 4, "starts": 2}}
    res = fb.plan(cfg)
    assert not res.feasible
    assert res.summary()["violation"]["max_rotation_rad"] > 0


def test_save_takes_only_this_plans_retimed_motion(tmp_path):
    cfg = {"scenario": {"problem": "joint", "shape_terms": 1},
           "optimizer": {"popsize": 4, "maxiter": 1, "refine": False}}
    a = fb.plan(cfg, seed=1)
    b = fb.plan(cfg, seed=2)
    for fastest, match in ((b.retimed(), "another plan"), ("yes", "expected"), (5, "expected")):
        with pytest.raises(fb.FbswarmError, match=match) as info:
            a.save(tmp_path / "o", plots=False, fastest=fastest)
        assert info.value.loc == ("fastest",)
    assert not (tmp_path / "o").exists()
    a.save(tmp_path / "o", plots=False, fastest=a.retimed())
    saved = json.loads((tmp_path / "o" / "result.json").read_text())
    assert saved["fastest"]["tf_min_s"] == pytest.approx(saved["tf_min_s"])


@pytest.mark.parametrize("target", [
    {"position": [1.5, 0.5, 2.0], "quat": [1.0, 0.0, 0.0, 0.0]},
    {"position": [1.5, 0.5, 2.0], "rotation": np.eye(3).tolist()},
])
def test_a_target_mapping_is_a_pose(target):
    prob = fb.PlanningProblem("cartesian", target=target)
    np.testing.assert_allclose(prob.target[0], target["position"])
    fb.inverse_kinematics(_R, target, seeds=1, self_motion=False)


@pytest.mark.parametrize("target, loc", [
    ({"position": [1, 0, 1]}, ("target",)),
    ({"quat": [1, 0, 0, 0]}, ("target", "position")),
    ({"position": [1, 0, 1], "quat": [1, 0, 0, 0], "rotation": np.eye(3).tolist()}, ("target",)),
    ({"position": [1, 0, 1], "quat": [1, 0, 0, 0], "speed": 1}, ("target", "speed")),
    ({"position": "x", "quat": [1, 0, 0, 0]}, ("target", "position")),
    ({0: [1, 0, 1], 1: [1, 0, 0, 0]}, ("target", "0")),
])
def test_a_bad_target_mapping_is_an_fbswarm_error_at_its_key(target, loc):
    for make in (lambda: fb.inverse_kinematics(_R, target), lambda: fb.PlanningProblem("cartesian", target=target)):
        with pytest.raises(fb.FbswarmError) as info:
            make()
        assert info.value.loc == loc, info.value


def test_arguments_of_the_wrong_type_are_fbswarm_errors(tmp_path):
    from fbswarm import results

    with pytest.raises(fb.FbswarmError) as info:
        fb.front(5, workers=0, progress=False, out=tmp_path)
    assert info.value.loc == ("cfg",)
    with pytest.raises(fb.FbswarmError) as info:
        fb.front(None, workers=0, progress=False, out=5)
    assert info.value.loc == ("out",)
    for kw, loc in ((dict(trajectory=None), ("trajectory",)), (dict(trajectory="../x.csv"), ("trajectory",))):
        with pytest.raises(fb.FbswarmError) as info:
            results.read(tmp_path, **kw)
        assert info.value.loc == loc
    with pytest.raises(fb.FbswarmError) as info:
        results.read(None)
    assert info.value.loc == ("folder",)


def test_tampered_pickles_are_fbswarm_errors():
    import pickle

    res = fb.plan({"scenario": {"problem": "joint", "shape_terms": 1},
                   "optimizer": {"popsize": 4, "maxiter": 1, "refine": False}})
    back = pickle.loads(pickle.dumps(res))
    assert back.fitness == res.fitness and back.summary()["x"] == res.summary()["x"]
    state = res.__getstate__()
    for damage in (lambda s: s.pop("_rollout_args"), lambda s: s.pop("problem"),
                   lambda s: s.update(trajectory=None), lambda s: s.update(_rollout_args=(0, "rk4")),
                   lambda s: s.update(_rollout_args="x")):
        bad = dict(state)
        damage(bad)
        blank = fb.PlanResult.__new__(fb.PlanResult)
        with pytest.raises(fb.FbswarmError) as info:
            blank.__setstate__(bad)
        assert info.value.loc[0] == "pickle", info.value
    from fbswarm.planning import _rebuild_problem

    for args in ({"problem": "joint", "colour": 1}, ["joint"], {"problem": "joint", "tf": "long"}):
        with pytest.raises(fb.FbswarmError) as info:
            _rebuild_problem(args)
        assert info.value.loc[0] == "pickle", info.value


# Files that are not what they are named as.

def test_an_undecodable_config_names_its_file(tmp_path, capsys):
    from fbswarm import cli
    from fbswarm.sweep import load as load_sweep

    path = tmp_path / "latin1.toml"
    path.write_bytes(b'[scenario]\nproblem = "joint" # caf\xe9\n')
    with pytest.raises(fb.FbswarmError) as info:
        fb.config.load(path)
    assert info.value.file == str(path) and "UTF-8" in info.value.msg
    with pytest.raises(fb.FbswarmError) as info:
        load_sweep(path)
    assert info.value.file == str(path)
    assert cli.main(["run", str(path), "--quiet"]) == 2
    assert str(path) in capsys.readouterr().err


@pytest.mark.parametrize("content, words", [
    (b'<robot name="x"><link name="a"/></robot>\xff\xfe', "not UTF-8"),
    (b"<!DOCTYPE html>\n<html><head><title>Panda</title></head><body>robot</body></html>\n", "<html>"),
    (b"just some text\n", "no XML element"),
])
def test_a_file_that_is_not_a_urdf_is_said_so_at_urdf(tmp_path, content, words):
    path = tmp_path / "arm.urdf"
    path.write_bytes(content)
    with pytest.raises(fb.FbswarmError) as info:
        fb.Robot.from_urdf(path)
    assert info.value.loc == ("urdf",) and words in info.value.msg and "not a URDF" in info.value.msg
    assert info.value.file == str(path)
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[robot]\nurdf = "{path}"\n')
    with pytest.raises(fb.FbswarmError) as info:
        fb.config.load(cfg)
    assert info.value.loc == ("robot", "urdf") and "not a URDF" in info.value.msg


def test_a_non_string_key_is_located_at_the_key():
    with pytest.raises(fb.FbswarmError) as info:
        fb.config.from_dict({"scenario": {1: 2}})
    assert info.value.loc == ("scenario", "1") and "strings" in info.value.msg
    with pytest.raises(fb.FbswarmError) as info:
        fb.Robot.from_dict({**_R.to_dict(), (1, 2): 3})
    assert "?" not in info.value.field and info.value.loc[0] == "(1, 2)"


def test_messages_say_what_was_given(tmp_path):
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem("joint", objective="peak", max_rotation=5e-324)
    assert info.value.loc == ("max_rotation",) and "5e-324" in info.value.msg and "got 0" not in info.value.msg
    cfg = tmp_path / "nan.toml"
    cfg.write_text('[scenario]\nproblem = "cartesian"\n[scenario.target]\nposition = [1.0, 0.0, 1.0]\n'
                   'rotation = [[nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n')
    with pytest.raises(fb.FbswarmError) as info:
        fb.config.load(cfg)
    assert info.value.loc == ("scenario", "target", "rotation", 0, 0) and "finite" in info.value.msg
    proc = run_python("""
        import fbswarm as fb
        try:
            fb.plan({"scenario": {"problem": "joint"}, "optimizer": {"popsize": 4, "maxiter": 1}})
        except fb.FbswarmError as e:
            print("LOC", e.field)
        """, env={"RAYON_NUM_THREADS": "abc"})
    assert "LOC RAYON_NUM_THREADS\n" in proc.stdout, proc.stdout + proc.stderr


def test_a_killed_save_leaves_nothing_behind_the_next_one(tmp_path):
    # A run killed outright (kill -9) in its save leaves its staging folder; the next save into
    # the folder removes it, and leaves alone the staging folder of a save at work.
    out = tmp_path / "o"
    proc = run_python(f"""
        import os, fbswarm as fb
        from fbswarm import output
        res = fb.plan({{"scenario": {{"problem": "joint", "shape_terms": 1}},
                        "optimizer": {{"popsize": 4, "maxiter": 1, "refine": False}}}})
        with output.output_set({str(out)!r}) as stage:
            (stage / "result.json").write_text("partial")
            os.kill(os.getpid(), 9)
        """, limit=False)
    assert proc.returncode == -9, proc.stderr
    assert len(list(out.glob(".staging-*"))) == 1
    (out / ".previous-abc").mkdir()
    from fbswarm import output

    with output.output_set(out) as busy:  # a save at work, while another one cleans up
        res = fb.plan({"scenario": {"problem": "joint", "shape_terms": 1},
                       "optimizer": {"popsize": 4, "maxiter": 1, "refine": False}})
        res.save(out, plots=False)
        assert list(out.glob(".staging-*")) == [busy] and not list(out.glob(".previous-*"))
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.csv"]
