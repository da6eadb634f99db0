"""Trajectory planning end to end: a problem, an optimizer run, the best plan and its rollout."""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from fbswarm import _core
from fbswarm._rotation import angles as _angles
from fbswarm import config as _config
from fbswarm import ik as _ik
from fbswarm import output
from fbswarm.errors import FbswarmError
from fbswarm.output import atomic_write
from fbswarm.optimize import OptimizeResult, minimize

#: IQPSO's w for planning (eq 35); the test functions use 0.1 (eq 34).
PLANNING_IQPSO_W = 0.5
#: Steps of the recorded rollout of a plan (smooth curves; at least the problem's steps), and
#: the final attitude accuracy (rad) it is refined to by doubling the steps.
RECORD_STEPS = 200
RECORD_TOL = 1e-10


def _floats(loc: str, value: Any) -> list[float]:
    """A flat list of numbers, or an FbswarmError at ``loc``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise FbswarmError(loc, f"expected a list of numbers, got {value!r}") from None
    if arr.ndim != 1:
        raise FbswarmError(loc, f"expected a list of numbers, got shape {arr.shape}")
    return arr.tolist()


def _number(loc: str, value: Any) -> float:
    """A number (not a bool), or an FbswarmError at ``loc``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise FbswarmError(loc, f"expected a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise FbswarmError(loc, f"too large: {value!r}") from None


def count(n: int, singular: str, plural: str | None = None) -> str:
    """``n`` and the noun in the number it takes: ``1 swarm point``, ``8 swarm points``."""
    return f"{n} {singular if n == 1 else (plural or singular + 's')}"


def _rates(values: Any, unit: str) -> str:
    """Per-joint rate limits, compact when all are equal: ``0.2 rad/s``, ``none (unlimited)``,
    ``[2.175, 2.175, 2.61] rad/s``, ``[1, 1, none] rad/s``."""
    v = np.asarray(values, dtype=float)
    show = lambda x: "none" if np.isinf(x) else f"{x:.4g}"
    if np.all(v == v[0]):
        return "none (unlimited)" if np.isinf(v[0]) else f"{show(v[0])} {unit}"
    return "[" + ", ".join(show(x) for x in v) + f"] {unit}"


class PlanningProblem:
    """A planning problem: ``paper``, ``joint`` or ``cartesian`` (see docs/guide/planning.md).

    ``objective`` says what is minimised about the base: ``"final"`` (the rotation left at
    t_f, eq 4), ``"peak"`` (the largest rotation over the motion) or ``"integral"``
    (∫₀¹ φ² dτ); the last two hold the final rotation within ``final_rotation`` degrees
    (default 1e-4). ``max_rotation`` (degrees) bounds the rotation over the whole motion for
    any objective. ``clearance`` (m) is the least distance held between the robot's bodies
    that may not touch, over the whole motion: by default 0.05 for the ``joint`` and
    ``cartesian`` problems of a robot with collision geometry, none for the ``paper`` problem;
    0 holds none. ``family="spline"`` with ``segments=M`` (default 8) shapes the ``joint`` or
    ``cartesian`` problem's path with the M − 1 quintic B-splines per joint of M uniform
    segments instead of the monomial shape terms (``shape_terms`` then follows from M).

    Build it from keyword arguments, ``PlanningProblem(problem="joint", thetaf=...)``, or
    from a config, ``PlanningProblem.from_config("plan.toml")``. Calling it on a decision
    vector gives the fitness; ``terms(x)`` every term; ``trajectory(x)`` the trajectory.
    """

    def __init__(
        self,
        problem: str = _config.PROBLEM,
        robot: _core.Robot | dict[str, Any] | None = None,
        theta0: Any = None,
        thetaf: Any = None,
        target: tuple[Any, Any] | None = None,
        tf: float = _config.TF,
        shape_terms: int | None = None,
        weights: dict[str, float] | None = None,
        steps: int | None = None,
        bounds: Any = None,
        family: str = "joint",
        objective: str = _config.OBJECTIVE,
        final_rotation: float | None = None,
        max_rotation: float | None = None,
        clearance: float | None = None,
        segments: int | None = None,
        *,
        _where: tuple[tuple[Any, ...], str | None] = ((), None),
    ) -> None:
        # The constructor's arguments, which pickling rebuilds the problem from.
        self._args = {"problem": problem, "robot": robot, "theta0": theta0, "thetaf": thetaf,
                      "target": target, "tf": tf, "shape_terms": shape_terms, "weights": weights,
                      "steps": steps, "bounds": bounds, "family": family, "objective": objective,
                      "final_rotation": final_rotation, "max_rotation": max_rotation,
                      "clearance": clearance, "segments": segments}
        if not isinstance(objective, str):
            raise FbswarmError("objective", f"expected a string, got {objective!r}")
        #: What the problem was given that it does not use, located (``final_rotation: ...``);
        #: each is issued as an FbswarmWarning, and a plan's summary repeats them.
        self.notes: list[str] = []
        self._where = _where  # where a config's notes are located: (("scenario",), file)
        if target is not None and problem != "cartesian":
            # Not dropped without a word: only the cartesian problem reaches a pose.
            raise FbswarmError("target", f"only the cartesian problem takes a target; the {problem} problem "
                                         f"ends at thetaf (give problem = \"cartesian\", or no target)")
        if final_rotation is not None and objective == "final":
            self._note("final_rotation", "applies to the path objectives (peak, integral) only, which hold "
                       "the final rotation within it; the final objective minimises the final rotation "
                       "itself and does not use it")
        if robot is None:
            robot = _core.Robot.default()
        elif isinstance(robot, dict):
            robot = _core.Robot.from_dict(robot)
        elif not isinstance(robot, _core.Robot):
            raise FbswarmError("robot", f"expected a Robot or a robot dict, got {type(robot).__name__}")
        default_scenario = robot.n == len(_config.THETA0)
        if theta0 is None:
            if not default_scenario:
                raise FbswarmError("theta0", "needed for a robot that is not 7-jointed")
            theta0 = _config.THETA0
        if thetaf is None and problem in ("joint", "cartesian") and target is None:
            if not default_scenario:
                raise FbswarmError("thetaf", "needed for a robot that is not 7-jointed")
            thetaf = _config.THETAF
        lohi = None
        if bounds is not None:
            try:
                arr = np.asarray(bounds, dtype=float)
            except (TypeError, ValueError):
                raise FbswarmError("bounds", f"expected (lo, hi) pairs, got {bounds!r}") from None
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise FbswarmError("bounds", f"expected (lo, hi) pairs, got shape {arr.shape}")
            lohi = (arr[:, 0].tolist(), arr[:, 1].tolist())
        tpos, tquat = (None, None) if target is None else _ik.pose("target", target)
        self.core = _core.Problem(
            robot,
            problem,
            np.asarray(_floats("theta0", theta0)),
            _number("tf", tf),
            thetaf=None if thetaf is None else np.asarray(_floats("thetaf", thetaf)),
            target_pos=tpos,
            target_quat=tquat,
            shape_terms=shape_terms,
            weights=weights,
            steps=steps,
            bounds=lohi,
            family=family,
            objective=objective,
            final_rotation=final_rotation,
            max_rotation=max_rotation,
            clearance=clearance,
            segments=segments,
        )
        self._last: tuple[bytes, dict[str, np.ndarray]] | None = None

    def _note(self, loc: str, msg: str) -> None:
        from fbswarm.errors import FbswarmWarning, warn

        where, file = self._where
        warning = FbswarmWarning(where + (loc,), msg, file=file)
        self.notes.append(f"{warning.field}: {msg}")
        warn(warning)

    @classmethod
    def from_config(cls, cfg: _config.Config | dict[str, Any] | str | os.PathLike[str]) -> PlanningProblem:
        """A problem from a ``Config``, a config dict or a TOML file."""
        cfg = _as_config(cfg)
        target = None
        if cfg.target_position is not None:
            target = (cfg.target_position, cfg.target_quat)
        try:
            return cls(
                problem=cfg.problem,
                robot=cfg.robot,
                theta0=cfg.theta0,
                thetaf=cfg.thetaf,
                target=target,
                tf=cfg.tf,
                shape_terms=cfg.shape_terms,
                weights=cfg.weights or None,
                steps=cfg.steps,
                bounds=cfg.bounds,
                family=cfg.family,
                objective=cfg.objective,
                final_rotation=cfg.final_rotation,
                max_rotation=cfg.max_rotation,
                clearance=cfg.clearance,
                segments=cfg.segments,
                _where=(("scenario",), cfg.source or None),
            )
        except _config.ConfigError:
            raise
        except FbswarmError as exc:
            if not exc.loc or exc.loc[0] not in _PROBLEM_ARGS:
                raise  # not a field of the scenario (RAYON_NUM_THREADS)
            raise _config.ConfigError(("scenario",) + exc.loc, exc.msg, file=cfg.source or None) from None

    # Thin views of the Rust problem.
    kind = property(lambda self: self.core.kind)
    dim = property(lambda self: self.core.dim)
    robot = property(lambda self: self.core.robot)
    bounds = property(lambda self: self.core.bounds)
    weights = property(lambda self: self.core.weights)
    theta0 = property(lambda self: self.core.theta0)
    thetaf = property(lambda self: self.core.thetaf)
    target = property(lambda self: self.core.target)
    tf = property(lambda self: self.core.tf)
    steps = property(lambda self: self.core.steps)
    family = property(lambda self: self.core.family)
    objective = property(lambda self: self.core.base_objective)
    #: Degrees.
    final_rotation = property(lambda self: self.core.final_rotation)
    max_rotation = property(lambda self: self.core.max_rotation)
    #: Metres, or None when no clearance is held.
    clearance = property(lambda self: self.core.clearance)
    shape_terms = property(lambda self: self.core.shape_terms)
    #: The spline family's segments M (K = M - 1), None for the other families.
    segments = property(lambda self: self.core.segments)

    def __call__(self, x: Any) -> float:
        return self.core(x)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild_problem, (self._args,))

    def terms(self, x: Any) -> dict[str, float]:
        return self.core.terms(x)

    def trajectory(self, x: Any) -> _core.Trajectory:
        return self.core.trajectory(x)

    @property
    def finals(self) -> np.ndarray:
        """The distinct final configurations (m × n) that reach a cartesian target with the
        base held at its start, by inverse kinematics and the arm's self-motion, nearest to θ0
        first; their straight paths are starts of the local stage. Empty for the other problems
        and when none reaches the target (see ``reach``)."""
        return np.asarray(self.core.finals)

    @property
    def reach(self) -> tuple[float, float] | None:
        """For a cartesian target no configuration reaches with the base held at its start:
        the best attempt's (position error m, attitude error rad); else None."""
        return self.core.reach

    def straight(self) -> np.ndarray:
        """The decision vector of no shaping: c = 0, β = 0, and free final angles at the thetaf
        given with the target (the straight path to the base-fixed solution), else, for a
        pose-only target, the nearest configuration to θ0 that reaches it (``finals[0]``), else θ0."""
        return np.asarray(self.core.straight())

    def feasibility(self, x: Any) -> dict[str, Any]:
        """Constraint violations per kind at ``x`` (exact rate peaks, the end-effector pose
        for ``cartesian``), ``feasible`` and the duration ``tf_min`` its path needs."""
        return self.core.feasibility(x)

    def outputs(self, x: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every final output at ``x`` with its exact Jacobian with respect to ``x``, as
        ``name: (value, jacobian)``: ``attitude_error`` (δq_b), ``base_position``,
        ``ee_position``, ``ee_attitude_error`` (``cartesian``), ``velocity_peaks``,
        ``acceleration_peaks``."""
        return self.core.outputs(x)

    def _eval(self, x: Any) -> dict[str, np.ndarray]:
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._last is None or self._last[0] != key:
            self._last = (key, self.core.nlp_eval(x))
        return self._last[1]

    def scipy(self) -> dict[str, Any]:
        """Keyword arguments of ``scipy.optimize.minimize`` for the local problem, with
        exact derivatives: ``fun`` = ½‖r‖² (``final``: r = δq_b) and its ``jac``, ``bounds``
        (the search box, and the epigraph variable z of ``peak``) and ``constraints`` (the
        equalities, e.g. the end-effector pose for ``cartesian``, as ``eq``; the rate limits
        at the trajectory's true peaks and the rotation limits as ``ineq`` >= 0). Its
        variables are ``problem.core.nlp_start(x)`` (x, and z for ``peak``). One evaluation
        serves all of them at a point::

            scipy.optimize.minimize(x0=problem.core.nlp_start(x0), method="SLSQP", **problem.scipy())
        """
        def fun(x: Any) -> float:
            r = self._eval(x)["r"]
            return 0.5 * float(r @ r)

        def jac(x: Any) -> np.ndarray:
            e = self._eval(x)
            return e["jr"].T @ e["r"]

        constraints: list[dict[str, Any]] = []
        probe = self.core.nlp_eval(self.core.nlp_start(self.straight()))
        if len(probe["ce"]):
            constraints.append({"type": "eq", "fun": lambda x: self._eval(x)["ce"],
                                "jac": lambda x: self._eval(x)["je"]})
        if len(probe["ci"]):
            constraints.append({"type": "ineq", "fun": lambda x: self._eval(x)["ci"],
                                "jac": lambda x: self._eval(x)["ji"]})
        lo, hi = self.core.nlp_bounds
        return {"fun": fun, "jac": jac, "bounds": list(zip(lo.tolist(), hi.tolist())),
                "constraints": constraints}

    def __repr__(self) -> str:
        return f"PlanningProblem({self.core!r})"


#: The arguments of a PlanningProblem, the fields of a config's [scenario] they come from.
_PROBLEM_ARGS = ("problem", "robot", "theta0", "thetaf", "target", "tf", "shape_terms", "weights",
                 "steps", "bounds", "family", "objective", "final_rotation", "max_rotation", "clearance",
                 "segments")


def _rebuild_problem(args: Any) -> PlanningProblem:
    """A pickled problem from its arguments; a damaged pickle is an FbswarmError."""
    import warnings

    from fbswarm.errors import FbswarmWarning

    if not isinstance(args, dict) or not set(args) <= set(_PROBLEM_ARGS):
        extra = sorted(map(str, set(args) - set(_PROBLEM_ARGS))) if isinstance(args, dict) else None
        raise FbswarmError("pickle", "not a pickled PlanningProblem: " + (
            f"unknown arguments {', '.join(extra)}" if extra else f"expected its arguments, got {type(args).__name__}"))
    try:
        with warnings.catch_warnings():  # issued when it was first built
            warnings.simplefilter("ignore", FbswarmWarning)
            return PlanningProblem(**args)
    except FbswarmError as exc:
        raise FbswarmError(("pickle",) + exc.loc, exc.msg) from None
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise FbswarmError("pickle", f"not a pickled PlanningProblem ({type(exc).__name__}: {exc})") from None


def _as_config(cfg: Any) -> _config.Config:
    if isinstance(cfg, _config.Config):
        return cfg
    if isinstance(cfg, dict):
        return _config.from_dict(cfg)
    if isinstance(cfg, (str, os.PathLike)):
        return _config.load(cfg)
    raise FbswarmError("config", f"expected a Config, dict or path, got {type(cfg).__name__}")


@dataclass
class PlanResult:
    """The outcome of ``plan``: the optimizer result, the plan's trajectory, its rollout, its
    fitness terms, whether it is feasible and what duration its path needs."""

    problem: PlanningProblem
    method: str
    seed: int
    result: OptimizeResult
    trajectory: _core.Trajectory
    rollout: _core.Rollout
    terms: dict[str, float]
    feasibility: dict[str, Any]
    #: The local solves of the refining stage (one dict per start), empty without one.
    local: list[dict[str, Any]]
    config: _config.Config | None = None
    #: When no plan is feasible: the feasibility of the least violating constrained solve (the
    #: plan itself is then the path that reaches the task needing the shortest duration).
    least_violation: dict[str, Any] | None = None
    #: Estimated error (rad) of the final base attitude in the problem's own rollout (its
    #: ``steps``), which the terms and the optimizer use.
    attitude_error_estimate: float = float("nan")
    #: For ``peak`` and ``integral``: ``"held"`` when the plan keeps the final rotation within
    #: ``final_rotation``; ``"relaxed"`` when no path found does, and the plan is the least
    #: peak (integral) among paths whose final rotation is within ``relaxed_final_rotation``
    #: degrees, the least final rotation found (lexicographic fallback). None for ``final``.
    objective_case: str | None = None
    relaxed_final_rotation: float | None = None
    #: The straight path of the problem (no shaping; the final angles given with the target,
    #: else the start's): its peak and final base rotation (rad) and end-effector error (m),
    #: the baseline a plan is read against.
    straight: dict[str, float] | None = None

    def __getstate__(self) -> dict[str, Any]:
        # The recorded rollout is rebuilt from the trajectory (deterministic), not pickled.
        state = dict(self.__dict__)
        roll = state.pop("rollout")
        state["_rollout_args"] = (roll.steps, roll.method)
        return state

    def __setstate__(self, state: Any) -> None:
        # A damaged pickle is an FbswarmError at "pickle", not a KeyError.
        need = {"problem": PlanningProblem, "trajectory": _core.Trajectory, "result": dict,
                "terms": dict, "feasibility": dict, "local": list}
        if not isinstance(state, dict) or "_rollout_args" not in state:
            raise FbswarmError("pickle", "not a pickled PlanResult (no recorded rollout)")
        for name, kind in need.items():
            if not isinstance(state.get(name), kind):
                raise FbswarmError(("pickle", name), f"expected a {kind.__name__}, got "
                                   f"{type(state.get(name)).__name__}")
        state = dict(state)
        args = state.pop("_rollout_args")
        if not isinstance(args, tuple) or len(args) != 2:
            raise FbswarmError(("pickle", "_rollout_args"), f"expected (steps, method), got {args!r}")
        steps, method = args
        try:
            roll = _core.rollout(state["problem"].robot, state["trajectory"], steps=steps, method=method)
        except FbswarmError as exc:
            raise FbswarmError(("pickle",) + exc.loc, exc.msg) from None
        self.__dict__.update(state)
        if not isinstance(self.result, OptimizeResult):
            self.result = OptimizeResult(self.result)
        self.rollout = roll

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.result.x)

    @property
    def fitness(self) -> float:
        return float(self.result.fun)

    @property
    def feasible(self) -> bool:
        return bool(self.feasibility["feasible"])

    @property
    def tf_min(self) -> float:
        return float(self.feasibility["tf_min"])

    @property
    def peak_rotation(self) -> float:
        """The largest base rotation angle (rad) over the motion, from the recorded rollout
        (refined between its samples)."""
        return float(self.rollout.peak_rotation)

    @property
    def peak_time(self) -> float:
        """The time (s) of ``peak_rotation``."""
        return float(self.rollout.peak_time)

    @property
    def final_rotation(self) -> float:
        """The base rotation angle (rad) left at t_f, from the recorded rollout."""
        return float(self.rollout.attitude_change)

    @property
    def between_nodes(self) -> float:
        """How far (rad) the recorded peak exceeds the largest rotation at the problem's own
        rollout nodes, the ones the ``peak`` objective bounds (0 when it does not)."""
        return max(0.0, self.peak_rotation - float(self.terms["peak_rotation_rad"]))

    @property
    def ee_error(self) -> tuple[float, float] | None:
        """For ``cartesian``: the end-effector's distance (m) and angle (rad) from the target
        at t_f in the recorded rollout (refined; ``terms`` has the optimizer's own); else None."""
        target = self.problem.target
        if self.problem.kind != "cartesian" or target is None:
            return None
        pos, quat = np.asarray(target[0], dtype=float), np.asarray(target[1], dtype=float)
        return (float(np.linalg.norm(self.rollout.ee_pos[-1] - pos)),
                float(_angles(quat, self.rollout.ee_quat[-1])[0]))

    @property
    def violation(self) -> dict[str, float]:
        """Constraint violation per kind: rate-limit excesses (relative) and, for
        ``cartesian``, the end-effector errors (m, rad)."""
        f = self.feasibility
        return {k: float(f[k]) for k in ("velocity", "acceleration", "ee_position_m", "ee_attitude_rad",
                                         "final_rotation_rad", "max_rotation_rad", "clearance_m")}

    @property
    def clearance(self) -> dict[str, Any] | None:
        """The least distance between the robot's checked bodies over the plan's path (a dense
        check, ``_core.path_clearance``): ``distance`` (m; negative when they overlap),
        ``pair`` (body names), ``time`` (s), ``points`` and ``normal``; None when the robot has
        no collision geometry. Whether the plan had to keep a margin is ``problem.clearance``."""
        if "_clearance" not in self.__dict__:
            self.__dict__["_clearance"] = _core.path_clearance(self.trajectory)
        return self.__dict__["_clearance"]

    @property
    def torque(self) -> dict[str, Any]:
        """The joint torques the plan asks of the motors (the free-floating inverse dynamics,
        ``joint_torques``, on 2001 uniform samples of the motion): ``peak_nm`` per joint,
        ``limit_nm`` (None where none), the worst ``ratio`` of a peak to its limit with its
        ``joint`` (index) and ``time_s`` (a refined check when the problem holds the limits;
        None without limits), and ``energy_j``, the mechanical energy ∫|τ·θ̇| dt."""
        if "_torque" not in self.__dict__:
            traj = self.trajectory
            t = np.linspace(0.0, float(traj.tf), TORQUE_SAMPLES)
            q, dq, ddq = traj.evaluate(t)
            tau = _core.joint_torques(self.problem.robot, q, dq, ddq)
            power = np.abs(np.sum(tau * dq, axis=1))
            energy = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))
            peaks = np.abs(tau).max(axis=0)
            limits = np.asarray(self.problem.robot.max_torque, dtype=float)
            rec: dict[str, Any] = {"peak_nm": peaks.tolist(),
                                   "limit_nm": [None if np.isinf(v) else float(v) for v in limits],
                                   "ratio": None, "joint": None, "time_s": None, "energy_j": energy}
            if np.isfinite(limits).any():
                f = self.feasibility
                if f.get("torque_joint") is not None:
                    rec.update(ratio=float(f["torque_ratio"]), joint=int(f["torque_joint"]),
                               time_s=float(f["torque_time"]))
                else:
                    ratios = np.where(np.isfinite(limits), peaks / limits, 0.0)
                    j = int(np.argmax(ratios))
                    rec.update(ratio=float(ratios[j]), joint=j,
                               time_s=float(t[int(np.argmax(np.abs(tau[:, j])))]))
            self.__dict__["_torque"] = rec
        return self.__dict__["_torque"]

    def _torque_line(self) -> str:
        rec = self.torque
        head = "  torque                 "
        energy = f"; energy {rec['energy_j']:.4g} J"
        if rec["ratio"] is None:
            peaks = ", ".join(f"{v:.3g}" for v in rec["peak_nm"])
            return head + f"peaks [{peaks}] N·m (no limits){energy}"
        j = rec["joint"]
        kept = "kept" if rec["ratio"] <= 1.0 + _core.TORQUE_TOLERANCE else "NOT kept"
        return (head + f"peak |τ|/limit {rec['ratio']:.4f} (joint {j + 1}: "
                f"{rec['peak_nm'][j]:.4g} of {rec['limit_nm'][j]:.4g} N·m at t = {rec['time_s']:.3g} s), "
                f"limits {kept}{energy}")

    def _clearance_record(self) -> dict[str, Any] | None:
        c = self.clearance
        if c is None:
            return None
        return {"distance_m": float(c["distance"]), "pair": list(c["pair"]), "time_s": float(c["time"]),
                "held_m": self.problem.clearance}

    def _clearance_line(self) -> str:
        c, margin = self.clearance, self.problem.clearance
        head = "  clearance              "
        if c is None:
            return head + "not checked: the robot has no two bodies with collision shapes to check"
        where = f"{c['pair'][0]} and {c['pair'][1]} at t = {c['time']:.3g} s"
        least = f"least {c['distance'] * 1e3:.4g} mm ({where})"
        if margin is None:
            overlap = "; the bodies overlap" if c["distance"] < 0 else ""
            return head + f"{least}; no margin held (clearance = 0){overlap}"
        kept = "kept" if c["distance"] >= margin - _core.CLEARANCE_TOLERANCE else "NOT kept"
        return head + f"{least}, margin {margin * 1e3:.4g} mm {kept}"

    def summary(self) -> dict[str, Any]:
        """The fields of result.json."""
        t = self.terms
        ee = self.ee_error
        return {
            "problem": self.problem.kind,
            "family": self.problem.family,
            "objective": self.problem.objective,
            "shape_terms": self.problem.shape_terms,
            "segments": self.problem.segments,
            "final_rotation_held_deg": (self.problem.final_rotation if self.problem.objective != "final"
                                        else None),
            "max_rotation_deg": self.problem.max_rotation,
            "objective_case": self.objective_case,
            "relaxed_final_rotation_deg": self.relaxed_final_rotation,
            "base_peak_rotation_rad": self.peak_rotation,
            "base_peak_time_s": self.peak_time,
            "base_final_rotation_rad": self.final_rotation,
            "base_node_peak_rotation_rad": float(self.terms["peak_rotation_rad"]),
            "base_peak_between_nodes_rad": self.between_nodes,
            "base_rotation_integral_rad2": float(self.terms["rotation_integral_rad2"]),
            "straight": self.straight,
            "method": self.method,
            "seed": self.seed,
            "feasible": self.feasible,
            "violation": self.violation,
            "tf_min_s": self.tf_min,
            "least_violation": None if self.least_violation is None else _feasibility_record(self.least_violation),
            "x": self.x.tolist(),
            "fitness": self.fitness,
            "swarm_fitness": float(self.result.get("swarm_fun", self.fitness)),
            "terms": dict(t),
            "nfev": int(self.result.nfev),
            "nit": int(self.result.nit),
            "local_solves": [{"status": r["status"], "iterations": int(r["iterations"]),
                              "evaluations": int(r["evaluations"]),
                              "feasible": bool(r["feasibility"]["feasible"]),
                              "attitude_error": float(r["attitude_error"])} for r in self.local],
            "message": self.result.message,
            "elapsed_s": float(self.result.elapsed),
            "final_theta": self.rollout.theta[-1].tolist(),
            "base_attitude_change_rad": t["attitude_change_rad"],
            "base_attitude_error_estimate_rad": self.attitude_error_estimate,
            "base_attitude_change_recorded_rad": float(self.rollout.attitude_change),
            "recorded_steps": len(self.rollout.t) - 1,
            "recorded_error_estimate_rad": float(self.rollout.error_estimate),
            "base_attitude_error": t["attitude_error"],
            "base_position_change_m": t["position_change_m"],
            "ee_position_error_m": t["ee_position_error_m"],
            "ee_attitude_error_rad": t["ee_attitude_error_rad"],
            "ee_position_error_recorded_m": None if ee is None else ee[0],
            "ee_attitude_error_recorded_rad": None if ee is None else ee[1],
            "final_base_quat": self.rollout.base_quat[-1].tolist(),
            "final_base_pos": self.rollout.base_pos[-1].tolist(),
            "tf": self.problem.tf,
            "retimed_duration_s": self.retimed_duration,
            "steps": self.problem.steps,
            "config": None if self.config is None else _config.to_dict(self.config),
            "clearance_m": self.problem.clearance,
            "clearance": self._clearance_record(),
            "peak_torque_nm": self.torque["peak_nm"],
            "peak_torque_ratio": self.torque["ratio"],
            "torque": self.torque,
            "target_reach": (None if self.problem.reach is None else
                             {"position_m": self.problem.reach[0], "attitude_rad": self.problem.reach[1]}),
            **self._problem_record(),
            "warnings": self._warnings(),
        }

    @property
    def retimed_duration(self) -> float | None:
        """The duration (s) of the plan's path under its minimum-time law (``retime``), or
        None when the robot has a joint without a finite rate limit."""
        if "_retimed_duration" not in self.__dict__:
            try:
                value: float | None = float(_core.retime(self.trajectory).duration)
            except FbswarmError:
                value = None
            self.__dict__["_retimed_duration"] = value
        return self.__dict__["_retimed_duration"]

    def retimed(self, grid: int | None = None) -> RetimedPlan:
        """The plan's path under its minimum-time law within the robot's rate limits (and its
        torque limits, if it has any), with its recorded rollout (refined to the same accuracy
        as the plan's): the same base motion in a shorter time. ``grid``: points of the time
        law (default ``_core.RETIME_GRID``)."""
        traj = _core.retime(self.trajectory, grid=grid)
        roll = _core.rollout(self.problem.robot, traj, steps=RECORD_STEPS, tol=RECORD_TOL)
        return RetimedPlan(plan=self, trajectory=traj, rollout=roll)

    def _problem_record(self) -> dict[str, Any]:
        """Without a config, what a reader of result.json needs to redraw the plan: the robot
        and, for ``cartesian``, the end-effector target."""
        if self.config is not None:
            return {}
        rec: dict[str, Any] = {"robot": self.problem.robot.to_dict()}
        target = self.problem.target
        if target is not None:
            rec["target"] = {"position": np.asarray(target[0]).tolist(),
                             "quat": np.asarray(target[1]).tolist()}
        return rec

    def text(self) -> str:
        """A human summary. The base rotation it leads with is the recorded rollout's, refined
        until its own error is ~1e-10 rad; the optimised rollout (the problem's ``steps``,
        what the optimizer saw) follows as detail, with its integration error."""
        t = self.terms
        th = np.array2string(self.rollout.theta[-1], precision=4, suppress_small=True)
        v = self.violation
        obj = self.problem.objective
        deg = np.degrees
        what = {"final": "the final base rotation", "peak": "the peak base rotation",
                "integral": "the integral of the base rotation squared"}[obj]
        held = ""
        if obj != "final":
            held = f", final held <= {self.problem.final_rotation:g} deg"
            if self.objective_case == "relaxed":
                held = (f", final NOT held at {self.problem.final_rotation:g} deg: relaxed to the "
                        f"least found, {self.relaxed_final_rotation:.3g} deg")
        robot = self.problem.robot
        base_mass = float(robot.to_dict()["base"]["mass"])
        m = self.problem.segments
        shaping = f"K = {self.problem.shape_terms}" if m is None else f"spline, M = {m} segments, K = {m - 1}"
        lines = [
            f"{self.problem.kind} problem, {self.method.upper()} (seed {self.seed}): "
            f"{self.result.message}",
            f"  robot                  {robot.name or 'unnamed'}: base {base_mass:.4g} kg, arm "
            f"{float(robot.total_mass) - base_mass:.4g} kg, {count(robot.n, 'joint')}, "
            + (f"torque limits {_rates(robot.max_torque, 'N·m')}" if np.isfinite(robot.max_torque).any()
               else "no torque limits"),
            f"  rate limits            velocity {_rates(robot.max_velocity, 'rad/s')}, acceleration "
            f"{_rates(robot.max_acceleration, 'rad/s²')}",
            f"  objective              {obj}: {what}{held} ({shaping})",
            f"  feasible               {'yes' if self.feasible else 'NO'}"
            f"  (the path needs t_f >= {self.tf_min:.4g} s; t_f = {self.problem.tf:g} s)",
            f"  base rotation          final {deg(self.final_rotation):.3g} deg, peak "
            f"{deg(self.peak_rotation):.4g} deg at t = {self.peak_time:.3g} s "
            f"(rollout refined to ~{self.rollout.error_estimate:.1e} rad, "
            f"{len(self.rollout.t) - 1} steps)",
        ]
        if self.straight is not None:
            lines.append(f"  straight path          final {deg(self.straight['final_rotation_rad']):.4g} deg, "
                         f"peak {deg(self.straight['peak_rotation_rad']):.4g} deg"
                         + (f", misses the target by {self.straight['ee_position_error_m'] * 1e3:.4g} mm"
                            if self.problem.kind == "cartesian" else ""))
        err = self.attitude_error_estimate
        steps = self.problem.steps
        lines += [
            f"  base position change   {float(self.rollout.position_change) * 1e3:.4f} mm",
            f"  rate-limit excess      velocity {v['velocity']:.2e}, acceleration "
            f"{v['acceleration']:.2e} (relative)",
            self._clearance_line(),
            self._torque_line(),
        ]
        ee = self.ee_error
        if ee is not None:
            lines.append(f"  end-effector error     {ee[0] * 1e3:.3g} mm, {deg(ee[1]):.3g} deg (refined rollout)")
        lines += [
            f"  optimised rollout      base final {deg(t['attitude_change_rad']):.3g} deg, node peak "
            f"{deg(t['peak_rotation_rad']):.4g} deg"
            + (f", end-effector error {t['ee_position_error_m'] * 1e3:.3g} mm, "
               f"{deg(t['ee_attitude_error_rad']):.3g} deg" if ee is not None else ""),
            f"                         (the optimizer's own {count(steps, 'step')}, integration error ~{err:.1e} rad "
            f"= {deg(err):.1e} deg; the figures above are the accurate ones)",
        ]
        swarm = float(self.result.get("swarm_fun", self.fitness))
        if self.method == "local":
            source = "no swarm: a multi-start local solve"
        elif swarm != self.fitness:
            source = f"the swarm's best point before the local solve had {swarm:.6e} (swarm_fitness)"
        else:
            source = "the swarm's best point"
        lines += [
            f"  final joint angles     {th} rad",
            f"  fitness                {self.fitness:.6e}, the penalty fitness at the plan (result.json's "
            f"fitness); {source}",
            f"  evaluations            {self.result.nfev} in {self.result.elapsed:.3f} s",
        ]
        return "\n".join(lines + self.warnings())

    def warnings(self) -> list[str]:
        """The summary's lines that flag a plan the user should not take at face value: what
        the config left to a default that changes the physics (``Config.warnings``: a URDF's
        light root link taken for the base, joints without rate limits), then what the plan
        itself shows. result.json's ``warnings`` holds the same, without the indent."""
        return [f"  {w}" for w in self._warnings()]

    def _warnings(self) -> list[str]:
        lines: list[str] = [f"warning: {w}" for w in (self.config.warnings if self.config is not None else ())]
        lines += [f"warning: {w}" for w in getattr(self.problem, "notes", ())]
        if self.problem.objective == "peak" and self.between_nodes > 1e-9:
            lines.append(f"note: between the {count(self.problem.steps, 'rollout node')} the objective bounds, "
                         f"the base turns {np.degrees(self.between_nodes):.2g} deg further "
                         f"(recorded peak {np.degrees(self.peak_rotation):.4g} deg); more steps bound it closer.")
        if self.objective_case == "relaxed":
            lines.append(f"warning: no path found keeps the final rotation within "
                         f"{self.problem.final_rotation:g} deg; the least found is "
                         f"{self.relaxed_final_rotation:.3g} deg, and the plan is the least "
                         f"{self.problem.objective} with the final rotation within it. A richer path "
                         f"(shape_terms) or a longer t_f may do better.")
            return lines
        if self.feasible:
            return lines
        least = self.least_violation or self.feasibility
        worst = max(_TOLERANCES, key=lambda k: float(least[k]) / _TOLERANCES[k])
        if self.problem.reach is not None:
            lines.append(f"warning: the target is out of reach of the arm with the base held at its start: "
                         f"the best inverse kinematics solution misses it by {self.problem.reach[0]:.3g} m "
                         f"and {np.degrees(self.problem.reach[1]):.3g} deg.")
        v = self.violation
        own = self.feasibility
        if own["clearance_m"] > _TOLERANCES["clearance_m"] and own.get("clearance_pair"):
            a, b = own["clearance_pair"]
            lines.append(f"warning: the plan does not keep the clearance: {a} and {b} come "
                         f"{float(own['clearance_m']) * 1e3:.3g} mm inside the {self.problem.clearance * 1e3:.4g} mm "
                         f"margin at t = {float(own['clearance_time']):.3g} s "
                         f"({float(own['clearance_distance_m']) * 1e3:.4g} mm apart).")
        if v["ee_position_m"] <= _TOLERANCES["ee_position_m"] and v["ee_attitude_rad"] <= _TOLERANCES["ee_attitude_rad"]:
            then = (f"This plan does the task and keeps the rate limits from t_f = {self.tf_min:.4g} s "
                    f"on: re-plan with a t_f at least that long.")
        else:
            then = (f"This plan is the least violating one; its path keeps the rate limits from "
                    f"t_f = {self.tf_min:.4g} s on.")
        lines.append(f"warning: NO FEASIBLE PLAN was found at t_f = {self.problem.tf:g} s; the smallest "
                     f"violation found is {worst} {float(least[worst]):.3e}. {then}")
        return lines

    def plot_names(self) -> list[str]:
        """The PNGs ``save`` writes for this plan."""
        return [n for n in PLOT_FILES if n != "convergence.png" or "best" in self.result.history]

    def save(self, out_dir: str | os.PathLike[str], plots: bool = True,
             fastest: RetimedPlan | None = None, *, hold: output.Hold | None = None) -> Path:
        """Writes result.json and trajectory.csv, then (with ``plots``) the PNGs, into ``out_dir``;
        with ``fastest`` (``self.retimed()``) the plan also holds its motion as
        trajectory_fastest.csv, and its summary under ``"fastest"`` in result.json.

        The plan comes first: its two files are written durably into a staging folder and
        moved into place together with Ctrl-C held back, replacing the previous plan and
        removing its PNGs (``fbswarm.output.output_set``, all or nothing). The PNGs follow as a
        second set. An error before the plan is in place leaves the folder as it was; a Ctrl-C
        then, or during the PNGs, keeps the plan and raises ``fbswarm.output.SaveInterrupted``
        (a ``KeyboardInterrupt``) naming the PNGs not written; an error while the PNGs are drawn
        keeps the plan and raises ``fbswarm.output.PartlySaved`` naming them. Two saves into one
        folder do not mix their files. ``hold`` (the ``fbswarm.output.Hold`` given to ``plan``)
        is released once the plan is in place, its Ctrl-C counted as one during the save.
        """
        if fastest is not None and not isinstance(fastest, RetimedPlan):
            raise FbswarmError("fastest", f"expected this plan's retimed motion (plan.retimed()) or None, "
                                          f"got {type(fastest).__name__}")
        if fastest is not None and not fastest.of(self):
            raise FbswarmError("fastest", "is the retimed motion of another plan; give this plan's, "
                                          "plan.retimed()")
        if hold is not None and not isinstance(hold, output.Hold):
            raise FbswarmError("hold", f"expected an fbswarm.output.Hold, got {type(hold).__name__}")
        out = Path(out_dir)
        names = self.plot_names() if plots else []
        files = PLAN_FILES + ((FASTEST_CSV,) if fastest is not None else ())
        with output.interrupts_held() as held:
            summary = self.summary()
            if fastest is not None:
                summary["fastest"] = fastest.summary()
            # A previous plan's PNGs and retimed motion go with it.
            with output.output_set(out, remove=PLOT_FILES + (() if fastest is not None else (FASTEST_CSV,))) as stage:
                output.write_json(stage / "result.json", summary, durable=True)
                atomic_write(stage / "trajectory.csv", trajectory_csv(self.rollout), durable=True)
                if fastest is not None:
                    atomic_write(stage / FASTEST_CSV, trajectory_csv(fastest.rollout), durable=True)
            plan_file = os.stat(out / "result.json")
        if hold is not None:
            held += hold.release()
        if held:
            raise output.SaveInterrupted(out, files, names)
        if not names:
            return out
        try:
            with output.output_set(out, unless_changed=("result.json", plan_file)) as stage:
                from fbswarm import plotting

                plotting.plan_figures(self, stage)
        except KeyboardInterrupt:
            raise output.SaveInterrupted(out, files, [n for n in names if not (out / n).exists()]) from None
        except Exception as exc:
            raise output.PartlySaved(out, files, [n for n in names if not (out / n).exists()], exc) from exc
        return out


#: The files of a saved plan, and its PNGs (convergence.png only after a swarm).
PLAN_FILES = ("result.json", "trajectory.csv")
PLOT_FILES = ("joints.png", "base_attitude.png", "base_position.png", "convergence.png")

#: The file of the retimed motion in a result folder.
FASTEST_CSV = "trajectory_fastest.csv"


@dataclass
class RetimedPlan:
    """A plan's path under its minimum-time law (``PlanResult.retimed``): the retimed
    trajectory and its recorded rollout. ``problem`` is the plan's."""

    plan: PlanResult
    trajectory: _core.RetimedTrajectory
    rollout: _core.Rollout

    @property
    def problem(self) -> PlanningProblem:
        return self.plan.problem

    def of(self, plan: PlanResult) -> bool:
        """Whether this is ``plan``'s path retimed (the same path: problem, robot and x)."""
        if plan is self.plan:
            return True
        mine = self.plan
        return (mine.problem.kind == plan.problem.kind and mine.problem.tf == plan.problem.tf
                and mine.problem.robot == plan.problem.robot and np.array_equal(mine.x, plan.x))

    @property
    def duration(self) -> float:
        return float(self.trajectory.duration)

    def summary(self) -> dict[str, Any]:
        """The ``"fastest"`` fields of result.json: both durations, the check of the limits,
        the rate peaks and the base rotation of the retimed rollout."""
        tr, roll = self.trajectory, self.rollout
        return {
            "duration_s": self.duration,
            "tf_s": self.plan.problem.tf,
            "tf_min_s": float(tr.tf_min),
            "grid": len(tr.grid),
            "law": str(tr.law),
            "max_excess": float(tr.max_excess),
            "repairs": int(tr.repairs),
            "stretch": float(tr.stretch),
            "peak_velocity": np.asarray(tr.peak_velocity).tolist(),
            "peak_acceleration": np.asarray(tr.peak_acceleration).tolist(),
            "torque_limited": bool(tr.torque_limited),
            "peak_torque_nm": np.asarray(roll.peak_torques).tolist(),
            "peak_torque_ratio": self._torque_ratio(),
            "base_final_rotation_rad": float(roll.attitude_change),
            "base_peak_rotation_rad": float(roll.peak_rotation),
            "base_peak_time_s": float(roll.peak_time),
            "recorded_steps": len(roll.t) - 1,
            "recorded_error_estimate_rad": float(roll.error_estimate),
            "file": FASTEST_CSV,
        }

    def _torque_ratio(self) -> float | None:
        """The worst ratio of a recorded peak torque to its limit (None without limits)."""
        limits = np.asarray(self.problem.robot.max_torque, dtype=float)
        if not np.isfinite(limits).any():
            return None
        peaks = np.asarray(self.rollout.peak_torques)
        return float(np.max(np.where(np.isfinite(limits), peaks / limits, 0.0)))

    def text(self) -> str:
        """Two lines for the summary printed by ``run --fastest``."""
        tf, tmin = self.plan.problem.tf, float(self.trajectory.tf_min)
        if self.trajectory.law == "uniform":
            head = (f"{self.duration:.4g} s against t_f = {tf:g} s: the uniform law at t_f,min (no "
                    f"faster law on the grid of {len(self.trajectory.grid)} points)")
        else:
            head = (f"{self.duration:.4g} s against t_f = {tf:g} s and the uniform "
                    f"t_f,min = {tmin:.4g} s ({100 * (1 - self.duration / tmin):.1f}% shorter)")
        return "\n".join([
            f"  fastest (retimed)      {head}",
            f"                         same path: base final {np.degrees(self.rollout.attitude_change):.3g} deg, "
            f"peak {np.degrees(self.rollout.peak_rotation):.4g} deg (rollout refined to "
            f"~{self.rollout.error_estimate:.1e} rad); largest rate excess {self.trajectory.max_excess:.1e}"
            + ("" if self._torque_ratio() is None else
               f"; torque limits {'held' if self.trajectory.torque_limited else 'NOT held'}, peak "
               f"|τ|/limit {self._torque_ratio():.4f}"),
        ])


#: The feasibility tolerances per violation kind (rates relative; m; rad).
_TOLERANCES = {"velocity": _core.RATE_TOLERANCE, "acceleration": _core.RATE_TOLERANCE,
               "ee_position_m": _core.POSITION_TOLERANCE, "ee_attitude_rad": _core.ATTITUDE_TOLERANCE,
               "final_rotation_rad": _core.ROTATION_TOLERANCE, "max_rotation_rad": _core.ROTATION_TOLERANCE,
               "clearance_m": _core.CLEARANCE_TOLERANCE}


#: Uniform samples of a plan's motion for its torque figures (PlanResult.torque).
TORQUE_SAMPLES = 2001


def _feasibility_record(f: dict[str, Any]) -> dict[str, Any]:
    """A feasibility dict as result.json holds it: flags as bools, the closest pair as a list
    of names, numbers as floats (an infinite distance, none checked, as None)."""
    out: dict[str, Any] = {}
    for k, v in f.items():
        if k in ("feasible", "task_feasible"):
            out[k] = bool(v)
        elif k == "clearance_pair":
            out[k] = None if v is None else list(v)
        elif k == "torque_joint":
            out[k] = None if v is None else int(v)
        else:
            out[k] = None if np.isinf(v) else float(v)
    return out


def trajectory_csv(roll: _core.Rollout) -> str:
    n = roll.theta.shape[1]
    header = (["t"] + [f"theta{i + 1}" for i in range(n)] + [f"dtheta{i + 1}" for i in range(n)]
              + [f"ddtheta{i + 1}" for i in range(n)]
              + ["base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z"]
              + ["ee_x", "ee_y", "ee_z", "ee_qw", "ee_qx", "ee_qy", "ee_qz"]
              + [f"tau{i + 1}" for i in range(n)])
    data = np.column_stack([roll.t, roll.theta, roll.dtheta, roll.ddtheta, roll.base_quat,
                            roll.base_pos, roll.ee_pos, roll.ee_quat, roll.torques])
    return output.csv_text(header, ([repr(float(v)) for v in row] for row in data))


#: Starts of the local stage. Hybrid: up to half are distinct good swarm points, then the
#: straight path, the straight paths to up to 4 other final configurations of a cartesian
#: target, then uniform draws in the box from the seed; ``method="local"``: the same without
#: the swarm points. Each start gets a short solve (SCOUT_ITER iterations); the FINALISTS best points
#: reached are then solved to convergence.
STARTS = 16
MAX_STARTS = 1000
SCOUT_ITER = 15
FINALISTS = 3


def plan(
    problem: PlanningProblem | _config.Config | dict[str, Any] | str | os.PathLike[str] | None = None,
    method: str | None = None,
    seed: int | None = None,
    popsize: int | None = None,
    maxiter: int | None = None,
    options: dict[str, Any] | None = None,
    *,
    init: str | None = None,
    callback: Callable[[OptimizeResult], Any] | None = None,
    progress: bool = False,
    record_steps: int | None = None,
    refine: bool | None = None,
    starts: int | None = None,
    local_iter: int | None = None,
    hold: output.Hold | None = None,
) -> PlanResult:
    """Plans a motion and returns the best feasible plan found.

    ``problem`` is a ``PlanningProblem``, a config (``Config``, dict or TOML path) or None for
    the default scenario (``cartesian`` at t_f = 30 s, objective ``peak``). Arguments given
    here override the config's optimizer table.

    Hybrid by default: the swarm (``method``: pso, qpso, iqpso — the default — or sapso;
    IQPSO with w = 0.5, eq 35, unless ``options`` says otherwise) explores, then a constrained
    local solver (SQP with exact derivatives) refines, and the best feasible result is the
    plan. Each of the ``starts`` (default 16: up to half of them distinct good swarm points,
    then the straight path, for a cartesian target the straight paths to up to 4 of its other
    final configurations (``PlanningProblem.finals``), then uniform draws in the box from the
    seed) gets a short solve, and the 3 most
    promising points reached are solved to the end. ``refine=False`` gives the pure swarm, the
    paper's method. ``method="local"`` is the same local stage without the swarm, from the
    straight path and uniform draws (its ``result.reason`` is ``"local"``). When no plan is
    feasible, the plan is the path that does the task in the shortest duration, if one was
    found (see ``PlanResult.least_violation``).

    ``local_iter`` caps the SQP iterations of each full local solve (default 200 for the path
    objectives, 100 for ``final``): more lets the solves of a rich family go on towards their
    optimum, at their cost (``[optimizer] local_iter``).

    ``progress`` shows a progress bar; ``record_steps`` sets the steps of the recorded rollout
    (default: 200, or the problem's if more). ``result.swarm_fun`` keeps the swarm's own best.
    ``hold`` (an ``fbswarm.output.Hold``) is started once the search ends and left holding
    Ctrl-C back, for the caller to release once the plan is saved
    (``PlanResult.save(..., hold=hold)``): a Ctrl-C in between cannot lose the plan.
    """
    if hold is not None and not isinstance(hold, output.Hold):
        raise FbswarmError("hold", f"expected an fbswarm.output.Hold, got {type(hold).__name__}")
    recorded: _config.Config | None = None  # the config result.json records, if there was one
    if isinstance(problem, PlanningProblem):
        prob = problem
        cfg = _config.Config(problem=prob.kind)  # the optimizer defaults only
    else:
        cfg = _config.default() if problem is None else _as_config(problem)
        prob = PlanningProblem.from_config(cfg)
        recorded = cfg
    if method is not None and not isinstance(method, str):
        raise FbswarmError("method", f"expected a string, got {method!r}")
    if callback is not None and not callable(callback):
        raise FbswarmError("callback", f"expected a callable, got {type(callback).__name__}")
    if record_steps is not None:
        # Checked before the search, whose plan a too large recording would lose.
        if isinstance(record_steps, bool) or not isinstance(record_steps, (int, np.integer)) or record_steps < 1:
            raise FbswarmError("record_steps", f"expected a positive integer, got {record_steps!r}")
        values = (int(record_steps) + 1) * (3 * prob.robot.n + 22)
        if values > _core.MAX_RECORD_VALUES:
            raise FbswarmError("record_steps", f"a recording of {record_steps} steps holds {values} values; "
                               f"at most {_core.MAX_RECORD_VALUES}")
    method = (method or cfg.method).lower()
    if method not in _config.METHODS + ("local",):
        raise FbswarmError("method", f"must be one of {', '.join(_config.METHODS + ('local',))}; got {method!r}")
    # The optimizer fields taken from the config: an error in one is located in it.
    from_config = {name for name, given in (("popsize", popsize), ("maxiter", maxiter), ("seed", seed),
                                            ("options", options), ("init", init)) if given is None}
    from_config.add("boundary")
    popsize = cfg.popsize if popsize is None else popsize
    maxiter = cfg.maxiter if maxiter is None else maxiter
    seed = cfg.seed if seed is None else seed
    refine = cfg.refine if refine is None else bool(refine)
    if starts is None:
        starts = cfg.starts if cfg.starts is not None else STARTS
    if isinstance(starts, bool) or not isinstance(starts, int) or not 1 <= starts <= MAX_STARTS:
        raise FbswarmError("starts", f"must be an integer from 1 to {MAX_STARTS}, got {starts!r}")
    if local_iter is not None:
        if (isinstance(local_iter, bool) or not isinstance(local_iter, int)
                or not 1 <= local_iter <= _core.MAX_LOCAL_ITER):
            raise FbswarmError("local_iter", f"must be an integer from 1 to {_core.MAX_LOCAL_ITER}, "
                                             f"got {local_iter!r}")
        if recorded is not None:
            # Recorded with the plan's config, which then reproduces it.
            recorded = dataclasses.replace(recorded, local_iter=local_iter)
    else:
        local_iter = cfg.local_iter  # checked with the config
    if options is not None and not isinstance(options, Mapping):
        raise FbswarmError("options", f"expected a dict of optimizer options, got {type(options).__name__}")
    opts = dict(cfg.options if options is None else options)
    if method == "iqpso":
        opts.setdefault("w", PLANNING_IQPSO_W)

    if method == "local":
        t0 = time.perf_counter()
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % 2**63)
        local, best = prob.core.refine(prob.core.multistart_starts(starts, seed), FINALISTS, SCOUT_ITER,
                                       max_iter=local_iter)
        x, least, spent, relaxed = _plan_point(prob, local, best, seed)
        res = OptimizeResult(
            x=x, fun=float(prob(x)), nit=0, nfev=sum(int(r["evaluations"]) for r in local) + spent,
            success=True, seed=seed, elapsed=time.perf_counter() - t0, history={},
            message=f"multi-start local solve, {count(len(local), 'start')}", reason="local",
        )
        res["swarm_fun"] = float(res.fun)
        return _recorded(prob, method, res, hold, local, record_steps, recorded, least, relaxed)

    bar = None
    hook = callback
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=maxiter, desc=f"{prob.kind} {method}", unit="it", leave=False, disable=None)

        def hook(r: OptimizeResult) -> Any:
            bar.update(1)
            bar.set_postfix_str(f"best {r.fun:.3e}")
            return callback(r) if callback is not None else None

    # A spline problem of many segments is searched on fewer, then refined level by level.
    levels = _nested_levels(prob) if refine else [prob]
    sprob = levels[-1]
    try:
        res = minimize(sprob.core.objective, sprob.bounds, method=method, popsize=popsize,
                       maxiter=maxiter, seed=seed, options=opts or None, callback=hook,
                       init=init or cfg.init, boundary=cfg.boundary)
    except FbswarmError as exc:
        if recorded is None or not exc.loc or exc.loc[0] not in from_config:
            raise
        raise _config.ConfigError(("optimizer",) + exc.loc, exc.msg, file=cfg.source or None) from None
    finally:
        if bar is not None:
            bar.close()
    if sprob is not prob and np.all(np.isfinite(res.x)):
        res["x"] = _lifted_through(levels, res.x)
        res["fun"] = float(prob(res.x))
    res["swarm_fun"] = float(res.fun)
    local: list[dict[str, Any]] = []
    least = relaxed = None
    if refine and np.all(np.isfinite(res.x)) and res.reason != "interrupted":
        t0 = time.perf_counter()
        try:
            points, used = _local_starts(sprob, res, starts)
            # A spline problem of a path objective also searches the joint family, whose best
            # plans, fitted by the splines, join the local results (_monomial_counterpart).
            coarse = _monomial_counterpart(sprob)
            if coarse is None:
                local, best = sprob.core.refine(points, FINALISTS, SCOUT_ITER, max_iter=local_iter)
            else:
                cres = minimize(coarse.core.objective, coarse.bounds, method=method, popsize=popsize,
                                maxiter=maxiter, seed=res.seed, options=opts or None,
                                init=init or cfg.init, boundary=cfg.boundary)
                cpoints, _ = _local_starts(coarse, cres, starts)
                # Both local stages at once, each filling the cores the other leaves idle; the
                # joint family's best distinct plans, fitted by the splines, restored and solved.
                (local, best), (clocal, _), lifted = sprob.core.refine_beside(
                    points, coarse.core, cpoints, FINALISTS, SCOUT_ITER, lift=coarse.shape_terms,
                    max_iter=local_iter)
                res["coarse_nfev"] = int(cres.nfev) + sum(int(r["evaluations"]) for r in clocal)
                res["nfev"] = int(res.nfev) + res["coarse_nfev"]
                local = local + lifted
                best = _best_distinct(local, 1)[0]
                used["lifted"] = len(lifted)
            # Level by level to the problem's segments: the best distinct plans of the coarser
            # level, lifted exactly (knot insertion), solved on the finer.
            for fine, rough in _coarse_to_fine(levels):
                res["nfev"] = int(res.nfev) + sum(int(r["evaluations"]) for r in local)
                local, best = _solved_again(fine, [fine.core.lift(local[i]["x"], rough.shape_terms)
                                                   for i in _best_distinct(local, FINALISTS)], local_iter)
            if sprob is not prob:
                used["levels"] = [p.segments for p in levels[::-1]]
            x, least, spent, relaxed = _plan_point(prob, local, best, int(res.seed))
        except KeyboardInterrupt:
            # Ctrl-C in the local stage keeps the finished search: the swarm's best.
            local, least, relaxed = [], None, None
            res["reason"] = "interrupted"
            res["message"] = f"{res.message}; interrupted in the local stage: the swarm's best"
        else:
            res["x"], res["fun"] = x, float(prob(x))
            res["nfev"] = int(res.nfev) + sum(int(r["evaluations"]) for r in local) + spent
            res["starts"] = used
            res["message"] = f"{res.message}; refined by SQP from {starts_text(res['starts'])}"
        res["elapsed"] = float(res.elapsed) + time.perf_counter() - t0
    return _recorded(prob, method, res, hold, local, record_steps, recorded, least, relaxed)


def replanned(prob: PlanningProblem, x: Any, record: Mapping[str, Any], cfg: _config.Config | None, *,
              note: str, evaluations: int = 0) -> PlanResult:
    """The plan of ``prob`` at ``x``, a decision vector found after the search whose summary
    is ``record`` (result.json's fields: its method, seed, counts, time and message), e.g. a
    front's point solved from a neighbour's path. The plan records ``note`` in its message and
    the ``evaluations`` spent on it; it has no local solves of its own."""
    x = np.asarray(x, dtype=float)
    res = OptimizeResult(x=x, fun=float(prob(x)), nit=int(record["nit"]),
                         nfev=int(record["nfev"]) + int(evaluations), success=True, seed=int(record["seed"]),
                         elapsed=float(record["elapsed_s"]), history={},
                         message=f"{record['message']}; {note}", reason="warm")
    res["swarm_fun"] = float(record.get("swarm_fitness", res.fun))
    return _recorded(prob, str(record["method"]), res, None, [], None, cfg)


def _local_starts(prob: PlanningProblem, res: OptimizeResult,
                  starts: int) -> tuple[list[list[float]], dict[str, int]]:
    """The starts of the hybrid plan's local stage after the swarm ``res``: up to half the
    ``starts`` distinct swarm points, the straight path, straight paths to other final
    configurations and uniform draws (from the swarm's seed). The stage solves each shortly,
    then the ``FINALISTS`` most promising to the end. Returns the starts and their counts."""
    points = prob.core.distinct_starts(res["pbest"], res["fpbest"], max(1, starts // 2))
    draws = starts - len(points)
    finals = len(prob.core.final_starts(max(0, min(_core.FINAL_STARTS, draws - 2)))) if draws else 0
    points += prob.core.multistart_starts(draws, int(res.seed)) if draws else []
    used = {"swarm": len(points) - draws, "straight": 1 if draws else 0, "finals": finals,
            "uniform": max(draws - 1 - finals, 0)}
    return points, used


#: Shape terms of the joint-family search that a spline problem of a path objective adds
#: (the default scenario's K; see ``_monomial_counterpart``).
LIFT_FROM_TERMS = 4


def _monomial_counterpart(prob: PlanningProblem) -> PlanningProblem | None:
    """For a spline problem of a path objective in its default box, the same task in the joint
    family with ``LIFT_FROM_TERMS`` monomial terms, which the hybrid plan searches too, after
    the splines' own search: the same swarm and local stage, whose best distinct plans are
    fitted by the splines (``lift_monomials``), moved onto the constraints and solved again
    beside the splines' own results. Neither search finds the better basin on every task
    (docs/guide/planning.md measures both). None for every other problem."""
    if prob.segments is None or prob.objective == "final" or prob._args.get("bounds") is not None:
        return None
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its notes are the spline problem's, issued once
        return PlanningProblem(**{**prob._args, "family": "joint", "segments": None,
                                  "shape_terms": LIFT_FROM_TERMS})


#: A spline problem of a path objective (in its default box) with at least twice this many
#: segments, an even number, is searched on half its segments (recursively), and the coarser
#: level's best distinct plans, lifted exactly, are solved on the finer (``_nested_levels``).
NESTED_BASE = 8


def _nested_levels(prob: PlanningProblem) -> list[PlanningProblem]:
    """The problems a hybrid plan of ``prob`` searches, finest (``prob``) first: for a spline
    problem of a path objective in its default box with M ≥ 2 ``NESTED_BASE`` segments, M
    even, ``prob`` then the levels of its half (the whole search runs on the coarsest, whose
    ``FINALISTS`` best distinct plans are lifted and solved on each finer level in turn; a plan
    is never worse than the coarser level's: the lift is exact, and a solve never ends worse
    than a feasible start); else ``[prob]``."""
    m = prob.segments
    if (m is None or m % 2 or m // 2 < NESTED_BASE or prob.objective == "final"
            or prob._args.get("bounds") is not None):
        return [prob]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its notes are the finer problem's, issued once
        half = PlanningProblem(**{**prob._args, "segments": m // 2})
    return [prob] + _nested_levels(half)


#: Restarts at most of a nested level's solves (``_solved_again``), and the least relative fall
#: of the best plan's objective value that makes another worth it.
NESTED_RESTARTS, NESTED_RESTART_GAIN = 3, 1e-3


def _solved_again(prob: PlanningProblem, starts: list[np.ndarray],
                  local_iter: int | None = None) -> tuple[list[dict[str, Any]], int]:
    """Full solves of ``prob`` from ``starts``, each started again from where it ended (a fresh
    penalty, damping and curvature estimate) while that lowers the best feasible plan's value
    by more than ``NESTED_RESTART_GAIN`` (relative), at most ``NESTED_RESTARTS`` times; the
    solves stop short of the finer level's optimum (at their iteration limit, or ``stalled``
    where the penalty and damping they built up hold the steps back), and a restart goes on
    with a fresh estimate. A solve never ends
    worse than a feasible start, so neither does a restart. The evaluations of every round
    are counted in the results'. ``local_iter``: each solve's SQP iterations at most."""
    local, best = prob.core.refine(starts, max_iter=local_iter)
    for _ in range(NESTED_RESTARTS):
        if not local[best]["feasibility"]["feasible"]:
            break
        again, b = prob.core.refine([r["x"] for r in local], max_iter=local_iter)
        for r, before in zip(again, local):
            r["start"] = before["start"]
            r["evaluations"] = int(r["evaluations"]) + int(before["evaluations"])
            r["iterations"] = int(r["iterations"]) + int(before["iterations"])
        gain = float(local[best]["value"]) - float(again[b]["value"])
        local, best = again, b
        if gain <= NESTED_RESTART_GAIN * abs(float(local[best]["value"])):
            break
    return local, best


def _coarse_to_fine(levels: list[PlanningProblem]) -> list[tuple[PlanningProblem, PlanningProblem]]:
    """The steps up ``levels`` (finest first, as ``_nested_levels`` gives them) from the
    coarsest: (finer, coarser) pairs."""
    return list(zip(levels[-2::-1], levels[:0:-1]))


def _lifted_through(levels: list[PlanningProblem], x: Any) -> np.ndarray:
    """``x`` of the coarsest of ``levels`` as the same trajectory of the finest."""
    x = np.asarray(x, dtype=float)
    for fine, rough in _coarse_to_fine(levels):
        x = fine.core.lift(x, rough.shape_terms)
    return x


def _best_distinct(local: list[dict[str, Any]], count_: int) -> list[int]:
    """Indices of up to ``count_`` local results, best first, that differ from those taken
    (some coordinate by more than 1e-6). The order is the core's (``local::compare``, which
    also gives ``refine``'s best): feasible first, then the least objective value
    (``value``), else the least violation, the first of equals. The core's own
    ``local::best_distinct`` is the same rule, for the joint family's plans that
    ``refine_beside`` lifts inside the core (a test holds the two to the same picks)."""
    def key(i: int) -> tuple[int, float]:
        r = local[i]
        feasible = r["feasibility"]["feasible"]
        return (0 if feasible else 1, float(r["value"]) if feasible else float(r["feasibility"]["violation"]))
    taken: list[int] = []
    for i in sorted(range(len(local)), key=key):
        x = np.asarray(local[i]["x"])
        if all(np.max(np.abs(x - np.asarray(local[j]["x"]))) > 1e-6 for j in taken):
            taken.append(i)
        if len(taken) == count_:
            break
    return taken


def starts_text(starts: Mapping[str, int]) -> str:
    """The starts of the local stage in words, as the run message and the convergence plot
    give them: ``starts`` counts the swarm points, the straight path (0 or 1), the straight
    paths to other final configurations of the target, the uniform draws and, for a spline
    plan of a path objective, the joint-family plans fitted by the splines
    (``result["starts"]``)."""
    parts = []
    if starts.get("swarm"):
        parts.append(count(int(starts["swarm"]), "swarm point"))
    if starts.get("straight"):
        parts.append("the straight path")
    if starts.get("finals"):
        parts.append(count(int(starts["finals"]), "other final configuration of the target",
                           "other final configurations of the target"))
    if starts.get("uniform"):
        parts.append(count(int(starts["uniform"]), "uniform draw"))
    if starts.get("lifted"):
        parts.append(count(int(starts["lifted"]), "joint-family plan", "joint-family plans")
                     + f" (K = {LIFT_FROM_TERMS}) fitted by the splines")
    if not parts:
        return "no starts"
    text = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    levels = starts.get("levels")
    if levels:
        text += (f" on {levels[0]} segments, then the best {FINALISTS} lifted and solved on "
                 + ", then ".join(str(m) for m in levels[1:]))
    return text


def _recorded(prob: PlanningProblem, method: str, res: OptimizeResult, hold: output.Hold | None,
              *args: Any) -> PlanResult:
    """``_result`` once the search is done: a Ctrl-C while the result is recorded must not
    lose it. It ends the run as one in the search does (reason "interrupted"), with the
    complete plan. With ``hold``, Ctrl-C stays held after the return (the caller releases it)."""
    if hold is not None:
        hold.start()
        out = _result(prob, method, res, *args)
        held = hold.held
    else:
        with output.interrupts_held() as held:
            out = _result(prob, method, res, *args)
    if held and out.result.get("reason") != "interrupted":
        out.result["reason"] = "interrupted"
        out.result["message"] = f"{out.result.message}; Ctrl-C after the search (the plan is complete)"
    return out


def _pose_reached(f: dict[str, Any]) -> bool:
    """Whether a path does the task at some speed: the target reached, and the clearance kept
    (which, unlike a rate limit, a longer t_f does not restore)."""
    return (f["ee_position_m"] <= _TOLERANCES["ee_position_m"]
            and f["ee_attitude_rad"] <= _TOLERANCES["ee_attitude_rad"]
            and f["clearance_m"] <= _TOLERANCES["clearance_m"])


def _plan_point(prob: PlanningProblem, local: list[dict[str, Any]],
                best: int, seed: int) -> tuple[np.ndarray, dict[str, Any] | None, int, float | None]:
    """The plan's decision vector from the local solves, when none is feasible the
    feasibility of the least violating one, and the evaluations spent here. Then a second local stage without the rate limits
    looks for paths that do the task at any speed: a rate violation, unlike a missed target,
    goes away with a longer t_f, so the plan becomes the path that does the task in the
    shortest duration, if any does. The last value is, for a path objective whose final
    rotation no path found keeps, the least final rotation found (degrees): the plan is then
    the least path measure among paths within it (see ``_relaxed``; ``seed`` draws its starts)."""
    if local[best]["feasibility"]["feasible"]:
        return np.asarray(local[best]["x"]), None, 0, None
    doing = [r for r in local if r["feasibility"]["task_feasible"]]
    if prob.objective != "final" and doing:
        return _relaxed(prob, doing, local, seed)
    free, _ = prob.core.refine([r["x"] for r in local], FINALISTS, SCOUT_ITER, rates=False)
    spent = sum(int(r["evaluations"]) for r in free)
    doing = [r for r in local + free if _pose_reached(r["feasibility"])]
    if not doing:
        return np.asarray(local[best]["x"]), local[best]["feasibility"], spent, None
    pick = min(doing, key=lambda r: r["feasibility"]["tf_min"])
    return np.asarray(pick["x"]), local[best]["feasibility"], spent, None


#: The lexicographic fallback's slack on the least final rotation found (relative, and
#: absolute in degrees).
RELAX_REL, RELAX_ABS = 1e-3, 1e-7


def _relaxed(prob: PlanningProblem, doing: list[dict[str, Any]], local: list[dict[str, Any]],
             seed: int) -> tuple[np.ndarray, dict[str, Any] | None, int, float | None]:
    """The lexicographic fallback of a path objective when no path found keeps the final
    rotation: first the least final rotation, a search of its own over several basins
    (``Problem.least_final``: ``final`` solves from the paths that do the task, the local
    stage's starts and ends, the straight paths to every final configuration of the target,
    and uniform draws from ``seed``), then the least path measure that keeps the final
    rotation within that value (slack RELAX_REL, RELAX_ABS). When the value found is within
    the final rotation asked, the plan is the path objective's solve from that path with the
    limit asked, if it is feasible (then the final rotation is held, not relaxed)."""
    given = [r["x"] for r in doing] + [r["x"] for r in local] + [r["start"] for r in local]
    first, b = prob.core.least_final(given, seed)
    spent = sum(int(r["evaluations"]) for r in first)
    least = first[b]
    if not least["feasibility"]["feasible"]:
        least = min(doing, key=lambda r: r["attitude_error"])
    phi = float(np.degrees(2.0 * np.arcsin(min(1.0, float(least["attitude_error"])))))
    if least["feasibility"]["feasible"] and phi <= prob.final_rotation:
        # The search found a path that holds the final rotation after all: the plan is the
        # path objective's solve from it with the final rotation held as asked (relaxed to
        # the least found, it would be held tighter than asked), when that solve is feasible.
        held, bh = prob.core.refine([least["x"]])
        spent += sum(int(r["evaluations"]) for r in held)
        if held[bh]["feasibility"]["feasible"]:
            return np.asarray(held[bh]["x"]), None, spent, None
    bound = phi * (1.0 + RELAX_REL) + RELAX_ABS
    if prob.max_rotation is not None and bound > prob.max_rotation:
        # The least final rotation found already exceeds the bound on the rotation over the
        # whole motion: no path found keeps max_rotation, and none is relaxed to. The plan is
        # the least final rotation found, reported infeasible (its violation says which bound).
        return np.asarray(least["x"]), prob.feasibility(least["x"]), spent, None
    relaxed = prob.core.with_objective(final_rotation=bound)
    second, b2 = relaxed.refine([least["x"]])
    spent += sum(int(r["evaluations"]) for r in second)
    x = second[b2]["x"] if second[b2]["feasibility"]["feasible"] else least["x"]
    return np.asarray(x), None, spent, bound


def _result(prob: PlanningProblem, method: str, res: OptimizeResult, local: list[dict[str, Any]],
            record_steps: int | None, recorded: _config.Config | None,
            least: dict[str, Any] | None = None, relaxed: float | None = None) -> PlanResult:
    steps = record_steps or max(prob.steps, RECORD_STEPS)
    tol = None if record_steps else RECORD_TOL
    traj = prob.trajectory(res.x)
    roll = _core.rollout(prob.robot, traj, steps=steps, tol=tol)
    estimate = _core.rollout(prob.robot, traj, steps=prob.steps).error_estimate
    feasibility = prob.feasibility(res.x)
    case = None
    if prob.objective != "final":
        case = "relaxed" if relaxed is not None else ("held" if feasibility["feasible"] else None)
    return PlanResult(problem=prob, method=method, seed=int(res.seed), result=res,
                      trajectory=traj, rollout=roll, terms=prob.terms(res.x),
                      feasibility=feasibility, local=local, config=recorded,
                      least_violation=least, attitude_error_estimate=float(estimate),
                      objective_case=case, relaxed_final_rotation=relaxed,
                      straight=straight_baseline(prob, steps, tol))


def retime(plan: PlanResult | _core.Trajectory, *, grid: int | None = None,
           torque: bool | None = None) -> _core.RetimedTrajectory:
    """The minimum-time law of a plan's path (a ``PlanResult`` or a ``Trajectory``) within its
    robot's joint velocity and acceleration limits and, with ``torque`` (default: whether the
    robot has torque limits), its joint torque limits: TOPP-RA's reachability analysis on
    ``grid`` points of the path parameter (default ``_core.RETIME_GRID``), with the limits
    kept between grid points (``RetimedTrajectory.max_excess`` reports the check). The base
    moves exactly as under the plan's uniform timing, in a shorter time."""
    if isinstance(plan, PlanResult):
        plan = plan.trajectory
    if not isinstance(plan, _core.Trajectory):
        raise FbswarmError("plan", f"expected a PlanResult or a Trajectory, got {type(plan).__name__}")
    return _core.retime(plan, grid=grid, torque=torque)


def check_retimable(cfg: _config.Config | _core.Robot) -> None:
    """Raises ``FbswarmError`` (a ``ConfigError`` for a config, located in it) when the robot
    of ``cfg`` has a joint without a finite positive velocity or acceleration limit: its path
    has no minimum-time law (``retime``). What ``run --fastest`` checks before the search."""
    if isinstance(cfg, _core.Robot):
        robot, where, source = cfg, (), None
    else:
        robot = _core.Robot.default() if cfg.robot is None else _core.Robot.from_dict(cfg.robot)
        where, source = ("robot",), cfg.source or None
    for name, values in (("max_velocity", robot.max_velocity), ("max_acceleration", robot.max_acceleration)):
        for j, v in enumerate(np.asarray(values, dtype=float)):
            if not (np.isfinite(v) and v > 0):
                msg = (f"the retimed motion (--fastest) needs a finite positive limit on every joint, "
                       f"got {v:g}; without one the shortest duration is 0")
                loc = where + ("joints", j, name)
                if source is not None or where:
                    raise _config.ConfigError(loc, msg, file=source)
                raise FbswarmError(loc, msg)


def straight_baseline(prob: PlanningProblem, steps: int, tol: float | None) -> dict[str, float]:
    """The straight path's peak and final base rotation (rad, recorded rollout) and its
    end-effector error (m): what a plan is read against."""
    x = prob.straight()
    roll = _core.rollout(prob.robot, prob.trajectory(x), steps=steps, tol=tol)
    return {"peak_rotation_rad": float(roll.peak_rotation), "peak_time_s": float(roll.peak_time),
            "final_rotation_rad": float(roll.attitude_change),
            "ee_position_error_m": float(prob.terms(x)["ee_position_error_m"])}
