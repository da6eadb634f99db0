"""Sweeps: many independent plans from one base config and a set of axes.

A sweep file (TOML)::

    base = "joint.toml"            # a config as `run` takes, relative to this file (or a [base] table)
    mode = "product"               # or "zip"
    out = "out/sweep"              # optional; --out overrides
    [axes]
    "scenario.tf" = [20.0, 30.0]   # a config field by its dotted path, and its values
    "optimizer.seed" = "1..50"     # an inclusive integer range
    targets = {sample = 100, seed = 7, around = "workspace"}   # sampled end-effector poses

Each item is the base config with its axis values set, planned by ``planning.plan`` exactly as
``python -m fbswarm run`` plans a config. Items run in this process or as Dask tasks; each
writes ``OUT/items/<key>.json``; a rerun skips the items done; ``OUT/sweep.csv`` (and
``sweep.parquet`` with pyarrow) holds one row per item.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import json
import math
import os
import re
import signal
import tomllib
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from fbswarm import config as _config
from fbswarm.errors import FbswarmError
from fbswarm.output import atomic_write

#: The name of the sampled-target axis.
TARGETS = "targets"
#: Items of a sweep at most (each is a plan of seconds): checked before any is made.
MAX_ITEMS = 100_000
#: Local worker processes at most.
MAX_WORKERS = 1024
_KEYS = {"base", "mode", "out", "axes"}
_RANGE = re.compile(r"^\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*$")


class SweepError(_config.ConfigError):
    """A malformed sweep file; the message names the file and the field."""


@dataclass
class Item:
    """One plan of a sweep: its key and its axis values (axis name: value)."""

    key: str
    params: dict[str, Any]


@dataclass
class Sweep:
    """A validated sweep: the base config dict, the axes and the items they give."""

    base: dict[str, Any]
    axes: dict[str, list[Any]]
    mode: str = "product"
    out: str = "out/sweep"
    items: list[Item] = field(default_factory=list)
    source: str = ""
    #: The base config's warnings (``Config.warnings``: what it left to a default that changes
    #: the physics, e.g. a URDF's), which every item's record keeps.
    warnings: list[str] = field(default_factory=list)


@dataclass
class SweepResult:
    """The outcome of ``sweep``: the table (one dict per item, in item order), the items run
    now, those found done, and the files written."""

    table: list[dict[str, Any]]
    ran: int
    skipped: int
    out: Path
    files: list[Path]

    @property
    def failed(self) -> int:
        return sum(1 for r in self.table if r["error"])

    @property
    def feasible(self) -> int:
        return sum(1 for r in self.table if r["feasible"])


def _fail(source: str, where: str, message: str) -> SweepError:
    return SweepError(where, message, file=source or None)


def load(path: str | os.PathLike[str]) -> Sweep:
    """Reads and validates a sweep file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SweepError((), str(exc.strerror or exc), file=str(path)) from None
    except UnicodeDecodeError as exc:
        raise SweepError((), f"not UTF-8 text (byte {exc.start}), so not a TOML sweep file", file=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError((), str(exc), file=str(path)) from None
    except RecursionError:
        raise SweepError((), "nested too deeply to read", file=str(path)) from None
    return from_dict(data, source=str(path), base_dir=path.parent)


def from_dict(data: dict[str, Any], source: str = "", base_dir: Path | None = None) -> Sweep:
    """Validates a sweep dict (as TOML parses it) and expands its items."""
    if not isinstance(data, dict):
        raise _fail(source, "sweep", "expected a table")
    for key in data:
        if key not in _KEYS:
            raise _fail(source, key, f"unknown key; expected one of {', '.join(sorted(_KEYS))}")
    if "base" not in data:
        raise _fail(source, "base", 'missing: give base = "config.toml" or a [base] table')
    base = data["base"]
    if isinstance(base, str):
        path = Path(base)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        if not path.is_file():
            raise _fail(source, "base", f"no config file {str(path)!r}")
        cfg = _config.load(path)
    elif isinstance(base, dict):
        cfg = _config.from_dict(base, source=f"{source + ': ' if source else ''}base", base_dir=base_dir)
    else:
        raise _fail(source, "base", f"expected a file name or a table, got {base!r}")
    base_dict = _config.to_dict(cfg)
    mode = data.get("mode", "product")
    if mode not in ("product", "zip"):
        raise _fail(source, "mode", f"must be product or zip; got {mode!r}")
    out = data.get("out", "out/sweep")
    if not isinstance(out, str) or not out:
        raise _fail(source, "out", "expected a folder name")
    raw = data.get("axes")
    if not isinstance(raw, dict) or not raw:
        raise _fail(source, "axes", "missing or empty: give at least one axis")
    axes: dict[str, list[Any]] = {}
    for name, value in _flatten(raw):
        where = f'axes."{name}"'
        if name == TARGETS:
            axes[name] = _sample_targets(source, where, value, base_dict)
            continue
        _check_path(source, where, name)
        if name.startswith("robot.") and "robot" not in base_dict:
            from fbswarm._core import Robot

            base_dict["robot"] = Robot.default().to_dict()
        if name.startswith("robot."):
            _check_robot_path(source, where, name, base_dict["robot"])
        axes[name] = _values(source, where, value)
    if mode == "zip":
        lengths = {n: len(v) for n, v in axes.items()}
        if len(set(lengths.values())) > 1:
            raise _fail(source, "axes", "zip mode needs axes of one length; got "
                        + ", ".join(f"{n}: {k}" for n, k in lengths.items()))
        rows: Iterable[tuple[Any, ...]] = zip(*axes.values())
    else:
        count = math.prod(len(v) for v in axes.values())
        if count > MAX_ITEMS:
            raise _fail(source, "axes", f"the product of the axes has {count} items; a sweep has at most "
                        f"{MAX_ITEMS} (" + " x ".join(str(len(v)) for v in axes.values()) + ")")
        rows = product(*axes.values())
    _check_values(source, base_dict, axes)
    base_digest = _digest(base_dict)
    items = [_item(dict(zip(axes, row)), base_digest) for row in rows]
    return Sweep(base=base_dict, axes=axes, mode=mode, out=out, items=items, source=source,
                 warnings=list(cfg.warnings))


def _check_values(source: str, base: dict[str, Any], axes: dict[str, list[Any]]) -> None:
    """The kind of each value of each axis (number, bool, string, list, table), before any
    item runs: all of one kind, and of the kind the base config has at that path. So a value
    of another kind (``"ten"`` for ``scenario.tf``) is an error of the sweep file, located at
    the axis and the value's index, not a run of every item and a table that cannot be
    typed. A value of the right kind that the schema refuses (``scenario.tf = -1.0``) is an
    item that fails: a row with an error."""
    for name, values in axes.items():
        if name == TARGETS:
            continue
        node: Any = base
        for part in name.split("."):
            if isinstance(node, dict):
                node = node.get(part)
            elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            else:
                node = None
        want = None if node is None else _kind(node)
        for i, value in enumerate(values):
            kind = _kind(value)
            if want is None:
                want = kind
            elif kind != want:
                where = "the base config's value" if node is not None else f"the axis's first value"
                raise _fail(source, f'axes."{name}"[{i}]', f"expected a {_KIND_NAMES.get(want, want)} "
                            f"(as {where}), got {value!r}")


def _kind(v: Any) -> str:
    """The kind of a config value: a number (int or float), a bool, or its type's name."""
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    return type(v).__name__


_KIND_NAMES = {"str": "string", "dict": "table", "bool": "bool (true or false)"}


def _flatten(raw: dict[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    """Axes as (dotted path, value); unquoted dotted keys come out of TOML as nested tables."""
    for k, v in raw.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and name != TARGETS:
            yield from _flatten(v, f"{name}.")
        else:
            yield name, v


def _check_path(source: str, where: str, name: str) -> None:
    parts = name.split(".")
    head = parts[0]
    if head == "robot":
        if len(parts) < 2 or not all(parts):
            raise _fail(source, where, "expected a robot field, e.g. robot.base.mass")
        return
    if head not in ("scenario", "optimizer") or len(parts) < 2:
        raise _fail(source, where, "unknown config field; expected scenario.*, optimizer.*, robot.* or targets")
    keys = _config._SCHEMA[head]
    assert isinstance(keys, set)
    if parts[1] not in keys:
        raise _fail(source, where, f"unknown config field; {head} has {', '.join(sorted(keys))}")
    nested = {"weights": set(_config.WEIGHTS), "target": {"position", "quat"}, "options": None}
    if parts[1] in nested:
        sub = nested[parts[1]]
        if len(parts) != 3 or (sub is not None and parts[2] not in sub):
            choices = ", ".join(sorted(sub)) if sub else "an option name"
            raise _fail(source, where, f"unknown config field; {head}.{parts[1]} takes {choices}")
    elif len(parts) != 2:
        raise _fail(source, where, f"unknown config field; {head}.{parts[1]} has no sub-fields")


def _check_robot_path(source: str, where: str, name: str, robot: dict[str, Any]) -> None:
    """A robot axis names a field the base robot has (``robot.joints.3.link.mass``: a joint
    index within the arm), so that a wrong path is an error of the sweep file, not a failed
    row per item."""
    node: Any = robot
    done = "robot"
    for part in name.split(".")[1:]:
        if isinstance(node, list):
            if not (part.isdigit() and part.isascii()):
                raise _fail(source, where, f"{done} is a list: expected an index from 0 to {len(node) - 1}, "
                            f"got {part!r}")
            if int(part) >= len(node):
                raise _fail(source, where, f"{done} has {len(node)} entries (0 to {len(node) - 1}), "
                            f"no {part}")
            node = node[int(part)]
        elif isinstance(node, dict):
            if part not in node:
                raise _fail(source, where, f"unknown robot field {part!r} in {done}; it has "
                            f"{', '.join(sorted(map(str, node)))}")
            node = node[part]
        else:
            raise _fail(source, where, f"{done} is a value, with no field {part!r}")
        done = f"{done}.{part}"


def _values(source: str, where: str, value: Any) -> list[Any]:
    if isinstance(value, str):
        m = _RANGE.match(value)
        if not m:
            raise _fail(source, where, f'expected a list or an integer range "a..b", got {value!r}')
        lo, hi = int(m.group(1)), int(m.group(2))
        if hi < lo:
            raise _fail(source, where, f"empty range {value!r}")
        if hi - lo + 1 > MAX_ITEMS:
            raise _fail(source, where, f"the range {value!r} has {hi - lo + 1} values; a sweep has at most "
                        f"{MAX_ITEMS} items")
        return list(range(lo, hi + 1))
    if not isinstance(value, list) or not value:
        raise _fail(source, where, f'expected a non-empty list or an integer range "a..b", got {value!r}')
    if len(value) > MAX_ITEMS:
        raise _fail(source, where, f"{len(value)} values; a sweep has at most {MAX_ITEMS} items")
    seen: dict[str, int] = {}
    for i, v in enumerate(value):
        # A value twice would be one item twice: planned and counted once or twice. Equal
        # numbers are one value (10 and 10.0).
        canon = _canonical(v)
        if canon in seen:
            raise _fail(source, f"{where}[{i}]", f"{v!r} is given twice (also at [{seen[canon]}])")
        seen[canon] = i
    return list(value)


def _canonical(v: Any) -> str:
    """A value's canonical JSON, equal numbers alike (10 and 10.0; true is not 1)."""
    def norm(x: Any) -> Any:
        if isinstance(x, bool) or x is None or isinstance(x, str):
            return x
        if isinstance(x, (int, float)):
            f = float(x) if abs(x) < 2**53 or isinstance(x, float) else None
            return ["n", f if f is not None and f == x else repr(x)]
        if isinstance(x, dict):
            return {str(k): norm(val) for k, val in x.items()}
        if isinstance(x, (list, tuple)):
            return [norm(val) for val in x]
        return repr(x)

    return json.dumps(norm(v), sort_keys=True)


def _sample_targets(source: str, where: str, spec: Any, base: dict[str, Any]) -> list[Any]:
    """End-effector poses of the base-fixed arm at joint angles drawn uniformly within the
    joint limits (reachable by construction), with the angles that reach them."""
    from fbswarm._core import Robot, kinematics

    if not isinstance(spec, dict) or set(spec) - {"sample", "seed", "around"} or "sample" not in spec:
        raise _fail(source, where, 'expected {sample = N, seed = S, around = "workspace"}')
    n, seed = spec["sample"], spec.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise _fail(source, f"{where}.sample", f"expected a positive integer, got {n!r}")
    if n > MAX_ITEMS:
        raise _fail(source, f"{where}.sample", f"a sweep has at most {MAX_ITEMS} items, got {n}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(source, f"{where}.seed", f"expected an integer >= 0, got {seed!r}")
    if spec.get("around", "workspace") != "workspace":
        raise _fail(source, f"{where}.around", f"must be workspace; got {spec['around']!r}")
    robot = Robot.from_dict(base["robot"]) if "robot" in base else Robot.default()
    lo = np.maximum(robot.lower_limits, -np.pi)
    hi = np.minimum(robot.upper_limits, np.pi)
    thetas = np.random.default_rng(seed).uniform(lo, hi, size=(n, robot.n))
    out = []
    for i, theta in enumerate(thetas):
        k = kinematics(robot, theta)
        out.append({"sample": i, "theta": theta.tolist(), "position": k.ee_pos.tolist(),
                    "quat": k.ee_quat.tolist()})
    return out


def _digest(data: Any) -> str:
    """A short sha256 of the canonical JSON of ``data``."""
    canon = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()[:10]


def _item(params: dict[str, Any], base_digest: str) -> Item:
    """An item with its stable key: a readable prefix and a short hash of its axis values and
    of the base config, so a rerun after the base changed plans again instead of resuming."""
    digest = _digest([base_digest, params])
    parts = []
    for name, v in params.items():
        v = v["sample"] if name == TARGETS else v
        label = name.rsplit(".", 1)[-1]
        text = v if isinstance(v, (str, int, float)) and not isinstance(v, bool) else "x"
        parts.append(re.sub(r"[^A-Za-z0-9.+-]", "", f"{label}{text}")[:24])
    return Item(key=f"{'_'.join(parts)[:60]}-{digest}", params=params)


def item_config(base: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """The item's config dict: the base with each axis value set at its path."""
    data = copy.deepcopy(base)
    for name, value in params.items():
        if name == TARGETS:
            sc = data.setdefault("scenario", {})
            sc["problem"] = "cartesian"
            sc["target"] = {"position": list(value["position"]), "quat": list(value["quat"])}
            continue
        node: Any = data
        *path, last = name.split(".")
        for part in path:
            node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
        if isinstance(node, list):
            node[int(last)] = copy.deepcopy(value)
        else:
            node[last] = copy.deepcopy(value)
    return data


def run_item(base: dict[str, Any], item: Item, out: str | None = None,
             warnings: Iterable[str] = ()) -> dict[str, Any]:
    """Plans one item and returns its record (the result summary with ``key`` and
    ``params``, or ``error``), written to ``out/items/<key>.json`` when ``out`` is given.
    ``warnings``: the base config's (``Sweep.warnings``), which the record keeps."""
    from fbswarm import planning

    try:
        cfg = _config.from_dict(item_config(base, item.params), source=f"item {item.key}")
        cfg.warnings = [*warnings, *cfg.warnings]
        res = planning.plan(cfg)
        if res.result.reason == "interrupted":  # Ctrl-C reached the swarm: not a result
            raise KeyboardInterrupt
        record = {"key": item.key, "params": item.params, "error": None, **res.summary()}
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        record = {"key": item.key, "params": item.params, "error": f"{type(exc).__name__}: {exc}"}
    if out is not None:
        _write_record(Path(out), record)
    return record


def run_batch(base: dict[str, Any], items: list[Item], out: str | None = None,
              warnings: Iterable[str] = ()) -> list[dict[str, Any]]:
    """One task: the items planned one after another."""
    return [run_item(base, it, out, warnings) for it in items]


def _write_record(out: Path, record: dict[str, Any]) -> None:
    folder = out / "items"
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / f"{record['key']}.json", json.dumps(record, indent=1) + "\n")


def _as_sweep(spec: Sweep | dict[str, Any] | str | os.PathLike[str]) -> Sweep:
    if isinstance(spec, Sweep):
        return spec
    if isinstance(spec, dict):
        return from_dict(spec)
    return load(spec)


def sweep(
    spec: Sweep | dict[str, Any] | str | os.PathLike[str],
    client: Any = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | os.PathLike[str] | None = None,
    batch: int = 1,
    progress: bool = True,
    plots: bool = True,
) -> SweepResult:
    """Runs a sweep (a ``Sweep``, a sweep dict or a sweep file) and writes its table.

    The items run on ``client`` (a ``distributed.Client``) if given; else on the cluster at
    ``scheduler``; else with ``workers=0`` in this process, one after another; else on a
    ``LocalCluster`` of ``workers`` single-threaded processes (default: the CPU count) with
    ``RAYON_NUM_THREADS=1``. Items whose JSON is in ``out/items`` are skipped. ``batch`` items
    go in one task. Ctrl-C cancels the pending tasks, writes the table of the items done and
    raises ``KeyboardInterrupt``.
    """
    sw = _as_sweep(spec)
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise FbswarmError("batch", f"must be a positive integer, got {batch!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 0 <= workers <= MAX_WORKERS):
        raise FbswarmError("workers", f"must be an integer from 0 (run here) to {MAX_WORKERS}, got {workers!r}")
    folder = Path(out if out is not None else sw.out)
    (folder / "items").mkdir(parents=True, exist_ok=True)
    todo = [it for it in sw.items if not _done(folder / "items" / f"{it.key}.json", it)]
    ran = 0
    try:
        if not todo:
            pass
        elif client is None and scheduler is None and workers == 0:
            ran = _run_here(sw, todo, folder, progress)
        else:
            ran = _run_dask(sw, todo, folder, client, scheduler, workers, batch, progress)
    finally:
        table = collect(sw, folder)
        files = write_table(sw, table, folder)
        if plots and table:
            from fbswarm import plotting

            files += plotting.sweep_figures(table, list(sw.axes), folder)
    return SweepResult(table=table, ran=ran, skipped=len(sw.items) - len(todo), out=folder, files=files)


def _bar(total: int, progress: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, unit="item", desc="sweep", disable=not progress or None, smoothing=0.1)


def _run_here(sw: Sweep, todo: list[Item], folder: Path, progress: bool) -> int:
    ran = 0
    with _bar(len(todo), progress) as bar:
        for it in todo:
            run_item(sw.base, it, str(folder), sw.warnings)
            ran += 1
            bar.update(1)
    return ran


def local_cluster(workers: int | None = None) -> Any:
    """A ``LocalCluster`` of single-threaded worker processes with ``RAYON_NUM_THREADS=1``
    (set by each nanny in its worker's environment before the worker starts), which leave
    Ctrl-C to this process."""
    from distributed import LocalCluster

    n = workers if workers else (os.cpu_count() or 1)
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                        env={"RAYON_NUM_THREADS": "1"}, preload=["fbswarm.sweep"],
                        dashboard_address=None)


def dask_setup(worker: Any) -> None:
    """A Dask preload (see ``local_cluster``): a local worker ignores SIGINT, as Ctrl-C in a
    terminal reaches every process of the group; the client cancels its tasks and closes it."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread of the worker process
        pass


def _run_dask(sw: Sweep, todo: list[Item], folder: Path, client: Any, scheduler: str | None,
              workers: int | None, batch: int, progress: bool) -> int:
    from distributed import Client, as_completed

    cluster = None
    own = client is None
    if own:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            cluster = local_cluster(workers)
            client = Client(cluster)
    futures = []
    ran = 0
    items = {it.key: it for it in todo}
    try:
        base = client.scatter(sw.base, broadcast=True)
        dest = str(folder.resolve())
        for i in range(0, len(todo), batch):
            chunk = todo[i:i + batch]
            futures.append(client.submit(run_batch, base, chunk, dest, list(sw.warnings), pure=False))
        with _bar(len(todo), progress) as bar:
            for fut in as_completed(futures):
                records = fut.result()
                for rec in records:  # the workers may not share this file system
                    if not _sound(folder / "items" / f"{rec['key']}.json", items[rec["key"]]):
                        _write_record(folder, rec)
                ran += len(records)
                bar.update(len(records))
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return ran


# The table.

#: Leading columns after the axes.
_LEAD = ("key", "feasible", "tf_min_s", "error")


#: The fields of an item's record and their types, when the item planned (no error): what
#: the table and the front read of it.
_RECORD_NUMBERS = ("tf_min_s", "fitness", "elapsed_s", "base_peak_rotation_rad", "base_peak_time_s",
                   "base_final_rotation_rad")
_RECORD_OPTIONAL = {"retimed_duration_s": (int, float), "objective_case": (str,)}


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def read_record(path: Path, item: Item) -> dict[str, Any]:
    """The record of ``item`` in ``path`` (``OUT/items/<key>.json``), checked: a JSON object
    written for this item (its key and axis values), holding either its error or the
    summary fields the table reads, of their types. Raises ``FbswarmError`` naming the file
    and the field."""
    where = str(path)
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as exc:
        text = getattr(exc, "strerror", None) or (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        raise FbswarmError((), f"not a readable item record ({text})", file=where) from None
    if not isinstance(rec, dict):
        raise FbswarmError((), f"expected a JSON object (an item record), got {type(rec).__name__}", file=where)
    if rec.get("key") != item.key:
        raise FbswarmError(("key",), f"expected {item.key!r} (the file's name), got {rec.get('key')!r}", file=where)
    if _canonical(rec.get("params")) != _canonical(item.params):
        raise FbswarmError(("params",), "not this item's axis values", file=where)
    error = rec.get("error", ...)
    if error is ...:
        raise FbswarmError(("error",), "missing", file=where)
    if error is not None:
        if not isinstance(error, str) or not error:
            raise FbswarmError(("error",), f"expected the error's text or null, got {error!r}", file=where)
        # An item that failed records its key, its axis values and its error, nothing else: an
        # error beside a plan's fields is a damaged record, planned again.
        extra = sorted(set(rec) - {"key", "params", "error"})
        if extra:
            raise FbswarmError(("error",), f"an item that failed records only its error, but this one "
                               f"also has {extra[0]!r}", file=where)
        return rec
    if not isinstance(rec.get("feasible"), bool):
        raise FbswarmError(("feasible",), f"expected true or false, got {rec.get('feasible')!r}", file=where)
    for name in _RECORD_NUMBERS:
        if not _number(rec.get(name)):
            raise FbswarmError((name,), f"expected a number, got {rec.get(name)!r}", file=where)
    for name, types in _RECORD_OPTIONAL.items():
        v = rec.get(name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, types)):
            raise FbswarmError((name,), f"expected {'a number' if int in types else 'a string'} or null, "
                               f"got {v!r}", file=where)
    warns = rec.get("warnings", [])
    if not isinstance(warns, list) or not all(isinstance(w, str) for w in warns):
        raise FbswarmError(("warnings",), "expected a list of strings", file=where)
    # The plan's decision vector, which a front's warm starts solve from: as long as its
    # problem's (θf where free, then K shape terms per joint; the record's own fields say).
    theta, k, x = rec.get("final_theta"), rec.get("shape_terms"), rec.get("x")
    if not isinstance(theta, list) or not theta or not all(_number(v) for v in theta):
        raise FbswarmError(("final_theta",), "expected a list of numbers", file=where)
    if not isinstance(k, int) or isinstance(k, bool) or k < 0:
        raise FbswarmError(("shape_terms",), f"expected a count, got {k!r}", file=where)
    dim = (0 if rec.get("problem") == "joint" else len(theta)) + len(theta) * k
    if not isinstance(x, list) or len(x) != dim or not all(_number(v) and math.isfinite(v) for v in x):
        raise FbswarmError(("x",), f"expected {dim} finite numbers", file=where)
    return rec


def _record_or_error(path: Path, item: Item) -> dict[str, Any] | None:
    """The item's record; None when it has none (not done); a record with the error when
    its file is damaged."""
    if not os.path.lexists(path):
        return None
    try:
        return read_record(path, item)
    except FbswarmError as exc:
        return {"key": item.key, "params": item.params, "error": f"damaged record: {exc}"}


def _sound(path: Path, item: Item) -> bool:
    """Whether ``item`` has a sound record in ``path``."""
    try:
        return os.path.lexists(path) and bool(read_record(path, item))
    except FbswarmError:
        return False


def _done(path: Path, item: Item) -> bool:
    """Whether ``item`` has a sound record in ``path``; a damaged one is planned again (with a
    warning naming the file)."""
    if not os.path.lexists(path):
        return False
    try:
        read_record(path, item)
    except FbswarmError as exc:
        from fbswarm.errors import FbswarmWarning, warn

        warn(FbswarmWarning(exc.loc, f"{exc.msg}; the item is planned again", file=exc.file))
        return False
    return True


def collect(sw: Sweep, folder: Path) -> list[dict[str, Any]]:
    """One row per item done, in item order: the axis columns, then key, feasible, tf_min_s,
    error and the summary fields (dicts of numbers flattened as ``violation.velocity``,
    lists and other dicts as JSON strings). A damaged record is a row with its error,
    naming the file; the axis columns are the item's own whatever the file says."""
    rows = []
    for it in sw.items:
        path = folder / "items" / f"{it.key}.json"
        rec = _record_or_error(path, it)
        if rec is None:
            continue
        row: dict[str, Any] = {}
        for name, v in it.params.items():
            if name == TARGETS:
                row[name] = v["sample"]
                row[f"{name}.position"] = json.dumps(v["position"])
                row[f"{name}.quat"] = json.dumps(v["quat"])
            else:
                row[name] = json.dumps(v) if isinstance(v, (list, dict)) else v
        row.update({k: rec.get(k) for k in _LEAD})
        row["feasible"] = bool(row["feasible"]) if row["feasible"] is not None else None
        for k, v in rec.items():
            if k in _LEAD or k == "params" or k in it.params or k.split(".")[0] in it.params:
                continue
            if isinstance(v, dict) and v and all(isinstance(x, (int, float)) for x in v.values()):
                row.update({f"{k}.{kk}": vv for kk, vv in v.items()})
            elif isinstance(v, (list, dict)):
                row[k] = json.dumps(v)
            else:
                row[k] = v
        rows.append(row)
    return rows


def _columns(rows: list[dict[str, Any]]) -> list[str]:
    cols: dict[str, None] = {}
    for r in rows:
        cols.update(dict.fromkeys(r))
    return list(cols)


def write_table(sw: Sweep, rows: list[dict[str, Any]], folder: Path) -> list[Path]:
    """``sweep.csv`` always and ``sweep.parquet`` when pyarrow is importable."""
    cols = _columns(rows)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: ("" if r.get(c) is None else r[c]) for c in cols})
    files = [folder / "sweep.csv"]
    atomic_write(files[0], buf.getvalue())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return files
    table = _typed_columns(rows, cols)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    files.append(folder / "sweep.parquet")
    atomic_write(files[1], sink.getvalue().to_pybytes())
    return files


def _typed_columns(rows: list[dict[str, Any]], cols: list[str]) -> Any:
    """The rows as a typed pyarrow table, column by column: a column whose values are of more
    than one kind (numbers, bools, strings; None is a missing value), or that arrow cannot
    type (an integer beyond int64, a seed of 2**64), holds their text instead, so that one odd
    value (an item's error, an axis of mixed values) never fails the table."""
    import pyarrow as pa

    arrays = {}
    for c in cols:
        values = [r.get(c) for r in rows]
        text = [None if v is None else str(v) for v in values]
        if len({_kind(v) for v in values if v is not None}) > 1:
            arrays[c] = pa.array(text, type=pa.string())
            continue
        try:
            arrays[c] = pa.array(values)
        except (pa.ArrowException, OverflowError, TypeError, ValueError):
            arrays[c] = pa.array(text, type=pa.string())
    return pa.table(arrays) if arrays else pa.table({})


def read_table(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of ``sweep.parquet`` (or, for a .csv path, ``sweep.csv`` as strings)."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return list(pq.read_table(path).to_pylist())
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
