"""Inverse kinematics of the arm with its base held at its start: the final configurations
that reach an end-effector pose, including a redundant arm's self-motion family."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from fbswarm import _core
from fbswarm.errors import FbswarmError


@dataclass(frozen=True)
class IkSolution:
    """One configuration and how well it reaches the pose."""

    #: Joint angles (rad).
    angles: np.ndarray
    #: ‖p_d − p_e‖ (m) and the attitude error angle (rad).
    position_error: float
    attitude_error: float

    @property
    def reached(self) -> bool:
        """Within ``fbswarm._core.IK_TOLERANCE`` (1e-10 m and rad)."""
        return self.position_error <= _core.IK_TOLERANCE and self.attitude_error <= _core.IK_TOLERANCE


def pose(loc: str, target: Any) -> tuple[list[float], list[float]]:
    """A target pose ``(position, rotation)``, or a mapping ``{"position": ..., "quat": ...}``
    (or ``"rotation"``) as a config gives it, as flat lists for the core: the rotation a unit
    quaternion (4 values, scalar first) or a 3×3 rotation matrix (row-major), or an
    FbswarmError at ``loc``."""
    if isinstance(target, Mapping):
        # As a config's [scenario.target] gives it: position, and quat or rotation.
        for key in target:
            if key not in ("position", "quat", "rotation"):
                raise FbswarmError((loc, str(key)), "unknown key; a target has position, and quat or rotation")
        if "position" not in target:
            raise FbswarmError((loc, "position"), "missing")
        if ("quat" in target) == ("rotation" in target):
            raise FbswarmError(loc, "give one of quat (a unit quaternion, scalar first) and rotation "
                                    "(a 3×3 rotation matrix)")
        pairs = (("position", target["position"]), ("quat", target["quat"]) if "quat" in target
                 else ("rotation", target["rotation"]))
    elif isinstance(target, (str, bytes)) or not hasattr(target, "__len__") or len(target) != 2:
        raise FbswarmError(loc, "expected a pair (position, rotation) or a mapping with position and quat "
                                "or rotation: rotation a unit quaternion (scalar first) or a 3×3 rotation matrix")
    else:
        try:
            pairs = (("position", target[0]), ("rotation", target[1]))
        except (KeyError, IndexError, TypeError):
            raise FbswarmError(loc, "expected a pair (position, rotation)") from None
    out = []
    for (name, value), shapes in zip(pairs, ([(3,)], [(4,), (3, 3)])):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise FbswarmError(f"{loc}.{name}", f"expected numbers, got {value!r}") from None
        if arr.shape not in shapes:
            raise FbswarmError(f"{loc}.{name}", f"expected shape {' or '.join(map(str, shapes))}, "
                                                f"got {arr.shape}")
        out.append(arr.ravel().tolist())
    return out[0], out[1]


def inverse_kinematics(robot: _core.Robot, target: Any, *, near: Any = None, seeds: int = 8,
                       seed: int = 0, self_motion: bool = True, max_solutions: int = 64) -> list[IkSolution]:
    """Every distinct configuration found (> 0.1 rad apart in some joint) that puts the
    end-effector at ``target = (position, rotation)`` with the base at its start, within the
    joint limits, nearest to ``near`` (default: the middle of the limits) first.

    Solves start from ``near`` and ``seeds`` uniform draws (from ``seed``); with
    ``self_motion``, each solution's self-motion family (a 7-joint arm's one free direction)
    is walked and sampled. Each solution carries its residual; when none reaches the pose
    (residual above 1e-10 m or rad), the list holds the best attempt alone, ``reached`` False.
    """
    if not isinstance(robot, _core.Robot):
        raise FbswarmError("robot", f"expected a Robot, got {type(robot).__name__}")
    position, rotation = pose("target", target)
    if near is not None:
        try:
            near = np.asarray(near, dtype=float)
        except (TypeError, ValueError):
            raise FbswarmError("near", f"expected a list of numbers, got {near!r}") from None
        if near.shape != (robot.n,):
            raise FbswarmError("near", f"needs {robot.n} values, got shape {near.shape}")
        near = near.tolist()
    for name, value in (("seed", seed), ("self_motion", self_motion)):
        if name == "self_motion" and not isinstance(value, (bool, np.bool_)):
            raise FbswarmError(name, f"expected True or False, got {value!r}")
        if name == "seed" and (isinstance(value, bool) or not isinstance(value, (int, np.integer))
                               or not 0 <= value < 2**64):
            raise FbswarmError(name, f"expected an integer from 0 to 2**64 - 1, got {value!r}")
    found = _core._inverse_kinematics(robot, position, rotation, near=near, seeds=seeds, seed=int(seed),
                                      self_motion=bool(self_motion), max_solutions=max_solutions)
    return [IkSolution(np.asarray(a), float(p), float(r)) for a, p, r in found]
