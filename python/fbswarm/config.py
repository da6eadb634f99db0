"""Planning configuration: TOML files (tomllib) or dicts, validated field by field.

A config has four tables, all optional::

    [robot]                 # an inline robot (the robot schema), or path = "robot.toml", or
                            #   urdf = "arm.urdf" with base_link, tip_link, base,
                            #   max_velocity, max_acceleration, limits, missing_meshes
                            #   (Robot.from_urdf); max_torque (N·m, one value or one per
                            #   joint) with any of them, or alone for the default robot
    [scenario]              # problem, family (joint, spline, paper), segments (spline), theta0,
                            #   thetaf, tf, shape_terms, steps, bounds,
                            #   objective, final_rotation, max_rotation (degrees),
                            #   clearance (m; default 0.05 with collision geometry),
    [scenario.target]       #   position, quat or rotation (3×3) (cartesian; default: the pose thetaf reaches
    [scenario.weights]      #   with the base held fixed); attitude, position, velocity, ...
    [optimizer]             # method, popsize, maxiter, seed, init, boundary, refine, starts,
                            #   local_iter (SQP iterations of each full local solve),
                            #   options = {...}
    [output]                # dir, plots, fastest (also save the retimed, fastest motion),
                            #   report (also write report.html)

Every error is a :class:`ConfigError`, an ``FbswarmError`` whose ``loc`` locates the field
and ``file`` names the file: ``plan.toml: scenario.theta0[2]: ...``.
"""

from __future__ import annotations

import copy
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fbswarm import _core
from fbswarm import errors as _errors
from fbswarm.errors import FbswarmError, FbswarmWarning

#: The default scenario (DESIGN §3): start and goal configurations (rad), duration (s) and
#: shape terms per joint. The default problem is ``cartesian``: reach the pose THETAF gives
#: with the base held fixed.
THETA0 = (0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0)
THETAF = (0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4)
TF = 30.0
SHAPE_TERMS = _core.DEFAULT_SHAPE_TERMS
PROBLEM = "cartesian"
#: What the planner minimises about the base: ``final`` (the rotation left at t_f, eq 4; the
#: default of a config or a PlanningProblem), ``peak`` (the largest rotation over the
#: motion, with the final one held within ``final_rotation``) or ``integral``.
OBJECTIVES = ("final", "peak", "integral")
OBJECTIVE = "final"
#: The default scenario (``python -m fbswarm run`` and ``fb.plan()`` without a config)
#: minimises the peak rotation; shape terms then default to PATH_SHAPE_TERMS.
DEFAULT_OBJECTIVE = "peak"

PROBLEMS = ("paper", "joint", "cartesian")
FAMILIES = ("joint", "paper", "spline")
#: The swarm methods; ``local`` (a multi-start local solve) is a planning method too.
METHODS = ("pso", "qpso", "iqpso", "sapso")
WEIGHTS = ("attitude", "position", "velocity", "acceleration", "ee_position", "ee_attitude", "path",
           "clearance")

#: The tables and their fields, for the sweep's axis paths; the values are checked by the
#: Rust schema (``fbswarm::config``), whose test keeps these names in step.
_SCHEMA = {
    "robot": None,  # validated by Robot.from_dict
    "scenario": {
        "problem", "family", "segments", "theta0", "thetaf", "tf", "shape_terms", "steps", "bounds",
        "target", "weights", "objective", "final_rotation", "max_rotation", "clearance",
    },
    "optimizer": {"method", "popsize", "maxiter", "seed", "init", "boundary", "refine", "starts",
                  "local_iter", "options"},
    "output": {"dir", "plots", "fastest", "report"},
}


class ConfigError(FbswarmError):
    """A bad config field: ``loc`` locates it, ``file`` is the config file (if any)."""


@dataclass
class Config:
    """A validated planning configuration."""

    robot: dict[str, Any] | None = None  # None: the default robot
    problem: str = PROBLEM
    family: str = "joint"
    theta0: list[float] = field(default_factory=lambda: list(THETA0))
    thetaf: list[float] | None = field(default_factory=lambda: list(THETAF))
    tf: float = TF
    shape_terms: int | None = None  # None: the problem's default (SHAPE_TERMS; paper: none)
    segments: int | None = None  # the spline family's M (K = M - 1); None: its default
    steps: int | None = None
    bounds: list[list[float]] | None = None
    target_position: list[float] | None = None
    target_quat: list[Any] | None = None  # a unit quaternion or a 3×3 rotation matrix
    weights: dict[str, float] = field(default_factory=dict)
    objective: str = OBJECTIVE
    final_rotation: float | None = None  # degrees; None: 1e-4
    max_rotation: float | None = None  # degrees; None: no limit
    clearance: float | None = None  # m; None: 0.05 with collision geometry (paper: none)
    method: str = "iqpso"
    popsize: int = 30
    maxiter: int = 100
    seed: int | None = 1
    init: str = "uniform"
    boundary: str = "clip"
    refine: bool = True
    starts: int | None = None
    local_iter: int | None = None  # SQP iterations of each full local solve; None: the solver's
    options: dict[str, Any] = field(default_factory=dict)
    out_dir: str = "out/run"
    plots: bool = True
    fastest: bool = False  # also retime the plan (``run --fastest``)
    report: bool = False  # also write report.html (``run --report``)
    source: str = ""  # the file the config came from, for messages
    #: What the config left to a default that changes the physics (a URDF's light root link
    #: taken for the base, joints without rate limits), located (``robot.base: ...``); each
    #: is also issued as an ``FbswarmWarning`` when the config is read.
    warnings: list[str] = field(default_factory=list)


def default() -> Config:
    """The default scenario: ``cartesian`` at t_f = 30 s to the pose THETAF reaches with the
    base held fixed, minimising the peak base rotation with the final one held within 1e-4°."""
    return Config(objective=DEFAULT_OBJECTIVE)


def _warn(cfg: Config, warning: FbswarmWarning) -> None:
    """Keeps a warning of the config in ``cfg.warnings`` and issues it (``warnings``)."""
    cfg.warnings.append(f"{warning.field}: {warning.msg}")
    _errors.warn(warning)


def _fail(source: str, where: str | tuple[Any, ...], message: str) -> ConfigError:
    return ConfigError(where, message, file=source or None)


def from_dict(data: dict[str, Any], source: str = "", base_dir: Path | None = None) -> Config:
    """Validates a config dict (as TOML parses it). The ``[scenario]``, ``[optimizer]`` and
    ``[output]`` tables are checked by the Rust schema (``fbswarm::config``: unknown keys,
    types, ranges, each error located); the ``[robot]`` table by ``Robot.from_dict``."""
    if not isinstance(data, dict):
        raise _fail(source, "config", "expected a table")
    _check_target_rotation(source, data)
    try:
        checked = _core._check_config(data)
    except FbswarmError as exc:
        raise ConfigError(exc.loc, exc.msg, file=source or None) from None
    cfg = Config(source=source)

    robot = data.get("robot")
    max_torque = None
    if isinstance(robot, dict) and "max_torque" in robot:
        robot = dict(robot)
        max_torque = robot.pop("max_torque")
        if not robot:
            robot = _core.Robot.default().to_dict()
    if robot is not None:
        if not isinstance(robot, dict):
            raise _fail(source, "robot", "expected a table (an inline robot or path = ...)")
        if "urdf" in robot:
            from fbswarm._core import Robot

            options = dict(robot)
            path = Path(options.pop("urdf"))
            allowed = ("base_link", "tip_link", "base", "max_velocity", "max_acceleration", "max_torque",
                       "limits", "missing_meshes")
            if max_torque is not None:
                options["max_torque"] = max_torque
                max_torque = None
            for key in options:
                if key not in allowed:
                    raise _fail(source, f"robot.{key}",
                                f"unknown key next to urdf; expected one of {', '.join(allowed)}")
            if base_dir is not None and not path.is_absolute():
                path = base_dir / path
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", FbswarmWarning)
                    cfg.robot = Robot.from_urdf(path, **options).to_dict()
            except FbswarmError as exc:
                where = f"{exc.file}: " if exc.file else ""
                raise _fail(source, ("robot",) + exc.loc, where + exc.msg) from None
            except (OSError, TypeError) as exc:
                raise _fail(source, "robot.urdf", str(exc)) from None
            for w in caught:
                if isinstance(w.message, FbswarmWarning):
                    _warn(cfg, FbswarmWarning(("robot",) + w.message.loc, w.message.msg, file=source or None))
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        elif "path" in robot:
            if set(robot) != {"path"}:
                raise _fail(source, "robot", "give either path = ... or an inline robot, not both")
            if not isinstance(robot["path"], str):
                raise _fail(source, "robot.path", f"expected a file name, got {robot['path']!r}")
            path = Path(robot["path"])
            if base_dir is not None and not path.is_absolute():
                path = base_dir / path
            try:
                cfg.robot = _core.Robot.load(path).to_dict()
            except (ValueError, OSError) as exc:
                raise _fail(source, "robot.path", str(exc)) from None
        else:
            try:
                cfg.robot = _core.Robot.from_dict(robot).to_dict()
            except FbswarmError as exc:
                raise _fail(source, ("robot",) + exc.loc, exc.msg) from None
        if max_torque is not None:
            try:
                cfg.robot = _core.Robot.from_dict(cfg.robot).with_max_torque(max_torque).to_dict()
            except FbswarmError as exc:
                raise _fail(source, ("robot",) + exc.loc, exc.msg) from None
            except TypeError:
                raise _fail(source, "robot.max_torque",
                            f"expected a torque (N·m) or one per joint, got {max_torque!r}") from None

    sc = checked["scenario"]
    for key in ("problem", "family", "segments", "theta0", "tf", "shape_terms", "steps", "bounds",
                "weights", "objective", "final_rotation", "max_rotation", "clearance"):
        if key in sc:
            setattr(cfg, key, sc[key])
    if "thetaf" in sc:
        cfg.thetaf = sc["thetaf"]
    elif cfg.robot is not None and len(cfg.robot["joints"]) != len(THETAF):
        cfg.thetaf = None
    if "target" in sc:
        t = sc["target"]
        cfg.target_position = t["position"]
        cfg.target_quat = t["quat"] if "quat" in t else t["rotation"]
        if "thetaf" not in sc:
            # A pose-only target: the final angles follow from it (inverse kinematics).
            cfg.thetaf = None
    op = checked["optimizer"]
    for key in ("method", "popsize", "maxiter", "seed", "init", "boundary", "refine", "starts", "local_iter",
                "options"):
        if key in op:
            setattr(cfg, key, op[key])
    out = checked["output"]
    if "dir" in out:
        cfg.out_dir = out["dir"]
    if "plots" in out:
        cfg.plots = out["plots"]
    if "fastest" in out:
        cfg.fastest = out["fastest"]
    if "report" in out:
        cfg.report = out["report"]
    return cfg


def _check_target_rotation(source: str, data: dict[str, Any]) -> None:
    """``[scenario.target]``'s rotation, a 3×3 matrix of finite numbers: its errors located at
    the entry (the schema can only say that no form of rotation matched)."""
    sc = data.get("scenario")
    target = sc.get("target") if isinstance(sc, dict) else None
    rot = target.get("rotation") if isinstance(target, dict) else None
    if rot is None:
        return
    where = ("scenario", "target", "rotation")
    if not isinstance(rot, (list, tuple)) or len(rot) != 3:
        raise _fail(source, where, f"expected a 3×3 rotation matrix (3 rows of 3 numbers), got {rot!r}")
    for i, row in enumerate(rot):
        if not isinstance(row, (list, tuple)) or len(row) != 3:
            raise _fail(source, where + (i,), f"expected a row of 3 numbers, got {row!r}")
        for j, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _fail(source, where + (i, j), f"expected a number, got {v!r}")
            if not math.isfinite(v):
                raise _fail(source, where + (i, j), f"must be finite, got {v!r}")


def load(path: str | Path) -> Config:
    """Reads and validates a TOML config file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError((), str(exc.strerror or exc), file=str(path)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError((), f"not UTF-8 text (byte {exc.start}), so not a TOML config", file=str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError((), str(exc), file=str(path)) from None
    except RecursionError:
        raise ConfigError((), "nested too deeply to read", file=str(path)) from None
    return from_dict(data, source=str(path), base_dir=path.parent)


def to_dict(cfg: Config) -> dict[str, Any]:
    """The config as a dict of the file schema (what result.json records)."""
    scenario: dict[str, Any] = {
        "problem": cfg.problem,
        "family": cfg.family,
        "theta0": list(cfg.theta0),
        "tf": cfg.tf,
    }
    if cfg.segments is not None:
        scenario["segments"] = cfg.segments
    if cfg.shape_terms is not None:
        scenario["shape_terms"] = cfg.shape_terms
    if cfg.thetaf is not None:
        scenario["thetaf"] = list(cfg.thetaf)
    if cfg.steps is not None:
        scenario["steps"] = cfg.steps
    if cfg.bounds is not None:
        scenario["bounds"] = copy.deepcopy(cfg.bounds)
    if cfg.target_position is not None:
        rot = cfg.target_quat
        key = "quat" if rot is not None and len(rot) == 4 and not hasattr(rot[0], "__len__") else "rotation"
        scenario["target"] = {"position": cfg.target_position, key: rot}
    if cfg.weights:
        scenario["weights"] = dict(cfg.weights)
    scenario["objective"] = cfg.objective
    for key in ("final_rotation", "max_rotation", "clearance"):
        if getattr(cfg, key) is not None:
            scenario[key] = getattr(cfg, key)
    optimizer: dict[str, Any] = {
        "method": cfg.method,
        "popsize": cfg.popsize,
        "maxiter": cfg.maxiter,
        "init": cfg.init,
        "boundary": cfg.boundary,
        "refine": cfg.refine,
    }
    if cfg.starts is not None:
        optimizer["starts"] = cfg.starts
    if cfg.local_iter is not None:
        optimizer["local_iter"] = cfg.local_iter
    if cfg.seed is not None:
        optimizer["seed"] = cfg.seed
    if cfg.options:
        optimizer["options"] = dict(cfg.options)
    out: dict[str, Any] = {"scenario": scenario, "optimizer": optimizer,
                           "output": {"dir": cfg.out_dir, "plots": cfg.plots,
                                      **({"fastest": True} if cfg.fastest else {}),
                                      **({"report": True} if cfg.report else {})}}
    if cfg.robot is not None:
        out["robot"] = copy.deepcopy(cfg.robot)
    return out
