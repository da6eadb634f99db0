"""The disturbance–duration front: one scenario planned over a range of durations.

Each point is first the scenario at one t_f, planned by ``planning.plan`` exactly as
``python -m fbswarm run`` plans it (the points are the items of a ``sweep`` over
``scenario.tf``, so they run here or on Dask and a rerun resumes). Then the points warm-start
each other: with zero momentum the base motion is a property of the path alone, so a plan's
path run over a longer t_f turns the base exactly as before with lower rates. Each point is
solved again from its better neighbours' paths, in both directions, keeps the better plan, and
every plan better than the next longer point's is carried there as it is
(``_core._front_pass``, passes until none changes). So among the feasible points the front never
rises with t_f, whatever basins the fresh searches found.

The front is the table t_f, feasible, peak and final base rotation, t_f,min of each point's
path and the duration of that path under its minimum-time law (``retime``: the same base
motion, as fast as the limits allow), the duration whose plan a point's path came from, and
one plot of the peak and final rotation against t_f with the infeasible durations marked: the
curve a mission engineer reads to choose a duration.
"""

from __future__ import annotations

import copy
import json
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fbswarm import config as _config
from fbswarm import output
from fbswarm.errors import FbswarmError

#: Columns of front.csv. ``path_from_tf_s``: the duration whose plan the point's path came
#: from by a warm start (empty: its own search's plan).
COLUMNS = ("tf_s", "feasible", "objective_case", "peak_rotation_deg", "peak_time_s",
           "final_rotation_deg", "tf_min_s", "retimed_duration_s", "path_from_tf_s", "elapsed_s", "error")
#: Most warm-start passes over a front; each solves only the points next to a plan that changed.
MAX_PASSES = 12
#: The folder (under the front's) of the plans that came from warm starts, one per point.
WARM = "warm"


@dataclass
class FrontResult:
    """The front's rows (one dict per duration, by t_f), its folder, the files written, the
    warm-start passes run and their wall time (s)."""

    rows: list[dict[str, Any]]
    out: Path
    files: list[Path]
    passes: int = 0
    warm_s: float = 0.0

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
    ``front.png`` into ``out`` (each point's own plan under ``out/items``, the plans that warm
    starts put in their place under ``out/warm``). ``objective`` overrides the config's.
    ``workers``/``scheduler`` as for ``sweep`` (``workers=0``: here, one after another); the
    warm-start passes run here, on the local solver's threads."""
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
    t0 = time.perf_counter()
    warm, passes = _warm_starts(spec, folder, progress, solve=bool(base["optimizer"].get("refine", True)))
    warm_s = time.perf_counter() - t0
    rows = [_row(warm.get(r["key"], r)) for r in res.table]
    rows.sort(key=lambda r: r["tf_s"])
    names = ["front.csv", "front.json"] + (["front.png"] if rows else [])
    # The three files as one set, as run writes its plan: a Ctrl-C or an error while they are
    # written leaves the previous set (fbswarm.output.output_set).
    with output.output_set(folder, remove=() if rows else ("front.png",)) as stage:
        output.atomic_write(stage / "front.csv",
                            output.csv_text(list(COLUMNS), ([_cell(r[c]) for c in COLUMNS] for r in rows)))
        output.write_json(stage / "front.json", {"config": base, "rows": rows, "warm_passes": passes,
                                                 "warm_s": warm_s})
        if rows:
            from fbswarm import plotting

            plotting.front_figure(rows, stage / "front.png",
                                  title=f"{base['scenario']['problem']} problem, objective "
                                        f"{base['scenario'].get('objective', 'final')}")
    return FrontResult(rows=rows, out=folder, files=[folder / n for n in names], passes=passes, warm_s=warm_s)


def _warm_starts(spec: Any, folder: Path, progress: bool, solve: bool) -> tuple[dict[str, dict[str, Any]], int]:
    """The warm-start passes over the points that planned: their plans in ``folder/items``,
    their problems from the items' configs. Returns the sweep rows of the points whose plan
    came from a neighbour (by key; their records are written to ``folder/warm``, the others'
    stale ones removed) and the passes run. Without ``solve`` (``refine = false``: the
    swarm's plans) the paths are only carried, not solved again."""
    from tqdm import tqdm

    from fbswarm import _core
    from fbswarm.planning import PlanningProblem, replanned
    from fbswarm.sweep import item_config, read_record

    points = []  # (tf, item, record, problem) of the items that planned, by t_f
    for it in spec.items:
        try:
            rec = read_record(folder / "items" / f"{it.key}.json", it)
        except FbswarmError:
            continue
        if rec.get("error") is not None:
            continue
        with warnings.catch_warnings():  # issued when the item was planned
            warnings.simplefilter("ignore")
            cfg = _config.from_dict(item_config(spec.base, it.params), source=f"item {it.key}")
            prob = PlanningProblem.from_config(cfg)
        points.append((float(it.params["scenario.tf"]), it, rec, prob, cfg))
    points.sort(key=lambda p: p[0])
    warm_dir = folder / WARM
    stale = set(warm_dir.glob("*.json")) if warm_dir.is_dir() else set()
    n = len(points)
    xs = [list(map(float, p[2]["x"])) for p in points]
    changed = [True] * n
    came: dict[int, tuple[int, bool, dict[str, Any]]] = {}
    passes = 0
    with tqdm(total=MAX_PASSES, desc="front warm starts", unit="pass", leave=False,
              disable=not progress or n < 2 or None) as bar:
        while n > 1 and any(changed) and passes < MAX_PASSES:
            out = _core._front_pass([p[3].core for p in points], xs, changed, solve)
            passes += 1
            changed = [o is not None for o in out]
            for j, o in enumerate(out):
                if o is not None:
                    came[j] = o
                    xs[j] = list(map(float, o[2]["x"]))
            bar.update(1)
            bar.set_postfix_str(f"{sum(changed)} improved")
    # The plans as recorded, from the shortest duration up; a recorded figure that rises over
    # the shorter point's (the passes compare the problem's own nodes; the recorded rollout is
    # refined between them) takes the shorter point's path as it is, so what the front shows
    # cannot rise either. A rise within the error of the problem's own rollout (what the
    # optimizer cannot see: the final rotations of `final` plans, ~1e-9 rad) is not one.
    key = {"peak": "base_peak_rotation_rad", "final": "base_final_rotation_rad"}
    measure = key.get(str(spec.base["scenario"].get("objective", "final")))
    records: list[dict[str, Any]] = []
    rows: dict[str, dict[str, Any]] = {}

    def record_of(j: int) -> dict[str, Any]:
        tf, it, rec, prob, cfg = points[j]
        src, refined, result = came[j]
        how = "solved from" if refined else "carried from"
        plan = replanned(prob, result["x"], rec, cfg, note=f"warm start: {how} the path of the plan at "
                                                         f"t_f = {points[src][0]:g} s",
                         evaluations=int(result["evaluations"]))
        return {"key": it.key, "params": it.params, "error": None, **plan.summary(),
                "path_from_tf_s": points[src][0], "path_refined": refined}

    for j, (tf, it, rec, prob, cfg) in enumerate(points):
        record = record_of(j) if j in came else rec
        before = records[j - 1] if j else None
        if (before is not None and measure is not None and before["feasible"]
                and (not record["feasible"]
                     or before[measure] + max(float(record["base_attitude_error_estimate_rad"]),
                                              _core.ROTATION_TOLERANCE) < record[measure])):
            x = prob.core.carry(before["x"], points[j - 1][0])
            came[j] = (came[j - 1][0] if j - 1 in came else j - 1, False, {"x": x, "evaluations": 0})
            record = record_of(j)
        records.append(record)
        if j in came:
            path = warm_dir / f"{it.key}.json"
            warm_dir.mkdir(parents=True, exist_ok=True)
            output.atomic_write(path, json.dumps(record, indent=1) + "\n")
            stale.discard(path)
            rows[it.key] = {"scenario.tf": tf, **record}
    for path in stale:
        path.unlink(missing_ok=True)
    return rows, passes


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
            "retimed_duration_s": num("retimed_duration_s"), "path_from_tf_s": num("path_from_tf_s"),
            "elapsed_s": num("elapsed_s"), "error": rec["error"], "key": rec["key"],
            "record": f"{WARM if rec.get('path_from_tf_s') is not None else 'items'}/{rec['key']}.json"}


def _cell(v: Any) -> str:
    return "" if v is None else repr(v) if isinstance(v, float) else str(v)
