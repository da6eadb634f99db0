"""The disturbance–duration front: one scenario planned over a range of durations.

Each point is the scenario at one t_f, planned by ``planning.plan`` exactly as
``python -m fbswarm run`` plans it (the points are the items of a ``sweep`` over
``scenario.tf``, so they run here or on Dask and a rerun resumes). The front is the table
t_f, feasible, peak and final base rotation, t_f,min of each point's path and the duration of
that path under its minimum-time law (``retime``: the same base motion, as fast as the limits
allow), and one plot of the peak and final rotation against t_f with the infeasible durations
marked: the curve a mission engineer reads to choose a duration.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fbswarm import config as _config
from fbswarm import output
from fbswarm.errors import FbswarmError

#: Columns of front.csv.
COLUMNS = ("tf_s", "feasible", "objective_case", "peak_rotation_deg", "peak_time_s",
           "final_rotation_deg", "tf_min_s", "retimed_duration_s", "elapsed_s", "error")


@dataclass
class FrontResult:
    """The front's rows (one dict per duration, by t_f), its folder and the files written."""

    rows: list[dict[str, Any]]
    out: Path
    files: list[Path]

    @property
    def failed(self) -> int:
        """Points whose plan failed (their row holds the error)."""
        return sum(1 for r in self.rows if r["error"])


def durations(tf: tuple[float, float], points: int) -> list[float]:
    """``points`` durations evenly spaced over ``tf`` = (a, b), a <= b."""
    if isinstance(points, bool) or not isinstance(points, int) or not 1 <= points <= 1000:
        raise FbswarmError("points", f"must be an integer from 1 to 1000, got {points!r}")
    try:
        a, b = (float(v) for v in tf)
    except (TypeError, ValueError):
        raise FbswarmError("tf", f"expected a pair (a, b) of durations in s, got {tf!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and 0 < a <= b):
        raise FbswarmError("tf", f"needs 0 < a <= b, got ({a}, {b})")
    if points == 1 or a == b:
        return [a] * (1 if a == b else points)
    return [float(v) for v in np.linspace(a, b, points)]


def front(
    cfg: _config.Config | dict[str, Any] | str | os.PathLike[str] | None = None,
    tf: tuple[float, float] = (10.0, 60.0),
    points: int = 11,
    *,
    objective: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | os.PathLike[str] = "out/front",
    progress: bool = True,
) -> FrontResult:
    """Plans ``cfg`` (a config, dict, TOML path or None for the default scenario) at
    ``points`` durations over ``tf`` and writes ``front.csv``, ``front.json`` and
    ``front.png`` into ``out`` (the plans themselves under ``out/items``). ``objective``
    overrides the config's. ``workers``/``scheduler`` as for ``sweep`` (``workers=0``: here,
    one after another)."""
    from fbswarm.planning import PlanningProblem
    from fbswarm.sweep import from_dict, sweep

    if cfg is None:
        cfg = _config.default()
    elif isinstance(cfg, dict):
        cfg = _config.from_dict(cfg)
    elif isinstance(cfg, (str, os.PathLike)):
        cfg = _config.load(cfg)
    elif not isinstance(cfg, _config.Config):
        raise FbswarmError("cfg", f"expected a Config, a config dict, a TOML path or None, "
                                  f"got {type(cfg).__name__}")
    if not isinstance(out, (str, os.PathLike)):
        raise FbswarmError("out", f"expected a folder name, got {type(out).__name__}")
    base = _config.to_dict(cfg)
    if objective is not None:
        if objective not in _config.OBJECTIVES:
            raise FbswarmError("objective", f"must be one of {', '.join(_config.OBJECTIVES)}; got {objective!r}")
        base["scenario"]["objective"] = objective
        if objective == "final":  # final_rotation is a path objective's bound
            base["scenario"].pop("final_rotation", None)
    values = durations(tf, points)
    # What the schema and the problem refuse is refused here, before any point is planned:
    # a duration out of range, an objective the problem does not take.
    for end_tf in sorted({values[0], values[-1]}):
        point = copy.deepcopy(base)
        point["scenario"]["tf"] = end_tf
        try:
            PlanningProblem.from_config(_config.from_dict(point, source=cfg.source))
        except FbswarmError as exc:
            if exc.loc[:2] == ("scenario", "tf"):
                raise FbswarmError("tf", exc.msg) from None
            if objective is not None and exc.loc[:2] == ("scenario", "objective"):
                raise FbswarmError("objective", exc.msg) from None
            raise
    spec = from_dict({"base": base, "axes": {"scenario.tf": values}})
    spec.warnings = list(cfg.warnings)
    folder = Path(out)
    res = sweep(spec, workers=workers, scheduler=scheduler, out=folder, progress=progress,
                       plots=False)
    rows = [_row(r) for r in res.table]
    rows.sort(key=lambda r: r["tf_s"])
    names = ["front.csv", "front.json"] + (["front.png"] if rows else [])
    # The three files as one set, as run writes its plan: a Ctrl-C or an error while they are
    # written leaves the previous set (fbswarm.output.output_set).
    with output.output_set(folder, remove=() if rows else ("front.png",)) as stage:
        output.atomic_write(stage / "front.csv",
                            output.csv_text(list(COLUMNS), ([_cell(r[c]) for c in COLUMNS] for r in rows)))
        output.write_json(stage / "front.json", {"config": base, "rows": rows})
        if rows:
            from fbswarm import plotting

            plotting.front_figure(rows, stage / "front.png",
                                  title=f"{base['scenario']['problem']} problem, objective "
                                        f"{base['scenario'].get('objective', 'final')}")
    return FrontResult(rows=rows, out=folder, files=[folder / n for n in names])


def _row(rec: dict[str, Any]) -> dict[str, Any]:
    """A front row from a sweep row."""
    def num(key: str, scale: float = 1.0) -> float | None:
        v = rec.get(key)
        return None if v is None or v == "" else float(v) * scale

    deg = 180.0 / np.pi
    return {"tf_s": float(rec["scenario.tf"]), "feasible": bool(rec["feasible"]) if not rec["error"] else False,
            "objective_case": rec.get("objective_case"),
            "peak_rotation_deg": num("base_peak_rotation_rad", deg), "peak_time_s": num("base_peak_time_s"),
            "final_rotation_deg": num("base_final_rotation_rad", deg), "tf_min_s": num("tf_min_s"),
            "retimed_duration_s": num("retimed_duration_s"),
            "elapsed_s": num("elapsed_s"), "error": rec["error"], "key": rec["key"]}


def _cell(v: Any) -> str:
    return "" if v is None else repr(v) if isinstance(v, float) else str(v)
