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
