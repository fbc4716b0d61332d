"""One validation layer for every user-facing input: the CLI, the Python API and the studio's JSON.

Why one layer: the same parameter (a torque limit, a step-time window, a library path) arrives as
command-line text, a Python number or a JSON value, and must be refused the same way — with one line
that names the option (or file and key), what is wrong, and what would be accepted — *before* any
solve runs or any file is written, so no work is done that cannot be kept.

Each check raises :class:`InputError` (a ``ValueError``), whose message starts with the name it was
given (``--torque-limit``, ``torque_limit``, ``robot.toml: bounds.torque``). The command line
wraps these checks into ``argparse`` types (:func:`gaitopt.cli.common.arg`), so a bad option is
refused by the parser with exit status 2.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

#: LGR collocation degrees CasADi provides (``collocation_points`` asserts 0 < d < 10).
DEGREES = range(1, 10)
#: Collocation intervals: at least one; the upper end only keeps a typo from eating all memory.
INTERVALS = range(1, 5001)
#: Parallel workers of a sweep.
WORKERS = range(1, 1025)
#: Points of one sweep range (a typo such as STEP 1e-9 must not allocate a billion points).
MAX_RANGE_POINTS = 100_000
PORTS = range(0, 65536)


class InputError(ValueError):
    """A user input outside what gaitopt accepts; the message names it and the valid values."""


# --- scalars -----------------------------------------------------------------------------------
def number(value: Any, name: str) -> float:
    """A finite real number (text is parsed; booleans are not numbers)."""
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            raise InputError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        out = float(value)
    except OverflowError:
        raise InputError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(out):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return out


def positive(value: Any, name: str) -> float:
    """A finite number > 0 (limits, friction coefficients, masses, lengths)."""
    out = number(value, name)
    if not out > 0:
        raise InputError(f"{name} must be > 0, got {out:g}")
    return out


#: The range each kind of limit must lie in, exclusive, and what it measures. Why ranges and not
#: just "> 0": a degenerate limit is refused before any solve, because it breaks the problem
#: instead of constraining it (a velocity limit of 1e-300 made IPOPT's bounds cross, a friction
#: coefficient of 1e300 ran for minutes); each range is far wider than any walking robot needs.
LIMITS: dict[str, tuple[float, float, str]] = {
    "torque": (1e-9, 1e7, "N m"),
    "velocity": (1e-9, 1e6, "rad/s or m/s"),
    "friction": (1e-9, 1e3, "a friction coefficient"),
    "step_time": (1e-3, 1e3, "s"),
    "step_length": (0.0, 1e3, "m"),
}
#: The kind of limit of each named solve input (the Python API's keyword arguments).
LIMIT_OF = {
    "friction": "friction",
    "torque_limit": "torque",
    "velocity_limit": "velocity",
    "step_length": "step_length",
}


def limit(value: Any, name: str, kind: str) -> float:
    """A finite number strictly inside the range of this kind of limit (:data:`LIMITS`)."""
    lo, hi, unit = LIMITS[kind]
    out = positive(value, name)
    if not lo < out < hi:
        raise InputError(f"{name} must be between {lo:g} and {hi:g} ({unit}), got {out:g}")
    return out


def tolerance(value: Any, name: str = "tolerance") -> float:
    """A refinement or verification tolerance: a finite number > 0."""
    return positive(value, name)


def integer(value: Any, name: str, valid: range) -> int:
    """An integer within ``valid`` (e.g. :data:`DEGREES`); text is parsed."""
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise InputError(f"{name} must be an integer, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if int(value) not in valid:
        raise InputError(
            f"{name} must be an integer from {valid.start} to {valid.stop - 1}, got {value}"
        )
    return int(value)


def choice(value: Any, name: str, choices: Iterable[str]) -> str:
    """One of ``choices``."""
    choices = list(choices)
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"unknown {name} {value!r}; choose one of {', '.join(choices)}")
    return value


def step_time(value: Any, name: str = "step_time") -> tuple[float, float]:
    """A step-time window (MIN, MAX) with 0 < MIN <= MAX, both within the step-time range of
    :data:`LIMITS`; text is ``"MIN,MAX"``."""
    lo, hi = pair(value, name)
    if not 0 < lo <= hi:
        raise InputError(f"{name} must satisfy 0 < MIN <= MAX, got {lo:g},{hi:g}")
    limit(lo, f"{name} MIN", "step_time")
    limit(hi, f"{name} MAX", "step_time")
    return lo, hi


def pair(value: Any, name: str) -> tuple[float, float]:
    """Two finite numbers (MIN, MAX) with MIN <= MAX; text is ``"MIN,MAX"``."""
    if isinstance(value, str):
        parts = value.split(",")
        if len(parts) != 2:
            raise InputError(f"{name} expects MIN,MAX (two numbers and a comma), got {value!r}")
        value = parts
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise InputError(f"{name} expects MIN,MAX, got {value!r}")
    lo, hi = number(value[0], f"{name} MIN"), number(value[1], f"{name} MAX")
    if lo > hi:
        raise InputError(f"{name} expects MIN <= MAX, got {lo:g},{hi:g}")
    return lo, hi


def assignment(item: str, name: str) -> tuple[str, str]:
    """``"NAME=VALUE"`` split, with the option named on a malformed item."""
    key, sep, value = item.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise InputError(f"{name} expects NAME=VALUE, got {item!r}")
    return key.strip(), value.strip()


def number_list(text: str, name: str) -> tuple[float, ...]:
    """``"START:STOP:STEP"`` (inclusive) or ``"a,b,c"``: the values a sweep axis takes."""
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(f"{name} expects START:STOP:STEP or a,b,c, got {text!r}")
        start, stop, step = (number(p, name) for p in parts)
        if step <= 0 or stop < start:
            raise InputError(f"{name} range {text!r} needs STEP > 0 and STOP >= START")
        n = int(round((stop - start) / step)) + 1
        if n > MAX_RANGE_POINTS:
            raise InputError(
                f"{name} range {text!r} has {n} points; at most {MAX_RANGE_POINTS} per axis"
            )
        return tuple(float(x) for x in np.round(start + step * np.arange(n), 10))
    items = [x for x in text.split(",")]
    if not text.strip() or any(not x.strip() for x in items):
        raise InputError(f"{name} expects START:STOP:STEP or a,b,c, got {text!r}")
    return tuple(number(x, name) for x in items)


def positive_list(text: str, name: str, kind: str | None = None) -> tuple[float, ...]:
    """:func:`number_list` of values > 0 (and inside the range of ``kind`` of :data:`LIMITS`)."""
    values = number_list(text, name)
    for v in values:
        positive(v, name) if kind is None else limit(v, name, kind)
    return values


# --- groups of inputs, as the Python API takes them -------------------------------------------
def limits(**values: Any) -> None:
    """Solve limits, when given, inside their ranges (``friction=``, ``torque_limit=``, ... see
    :data:`LIMIT_OF`; other names need only be positive)."""
    for name, value in values.items():
        if value is not None:
            positive(value, name) if name not in LIMIT_OF else limit(value, name, LIMIT_OF[name])


# --- files -------------------------------------------------------------------------------------
def output_file(
    path: str | os.PathLike,
    name: str,
    suffix: str | None = None,
    allowed: Iterable[str] | None = None,
) -> Path:
    """The file an output option will write, checked now: its directory exists and is writable
    and it is not a directory. ``suffix`` is appended if missing (as :meth:`Gait.save` does), so
    the returned path is the one that will be written; ``allowed`` lists the suffixes a writer
    understands (e.g. a figure's formats)."""
    path = Path(path)
    if not str(path).strip():
        raise InputError(f"{name} needs a file name")
    if allowed is not None and path.suffix.lower() not in (allowed := sorted(allowed)):
        raise InputError(f"{name} {path}: the file name must end in {', '.join(allowed)}")
    if path.is_dir():
        raise InputError(f"{name} {path} is a directory; give a file name, e.g. {path / 'gait'}")
    if suffix and path.suffix != suffix:
        path = path.with_name(path.name + suffix)
    parent = path.parent
    if not parent.is_dir():
        raise InputError(f"{name} {path}: directory {parent} does not exist; create it first")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"{name} {path}: not writable")
    return path


# --- composite values --------------------------------------------------------------------
def position_overrides(
    items: Iterable[str], name: str = "--position-bound"
) -> dict[str, tuple[float, float]]:
    """``["hip_b=-1,1", ...]`` as {coordinate: (lo, hi)}."""
    out = {}
    for item in items:
        key, pair_text = assignment(item, name)
        out[key] = pair(pair_text, f"{name} {key}")
    return out


def cost_choice(text: str) -> str | dict[str, float]:
    """A cost name, or a mix ``"effort+laban-light*2"`` (``name*weight`` terms joined by ``+``,
    as :attr:`GaitSpec.cost_name` prints them) as {name: weight}."""
    if "+" not in text and "*" not in text:
        return text.strip()
    out = {}
    for term in text.split("+"):
        name, sep, weight = term.partition("*")
        try:
            out[name.strip()] = float(weight) if sep else 1.0
        except ValueError:
            raise InputError(
                f"cost mix {text!r}: weight of {name.strip()!r} is not a number"
            ) from None
    return out


# --- text ------------------------------------------------------------------------------------
def is_number_text(text: str) -> bool:
    """Whether ``text`` reads as a number (``float`` accepts it: "50", "-0.5", "1e3", "nan")."""
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def one_line(text: str) -> str:
    """``text`` as one printable line: whitespace runs become one space, other control
    characters their escapes (an argument must not break the message or drive the terminal)."""
    text = " ".join(text.split())
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
