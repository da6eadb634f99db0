"""Property tests of the seam: for generated arguments, robot dicts, trajectories, configs and
command lines, the only outcomes allowed are a valid result or an ``FbswarmError`` naming a
field: never another exception type, never NaN from accepted input."""

import contextlib
import io
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import fbswarm as fb
from fbswarm import cli, config

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

ROBOT = fb.Robot.default()

#: Numbers as users and bugs give them: ordinary ones, the edges of f64, NaN, inf, bools.
wild_floats = st.one_of(
    st.floats(-10, 10),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e308, -1e308, 1e62, 1e20]),
)
wild_ints = st.one_of(st.integers(-3, 8), st.sampled_from([10**6, 10**9, 2**62, 2**64, 2**70, -2**70]))
wild_numbers = st.one_of(wild_floats, wild_ints, st.booleans())
junk = st.one_of(st.none(), st.text(max_size=5), st.lists(st.integers(0, 3), max_size=3), st.booleans())


def located(err):
    """An FbswarmError names a field (or, for a file, the file)."""
    assert isinstance(err, fb.FbswarmError)
    event(f"error at {err.loc[:1]}")
    assert err.loc or err.file, repr(err)
    assert all(isinstance(k, (str, int)) for k in err.loc)


def finite(*arrays):
    for a in arrays:
        assert np.all(np.isfinite(np.asarray(a, dtype=float))), a


# minimize


bounds_st = st.one_of(
    st.lists(st.tuples(wild_floats, wild_floats), min_size=0, max_size=4),
    st.lists(st.tuples(st.floats(-5, 0), st.floats(0.1, 5)), min_size=1, max_size=4),
    junk,
)


WILD_ARGS = {
    "bounds": bounds_st,
    "method": st.one_of(st.sampled_from(["PSO", "bogus", ""]), wild_ints),
    "popsize": st.one_of(st.integers(-1, 8), st.sampled_from([10**7, 2**62, 2**70, True, 2.5, "4"])),
    "maxiter": st.one_of(st.integers(-1, 4), st.sampled_from([10**9, 2**64, True, None])),
    "seed": wild_ints,
    "options": st.one_of(st.dictionaries(st.sampled_from(["w", "c1", "a", "b", "schedule", "vmax", "zz"]),
                                         st.one_of(wild_floats, st.text(max_size=3)), max_size=2), junk),
    "init": st.sampled_from(["x", "", "PAPER"]),
    "boundary": st.sampled_from(["x", "clamp"]),
    "target": wild_floats,
    "max_time": wild_floats,
}


@st.composite
def minimize_args(draw):
    """Valid arguments with up to two of them replaced by wild ones."""
    kw = {
        "bounds": draw(st.lists(st.tuples(st.floats(-5, 0), st.floats(0.1, 5)), min_size=1, max_size=4)),
        "method": draw(st.sampled_from(["pso", "qpso", "iqpso", "sapso"])),
        "popsize": draw(st.integers(2, 8)),
        "maxiter": draw(st.integers(1, 4)),
        "seed": draw(st.one_of(st.none(), st.integers(0, 2**64 - 1))),
        "init": draw(st.sampled_from(["uniform", "paper"])),
        "boundary": draw(st.sampled_from(["clip", "reflect"])),
    }
    for key in draw(st.lists(st.sampled_from(sorted(WILD_ARGS)), max_size=2, unique=True)):
        kw[key] = draw(WILD_ARGS[key])
    return kw


@pytest.mark.slow
@SETTINGS
@given(kw=minimize_args(), python=st.booleans())
def test_minimize_gives_a_result_or_names_the_field(kw, python):
    fun = (lambda x: float(np.sum(x**2))) if python else fb.functions.sphere
    try:
        res = fb.minimize(fun, **kw)
    except fb.FbswarmError as e:
        located(e)
    else:
        event("result")
        assert res.nit <= kw["maxiter"] and np.isfinite(res.fun)
        finite(res.x)


# trajectories and rollouts


def _vector(n=7):
    return st.one_of(
        st.lists(st.floats(-1.5, 1.5), min_size=n, max_size=n),
        st.lists(wild_floats, min_size=n, max_size=n),
        st.lists(st.floats(-1, 1), min_size=0, max_size=n + 1),
    )


@SETTINGS
@given(
    theta0=_vector(), thetaf=_vector(),
    coeffs=st.one_of(st.none(), st.integers(0, 3).flatmap(
        lambda k: st.lists(st.one_of(st.floats(-3, 3), wild_floats), min_size=7 * k, max_size=7 * k)
        .map(lambda v, k=k: np.reshape(np.asarray(v, float), (7, k))))),
    tf=st.one_of(st.floats(0.5, 60), wild_numbers),
    paper=st.booleans(),
    times=st.one_of(wild_floats, st.lists(st.floats(-5, 100), max_size=4)),
    steps=st.one_of(st.none(), st.integers(-1, 40), st.sampled_from([True, 10**30])),
)
def test_trajectories_and_rollouts_are_finite_or_name_the_field(theta0, thetaf, coeffs, tf, paper, times, steps):
    try:
        if paper:
            traj = fb.PaperTrajectory(ROBOT, theta0, np.asarray(thetaf) * 1e-3, tf, coeffs)
        else:
            traj = fb.JointTrajectory(ROBOT, theta0, thetaf, coeffs, tf)
        q, dq, ddq = traj.evaluate(times)
        finite(q, dq, ddq)
        event("result")
        if steps is None or (isinstance(steps, int) and 1 <= steps <= 40):
            roll = fb.rollout(ROBOT, traj, steps=steps or 16, tol=None)
            finite(roll.base_quat, roll.base_pos, roll.ee_pos, [roll.attitude_change])
        else:
            fb.rollout(ROBOT, traj, steps=steps)
            raise AssertionError(f"steps={steps!r} accepted")
    except fb.FbswarmError as e:
        located(e)


# robot dicts (the current schema: standard/modified DH with alpha, a, d)


def _paths(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


#: The default robot as DH rows and in the general form (origins and axes).
BASE_DICTS = [ROBOT.to_dict(), ROBOT.to_general().to_dict()]
ALL_PATHS = [sorted(_paths(d), key=repr) for d in BASE_DICTS]


@st.composite
def robot_dicts(draw):
    import copy

    form = draw(st.integers(0, 1))
    d = copy.deepcopy(BASE_DICTS[form])
    if form == 0:
        d["convention"] = draw(st.sampled_from(["standard", "modified"]))
    elif draw(st.integers(0, 9)) == 0:
        d["convention"] = draw(st.sampled_from(["standard", "modified"]))  # fields mismatch
    for _ in range(draw(st.integers(0, 3))):
        path = draw(st.sampled_from(ALL_PATHS[form]))
        holder = d
        try:
            for k in path[:-1]:
                holder = holder[k]
            action = draw(st.sampled_from(["set", "scale", "scale", "delete", "numpy"]))
            if action == "scale":
                factor = draw(st.floats(0.5, 2.0))
                holder[path[-1]] = (np.asarray(holder[path[-1]], float) * factor).tolist()
            elif action == "delete":
                del holder[path[-1]]
            elif action == "numpy":
                holder[path[-1]] = np.asarray(holder[path[-1]])
            else:
                holder[path[-1]] = draw(st.one_of(wild_numbers, junk))
        except (KeyError, IndexError, TypeError, ValueError):
            pass
    if draw(st.integers(0, 4)) == 0:
        d[draw(st.sampled_from(["extra", "joints"]))] = draw(junk)
    return d


@SETTINGS
@given(d=robot_dicts())
def test_robot_dicts_give_a_robot_or_name_the_field(d):
    try:
        r = fb.Robot.from_dict(d)
    except fb.FbswarmError as e:
        located(e)
    else:
        event("result")
        assert fb.Robot.from_dict(r.to_dict()) == r


# configs


CONFIG_FIELDS = {
    ("scenario", "problem"): st.sampled_from(["joint", "cartesian", "paper"]),
    ("scenario", "family"): st.sampled_from(["joint", "paper"]),
    ("scenario", "theta0"): st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7),
    ("scenario", "thetaf"): st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7),
    ("scenario", "tf"): st.floats(5, 40),
    ("scenario", "shape_terms"): st.integers(0, 3),
    ("scenario", "steps"): st.integers(4, 40),
    ("scenario", "weights"): st.dictionaries(st.sampled_from(["attitude", "velocity", "position"]),
                                             st.floats(0, 10), max_size=2),
    ("optimizer", "method"): st.sampled_from(["pso", "iqpso", "local"]),
    ("optimizer", "popsize"): st.integers(2, 40),
    ("optimizer", "seed"): st.integers(0, 100),
    ("optimizer", "refine"): st.booleans(),
}
WILD_VALUE = st.one_of(wild_numbers, junk, _vector(), _vector(3),
                       st.dictionaries(st.sampled_from(["attitude", "position", "quat", "q"]),
                                       st.one_of(wild_numbers, _vector(3)), max_size=2))


@st.composite
def configs(draw):
    """Valid fields, then up to two fields (known or not) set to wild values."""
    out: dict = {"scenario": {}, "optimizer": {}}
    for (table, key), strat in CONFIG_FIELDS.items():
        if draw(st.integers(0, 3)) == 0:
            out[table][key] = draw(strat)
    for _ in range(draw(st.integers(0, 2))):
        table = draw(st.sampled_from(["scenario", "optimizer", "output", "robot", "zz"]))
        key = draw(st.sampled_from(sorted({k for _, k in CONFIG_FIELDS} | {"zz", "bounds", "target", "dir"})))
        value = draw(st.one_of(WILD_VALUE, robot_dicts()) if table == "robot" else WILD_VALUE)
        if table == "robot" and draw(st.booleans()):
            out["robot"] = value
        else:
            out.setdefault(table, {})
            if isinstance(out[table], dict):
                out[table][key] = value
    return out


@SETTINGS
@given(cfg=configs())
def test_configs_give_a_problem_or_name_the_field(cfg):
    try:
        c = config.from_dict(cfg)
        prob = fb.PlanningProblem.from_config(c)
    except fb.FbswarmError as e:
        located(e)
    else:
        event("result")
        x = prob.straight()
        finite(x, [prob(x)])


# command lines

COMMANDS = ["run", "functions", "compare", "reproduce", "sweep", "animate", "bogus"]
FLAGS = ["--runs", "--dim", "--popsize", "--maxiter", "--seed", "--method", "--out", "--workers", "--batch",
         "--fps", "--duration", "--quiet", "--no-refine", "--bogus"]
VALUES = ["0", "-1", "3", "2.5", "x", "99999999999999999999999", "iqpso", "nope.toml", "", "out"]


class _Ran(Exception):
    """The arguments were accepted and the work would start."""


@SETTINGS
@given(argv=st.tuples(st.sampled_from(COMMANDS),
                      st.lists(st.one_of(st.sampled_from(FLAGS), st.sampled_from(VALUES)), max_size=4))
       .map(lambda t: [t[0], *t[1]]))
def test_command_lines_run_or_fail_in_one_line(argv, tmp_path_factory):
    import importlib

    def ran(*args, **kw):
        raise _Ran

    mod = importlib.import_module  # (fbswarm.sweep is also the name of a function)
    patches = [(mod("fbswarm.planning"), "plan"), (mod("fbswarm.function_experiment"), "run_experiment"),
               (mod("fbswarm.experiments"), "compare"), (mod("fbswarm.animate"), "animate"),
               (mod("fbswarm.sweep"), "sweep")]
    saved = [(m, n, getattr(m, n)) for m, n in patches]
    here = os.getcwd()
    err = io.StringIO()
    os.chdir(tmp_path_factory.mktemp("cli"))
    try:
        for m, n in patches:
            setattr(m, n, ran)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = cli.main(argv)
            except SystemExit as e:
                code = e.code
            except _Ran:
                return
    finally:
        os.chdir(here)
        for m, n, f in saved:
            setattr(m, n, f)
    lines = err.getvalue().strip().splitlines()
    if code in (0, None):
        return
    assert code == 2, (argv, code, err.getvalue())
    assert len(lines) <= 1 or not err.getvalue().startswith("error"), (argv, err.getvalue())
    assert "Traceback" not in err.getvalue(), (argv, err.getvalue())
    if lines:
        assert lines[-1].startswith(("error:", "usage:")), (argv, err.getvalue())


def test_nan_results_never_come_from_accepted_input_sanity():
    # The strategies above do produce both outcomes.
    with pytest.raises(fb.FbswarmError):
        fb.JointTrajectory(ROBOT, [math.nan] * 7, [0] * 7)
    q, _, _ = fb.JointTrajectory(ROBOT, [0] * 7, [0.1] * 7, tf=10).evaluate([1.0])
    finite(q)


# URDF files: the Panda of tests/data with attributes changed or removed and elements dropped.

PANDA_URDF = os.path.join(os.path.dirname(__file__), "data", "panda.urdf")


def _urdf_nodes():
    import xml.etree.ElementTree as ET

    root = ET.parse(PANDA_URDF).getroot()
    return [(i, key) for i, el in enumerate(root.iter()) for key in [None, *el.attrib]]


URDF_NODES = _urdf_nodes()


@SETTINGS
@given(edits=st.lists(st.tuples(st.sampled_from(URDF_NODES),
                                st.one_of(st.none(), st.sampled_from(["", "x", "nan", "-1", "1e308",
                                                                      "0 0", "1 2 3 4", "inf"]))),
                      min_size=1, max_size=3))
def test_mutated_urdf_files_give_a_robot_or_a_located_error(edits, tmp_path_factory):
    import xml.etree.ElementTree as ET

    tree = ET.parse(PANDA_URDF)
    elements = list(tree.getroot().iter())
    parents = {child: parent for parent in elements for child in parent}
    for (index, key), value in edits:
        el = elements[index]
        if key is None:
            if el in parents and el in list(parents[el]):
                parents[el].remove(el)  # drop the element
        elif value is None:
            el.attrib.pop(key, None)
        else:
            el.set(key, value)
    path = tmp_path_factory.mktemp("urdf") / "arm.urdf"
    tree.write(path)
    import warnings

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            r = fb.Robot.from_urdf(path, tip_link="panda_link8",
                                   base={"mass": 200.0, "inertia": np.eye(3) * 20.0})
    except fb.FbswarmError as e:
        located(e)
    else:
        # Its warnings are located too: the options that would state what the file does not.
        assert all(isinstance(w.message, fb.FbswarmWarning)
                   and w.message.loc in {("max_velocity",), ("max_acceleration",), ("max_torque",)} for w in caught)
        event("result")
        assert fb.Robot.from_dict(r.to_dict()) == r
        assert np.all(np.isfinite(fb.kinematics(r, np.zeros(r.n)).ee_pos))


# URDF files generated whole: random trees of links and joints, elements nested to random
# depths, attributes damaged. A robot or a located error, never a crash.

_JOINT_TYPES = ["fixed", "revolute", "continuous", "prismatic", "floating", "bogus"]
_INERTIAL = ('<inertial><origin xyz="0 0 0.1"/><mass value="{m}"/>'
             '<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>')


@st.composite
def urdf_texts(draw):
    n = draw(st.integers(1, 12))
    parents = [draw(st.integers(0, i)) for i in range(n)]  # link i + 1 hangs from link parents[i]
    damage = st.sampled_from(["1", "0.5", "-1", "0", "nan", "inf", "1e308", "x", ""])
    links = []
    for k in range(n + 1):
        body = "" if draw(st.booleans()) and k else _INERTIAL.format(m=draw(damage), i=draw(damage))
        depth = draw(st.sampled_from([0, 0, 1, 5, 99, 100, 101, 300]))
        body += "<x>" * depth + "</x>" * depth
        links.append(f'<link name="l{k}">{body}</link>')
    joints = []
    for i, p in enumerate(parents):
        kind = draw(st.sampled_from(_JOINT_TYPES))
        child = i + 1 if draw(st.integers(0, 20)) else draw(st.integers(0, n))  # sometimes a cycle
        joints.append(f'<joint name="j{i}" type="{kind}"><parent link="l{p}"/><child link="l{child}"/>'
                      f'<origin xyz="0 0 {draw(damage)}"/><axis xyz="{draw(st.sampled_from(["0 0 1", "1 0 0", "0 0 0", "x"]))}"/>'
                      f'<limit lower="-{draw(damage)}" upper="{draw(damage)}" velocity="1" effort="1"/></joint>')
    text = '<robot name="gen">' + "".join(links) + "".join(joints) + "</robot>"
    if draw(st.integers(0, 9)) == 0:
        cut = draw(st.integers(0, len(text)))
        text = text[:cut]  # a truncated file
    return text


@SETTINGS
@given(text=urdf_texts(), tip=st.one_of(st.none(), st.integers(0, 12)))
def test_generated_urdf_trees_give_a_robot_or_a_located_error(text, tip, tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "gen.urdf"
    path.write_text(text)
    try:
        r = fb.Robot.from_urdf(path, tip_link=None if tip is None else f"l{tip}",
                               base={"mass": 100.0, "inertia": np.eye(3) * 10.0},
                               limits=None)
    except fb.FbswarmError as e:
        located(e)
    else:
        event("result")
        assert fb.Robot.from_dict(r.to_dict()) == r
        assert np.all(np.isfinite(fb.kinematics(r, np.zeros(r.n)).ee_pos))


# Sweep files: random axes and values. A sweep of at most MAX_ITEMS items or a located error.

_AXIS_NAMES = ["scenario.tf", "optimizer.seed", "optimizer.popsize", "scenario.weights.velocity",
               "optimizer.options.w", "robot.base.mass", "scenario.nope", "optimizer", "targets",
               "scenario.thetaf"]
_axis_values = st.one_of(
    st.lists(st.one_of(wild_numbers, st.text(max_size=3), st.none(), st.lists(wild_floats, max_size=7)),
             min_size=0, max_size=4),
    st.builds(lambda a, b: f"{a}..{b}", st.integers(-5, 10**6), st.integers(-5, 10**10)),
    st.fixed_dictionaries({"sample": st.one_of(st.integers(-1, 3), st.just(10**9))}),
    junk,
)


@SETTINGS
@given(axes=st.dictionaries(st.sampled_from(_AXIS_NAMES), _axis_values, max_size=3),
       mode=st.sampled_from(["product", "zip", "other"]))
def test_generated_sweep_files_give_a_sweep_or_a_located_error(axes, mode, tmp_path_factory):
    sweep = __import__("importlib").import_module("fbswarm.sweep")
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "base.toml").write_text('[scenario]\nproblem = "joint"\ntf = 10.0\n[optimizer]\npopsize = 4\n'
                                      'maxiter = 1\nseed = 1\n')
    data = {"base": "base.toml", "mode": mode, "axes": axes}
    try:
        sw = sweep.from_dict(data, source="gen.toml", base_dir=folder)
    except fb.FbswarmError as e:
        located(e)
        assert "\n" not in str(e)
    else:
        event("sweep")
        assert 1 <= len(sw.items) <= sweep.MAX_ITEMS
        assert len({it.key for it in sw.items}) == len(sw.items)
        kinds = {name: {sweep._kind(v) for v in values} for name, values in sw.axes.items() if name != "targets"}
        assert all(len(k) == 1 for k in kinds.values()), kinds


@SETTINGS
@given(rows=st.lists(st.dictionaries(st.sampled_from(["a", "b", "error"]),
                                     st.one_of(wild_numbers, st.text(max_size=3), st.none()),
                                     min_size=1, max_size=3),
                     min_size=1, max_size=5))
def test_any_rows_give_a_table(rows, tmp_path_factory):
    pytest.importorskip("pyarrow")
    sweep = __import__("importlib").import_module("fbswarm.sweep")
    folder = tmp_path_factory.mktemp("table")
    files = sweep.write_table(None, rows, folder)
    assert len(sweep.read_table(files[-1])) == len(rows)


# Result folders: a saved plan with random damage. A plan read or a one-line error naming the file.

@pytest.fixture(scope="module")
def saved_plan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("saved") / "run"
    fb.plan(popsize=4, maxiter=1, refine=False, seed=2).save(folder, plots=False)
    return folder


_cells = st.sampled_from(["", "x", "nan", "inf", "-inf", "1e308", "-1e7", "0", "1,2", "\"", "1e-320"])
_json_values = st.one_of(st.none(), st.booleans(), st.integers(), st.text(max_size=4),
                         st.lists(st.integers(), max_size=2), st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(csv_edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 10**3), _cells), max_size=3),
       json_edits=st.lists(st.tuples(st.sampled_from(["config", "robot", "target", "x", "message", "final_theta",
                                                      "fitness", None]), _json_values), max_size=2),
       reorder=st.sampled_from([None, "reverse", "swap", "drop_last_col", "truncate", "empty", "drop_row"]))
def test_damaged_result_folders_are_read_or_refused_in_one_line(saved_plan, csv_edits, json_edits, reorder,
                                                                 tmp_path_factory):
    import json
    import shutil

    from fbswarm import animate, results

    folder = tmp_path_factory.mktemp("damaged") / "run"
    shutil.copytree(saved_plan, folder)
    csv_path, res_path = folder / "trajectory.csv", folder / "result.json"
    lines = csv_path.read_text().splitlines()
    rows = [line.split(",") for line in lines]
    for r, c, cell in csv_edits:
        row = rows[1 + r % (len(rows) - 1)]
        row[c % len(row)] = cell
    if reorder == "reverse":
        rows[1:] = rows[:0:-1]
    elif reorder == "swap":
        rows[1], rows[2] = rows[2], rows[1]
    elif reorder == "drop_last_col":
        rows = [r[:-1] for r in rows]
    elif reorder == "drop_row":
        del rows[len(rows) // 2]
    text = "\n".join(",".join(r) for r in rows) + "\n"
    if reorder == "truncate":
        text = text[: len(text) // 3]
    elif reorder == "empty":
        text = ""
    csv_path.write_text(text)
    summary = json.loads(res_path.read_text())
    for key, value in json_edits:
        if key is None:
            summary = value  # not an object at all
            break
        summary[key] = value
    res_path.write_text(json.dumps(summary))
    for read in (results.read, animate.load_dir):
        try:
            out = read(folder)
        except fb.FbswarmError as e:
            assert e.file and "\n" not in str(e), repr(e)
            event(f"refused: {e.msg[:20]}")
        else:
            event("read")
            saved = out if isinstance(out, results.SavedPlan) else None
            if saved is not None:
                assert np.all(np.isfinite(saved.data)) and np.all(np.diff(saved.t) > 0)
