"""Writing results: atomic files that honour the umask, CSV and JSON text, and output sets.

Every file is written to a temporary name in its folder and renamed into place, so an
interrupted write never leaves a half-written file; its mode is 0666 less the umask, as any
other tool's output. An *output set* (``run``'s result.json and trajectory.csv, then its PNGs)
is written into a staging folder inside the output folder and moved into place under a lock on
that folder with Ctrl-C held back, all or nothing: every name is checked before the first
move, and a move that fails puts back what was there. So an interrupted or failed save leaves
the previous set, and two runs into one folder never mix their files. This module imports
nothing of fbswarm but its error (plotting and planning both use it).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from fbswarm.errors import FbswarmError


def current_umask() -> int:
    """The process's umask (read from /proc where it can, else by setting and restoring it)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike[str], data: str | bytes, durable: bool = False) -> Path:
    """Writes ``data`` to ``path`` through a temporary file in the same folder (mode 0666
    less the umask); with ``durable``, the data reach the disk before the rename."""
    path = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~current_umask())
            f.write(raw)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def json_text(obj: Any) -> str:
    return json.dumps(obj, indent=2) + "\n"


def write_json(path: str | os.PathLike[str], obj: Any, durable: bool = False) -> Path:
    return atomic_write(path, json_text(obj), durable=durable)


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def write_csv(path: str | os.PathLike[str], header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    return atomic_write(path, csv_text(header, rows))


def check_names(folder: str | os.PathLike[str], names: Iterable[str]) -> None:
    """Raises ``FbswarmError`` when one of ``names`` in ``folder`` is something a file cannot
    replace (a folder)."""
    for name in names:
        path = Path(folder) / name
        if path.is_dir() and not path.is_symlink():
            raise FbswarmError((), "is a folder where a file is to be written", file=str(path))


def prepare_folder(folder: str | os.PathLike[str], names: Iterable[str] = ()) -> Path:
    """Creates ``folder`` (and its parents) and checks that files can be written in it, under
    each of ``names`` too, so a long run learns before it starts that it could not save.
    Raises ``FbswarmError``."""
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise FbswarmError((), "exists and is not a folder", file=str(path)) from None
    except OSError as exc:
        raise FbswarmError((), f"cannot create the folder: {exc.strerror or exc}", file=str(path)) from None
    if not path.is_dir():
        raise FbswarmError((), "is not a folder", file=str(path))
    try:
        fd, tmp = tempfile.mkstemp(dir=path, prefix=".probe.", suffix=".tmp")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise FbswarmError((), f"cannot write in this folder: {exc.strerror or exc}", file=str(path)) from None
    check_names(path, names)
    return path


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` itself (flock on its descriptor; no lock file)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def interrupts_held() -> Iterator[list[int]]:
    """Holds Ctrl-C back while the block runs and yields the list of those that came (one
    entry each); the caller decides what to do with them. (A signal mask would not do: the
    kernel may hand the signal to another thread, rayon's, whose handler runs on the main
    thread all the same.) Only the main thread has Python signal handlers: elsewhere nothing
    is held."""
    held: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    old = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield held
    finally:
        signal.signal(signal.SIGINT, old)


class Hold:
    """Ctrl-C held back from ``start()`` until ``release()``, across calls: from the moment a
    search ends until its plan is in place (``planning.plan(..., hold=...)``, then
    ``PlanResult.save(..., hold=...)``). ``held`` lists the Ctrl-C that came. ``release()``
    puts the handler back and returns what was held, once; ``deliver()`` releases and then
    delivers a held Ctrl-C as the handler now in place would have. Only the main thread has
    Python signal handlers: elsewhere nothing is held."""

    def __init__(self) -> None:
        self.held: list[int] = []
        self._old: Any = None
        self._active = False

    @property
    def active(self) -> bool:
        return self._active

    def start(self) -> Hold:
        if self._active or threading.current_thread() is not threading.main_thread():
            return self
        self._old = signal.signal(signal.SIGINT, lambda signum, frame: self.held.append(signum))
        self._active = True
        return self

    def release(self) -> list[int]:
        if self._active:
            self._active = False
            signal.signal(signal.SIGINT, self._old)
        held, self.held = self.held, []
        return held

    def deliver(self) -> None:
        _deliver(self.release())


def _deliver(held: list[int]) -> None:
    """Delivers a held Ctrl-C as the handler now in place would have."""
    if not held:
        return
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler):
        handler(signal.SIGINT, None)  # Python's own handler raises KeyboardInterrupt
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signal.SIGINT)


@contextlib.contextmanager
def _no_interrupt() -> Iterator[None]:
    """Holds Ctrl-C back until the block ends, then delivers it."""
    with interrupts_held() as held:
        yield
    _deliver(held)


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _move_into(out: Path, files: Sequence[Path], remove: Iterable[str] = ()) -> None:
    """Moves ``files`` into ``out`` (each replacing a file of its name) and removes the names
    ``remove`` there, all or nothing: every name is checked first, and when a move fails the
    files that were there are put back before the error propagates."""
    names = [f.name for f in files]
    remove = [r for r in remove if r not in names]
    check_names(out, names + remove)
    backup = Path(tempfile.mkdtemp(dir=out, prefix=".previous-"))
    kept: list[str] = []  # names whose previous file is in backup
    placed: list[str] = []
    try:
        for name in names + remove:
            if os.path.lexists(out / name):
                try:  # a second name for the old file: out keeps it until the new one replaces it
                    os.link(out / name, backup / name, follow_symlinks=False)
                except OSError:
                    os.replace(out / name, backup / name)
                kept.append(name)
        for f in files:
            os.replace(f, out / f.name)
            placed.append(f.name)
        for name in remove:
            if os.path.lexists(out / name):
                os.unlink(out / name)
    except BaseException:
        for name in placed:
            if name not in kept:
                with contextlib.suppress(OSError):
                    os.unlink(out / name)
        for name in kept:
            with contextlib.suppress(OSError):
                os.replace(backup / name, out / name)
        raise
    finally:
        shutil.rmtree(backup, ignore_errors=True)
    _fsync_folder(out)


class SaveInterrupted(KeyboardInterrupt):
    """Ctrl-C during a save after its first part was in place: ``saved`` names the files that
    are, ``missing`` those not written, in ``folder``."""

    def __init__(self, folder: Path, saved: Sequence[str], missing: Sequence[str]) -> None:
        self.folder, self.saved, self.missing = Path(folder), list(saved), list(missing)
        super().__init__(f"interrupted: {', '.join(self.saved)} saved in {self.folder}"
                         + (f"; not written: {', '.join(self.missing)}" if self.missing else ""))


class PartlySaved(Exception):
    """An error in a later part of a save once its first part was in place: ``saved`` names
    the files that are in ``folder``, ``missing`` those not written, ``cause`` the error."""

    def __init__(self, folder: Path, saved: Sequence[str], missing: Sequence[str], cause: BaseException) -> None:
        self.folder, self.saved, self.missing, self.cause = Path(folder), list(saved), list(missing), cause
        first = str(cause).splitlines()[0] if str(cause) else type(cause).__name__
        super().__init__(f"{', '.join(self.missing) or 'nothing more'} not written ({first}); "
                         f"{', '.join(self.saved)} saved in {self.folder}")


@contextlib.contextmanager
def output_set(folder: str | os.PathLike[str], remove: Iterable[str] = (),
               unless_changed: tuple[str, os.stat_result] | None = None) -> Iterator[Path]:
    """Yields a staging folder to write a set of files into; when the block ends, the files
    replace those of the same names in ``folder`` together, and the names ``remove`` (files of
    a previous set that this one has not) go with them, all or nothing. An error or Ctrl-C
    inside the block, or a move that fails, leaves ``folder`` as it was. With
    ``unless_changed = (name, stat)``, the set is dropped when ``folder/name`` is no longer
    the file of that ``os.stat`` (another save replaced it meanwhile)."""
    out = prepare_folder(folder)
    with _folder_lock(out):
        _clean_stale(out)
        stage = Path(tempfile.mkdtemp(dir=out, prefix=".staging-"))
        owner = _lock_stage(stage)
    try:
        yield stage
        with _no_interrupt(), _folder_lock(out):
            if unless_changed is not None:
                name, st = unless_changed
                try:
                    now = os.stat(out / name)
                except OSError:
                    return
                if (now.st_ino, now.st_dev) != (st.st_ino, st.st_dev):
                    return
            _move_into(out, sorted(stage.iterdir()), remove)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if owner is not None:
            os.close(owner)


def _lock_stage(stage: Path) -> int | None:
    """A lock on a staging folder for as long as its save works in it (flock on its
    descriptor, released when the process ends however it ends): ``_clean_stale`` leaves a
    locked one alone."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        return None
    fd = os.open(stage, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def _clean_stale(out: Path) -> None:
    """Removes what a save killed outright (kill -9, a power cut) left in ``out``: its staging
    folders, which no process holds a lock on, and the backups of a move (``.previous-*``;
    called under the folder's lock, so no move is under way). A save at work keeps its own."""
    try:
        import fcntl
    except ImportError:
        return
    try:
        entries = list(os.scandir(out))
    except OSError:
        return
    for entry in entries:
        if not entry.is_dir(follow_symlinks=False):
            continue
        if entry.name.startswith(".previous-"):
            shutil.rmtree(entry.path, ignore_errors=True)
        elif entry.name.startswith(".staging-"):
            try:
                fd = os.open(entry.path, os.O_RDONLY)
            except OSError:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # a save at work holds it
                os.close(fd)
                continue
            try:
                shutil.rmtree(entry.path, ignore_errors=True)
            finally:
                os.close(fd)


__all__ = ["Hold", "PartlySaved", "SaveInterrupted", "atomic_write", "check_names", "csv_text", "current_umask",
           "interrupts_held", "json_text", "output_set", "prepare_folder", "write_csv", "write_json"]
