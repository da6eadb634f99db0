"""The one exception of fbswarm for bad input, :class:`FbswarmError`, and its one warning,
:class:`FbswarmWarning`.

Every error about a value the user gave, from the Rust core or from the Python front, is an
``FbswarmError``. Its ``loc`` is the location of the bad field as data, a tuple of keys and
list indices from the top of the input (``("scenario", "weights", "velocity")``,
``("joints", 3, "link", "inertia")``), as pydantic-core's ``ErrorDetails.loc``; ``msg`` says
what is wrong and ``file`` names the file the value came from, if any. It is a
``ValueError``, so ``except ValueError`` keeps working, and a ``TypeError`` too: an argument
of the wrong type (None where a Robot is needed) is one, and ``except TypeError`` around
such a call keeps working. ``str(err)`` reads
``plan.toml: scenario.weights.velocity: must be >= 0, got -1``.
"""

from __future__ import annotations

import os
import re
import sys
import warnings
from types import FrameType
from typing import Iterable, Union

LocItem = Union[str, int]

_SEGMENT = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_loc(text: str) -> tuple[LocItem, ...]:
    """``"joints[3].link.inertia"`` as ``("joints", 3, "link", "inertia")``; an all-digit
    segment (``joints.3.mass``) is an index too. The same reading as the core's ``Loc``."""
    out: list[LocItem] = []
    for name, index in _SEGMENT.findall(text):
        if index:
            out.append(int(index))
        elif name.isdigit() and name.isascii():
            out.append(int(name))
        else:
            out.append(name)
    return tuple(out)


def format_loc(loc: Iterable[LocItem]) -> str:
    """The dotted/indexed form of a location: ``joints[3].link.inertia``."""
    text = ""
    for key in loc:
        if isinstance(key, int) and not isinstance(key, bool):
            text += f"[{key}]"
        else:
            text += f".{key}" if text else str(key)
    return text


class _Located(Exception):
    """What an error and a warning of fbswarm share: ``loc`` locates the field, ``msg`` says
    what is wrong or was taken, ``file`` is the file it was read from (or None); ``str()``
    reads ``file: loc: msg``."""

    loc: tuple[LocItem, ...]
    msg: str
    file: str | None

    def __init__(self, loc: Iterable[LocItem] | str, msg: str, file: str | None = None) -> None:
        self.loc = parse_loc(loc) if isinstance(loc, str) else tuple(loc)
        self.msg = str(msg)
        self.file = None if file is None else str(file)
        super().__init__(self.loc, self.msg, self.file)

    @property
    def field(self) -> str:
        """The location in its dotted/indexed form (``scenario.weights.velocity``)."""
        return format_loc(self.loc)

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.field) if p]
        return ": ".join(parts + [self.msg])


class FbswarmError(_Located, ValueError, TypeError):
    """A bad input value or argument: ``loc`` locates it, ``msg`` says what is wrong, ``file``
    is the file it was read from (or None)."""

    def within(self, *outer: LocItem) -> FbswarmError:
        """The same error, for a value that sits inside ``outer`` (of the same class)."""
        return type(self)(tuple(outer) + self.loc, self.msg, self.file)


class FbswarmWarning(_Located, UserWarning):
    """A default taken for the user that changes the physics (a URDF's light root link taken
    for the satellite base, joints without rate limits): the input is accepted, and the
    warning says what to state instead. ``loc`` locates the option that would state it,
    ``msg`` says what was taken, ``file`` names the file (or None); ``str(w)`` reads as an
    ``FbswarmError`` does. ``python -m fbswarm run`` prints these, and a plan made from a
    config keeps them (``PlanResult.warnings()``, result.json's ``warnings``)."""


def warn(warning: FbswarmWarning) -> None:
    """Issues ``warning`` (``warnings.warn``), attributed to the first caller outside fbswarm."""
    package = os.path.dirname(os.path.abspath(__file__))
    frame: FrameType | None = sys._getframe(0)
    level = 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package + os.sep):
        frame, level = frame.f_back, level + 1
    warnings.warn(warning, stacklevel=level)


__all__ = ["FbswarmError", "FbswarmWarning", "LocItem", "format_loc", "parse_loc", "warn"]
