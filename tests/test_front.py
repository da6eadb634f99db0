"""The disturbance-duration front."""

import json

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import config

SMALL = {"scenario": {"problem": "joint", "shape_terms": 1, "objective": "peak"},
         "optimizer": {"popsize": 6, "maxiter": 4, "starts": 2, "seed": 3}}


@pytest.mark.slow
def test_each_point_of_the_front_is_the_plan_at_its_duration(tmp_path):
    res = fb.front(SMALL, tf=(12.0, 30.0), points=2, workers=0, out=tmp_path, progress=False)
    assert [r["tf_s"] for r in res.rows] == [12.0, 30.0]
    assert all(p.exists() for p in res.files) and (tmp_path / "front.png").exists()
    text = (tmp_path / "front.csv").read_text().splitlines()
    assert text[0].startswith("tf_s,feasible,objective_case,peak_rotation_deg") and len(text) == 3
    # The point at 30 s, bit for bit as plan() gives it at that t_f.
    cfg = config.from_dict({**SMALL, "scenario": {**SMALL["scenario"], "tf": 30.0}})
    direct = fb.plan(cfg)
    rec = json.loads((tmp_path / "items" / f"{res.rows[1]['key']}.json").read_text())
    assert np.array_equal(np.array(rec["x"]), direct.x)
    assert res.rows[1]["peak_rotation_deg"] == np.degrees(direct.peak_rotation)
    # Each point's path retimed to its minimum time: never longer than its uniform t_f,min.
    assert res.rows[1]["retimed_duration_s"] == direct.retimed_duration
    assert all(0 < r["retimed_duration_s"] <= r["tf_min_s"] * (1 + 1e-9) for r in res.rows)
    assert "retimed_duration_s" in text[0].split(",")


#: A case built to tempt the front to rise: with this small search the fresh plan at 32 s
#: (20.8 deg) is worse than the one at 30 s (18.2 deg), both feasible.
TEMPTING = {"scenario": {"problem": "joint", "shape_terms": 3, "objective": "peak"},
            "optimizer": {"popsize": 6, "maxiter": 3, "starts": 2, "seed": 1}}


@pytest.mark.slow
def test_the_front_never_rises_with_tf_where_a_fresh_search_would(tmp_path):
    res = fb.front(TEMPTING, tf=(30.0, 32.0), points=2, workers=0, out=tmp_path, progress=False)
    fresh = [json.loads((tmp_path / "items" / f"{r['key']}.json").read_text()) for r in res.rows]
    # The temptation: each duration's own search, the longer one in a worse basin.
    assert all(f["feasible"] for f in fresh)
    assert fresh[1]["base_peak_rotation_rad"] > fresh[0]["base_peak_rotation_rad"] + np.radians(1.0)
    # The front: the longer duration's plan is the shorter one's path (or better), never worse
    # (a path carried as it is turns the base alike up to the rounding of its rollout).
    assert all(r["feasible"] for r in res.rows)
    assert res.rows[1]["peak_rotation_deg"] <= res.rows[0]["peak_rotation_deg"] * (1 + 1e-12)
    assert res.rows[1]["path_from_tf_s"] == 30.0
    # The shorter duration keeps its own plan, or a better one from the longer's path.
    assert res.rows[0]["path_from_tf_s"] in (None, 32.0)
    assert res.rows[0]["peak_rotation_deg"] <= np.degrees(fresh[0]["base_peak_rotation_rad"]) * (1 + 1e-12)
    # The warm plan is a plan of the 32 s problem: it reproduces from its record.
    rec = json.loads((tmp_path / res.rows[1]["record"]).read_text())
    prob = fb.PlanningProblem.from_config(config.from_dict(rec["config"]))
    assert prob.tf == 32.0 and prob.feasibility(rec["x"])["feasible"]
    assert "warm start" in rec["message"]
    # The report of the front shows that plan at 32 s, not the fresh search's.
    from fbswarm import report

    shown = report._front_point(tmp_path, 32.0)
    assert shown.summary["x"] == rec["x"]


@pytest.mark.parametrize("kwargs, loc", [
    ({"points": 0}, ("points",)),
    ({"points": True}, ("points",)),
    ({"tf": (20.0, 10.0)}, ("tf",)),
    ({"tf": "10..20"}, ("tf",)),
    ({"objective": "mean"}, ("objective",)),
])
def test_bad_front_arguments_name_their_key(kwargs, loc, tmp_path):
    with pytest.raises(fb.FbswarmError) as err:
        fb.front(SMALL, out=tmp_path, workers=0, progress=False, **kwargs)
    assert err.value.loc == loc


@pytest.mark.parametrize("args", [["--tf", "1e-9..1e-8"], ["--tf", "1e10..1e11"]])
def test_durations_the_schema_refuses_are_refused_before_any_point(tmp_path, capsys, args):
    from fbswarm import cli

    cfg = tmp_path / "c.toml"
    cfg.write_text('[scenario]\nproblem = "joint"\nshape_terms = 1\n[optimizer]\npopsize = 6\nmaxiter = 4\n')
    out = tmp_path / "f"
    assert cli.main(["front", str(cfg), *args, "--workers", "0", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: tf: "), err
    assert not (out / "front.csv").exists() and not (out / "items").exists()


def test_an_objective_the_problem_refuses_is_refused_before_any_point(tmp_path):
    from pathlib import Path

    paper = Path(__file__).resolve().parent.parent / "examples" / "paper.toml"
    with pytest.raises(fb.FbswarmError) as err:
        fb.front(paper, objective="peak", points=2, workers=0, out=tmp_path, progress=False)
    assert err.value.loc == ("objective",)
    assert not (tmp_path / "items").exists()


def test_failed_points_exit_4(tmp_path, capsys, monkeypatch):
    from fbswarm import cli, planning

    real = planning.plan

    def fail_long(cfg, *a, **k):  # the 30 s point fails in its plan
        if cfg.tf > 20:
            raise RuntimeError("the solver broke")
        return real(cfg, *a, **k)

    monkeypatch.setattr(planning, "plan", fail_long)
    cfg = tmp_path / "c.toml"
    cfg.write_text('[scenario]\nproblem = "joint"\nshape_terms = 1\n[optimizer]\npopsize = 4\nmaxiter = 1\n'
                   'refine = false\n')
    code = cli.main(["front", str(cfg), "--tf", "10..30", "--points", "2", "--workers", "0", "--quiet",
                     "--out", str(tmp_path / "f")])
    captured = capsys.readouterr()
    assert code == 4, captured.err
    assert "1 of 2 points failed" in captured.err
    rows = json.loads((tmp_path / "f" / "front.json").read_text())["rows"]
    assert [r["error"] is None for r in rows] == [True, False]


def test_the_front_files_are_written_as_one_set(tmp_path, monkeypatch):
    import os
    import signal
    import time

    from fbswarm import plotting

    args = dict(tf=(10.0, 12.0), points=2, workers=0, out=tmp_path, progress=False)
    cfg = {"scenario": {"problem": "joint", "shape_terms": 1},
           "optimizer": {"popsize": 4, "maxiter": 1, "refine": False}}
    fb.front(cfg, **args)
    before = {n: (tmp_path / n).read_bytes() for n in ("front.csv", "front.json", "front.png")}
    real = plotting.front_figure

    def interrupted(*a, **k):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        return real(*a, **k)

    monkeypatch.setattr(plotting, "front_figure", interrupted)
    with pytest.raises(KeyboardInterrupt):
        fb.front(cfg, **{**args, "tf": (10.0, 14.0), "points": 3})
    # The previous set, whole: no front.csv of three points beside the old plot.
    assert {n: (tmp_path / n).read_bytes() for n in before} == before
    assert not list(tmp_path.glob(".staging-*"))


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_TINY = {"scenario": {"problem": "joint", "shape_terms": 1},
         "optimizer": {"popsize": 4, "maxiter": 1, "refine": False, "seed": 3}}


@pytest.fixture(scope="module")
def planned_front(tmp_path_factory):
    out = tmp_path_factory.mktemp("front")
    res = fb.front(_TINY, tf=(10.0, 12.0), points=2, workers=0, out=out, progress=False)
    return out, res


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_damage_to_front_items_is_planned_again(planned_front, tmp_path_factory, data):
    import shutil
    import warnings

    folder, first = planned_front
    out = tmp_path_factory.mktemp("damaged")
    shutil.copytree(folder, out, dirs_exist_ok=True)
    path = out / "items" / f"{first.rows[0]['key']}.json"
    rec = json.loads(path.read_text())
    value = data.draw(st.none() | st.booleans() | st.floats() | st.text(max_size=4) | st.lists(st.integers(), max_size=2))
    if data.draw(st.booleans()):
        rec[data.draw(st.sampled_from(sorted(rec)))] = value
        path.write_text(json.dumps(rec))
    else:
        raw = path.read_bytes()
        path.write_bytes(raw[:data.draw(st.integers(0, len(raw)))])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fb.FbswarmWarning)
        res = fb.front(_TINY, tf=(10.0, 12.0), points=2, workers=0, out=out, progress=False)
    assert [r["tf_s"] for r in res.rows] == [10.0, 12.0] and res.failed == 0
    assert [r["peak_rotation_deg"] for r in res.rows] == [r["peak_rotation_deg"] for r in first.rows]
    assert len((out / "front.csv").read_text().splitlines()) == 3
