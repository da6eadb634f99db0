"""fbswarm: plan arm motions of a free-floating space robot that disturb its base least.

The physics and the optimizers run in the Rust extension ``fbswarm._core``; this package
re-exports them and adds configuration, experiments and plotting.
"""

# The interpreter has loaded these before any package, and ``_signal`` is the built-in module
# under ``signal`` (no file to read, no enum to import): the start-up handler below is in place
# after as little work as possible.
import _signal
import os as _os
import sys as _sys


def _interrupted_while_starting(signum: int, frame: object) -> None:
    """Ctrl-C while the command line is still importing: exit as an interrupted command does
    (code 130, one line), not with a traceback. ``cli.main`` restores Python's handler before
    any work, so nothing is lost: the process ends at once, as no exception raised inside an
    import can be swallowed by the importing code or turned into an ImportError there (numpy's
    C extensions do that)."""
    _sys.stderr.write("interrupted\n")
    _sys.stderr.flush()
    _os._exit(130)


# Only when this import starts the command line (``python -m fbswarm``: argv[0] is "-m" while
# the package imports; the ``fbswarm`` script), and only over Python's own handler.
_argv0 = _sys.argv[0] if _sys.argv else ""
if ((_argv0 == "-m" or _os.path.basename(_argv0) == "fbswarm")
        and _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler):
    _signal.signal(_signal.SIGINT, _interrupted_while_starting)

from fbswarm.errors import FbswarmError, FbswarmWarning  # noqa: E402
from fbswarm._core import (  # noqa: E402
    JointTrajectory,
    Kinematics,
    PaperTrajectory,
    RetimedTrajectory,
    Robot,
    Rollout,
    __version__,
    base_twist,
    joint_torques,
    base_acceleration,
    clearance,
    collision_shapes,
    distances,
    generalized_jacobian,
    kinematics,
    path_clearance,
    rollout,
)
from fbswarm import functions  # noqa: E402
from fbswarm.optimize import OptimizeResult, lambda_schedule, minimize, minimize_runs  # noqa: E402
from fbswarm.ik import IkSolution, inverse_kinematics  # noqa: E402
from fbswarm.planning import PlanningProblem, PlanResult, RetimedPlan, plan, retime  # noqa: E402
from fbswarm.front import FrontResult, front  # noqa: E402
from fbswarm.sweep import sweep  # noqa: E402
from fbswarm.validate import Validation, validate  # noqa: E402

__all__ = [
    "FbswarmError",
    "FbswarmWarning",
    "FrontResult",
    "IkSolution",
    "JointTrajectory",
    "Kinematics",
    "OptimizeResult",
    "PaperTrajectory",
    "PlanResult",
    "PlanningProblem",
    "RetimedPlan",
    "RetimedTrajectory",
    "Robot",
    "Rollout",
    "Validation",
    "__version__",
    "base_twist",
    "joint_torques",
    "base_acceleration",
    "clearance",
    "collision_shapes",
    "distances",
    "functions",
    "front",
    "generalized_jacobian",
    "inverse_kinematics",
    "kinematics",
    "lambda_schedule",
    "minimize",
    "minimize_runs",
    "path_clearance",
    "plan",
    "retime",
    "rollout",
    "sweep",
    "validate",
]
