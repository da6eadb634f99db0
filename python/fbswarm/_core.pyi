"""Type stubs of the Rust extension ``fbswarm._core``."""

from os import PathLike
from typing import Any, Callable, Sequence, final

from typing_extensions import Self, disjoint_base

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fbswarm.errors import FbswarmError as FbswarmError

__all__ = [
    "ATTITUDE_TOLERANCE",
    "CLEARANCE_TOLERANCE",
    "TORQUE_TOLERANCE",
    "DEFAULT_CLEARANCE",
    "DEFAULT_SHAPE_TERMS",
    "DEFAULT_STEPS",
    "FINAL_STARTS",
    "MAX_LOCAL_ITER",
    "FbswarmError",
    "IK_TOLERANCE",
    "JointTrajectory",
    "Kinematics",
    "MAX_RECORD_VALUES",
    "Objective",
    "PATH_SHAPE_TERMS",
    "POSITION_TOLERANCE",
    "PaperTrajectory",
    "Problem",
    "RATE_TOLERANCE",
    "RETIME_CHECK_PARTS",
    "RETIME_GRID",
    "RETIME_MAX_GRID",
    "RETIME_MIN_GRID",
    "ROTATION_TOLERANCE",
    "RetimedTrajectory",
    "Robot",
    "Rollout",
    "TestFunction",
    "Trajectory",
    "__version__",
    "_check_config",
    "_front_pass",
    "_inverse_kinematics",
    "_lambda_schedule",
    "_minimize",
    "_minimize_runs",
    "base_twist",
    "joint_torques",
    "base_acceleration",
    "clearance",
    "collision_shapes",
    "distances",
    "generalized_jacobian",
    "kinematics",
    "path_clearance",
    "retime",
    "rollout",
]

__version__: str
DEFAULT_STEPS: int
MAX_RECORD_VALUES: int

_Array = NDArray[np.float64]

@final
class Robot:
    @staticmethod
    def default() -> Robot: ...
    @staticmethod
    def from_dict(d: dict[str, Any]) -> Robot: ...
    @staticmethod
    def load(path: str | PathLike[str]) -> Robot: ...
    def save(self, path: str | PathLike[str]) -> None: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_general(self) -> Robot: ...
    @staticmethod
    def from_urdf(
        path: str | PathLike[str],
        base_link: str | None = None,
        tip_link: str | None = None,
        base: dict[str, Any] | None = None,
        max_velocity: float | Sequence[float] | None = None,
        max_acceleration: float | Sequence[float] | None = None,
        max_torque: float | Sequence[float] | None = None,
        limits: dict[str, Sequence[float]] | None = None,
        missing_meshes: str = "error",
    ) -> Robot: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]: ...
    @property
    def name(self) -> str: ...
    @property
    def n(self) -> int: ...
    @property
    def body_names(self) -> list[str]: ...
    @property
    def has_geometry(self) -> bool: ...
    @property
    def checked_pairs(self) -> list[tuple[str, str]]: ...
    @property
    def convention(self) -> str: ...
    @property
    def total_mass(self) -> float: ...
    @property
    def lower_limits(self) -> _Array: ...
    @property
    def upper_limits(self) -> _Array: ...
    @property
    def max_velocity(self) -> _Array: ...
    @property
    def max_acceleration(self) -> _Array: ...
    @property
    def max_torque(self) -> _Array: ...
    def with_max_torque(self, max_torque: float | Sequence[float]) -> Robot: ...

@final
class Kinematics:
    @property
    def frames(self) -> _Array: ...
    @property
    def com(self) -> _Array: ...
    @property
    def axes(self) -> _Array: ...
    @property
    def axis_points(self) -> _Array: ...
    @property
    def ee_frame(self) -> _Array: ...
    @property
    def ee_pos(self) -> _Array: ...
    @property
    def ee_quat(self) -> _Array: ...
    @property
    def system_com(self) -> _Array: ...

def kinematics(
    robot: Robot,
    theta: ArrayLike,
    base_quat: Sequence[float] | None = None,
    base_pos: Sequence[float] | None = None,
) -> Kinematics: ...
def base_twist(
    robot: Robot, theta: ArrayLike, dtheta: ArrayLike, base_quat: Sequence[float] | None = None
) -> _Array: ...
def base_acceleration(robot: Robot, theta: ArrayLike, dtheta: ArrayLike, ddtheta: ArrayLike) -> _Array: ...
def joint_torques(robot: Robot, theta: ArrayLike, dtheta: ArrayLike, ddtheta: ArrayLike) -> _Array: ...
def clearance(robot: Robot, theta: ArrayLike) -> dict[str, Any] | None: ...
def distances(robot: Robot, theta: ArrayLike) -> list[dict[str, Any]]: ...
def collision_shapes(robot: Robot, theta: ArrayLike) -> list[dict[str, Any]]: ...
def path_clearance(traj: Trajectory, samples: int | None = None) -> dict[str, Any] | None: ...
def generalized_jacobian(
    robot: Robot, theta: ArrayLike, base_quat: Sequence[float] | None = None
) -> _Array: ...

@disjoint_base
class Trajectory:
    def evaluate(self, t: ArrayLike) -> tuple[_Array, _Array, _Array]: ...
    def peak_rates(self, samples: int | None = None) -> tuple[_Array, _Array]: ...
    @property
    def tf(self) -> float: ...
    @property
    def n(self) -> int: ...
    @property
    def theta0(self) -> _Array: ...
    @property
    def thetaf(self) -> _Array: ...
    @property
    def coeffs(self) -> _Array: ...

@final
class PaperTrajectory(Trajectory):
    def __new__(
        cls, robot: Robot, theta0: ArrayLike, beta: ArrayLike, tf: float, coeffs: ArrayLike | None = None
    ) -> Self: ...
    @property
    def beta(self) -> _Array: ...

@final
class JointTrajectory(Trajectory):
    def __new__(
        cls,
        robot: Robot,
        theta0: ArrayLike,
        thetaf: ArrayLike,
        coeffs: ArrayLike | None = None,
        tf: float = 10.0,
        segments: int | None = None,
    ) -> Self: ...

@final
class Rollout:
    steps: int
    method: str
    error_estimate: float
    @property
    def t(self) -> _Array: ...
    @property
    def theta(self) -> _Array: ...
    @property
    def dtheta(self) -> _Array: ...
    @property
    def ddtheta(self) -> _Array: ...
    @property
    def base_quat(self) -> _Array: ...
    @property
    def base_pos(self) -> _Array: ...
    @property
    def com(self) -> _Array: ...
    @property
    def torques(self) -> _Array: ...
    @property
    def peak_torques(self) -> _Array: ...
    @property
    def ee_pos(self) -> _Array: ...
    @property
    def ee_quat(self) -> _Array: ...
    @property
    def attitude_error(self) -> float: ...
    @property
    def peak_rotation(self) -> float: ...
    @property
    def peak_time(self) -> float: ...
    @property
    def attitude_change(self) -> float: ...
    @property
    def position_change(self) -> float: ...

@final
class RetimedTrajectory:
    def evaluate(self, t: ArrayLike) -> tuple[_Array, _Array, _Array]: ...
    def peak_rates(self, samples: int | None = None) -> tuple[_Array, _Array]: ...
    @property
    def duration(self) -> float: ...
    @property
    def tf(self) -> float: ...
    @property
    def tf_min(self) -> float: ...
    @property
    def n(self) -> int: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def path(self) -> Trajectory: ...
    @property
    def theta0(self) -> _Array: ...
    @property
    def thetaf(self) -> _Array: ...
    @property
    def grid(self) -> _Array: ...
    @property
    def times(self) -> _Array: ...
    @property
    def sdot(self) -> _Array: ...
    @property
    def max_velocity(self) -> _Array: ...
    @property
    def max_acceleration(self) -> _Array: ...
    @property
    def max_torque(self) -> _Array: ...
    @property
    def torque_limited(self) -> bool: ...
    @property
    def peak_torque(self) -> _Array: ...
    @property
    def peak_velocity(self) -> _Array: ...
    @property
    def peak_acceleration(self) -> _Array: ...
    @property
    def max_excess(self) -> float: ...
    @property
    def max_ratio(self) -> float: ...
    @property
    def law(self) -> str: ...
    @property
    def repairs(self) -> int: ...
    @property
    def stretch(self) -> float: ...
    @property
    def check_samples(self) -> int: ...

def retime(traj: Trajectory, grid: int | None = None, torque: bool | None = None) -> RetimedTrajectory: ...
def rollout(
    robot: Robot,
    traj: Trajectory | RetimedTrajectory,
    steps: int | None = None,
    method: str = "magnus6",
    tol: float | None = None,
) -> Rollout: ...

RATE_TOLERANCE: float
RETIME_GRID: int
RETIME_MIN_GRID: int
RETIME_MAX_GRID: int
RETIME_CHECK_PARTS: int
ROTATION_TOLERANCE: float
DEFAULT_SHAPE_TERMS: int
PATH_SHAPE_TERMS: int
POSITION_TOLERANCE: float
ATTITUDE_TOLERANCE: float
CLEARANCE_TOLERANCE: float
TORQUE_TOLERANCE: float
DEFAULT_CLEARANCE: float
IK_TOLERANCE: float
FINAL_STARTS: int
MAX_LOCAL_ITER: int

@final
class Problem:
    def __new__(
        cls,
        robot: Robot,
        problem: str,
        theta0: ArrayLike,
        tf: float,
        thetaf: ArrayLike | None = None,
        target_pos: Sequence[float] | None = None,
        target_quat: Sequence[float] | None = None,
        shape_terms: int | None = None,
        weights: dict[str, float] | None = None,
        steps: int | None = None,
        bounds: tuple[Sequence[float], Sequence[float]] | None = None,
        family: str = "joint",
        objective: str = "final",
        final_rotation: float | None = None,
        max_rotation: float | None = None,
        clearance: float | None = None,
        segments: int | None = None,
    ) -> Self: ...
    def with_clearance(self, margin: float) -> Problem: ...
    @property
    def clearance(self) -> float | None: ...
    @property
    def clearance_taus(self) -> _Array: ...
    def with_objective(
        self,
        objective: str | None = None,
        final_rotation: float | None = None,
        max_rotation: float | None = None,
    ) -> Problem: ...
    @property
    def base_objective(self) -> str: ...
    @property
    def final_rotation(self) -> float: ...
    @property
    def max_rotation(self) -> float | None: ...
    @property
    def nlp_bounds(self) -> tuple[_Array, _Array]: ...
    def nlp_start(self, x: ArrayLike) -> _Array: ...
    def lift(self, x: ArrayLike, k: int) -> _Array: ...
    def lift_monomials(self, x: ArrayLike, k: int) -> _Array: ...
    def carry(self, x: ArrayLike, from_tf: float) -> _Array: ...
    @property
    def kind(self) -> str: ...
    @property
    def family(self) -> str | None: ...
    @property
    def dim(self) -> int: ...
    @property
    def tf(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def theta0(self) -> _Array: ...
    @property
    def thetaf(self) -> _Array | None: ...
    @property
    def straight_thetaf(self) -> _Array | None: ...
    @property
    def finals(self) -> _Array: ...
    @property
    def reach(self) -> tuple[float, float] | None: ...
    @property
    def shape_terms(self) -> int: ...
    @property
    def segments(self) -> int | None: ...
    @property
    def target(self) -> tuple[_Array, _Array] | None: ...
    @property
    def weights(self) -> dict[str, float]: ...
    @property
    def bounds(self) -> tuple[_Array, _Array]: ...
    @property
    def objective(self) -> Objective: ...
    def __call__(self, x: ArrayLike) -> float: ...
    def terms(self, x: ArrayLike) -> dict[str, float]: ...
    def nlp_eval(self, x: ArrayLike) -> dict[str, _Array]: ...
    def outputs(self, x: ArrayLike) -> dict[str, tuple[_Array, _Array]]: ...
    def feasibility(self, x: ArrayLike) -> dict[str, Any]: ...
    def refine(
        self,
        starts: Sequence[Sequence[float]],
        finalists: int | None = None,
        scout_iter: int = 15,
        max_iter: int | None = None,
        rates: bool = True,
        restore: bool = False,
    ) -> tuple[list[dict[str, Any]], int]: ...
    def refine_beside(
        self,
        starts: Sequence[Sequence[float]],
        other: Problem,
        other_starts: Sequence[Sequence[float]],
        finalists: int,
        scout_iter: int = 15,
        lift: int | None = None,
        max_iter: int | None = None,
    ) -> tuple[tuple[list[dict[str, Any]], int], tuple[list[dict[str, Any]], int], list[dict[str, Any]]]: ...
    def least_final(
        self, given: Sequence[Sequence[float]], seed: int
    ) -> tuple[list[dict[str, Any]], int]: ...
    def distinct_starts(
        self, points: ArrayLike, fitness: ArrayLike, count: int, min_distance: float = 0.05
    ) -> list[list[float]]: ...
    def multistart_starts(self, count: int, seed: int) -> list[list[float]]: ...
    def final_starts(self, count: int) -> list[list[float]]: ...
    def straight(self) -> _Array: ...
    def trajectory(self, x: ArrayLike) -> Trajectory: ...

# --- swarm optimizers ---
@final
class TestFunction:
    """A built-in test function of Table 2 ("sphere", "rastrigin", "griewank", "schwefel222")."""

    def __new__(
        cls, name: str) -> Self: ...
    @property
    def name(self) -> str: ...
    @property
    def range(self) -> tuple[float, float]: ...
    def bounds(self, dim: int) -> list[tuple[float, float]]: ...
    def __call__(self, x: ArrayLike) -> Any: ...  # float for a 1-D x, else an array of x.shape[:-1]

@final
class Objective:
    """A Rust objective of fixed dimension (planning problems), usable by ``minimize``."""

    @property
    def dim(self) -> int: ...
    @property
    def name(self) -> str: ...
    def __call__(self, x: ArrayLike) -> Any: ...

def _check_config(data: dict[str, Any]) -> dict[str, dict[str, Any]]: ...
def _front_pass(
    problems: Sequence[Problem], xs: Sequence[Sequence[float]], changed: Sequence[bool],
    solve: bool = True,
) -> list[tuple[int, bool, dict[str, Any]] | None]: ...
def _inverse_kinematics(
    robot: Robot,
    position: Sequence[float],
    rotation: Sequence[float],
    near: Sequence[float] | None = None,
    seeds: int | None = None,
    seed: int = 0,
    self_motion: bool = True,
    max_solutions: int | None = None,
) -> list[tuple[_Array, float, float]]: ...
def _minimize(
    fun: TestFunction | Objective | Callable[..., Any],
    bounds: Any,
    method: Any,
    popsize: Any,
    maxiter: Any,
    seed: Any,
    options: Any,
    init: Any,
    boundary: Any,
    target: Any,
    max_time: Any,
    keep_positions: Any,
    vectorized: Any,
    callback: Any,
) -> dict[str, Any]: ...
def _minimize_runs(
    fun: TestFunction | Objective,
    bounds: Any,
    method: Any,
    popsize: Any,
    maxiter: Any,
    seeds: Any,
    options: Any,
    init: Any,
    boundary: Any,
    target: Any,
    max_time: Any,
    keep_positions: Any,
) -> list[dict[str, Any]]: ...
def _lambda_schedule(
    t: ArrayLike, n: float, w: float, a: float = 1.0, b: float = 0.5, kind: str = "paper"
) -> Any: ...
