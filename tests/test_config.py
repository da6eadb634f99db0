"""Planning configs: every example loads and plans, and bad values name their field."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import config

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def small(path, tmp_path, popsize=8, maxiter=5):
    """A copy of an example config with a small budget and its output in tmp_path."""
    data = tomllib.loads(Path(path).read_text())
    data.setdefault("optimizer", {}).update(popsize=popsize, maxiter=maxiter)
    data.setdefault("output", {})["dir"] = str(tmp_path / "out")
    return data


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_every_example_plans_on_a_small_budget(example, tmp_path):
    cfg = config.from_dict(small(EXAMPLES / example, tmp_path), source=example, base_dir=EXAMPLES)
    res = fb.plan(cfg)
    # A spline plan of a path objective also spent the joint family's local solves.
    local = sum(r["evaluations"] for r in res.local) + res.result.get("coarse_nfev", 0)
    swarm = 8 + 8 * 5 if cfg.method != "local" else 0
    if res.local and not res.feasible:  # then local solves without the rate limits follow
        assert res.result.nfev > swarm + local
    else:
        assert res.result.nfev == swarm + local
    assert np.isfinite(res.fitness)
    res.save(tmp_path / "out", plots=False)
    assert json.loads((tmp_path / "out" / "result.json").read_text())["problem"] == cfg.problem


@pytest.mark.parametrize("data,field", [
    ({"scenario": {"problem": "circle"}}, "scenario.problem"),
    ({"scenario": {"thetaf0": [0] * 7}}, "scenario.thetaf0"),
    ({"scenario": {"tf": -1}}, "scenario.tf"),
    ({"scenario": {"theta0": [0, 0, "x", 0, 0, 0, 0]}}, "scenario.theta0[2]"),
    ({"scenario": {"weights": {"attitude": -1}}}, "scenario.weights.attitude"),
    ({"scenario": {"weights": {"speed": 1}}}, "scenario.weights.speed"),
    ({"scenario": {"problem": "cartesian", "target": {"position": [0, 0, 1]}}}, "scenario.target"),
    ({"optimizer": {"method": "ga"}}, "optimizer.method"),
    ({"optimizer": {"popsize": 1}}, "optimizer.popsize"),
    ({"optimizer": {"seed": 1.5}}, "optimizer.seed"),
    ({"output": {"plots": "yes"}}, "output.plots"),
    ({"robot": {"path": "missing.toml"}}, "robot.path"),
    ({"robot": {"convention": "standard"}}, "robot."),
    ({"extra": {}}, "extra"),
])
def test_config_errors_name_the_field(data, field):
    with pytest.raises(ValueError) as err:
        fb.PlanningProblem.from_config(config.from_dict(data, source="plan.toml"))
    assert str(err.value).startswith(f"plan.toml: {field}"), str(err.value)


def test_problem_errors_name_the_field():
    with pytest.raises(ValueError, match=r"plan.toml: scenario.theta0\[1\]"):
        fb.PlanningProblem.from_config(config.from_dict({"scenario": {"theta0": [0, 9, 0, 0, 0, 0, 0]}},
                                                        source="plan.toml"))
    with pytest.raises(ValueError, match="weights.speed"):
        fb.PlanningProblem("joint", weights={"speed": 1.0})
    with pytest.raises(ValueError, match="bounds"):
        fb.PlanningProblem("joint", bounds=[[0, 1]] * 3)
