"""Every bad input is one exception, ``fbswarm.FbswarmError`` (a ValueError), whose ``loc``
locates the field as data, from the Rust core and from the Python front alike."""

import pickle

import numpy as np
import pytest

import fbswarm as fb
from fbswarm import config


def _robot_dict():
    return fb.Robot.default().to_dict()


def test_one_class_for_core_and_front_and_it_is_a_value_error():
    assert fb.FbswarmError is fb._core.FbswarmError
    assert issubclass(fb.FbswarmError, ValueError)
    assert issubclass(config.ConfigError, fb.FbswarmError)


def test_a_robot_error_from_the_core_carries_its_location_as_a_tuple():
    d = _robot_dict()
    d["joints"][3]["link"]["mass"] = -1.0
    with pytest.raises(fb.FbswarmError) as info:
        fb.Robot.from_dict(d)
    assert info.value.loc == ("joints", 3, "link", "mass")
    assert str(info.value).startswith("joints[3].link.mass: ")


def test_an_option_error_of_the_optimizer_names_the_option():
    with pytest.raises(fb.FbswarmError) as info:
        fb.minimize(fb.functions.sphere, [(0, 1)] * 2, options={"w": "x"})
    assert info.value.loc == ("options", "w")
    with pytest.raises(fb.FbswarmError) as info:
        fb.minimize(fb.functions.sphere, [(0, 1)] * 2, popsize=1)
    assert info.value.loc == ("popsize",)


def test_a_config_error_has_the_file_apart_from_the_location(tmp_path):
    p = tmp_path / "plan.toml"
    p.write_text("[scenario.weights]\nvelocity = -1\n")
    with pytest.raises(config.ConfigError) as info:
        config.load(p)
    e = info.value
    assert e.loc == ("scenario", "weights", "velocity")
    assert e.file == str(p)
    assert str(e) == f"{p}: scenario.weights.velocity: must be >= 0, got -1.0"


def test_a_core_error_inside_a_config_is_located_from_the_top_of_the_config():
    with pytest.raises(config.ConfigError) as info:
        fb.PlanningProblem.from_config({"scenario": {"steps": 0}})
    assert info.value.loc[0] == "scenario"
    d = {"robot": _robot_dict()}
    d["robot"]["joints"][0]["limits"] = [1.0, 0.0]
    with pytest.raises(config.ConfigError) as info:
        config.from_dict(d)
    assert info.value.loc == ("robot", "joints", 0, "limits")


def test_limit_messages_are_rounded_with_units_and_keep_their_side_of_the_limit():
    hi = float(np.radians(120.0))
    for value, shown in ((2.5, "2.5 rad (143.2°) is outside joint 4's limits [-2.094, 2.094] rad "
                               "([-120°, 120°])"),
                         # Just outside: as many digits as show it outside, no more.
                         (hi + 1e-9, "2.094395103 rad (120.0000001°) is outside joint 4's limits "
                                     "[-2.094395102, 2.094395102] rad ([-120°, 120°])")):
        theta0 = [0.0, 0.5, 0.0, value, 0.0, 0.5, 0.0]
        with pytest.raises(config.ConfigError) as info:
            fb.PlanningProblem.from_config({"scenario": {"problem": "joint", "theta0": theta0}})
        assert info.value.loc == ("scenario", "theta0", 3)
        assert info.value.msg == shown
    d = {"robot": _robot_dict()}
    d["robot"]["joints"][0]["limits"] = [0.3, 0.3]
    with pytest.raises(config.ConfigError) as info:
        config.from_dict(d)
    assert info.value.loc == ("robot", "joints", 0, "limits")
    assert info.value.msg == "min must be below max, got [0.3, 0.3] rad"
    # Degrees where the schema has degrees.
    with pytest.raises(fb.FbswarmError) as info:
        fb.PlanningProblem(objective="peak", final_rotation=1.0, max_rotation=0.5)
    assert info.value.msg == "must be at least final_rotation (1 degrees), got 0.5"
    # The config's own check rounds too, keeping a value just below the bound apart from it.
    with pytest.raises(config.ConfigError) as info:
        config.from_dict({"scenario": {"objective": "peak", "final_rotation": 1.0, "max_rotation": 0.99999}})
    assert info.value.loc == ("scenario", "max_rotation")
    assert info.value.msg == "must be at least final_rotation (1 degrees), got 0.99999"


def test_errors_pickle_with_their_location():
    e = fb.FbswarmError(("scenario", "theta0", 2), "must be finite", file="a.toml")
    back = pickle.loads(pickle.dumps(e))
    assert (back.loc, back.msg, back.file, str(back)) == (e.loc, e.msg, e.file, str(e))
    c = pickle.loads(pickle.dumps(config.ConfigError("optimizer.seed", "bad")))
    assert type(c) is config.ConfigError and c.loc == ("optimizer", "seed")


def test_a_trajectory_error_names_the_element():
    r = fb.Robot.default()
    with pytest.raises(fb.FbswarmError) as info:
        fb.JointTrajectory(r, [0, np.nan, 0, 0, 0, 0, 0], np.zeros(7), tf=10)
    assert info.value.loc == ("theta0", 1)


def test_the_config_schema_lives_in_rust_and_knows_the_fields_the_sweep_uses():
    for table, fields in config._SCHEMA.items():
        if fields is None:
            continue
        for name in fields:
            with pytest.raises(fb.FbswarmError) as info:
                fb._core._check_config({table: {name: object()}})
            assert info.value.loc[:2] == (table, name), (table, name, info.value)
            assert "unknown key" not in info.value.msg
    with pytest.raises(fb.FbswarmError) as info:
        fb._core._check_config({"scenario": {"weights": {"speed": 1}}})
    assert info.value.loc == ("scenario", "weights", "speed") and "unknown key" in info.value.msg
    with pytest.raises(fb.FbswarmError) as info:
        fb._core._check_config({"optimizer": {"refine": 1, "popsize": True}})
    assert info.value.loc[0] == "optimizer"
    assert fb._core._check_config({"scenario": {"tf": 10}}) == {"scenario": {"tf": 10.0}, "optimizer": {},
                                                               "output": {}}
