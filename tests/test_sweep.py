"""Sweeps: items, keys, resume, failures, the table, and Dask against a sequential run."""

import importlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import cli, config

#: The module (``fbswarm.sweep`` the attribute is the function ``sweep``).
sweep = importlib.import_module("fbswarm.sweep")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Columns that differ between runs of the same items (wall-clock time).
TIMING = {"elapsed_s"}


def fast_base(folder: Path, refine: bool = False) -> Path:
    """examples/joint.toml with a tiny budget."""
    text = (EXAMPLES / "joint.toml").read_text()
    text = text.replace("popsize = 30\nmaxiter = 100",
                        f"popsize = 6\nmaxiter = 3\nrefine = {'true' if refine else 'false'}\nstarts = 2")
    assert "popsize = 6" in text
    path = folder / "base.toml"
    path.write_text(text)
    return path


def write_sweep(folder: Path, axes: str, base: str = 'base = "base.toml"\n', extra: str = "") -> Path:
    fast_base(folder)
    path = folder / "sweep.toml"
    path.write_text(f"{base}{extra}[axes]\n{axes}")
    return path


SIX = '"scenario.tf" = [10.0, 12.0]\n"optimizer.seed" = "1..3"\n'


def comparable(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.fixture(scope="module")
def client():
    pytest.importorskip("distributed")
    from distributed import Client

    cluster = sweep.local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def sequential(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seq")
    spec = sweep.load(write_sweep(folder, SIX))
    res = fb.sweep(spec, workers=0, out=folder / "out", progress=False)
    return spec, res


def test_six_items_product_with_axis_columns_named_as_in_the_file(sequential):
    spec, res = sequential
    assert len(spec.items) == 6 and res.ran == 6 and res.skipped == 0
    assert [(r["scenario.tf"], r["optimizer.seed"]) for r in res.table] == [
        (tf, s) for tf in (10.0, 12.0) for s in (1, 2, 3)]
    assert len({r["key"] for r in res.table}) == 6
    row = res.table[0]
    assert row["error"] is None and isinstance(row["feasible"], bool)
    for col in ("tf_min_s", "base_attitude_change_rad", "fitness", "nfev", "elapsed_s", "method",
                "seed", "violation.velocity"):
        assert col in row, col
    assert len(json.loads(row["x"])) > 0
    assert (res.out / "sweep.csv").exists() and (res.out / "summary.png").exists()
    assert (res.out / "axis_scenario.tf.png").exists()


def test_keys_are_stable_and_readable(tmp_path):
    a = sweep.load(write_sweep(tmp_path, SIX)).items
    b = sweep.load(write_sweep(tmp_path, SIX)).items
    assert [i.key for i in a] == [i.key for i in b]
    assert a[0].key.startswith("tf10.0_seed1-")
    # Another base config gives other keys: a rerun plans again instead of resuming.
    path = write_sweep(tmp_path, SIX)
    (tmp_path / "base.toml").write_text((tmp_path / "base.toml").read_text().replace("maxiter = 3", "maxiter = 4"))
    c = sweep.load(path).items
    assert all(x.key != y.key for x, y in zip(a, c))


def test_rayon_threads_is_one_in_the_local_workers(client):
    assert client.submit(os.getenv, "RAYON_NUM_THREADS", pure=False).result() == "1"
    assert set(client.run(os.getenv, "RAYON_NUM_THREADS").values()) == {"1"}


def test_dask_table_equals_the_sequential_table(client, sequential, tmp_path):
    spec, seq = sequential
    res = fb.sweep(spec, client, out=tmp_path / "out", progress=False)
    assert res.ran == 6
    assert comparable(res.table) == comparable(seq.table)
    if seq.files[-1].suffix == ".parquet":
        assert comparable(sweep.read_table(res.out / "sweep.parquet")) == comparable(
            sweep.read_table(seq.out / "sweep.parquet"))


def test_a_scheduler_address_runs_the_sweep_on_that_cluster(client, sequential, tmp_path):
    spec, seq = sequential
    res = fb.sweep(spec, scheduler=client.scheduler.address, out=tmp_path / "out", progress=False,
                   plots=False)
    assert res.ran == 6 and comparable(res.table) == comparable(seq.table)
    assert client.submit(os.getpid, pure=False).result() != os.getpid()  # the cluster is still up


def test_batches_give_the_same_table(client, sequential, tmp_path):
    spec, seq = sequential
    res = fb.sweep(spec, client, out=tmp_path / "out", batch=2, progress=False)
    assert res.ran == 6
    assert comparable(res.table) == comparable(seq.table)


def test_an_item_is_the_plan_of_its_config_bit_for_bit(tmp_path):
    fast_base(tmp_path, refine=True)
    (tmp_path / "sweep.toml").write_text('base = "base.toml"\n[axes]\n"scenario.tf" = [12.0]\n'
                                         '"optimizer.seed" = [5]\n')
    res = fb.sweep(tmp_path / "sweep.toml", workers=0, out=tmp_path / "out", progress=False, plots=False)
    cfg = config.load(tmp_path / "base.toml")
    cfg.tf, cfg.seed = 12.0, 5
    ref = fb.plan(cfg)
    row = res.table[0]
    assert json.loads(row["x"]) == ref.x.tolist()
    assert row["fitness"] == ref.fitness
    assert row["base_attitude_change_rad"] == ref.summary()["base_attitude_change_rad"]


def test_resume_runs_only_the_missing_items(tmp_path):
    spec = sweep.load(write_sweep(tmp_path, SIX))
    first = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert first.ran == 6
    gone = [spec.items[1].key, spec.items[4].key]
    for key in gone:
        (tmp_path / "out" / "items" / f"{key}.json").unlink()
    again = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert (again.ran, again.skipped) == (2, 4)
    assert comparable(again.table) == comparable(first.table)
    for key in gone:
        assert (tmp_path / "out" / "items" / f"{key}.json").exists()


def test_a_bad_item_is_recorded_and_the_others_succeed(tmp_path):
    spec = sweep.load(write_sweep(tmp_path, '"scenario.tf" = [10.0, -1.0]\n"optimizer.seed" = [1, 2]\n'))
    res = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False)
    bad = [r for r in res.table if r["scenario.tf"] == -1.0]
    good = [r for r in res.table if r["scenario.tf"] == 10.0]
    assert len(bad) == 2 and len(good) == 2 and res.failed == 2
    for r in bad:
        assert r["error"].startswith("ConfigError: ") and "scenario.tf" in r["error"]
        assert r["key"] in r["error"]
        rec = json.loads((res.out / "items" / f"{r['key']}.json").read_text())
        assert set(rec) == {"key", "params", "error"} and rec["params"]["scenario.tf"] == -1.0
    assert all(r["error"] is None and r["fitness"] is not None for r in good)


@pytest.mark.parametrize("axes, base, field", [
    ('"scenario.tff" = [1.0]\n', 'base = "base.toml"\n', 'axes."scenario.tff"'),
    ('"optimizer.seed" = "1..x"\n', 'base = "base.toml"\n', 'axes."optimizer.seed"'),
    ('"optimizer.seed" = [1]\n', "", "base"),
    ('"scenario.weights.speed" = [1.0]\n', 'base = "base.toml"\n', 'axes."scenario.weights.speed"'),
])
def test_a_malformed_sweep_file_gives_one_line_and_exit_2(tmp_path, capsys, axes, base, field):
    path = write_sweep(tmp_path, axes, base=base)
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and field in err and str(path) in err


def test_zip_of_unequal_axes_names_them(tmp_path):
    path = write_sweep(tmp_path, SIX, extra='mode = "zip"\n')
    with pytest.raises(sweep.SweepError, match=r"scenario\.tf: 2, optimizer\.seed: 3"):
        sweep.load(path)
    ok = write_sweep(tmp_path, '"scenario.tf" = [10.0, 12.0]\n"optimizer.seed" = [4, 5]\n', extra='mode = "zip"\n')
    assert [i.params for i in sweep.load(ok).items] == [
        {"scenario.tf": 10.0, "optimizer.seed": 4}, {"scenario.tf": 12.0, "optimizer.seed": 5}]


def test_sampled_targets_are_reachable_and_deterministic(tmp_path):
    axes = 'targets = {sample = 5, seed = 7, around = "workspace"}\n'
    items = sweep.load(write_sweep(tmp_path, axes)).items
    again = sweep.load(write_sweep(tmp_path, axes)).items
    other = sweep.load(write_sweep(tmp_path, axes.replace("seed = 7", "seed = 8"))).items
    assert len(items) == 5 and [i.params for i in items] == [i.params for i in again]
    assert items[0].params != other[0].params
    robot = fb.Robot.default()
    positions = set()
    for it in items:
        t = it.params["targets"]
        theta = np.array(t["theta"])
        assert np.all(theta >= robot.lower_limits) and np.all(theta <= robot.upper_limits)
        k = fb.kinematics(robot, theta)
        assert np.allclose(k.ee_pos, t["position"]) and np.allclose(k.ee_quat, t["quat"])
        cfg = config.from_dict(sweep.item_config(sweep.load(tmp_path / "sweep.toml").base, it.params))
        assert cfg.problem == "cartesian" and cfg.target_position == t["position"]
        positions.add(tuple(t["position"]))
    assert len(positions) == 5


def test_robot_axis_and_the_cli(tmp_path, capsys):
    path = write_sweep(tmp_path, '"robot.base.mass" = [300.0, 500.0]\n')
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert "2 items: 2 run now, 0 done before" in capsys.readouterr().out
    rows = sweep.read_table(tmp_path / "out" / "sweep.csv")
    assert [r["robot.base.mass"] for r in rows] == ["300.0", "500.0"]
    assert rows[0]["error"] == "" and rows[0]["base_attitude_change_rad"] != rows[1]["base_attitude_change_rad"]


def test_the_example_sweep_file_loads():
    spec = sweep.load(EXAMPLES / "sweeps" / "joint.toml")
    assert len(spec.items) == 30 and list(spec.axes) == ["scenario.tf", "optimizer.seed"]
    assert spec.base["scenario"]["problem"] == "joint"


# Hostile sweep files: bounded sizes, mixed kinds, bad worker counts, failed items.

@pytest.mark.parametrize("axes, field", [
    ('"optimizer.seed" = "1..1000000000"\n', 'axes."optimizer.seed"'),
    ('"optimizer.seed" = "1..1000"\n"optimizer.popsize" = "2..1000"\n', "axes"),
    ('targets = {sample = 1000000000}\n', 'axes."targets".sample'),
])
def test_sweep_sizes_are_bounded_before_the_items_are_made(tmp_path, capsys, axes, field):
    path = write_sweep(tmp_path, axes)
    with pytest.raises(sweep.SweepError) as info:
        sweep.load(path)
    assert info.value.field.startswith(field) and str(sweep.MAX_ITEMS) in info.value.msg
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1


def test_an_axis_of_mixed_kinds_is_refused_before_any_item(tmp_path, capsys):
    path = write_sweep(tmp_path, '"scenario.tf" = ["ten", 10.0]\n')
    with pytest.raises(sweep.SweepError) as info:
        sweep.load(path)
    assert info.value.loc == ("axes", "scenario", "tf", 0) or 'axes."scenario.tf"[0]' in str(info.value)
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    # An axis the base config does not set: its values are of one kind among themselves.
    path = write_sweep(tmp_path, '"optimizer.options.w" = [0.5, "x"]\n')
    with pytest.raises(sweep.SweepError, match=r"\[1\]"):
        sweep.load(path)


def test_a_table_of_mixed_values_is_written_as_text(tmp_path):
    pytest.importorskip("pyarrow")
    rows = [{"a": 1.0, "b": "x", "error": None}, {"a": "ten", "b": None, "error": "ConfigError: …"},
            {"a": True, "b": "y", "error": None}]
    files = sweep.write_table(None, rows, tmp_path)
    back = sweep.read_table(files[-1])
    assert [r["a"] for r in back] == ["1.0", "ten", "True"] and [r["b"] for r in back] == ["x", None, "y"]


def test_bad_worker_counts_are_one_line_errors_before_dask_starts(tmp_path, capsys):
    path = write_sweep(tmp_path, '"optimizer.seed" = [1]\n')
    for bad in (-1, True, 10**6):
        with pytest.raises(fb.FbswarmError) as info:
            fb.sweep(path, workers=bad, out=tmp_path / "out", progress=False)
        assert info.value.loc == ("workers",)
    assert cli.main(["sweep", str(path), "--workers", "-1", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "workers" in err and err.count("\n") == 1


def test_a_sweep_with_failed_items_exits_4_and_counts_them(tmp_path, capsys):
    path = write_sweep(tmp_path, '"scenario.tf" = [10.0, -1.0]\n')
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "out"), "--quiet"]) == 4
    captured = capsys.readouterr()
    assert "1 failed" in captured.out and "1 of 2 items failed" in captured.err
    # All done and none failed: 0.
    path = write_sweep(tmp_path, '"scenario.tf" = [10.0]\n')
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(tmp_path / "ok"), "--quiet"]) == 0


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_and_duplicates_no_item(tmp_path):
    """kill -9 of a worker process while it plans: Dask runs its task again elsewhere (the
    nanny starts a new worker), and the table equals a clean run's."""
    pytest.importorskip("distributed")
    import signal
    import threading
    import time

    from distributed import Client

    base = fast_base(tmp_path)
    base.write_text(base.read_text().replace("popsize = 6\nmaxiter = 3", "popsize = 30\nmaxiter = 150"))
    path = tmp_path / "sweep.toml"
    path.write_text('base = "base.toml"\n[axes]\n"optimizer.seed" = "1..6"\n')
    spec = sweep.load(path)
    clean = fb.sweep(spec, workers=0, out=tmp_path / "clean", progress=False, plots=False)
    cluster = sweep.local_cluster(2)
    client = Client(cluster)
    outcome = {}

    def run():
        try:
            outcome["res"] = fb.sweep(spec, client, out=tmp_path / "out", progress=False, plots=False)
        except BaseException as exc:  # noqa: BLE001 - reported below
            outcome["exc"] = exc

    thread = threading.Thread(target=run)
    killed = None
    try:
        thread.start()
        deadline = time.monotonic() + 300
        while killed is None and thread.is_alive():
            assert time.monotonic() < deadline, "no task was ever processing"
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy:
                pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = pid
            else:
                time.sleep(0.01)
        thread.join(timeout=600)
        assert not thread.is_alive(), "the sweep did not finish"
    finally:
        client.close()
        cluster.close()
        thread.join(timeout=60)
    assert killed is not None, "the sweep ended before a worker could be killed"
    assert "exc" not in outcome, outcome.get("exc")
    res = outcome["res"]
    keys = [r["key"] for r in res.table]
    assert len(keys) == len(set(keys)) == 6
    assert sorted(p.name for p in (tmp_path / "out" / "items").iterdir()) == sorted(f"{k}.json" for k in keys)
    assert comparable(res.table) == comparable(clean.table)


def test_a_value_given_twice_on_an_axis_is_refused(tmp_path):
    with pytest.raises(sweep.SweepError, match=r"given twice") as info:
        sweep.load(write_sweep(tmp_path, '"scenario.tf" = [10.0, 12.0, 10.0]\n'))
    assert '"scenario.tf"[2]' in str(info.value) or info.value.loc[-1] == 2


def test_a_seed_beyond_int64_does_not_fail_the_table(tmp_path):
    pytest.importorskip("pyarrow")
    rows = [{"optimizer.seed": 2**64 - 1, "key": "a"}, {"optimizer.seed": 1, "key": "b"}]
    files = sweep.write_table(None, rows, tmp_path)
    assert [r["optimizer.seed"] for r in sweep.read_table(files[-1])] == [str(2**64 - 1), "1"]


# Damaged item records: planned again, never a traceback nor a row the sweep did not plan.

def _two_items(tmp_path):
    spec = sweep.load(write_sweep(tmp_path, '"scenario.tf" = [10.0, 12.0]\n'))
    first = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert first.ran == 2 and first.failed == 0
    return spec, first


@pytest.mark.parametrize("damage", [
    "[]", "5", '"text"', "{not json", "", '{"key": "x"}',
    '{"key": "%(key)s", "params": {"scenario.tf": 999.0}, "error": null, "feasible": true}',
    '{"key": "%(key)s", "params": {"scenario.tf": 10.0}, "error": null}',
    '{"key": "%(key)s", "params": {"scenario.tf": 10.0}, "error": 5}',
])
def test_a_damaged_item_record_is_planned_again(tmp_path, damage):
    spec, first = _two_items(tmp_path)
    key = spec.items[0].key
    path = tmp_path / "out" / "items" / f"{key}.json"
    path.write_text(damage % {"key": key} if "%(key)s" in damage else damage)
    with pytest.warns(fb.FbswarmWarning, match="planned again") as caught:
        again = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert caught[0].message.file == str(path)
    assert (again.ran, again.skipped, again.failed) == (1, 1, 0)
    assert comparable(again.table) == comparable(first.table)
    sweep.read_record(path, spec.items[0])  # sound again


def test_a_record_cannot_add_a_row_nor_change_an_axis(tmp_path):
    spec, first = _two_items(tmp_path)
    path = tmp_path / "out" / "items" / f"{spec.items[0].key}.json"
    rec = json.loads(path.read_text())
    rec["scenario.tf"] = 999.0  # an edited record: the axis value is the item's
    path.write_text(json.dumps(rec))
    again = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert again.ran == 0 and [r["scenario.tf"] for r in again.table] == [10.0, 12.0]
    # A record damaged after the check is a failed row naming its file.
    path.write_text("[]")
    rows = sweep.collect(spec, tmp_path / "out")
    assert rows[0]["error"].startswith("damaged record: ") and str(path) in rows[0]["error"]
    assert rows[0]["scenario.tf"] == 10.0


def test_the_cli_resumes_over_a_damaged_record_and_rewrites_the_table(tmp_path, capsys):
    path = write_sweep(tmp_path, '"scenario.tf" = [10.0, 12.0]\n')
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet"]) == 0
    item = sorted((out / "items").iterdir())[0]
    item.write_text("[]")
    (out / "sweep.csv").unlink()
    assert cli.main(["sweep", str(path), "--workers", "0", "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "1 run now, 1 done before" in captured.out
    assert str(item) in captured.err and "Traceback" not in captured.err
    assert len(sweep.read_table(out / "sweep.csv")) == 2


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                     lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                     max_leaves=8)


@pytest.fixture(scope="module")
def planned_twice(tmp_path_factory):
    """A sweep of two items, planned once: each example damages a copy of its folder."""
    tmp_path = tmp_path_factory.mktemp("planned")
    spec, _ = _two_items(tmp_path)
    return tmp_path


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_damage_to_item_records_never_breaks_a_resume(tmp_path_factory, planned_twice, data):
    import shutil

    tmp_path = tmp_path_factory.mktemp("damage")
    shutil.copytree(planned_twice, tmp_path, dirs_exist_ok=True)
    spec = sweep.load(tmp_path / "sweep.toml")
    key = spec.items[1].key
    path = tmp_path / "out" / "items" / f"{key}.json"
    rec = json.loads(path.read_text())
    how = data.draw(st.sampled_from(["replace", "field", "drop", "bytes"]))
    if how == "replace":
        path.write_text(json.dumps(data.draw(_JSON)))
    elif how == "field":
        rec[data.draw(st.sampled_from(sorted(rec)))] = data.draw(_JSON)
        path.write_text(json.dumps(rec))
    elif how == "drop":
        rec.pop(data.draw(st.sampled_from(sorted(rec))))
        path.write_text(json.dumps(rec))
    else:
        raw = path.read_bytes()
        cut = data.draw(st.integers(0, len(raw)))
        path.write_bytes(raw[:cut] + data.draw(st.binary(max_size=8)))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fb.FbswarmWarning)
        again = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert [r["scenario.tf"] for r in again.table] == [10.0, 12.0]
    assert again.ran in (0, 1) and again.failed == 0
    for it in spec.items:
        sweep.read_record(tmp_path / "out" / "items" / f"{it.key}.json", it)


def test_an_error_written_into_a_plans_record_is_damage_planned_again(tmp_path_factory, planned_twice):
    """A planned item's record whose error field was overwritten (found by the test above):
    it holds a plan's fields beside an error, so it is damaged and planned again, not counted
    as a failed item."""
    import shutil

    tmp_path = tmp_path_factory.mktemp("error_field")
    shutil.copytree(planned_twice, tmp_path, dirs_exist_ok=True)
    spec = sweep.load(tmp_path / "sweep.toml")
    path = tmp_path / "out" / "items" / f"{spec.items[1].key}.json"
    rec = json.loads(path.read_text())
    rec["error"] = "0"
    path.write_text(json.dumps(rec))
    with pytest.raises(fb.FbswarmError, match="records only its error") as e:
        sweep.read_record(path, spec.items[1])
    assert e.value.loc == ("error",)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fb.FbswarmWarning)
        again = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    assert again.ran == 1 and again.failed == 0


def test_equal_numbers_on_an_axis_are_one_value(tmp_path):
    for values in ("[10, 10.0]", "[10.0, 12.0, 10]"):
        with pytest.raises(sweep.SweepError, match=r"given twice"):
            sweep.load(write_sweep(tmp_path, f'"scenario.tf" = {values}\n'))
    with pytest.raises(sweep.SweepError, match=r"given twice"):
        sweep.load(write_sweep(tmp_path, '"scenario.theta0" = [[0, 0.5, 0, 1, 0, 0.5, 0], '
                                          '[0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0]]\n'))
    assert len(sweep.load(write_sweep(tmp_path, '"optimizer.refine" = [true, false]\n')).items) == 2


@pytest.mark.parametrize("axis, words", [
    ('"robot.joints.99.link.mass"', "7 entries"),
    ('"robot.joints.x.link.mass"', "index"),
    ('"robot.base.colour"', "unknown robot field"),
    ('"robot.base.mass.value"', "is a value"),
])
def test_a_robot_axis_that_names_no_field_is_refused_before_any_item(tmp_path, axis, words):
    with pytest.raises(sweep.SweepError, match=words) as info:
        sweep.load(write_sweep(tmp_path, f"{axis} = [1.0, 2.0]\n"))
    assert info.value.loc[0] == "axes"
    assert len(sweep.load(write_sweep(tmp_path, '"robot.joints.6.link.mass" = [1.0, 2.0]\n')).items) == 2


@pytest.mark.slow
def test_the_items_keep_the_warnings_of_a_urdf_base(tmp_path):
    urdf = Path(__file__).parent / "data" / "panda.urdf"
    (tmp_path / "base.toml").write_text(
        f'[robot]\nurdf = "{urdf}"\ntip_link = "panda_hand_tcp"\nmax_velocity = 0.5\n'
        '[scenario]\nproblem = "joint"\ntheta0 = [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.5]\n'
        'thetaf = [1.0, 0.3, -0.8, -1.2, 0.9, 2.4, -0.6]\nshape_terms = 1\n'
        '[optimizer]\npopsize = 4\nmaxiter = 1\nrefine = false\n')
    (tmp_path / "sweep.toml").write_text('base = "base.toml"\n[axes]\n"scenario.tf" = [20.0, 30.0]\n')
    with pytest.warns(fb.FbswarmWarning):
        spec = sweep.load(tmp_path / "sweep.toml")
    assert spec.warnings
    res = fb.sweep(spec, workers=0, out=tmp_path / "out", progress=False, plots=False)
    for r in res.table:
        assert "max_acceleration" in r["warnings"], r["warnings"]
    with pytest.warns(fb.FbswarmWarning):
        front = fb.front(tmp_path / "base.toml", tf=(20.0, 30.0), points=2, workers=0, out=tmp_path / "f",
                         progress=False)
    rec = json.loads((tmp_path / "f" / "items" / f"{front.rows[0]['key']}.json").read_text())
    assert any("max_acceleration" in w for w in rec["warnings"])
