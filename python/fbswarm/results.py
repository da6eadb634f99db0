"""Reading a result folder written by ``run`` (result.json and trajectory.csv), checked.

``animate`` and ``validate`` read plans through :func:`read`, so both refuse the same damaged
folders, with one line naming the file: a result.json that is not a JSON object or whose
fields have the wrong types, a trajectory.csv that is not a table of finite numbers of
sensible size, whose times do not increase, or that lacks a column.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fbswarm.errors import FbswarmError

#: The largest magnitude of a value in trajectory.csv: the robot's own bound on lengths and
#: angles (``Robot`` rejects larger ones); times, rates and quaternions are far inside it.
MAX_VALUE = 1e6

#: The columns every trajectory.csv has, beside the per-joint ones.
BASE_COLUMNS = ("t", "base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z",
                "ee_x", "ee_y", "ee_z", "ee_qw", "ee_qx", "ee_qy", "ee_qz")

#: The type each field of result.json has when it is there.
_FIELDS: dict[str, tuple[type, ...]] = {"config": (dict,), "robot": (dict,), "target": (dict,),
                                         "x": (list,), "message": (str,), "fastest": (dict,)}


@dataclass
class SavedPlan:
    """A result folder as read: its summary (result.json), the trajectory table and the
    number of joints."""

    folder: Path
    summary: dict[str, Any]
    header: list[str]
    data: np.ndarray
    n: int
    #: The table read: trajectory.csv, or the retimed motion's (``fbswarm.planning.FASTEST_CSV``).
    trajectory_name: str = "trajectory.csv"

    @property
    def result_file(self) -> Path:
        return self.folder / "result.json"

    @property
    def trajectory_file(self) -> Path:
        return self.folder / self.trajectory_name

    def cols(self, *names: str) -> np.ndarray:
        """The columns ``names`` of the table, (rows, len(names))."""
        idx = {name: i for i, name in enumerate(self.header)}
        return self.data[:, [idx[c] for c in names]]

    @property
    def t(self) -> np.ndarray:
        return self.cols("t")[:, 0]

    def joints(self, prefix: str = "theta") -> np.ndarray:
        return self.cols(*[f"{prefix}{i + 1}" for i in range(self.n)])

    def fastest_grid(self) -> int:
        """The grid of the retimed motion recorded in result.json's ``fastest`` block, checked
        against the table read (trajectory_fastest.csv) before anything is rebuilt from it: an
        integer grid whose intervals divide the table's (the recorded rollout takes a whole
        number of steps per grid interval), and the block's duration the table's. Raises
        ``FbswarmError`` at result.json's field."""
        from fbswarm import _core

        block = self.summary.get("fastest")
        res = str(self.result_file)
        if block is None:
            raise FbswarmError(("fastest",), "missing: the folder has no retimed motion recorded "
                               "(written by run --fastest?)", file=res)
        grid = block.get("grid")
        if isinstance(grid, bool) or not isinstance(grid, int):
            raise FbswarmError(("fastest", "grid"), f"expected an integer, got {grid!r}", file=res)
        intervals = len(self.data) - 1
        if not 3 <= grid <= _core.RETIME_MAX_GRID or intervals % (grid - 1):
            raise FbswarmError(("fastest", "grid"), f"{grid} does not fit {self.trajectory_name}: its "
                               f"{intervals} intervals are not a whole number per grid interval", file=res)
        duration = block.get("duration_s")
        if duration is not None:
            if isinstance(duration, bool) or not isinstance(duration, (int, float)):
                raise FbswarmError(("fastest", "duration_s"), f"expected a number, got {duration!r}", file=res)
            end = float(self.t[-1])
            if not abs(float(duration) - end) <= 1e-9 * max(1.0, abs(end)):
                raise FbswarmError(("fastest", "duration_s"), f"{duration!r} s, but {self.trajectory_name} "
                                   f"ends at {end!r} s", file=res)
        return grid

    def problem(self) -> Any:
        """The planning problem rebuilt from the config recorded in result.json, or None
        when it records none. Raises ``FbswarmError`` at result.json when it does not
        rebuild."""
        cfg = self.summary.get("config")
        if cfg is None:
            return None
        from fbswarm.planning import PlanningProblem

        try:
            return PlanningProblem.from_config(cfg)
        except (ValueError, TypeError) as exc:
            raise FbswarmError((), f"its config does not rebuild the problem ({exc})",
                               file=str(self.result_file)) from None

    def robot(self, problem: Any = None) -> Any:
        """The robot of the plan: the problem's, else the one recorded, else the default."""
        from fbswarm import _core

        if problem is not None:
            return problem.robot
        try:
            if self.summary.get("robot"):
                return _core.Robot.from_dict(self.summary["robot"])
        except (ValueError, TypeError) as exc:
            raise FbswarmError((), f"its robot does not rebuild ({exc})", file=str(self.result_file)) from None
        return _core.Robot.default()


def read(folder: str | Path, trajectory: str = "trajectory.csv") -> SavedPlan:
    """Reads and checks a result folder: result.json and the table ``trajectory`` (the
    uniform plan's trajectory.csv, or the retimed motion's). Raises ``FbswarmError`` naming
    the file at fault."""
    if not isinstance(folder, (str, os.PathLike)):
        raise FbswarmError(("folder",), f"expected a folder name, got {type(folder).__name__}")
    if not isinstance(trajectory, str) or not trajectory or Path(trajectory).name != trajectory:
        raise FbswarmError(("trajectory",), f"expected the name of a table in the folder "
                           f"(trajectory.csv or trajectory_fastest.csv), got {trajectory!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise FbswarmError((), "no such folder", file=str(folder))
    res, csv = folder / "result.json", folder / trajectory
    for f in (res, csv):
        if not f.is_file():
            raise FbswarmError((), "missing (not a folder written by run?)", file=str(f))
    try:
        summary = json.loads(res.read_text())
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise FbswarmError((), f"not valid JSON ({str(exc).splitlines()[0] if str(exc) else exc})",
                           file=str(res)) from None
    if not isinstance(summary, dict):
        raise FbswarmError((), f"expected a JSON object, got {type(summary).__name__}", file=str(res))
    for key, types in _FIELDS.items():
        if summary.get(key) is not None and not isinstance(summary[key], types):
            raise FbswarmError((key,), f"expected {types[0].__name__}, got {type(summary[key]).__name__}",
                               file=str(res))
    try:
        text = csv.read_text()
        header = text.split("\n", 1)[0].strip().split(",")
        with warnings.catch_warnings():  # an empty file: the error below says so
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    except (ValueError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FbswarmError((), f"unreadable ({first})", file=str(csv)) from None
    n = sum(1 for name in header if name.startswith("theta") and name[5:].isdigit())
    if n == 0 or len(data) < 2 or data.shape[1] != len(header):
        raise FbswarmError((), "needs a header, joint columns and at least 2 rows", file=str(csv))
    needed = list(BASE_COLUMNS) + [f"{p}{i + 1}" for p in ("theta", "dtheta", "ddtheta") for i in range(n)]
    missing = [c for c in needed if c not in header]
    if missing:
        raise FbswarmError((), f"no column {missing[0]}", file=str(csv))
    if not np.all(np.isfinite(data)):
        raise FbswarmError((), "holds NaN or infinite values", file=str(csv))
    big = np.abs(data) > MAX_VALUE
    if big.any():
        row, c = (int(v) for v in np.argwhere(big)[0])
        raise FbswarmError((), f"{header[c]} = {data[row, c]:g} at row {row + 1} is beyond "
                           f"{MAX_VALUE:g} in magnitude", file=str(csv))
    plan = SavedPlan(folder=folder, summary=summary, header=header, data=data, n=n, trajectory_name=trajectory)
    if not np.all(np.diff(plan.t) > 0):
        raise FbswarmError((), "the times are not increasing", file=str(csv))
    return plan


__all__ = ["MAX_VALUE", "SavedPlan", "read"]
