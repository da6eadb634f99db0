"""Trajectory planning end to end: a problem, an optimizer run, the best plan and its rollout."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fbswarm import _core
from fbswarm import config as _config
from fbswarm.optimize import OptimizeResult, minimize

#: IQPSO's w for planning (eq 35); the test functions use 0.1 (eq 34).
PLANNING_IQPSO_W = 0.5
#: Steps of the recorded rollout of a plan (smooth curves; at least the problem's steps).
RECORD_STEPS = 200


class PlanningProblem:
    """A planning problem: ``paper``, ``joint`` or ``cartesian`` (see the README).

    Build it from keyword arguments, ``PlanningProblem(problem="joint", thetaf=...)``, or
    from a config, ``PlanningProblem.from_config("plan.toml")``. Calling it on a decision
    vector gives the fitness; ``terms(x)`` every term; ``trajectory(x)`` the trajectory.
    """

    def __init__(
        self,
        problem: str = "joint",
        robot: _core.Robot | dict[str, Any] | None = None,
        theta0: Any = None,
        thetaf: Any = None,
        target: tuple[Any, Any] | None = None,
        tf: float = _config.TF,
        shape_terms: int = 1,
        weights: dict[str, float] | None = None,
        steps: int | None = None,
        bounds: Any = None,
    ) -> None:
        if robot is None:
            robot = _core.Robot.default()
        elif isinstance(robot, dict):
            robot = _core.Robot.from_dict(robot)
        elif not isinstance(robot, _core.Robot):
            raise ValueError(f"robot: expected a Robot or a robot dict, got {type(robot).__name__}")
        default_scenario = robot.n == len(_config.THETA0)
        if theta0 is None:
            if not default_scenario:
                raise ValueError("theta0: needed for a robot that is not 7-jointed")
            theta0 = _config.THETA0
        if thetaf is None and problem in ("joint", "cartesian") and target is None:
            if not default_scenario:
                raise ValueError("thetaf: needed for a robot that is not 7-jointed")
            thetaf = _config.THETAF
        lohi = None
        if bounds is not None:
            arr = np.asarray(bounds, dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise ValueError(f"bounds: expected (lo, hi) pairs, got shape {arr.shape}")
            lohi = (arr[:, 0].tolist(), arr[:, 1].tolist())
        tpos, tquat = (None, None) if target is None else (list(target[0]), list(target[1]))
        self.core = _core.Problem(
            robot,
            problem,
            np.asarray(theta0, dtype=float),
            float(tf),
            thetaf=None if thetaf is None else np.asarray(thetaf, dtype=float),
            target_pos=tpos,
            target_quat=tquat,
            shape_terms=shape_terms,
            weights=weights,
            steps=steps,
            bounds=lohi,
        )

    @classmethod
    def from_config(cls, cfg: _config.Config | dict[str, Any] | str | os.PathLike[str]) -> PlanningProblem:
        """A problem from a ``Config``, a config dict or a TOML file."""
        cfg = _as_config(cfg)
        target = None
        if cfg.target_position is not None:
            target = (cfg.target_position, cfg.target_quat)
        prefix = f"{cfg.source}: " if cfg.source else ""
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
            )
        except _config.ConfigError:
            raise
        except ValueError as exc:
            raise _config.ConfigError(f"{prefix}scenario.{exc}") from None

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

    def __call__(self, x: Any) -> float:
        return self.core(x)

    def terms(self, x: Any) -> dict[str, float]:
        return self.core.terms(x)

    def trajectory(self, x: Any) -> _core.Trajectory:
        return self.core.trajectory(x)

    def straight(self) -> np.ndarray:
        """The decision vector of no shaping (c = 0) or no motion (β = 0)."""
        return np.zeros(self.dim)

    def __repr__(self) -> str:
        return f"PlanningProblem({self.core!r})"


def _as_config(cfg: Any) -> _config.Config:
    if isinstance(cfg, _config.Config):
        return cfg
    if isinstance(cfg, dict):
        return _config.from_dict(cfg)
    if isinstance(cfg, (str, os.PathLike)):
        return _config.load(cfg)
    raise ValueError(f"config: expected a Config, dict or path, got {type(cfg).__name__}")


@dataclass
class PlanResult:
    """The outcome of ``plan``: optimizer result, best trajectory, its rollout and terms."""

    problem: PlanningProblem
    method: str
    seed: int
    result: OptimizeResult
    trajectory: _core.Trajectory
    rollout: _core.Rollout
    terms: dict[str, float]
    config: _config.Config | None = None

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.result.x)

    @property
    def fitness(self) -> float:
        return float(self.result.fun)

    def summary(self) -> dict[str, Any]:
        """The fields of result.json."""
        t = self.terms
        return {
            "problem": self.problem.kind,
            "method": self.method,
            "seed": self.seed,
            "x": self.x.tolist(),
            "fitness": self.fitness,
            "swarm_fitness": float(self.result.get("swarm_fun", self.fitness)),
            "terms": dict(t),
            "nfev": int(self.result.nfev),
            "nit": int(self.result.nit),
            "message": self.result.message,
            "elapsed_s": float(self.result.elapsed),
            "final_theta": self.rollout.theta[-1].tolist(),
            "base_attitude_change_rad": t["attitude_change_rad"],
            "base_attitude_error": t["attitude_error"],
            "base_position_change_m": t["position_change_m"],
            "ee_position_error_m": t["ee_position_error_m"],
            "ee_attitude_error_rad": t["ee_attitude_error_rad"],
            "final_base_quat": self.rollout.base_quat[-1].tolist(),
            "final_base_pos": self.rollout.base_pos[-1].tolist(),
            "tf": self.problem.tf,
            "steps": self.problem.steps,
            "config": None if self.config is None else _config.to_dict(self.config),
        }

    def text(self) -> str:
        """A human summary."""
        t = self.terms
        th = np.array2string(self.rollout.theta[-1], precision=4, suppress_small=True)
        return "\n".join([
            f"{self.problem.kind} problem, {self.method.upper()} (seed {self.seed}): "
            f"{self.result.message}",
            f"  fitness                {self.fitness:.6e}",
            f"  base attitude change   {np.degrees(t['attitude_change_rad']):.6f} deg  "
            f"(|dq_b| = {t['attitude_error']:.3e})",
            f"  base position change   {t['position_change_m'] * 1e3:.4f} mm",
            f"  velocity penalty       {t['velocity_penalty']:.3e} rad/s",
            f"  acceleration penalty   {t['acceleration_penalty']:.3e} rad/s^2",
            f"  end-effector error     {t['ee_position_error_m'] * 1e3:.4f} mm, "
            f"{np.degrees(t['ee_attitude_error_rad']):.5f} deg",
            f"  final joint angles     {th} rad",
            f"  evaluations            {self.result.nfev} in {self.result.elapsed:.3f} s",
        ] + self.warnings())

    def warnings(self) -> list[str]:
        """Lines that flag a plan the user should not take at face value."""
        t, out = self.terms, []
        if t["velocity_penalty"] > 1e-9 or t["acceleration_penalty"] > 1e-9:
            out.append("  warning: the plan exceeds the joint-rate limits (see the penalties); the "
                       "task may be infeasible within them at this t_f")
        if self.problem.kind == "cartesian" and (t["ee_position_error_m"] > 1e-3
                                                 or t["ee_attitude_error_rad"] > np.radians(0.1)):
            out.append("  warning: the end-effector target is missed by more than 1 mm or 0.1°")
        return out

    def save(self, out_dir: str | os.PathLike[str], plots: bool = True) -> Path:
        """Writes result.json, trajectory.csv and (with ``plots``) PNGs into ``out_dir``.

        Each file is written to a temporary name and renamed into place, so an interrupted
        save never leaves a half-written file.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "result.json", json.dumps(self.summary(), indent=2) + "\n")
        atomic_write(out / "trajectory.csv", trajectory_csv(self.rollout))
        if plots:
            from fbswarm import plotting

            plotting.plan_figures(self, out)
        return out


def atomic_write(path: Path, data: str | bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def trajectory_csv(roll: _core.Rollout) -> str:
    n = roll.theta.shape[1]
    header = (["t"] + [f"theta{i + 1}" for i in range(n)] + [f"dtheta{i + 1}" for i in range(n)]
              + [f"ddtheta{i + 1}" for i in range(n)]
              + ["base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z"]
              + ["ee_x", "ee_y", "ee_z", "ee_qw", "ee_qx", "ee_qy", "ee_qz"])
    data = np.column_stack([roll.t, roll.theta, roll.dtheta, roll.ddtheta, roll.base_quat,
                            roll.base_pos, roll.ee_pos, roll.ee_quat])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in data:
        w.writerow([repr(float(v)) for v in row])
    return buf.getvalue()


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
    polish: bool | None = None,
) -> PlanResult:
    """Plans with a swarm optimizer and returns the best plan.

    ``problem`` is a ``PlanningProblem``, a config (``Config``, dict or TOML path) or None
    for the default ``joint`` scenario. Arguments given here override the config's optimizer
    table. IQPSO uses w = 0.5 (eq 35) unless ``options`` says otherwise. ``progress`` shows a
    progress bar; ``record_steps`` sets the steps of the recorded rollout of the best plan
    (default: 200, or the problem's if more). ``polish`` (default: on for ``cartesian``) refines the swarm's
    best by Levenberg–Marquardt on the pose residuals, kept only if it lowers the fitness;
    ``result.swarm_fun`` keeps the swarm's own best.
    """
    recorded: _config.Config | None = None  # the config result.json records, if there was one
    if isinstance(problem, PlanningProblem):
        prob = problem
        cfg = _config.Config(problem=prob.kind)  # the optimizer defaults only
    else:
        cfg = _config.Config() if problem is None else _as_config(problem)
        prob = PlanningProblem.from_config(cfg)
        recorded = cfg
    method = (method or cfg.method).lower()
    if method not in _config.METHODS:
        raise ValueError(f"method: must be one of {', '.join(_config.METHODS)}; got {method!r}")
    popsize = cfg.popsize if popsize is None else popsize
    maxiter = cfg.maxiter if maxiter is None else maxiter
    seed = cfg.seed if seed is None else seed
    opts = dict(cfg.options if options is None else options)
    if method == "iqpso":
        opts.setdefault("w", PLANNING_IQPSO_W)

    bar = None
    hook = callback
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=maxiter, desc=f"{prob.kind} {method}", unit="it", leave=False, disable=None)

        def hook(r: OptimizeResult) -> Any:
            bar.update(1)
            bar.set_postfix_str(f"best {r.fun:.3e}")
            return callback(r) if callback is not None else None

    try:
        res = minimize(prob.core.objective, prob.bounds, method=method, popsize=popsize,
                       maxiter=maxiter, seed=seed, options=opts or None, callback=hook,
                       init=init or cfg.init, boundary=cfg.boundary)
    finally:
        if bar is not None:
            bar.close()
    res["swarm_fun"] = float(res.fun)
    if polish is None:
        polish = prob.kind == "cartesian"
    if polish:
        x = np.asarray(prob.core.polish(res.x, 500))
        if not np.array_equal(x, res.x):
            res["x"], res["fun"] = x, float(prob(x))
            res["message"] = f"{res.message}; polished by Levenberg-Marquardt"
    traj = prob.trajectory(res.x)
    roll = _core.rollout(prob.robot, traj, steps=record_steps or max(prob.steps, RECORD_STEPS))
    return PlanResult(problem=prob, method=method, seed=int(res.seed), result=res,
                      trajectory=traj, rollout=roll, terms=prob.terms(res.x), config=recorded)
