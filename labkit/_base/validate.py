"""Argument checks shared by labkit's public functions.

Each check raises ``ValueError`` with a message that names the argument, what
was wrong with it and, where it helps, where (which sample) it went wrong, so
a student sees the cause instead of a traceback from deep inside numpy.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["positive", "finite", "nonnegative", "pair", "flag", "count", "frequencies",
           "time_vector", "uniform_step", "step_range", "signal", "rows"]


def finite(name: str, value, *, where: str = "") -> float:
    """Return ``value`` as a float, or raise if it is not a finite number (a string such as
    ``"2"`` or a bool is not one, though ``float`` would take it)."""
    if isinstance(value, str | bytes | bool | np.bool_):
        raise ValueError(f"{_prefix(where)}{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{_prefix(where)}{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{_prefix(where)}{name} must be finite, got {x}")
    return x


def positive(name: str, value, *, where: str = "") -> float:
    """Return ``value`` as a float, or raise if it is not finite and > 0."""
    x = finite(name, value, where=where)
    if x <= 0:
        raise ValueError(f"{_prefix(where)}{name} must be > 0, got {x}")
    return x


def nonnegative(name: str, value, *, where: str = "") -> float:
    """Return ``value`` as a float, or raise if it is not finite and >= 0."""
    x = finite(name, value, where=where)
    if x < 0:
        raise ValueError(f"{_prefix(where)}{name} must be >= 0, got {x}")
    return x


def pair(name: str, value, *, where: str = "", each=finite) -> tuple[float, float]:
    """Return ``value`` as two floats, each passed through ``each`` (e.g. :func:`positive`),
    or raise if it is not a pair of numbers (a string, a lone number, three of them)."""
    try:
        two = not isinstance(value, str | bytes | dict) and len(value) == 2
    except TypeError:   # a number: no len
        two = False
    if not two:
        raise ValueError(f"{_prefix(where)}{name} must be a pair (low, high), got {value!r}")
    low, high = (each(name, x, where=where) for x in value)
    return low, high


def flag(name: str, value, *, where: str = "") -> bool:
    """Return ``value`` as a bool, or raise if it is not True or False (a string such as
    ``"no"`` is truthy, which is how it would otherwise be read)."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{_prefix(where)}{name} must be True or False, got {value!r}")
    return bool(value)


def count(name: str, value, minimum: int = 0, maximum: int | None = None, *,
          where: str = "") -> int:
    """Return ``value`` as an int in [minimum, maximum], or raise if it is not a whole number
    (a bool, a float such as ``2.0``, a string or nan is not one; numpy integers are)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{_prefix(where)}{name} must be a whole number, got {value!r}")
    n = int(value)
    if n < minimum or (maximum is not None and n > maximum):
        upper = f" and <= {maximum}" if maximum is not None else ""
        raise ValueError(f"{_prefix(where)}{name} must be >= {minimum}{upper}, got {n}")
    return n


def frequencies(name: str, value, *, where: str = "", signed: bool = False,
                what: str = "a frequency") -> np.ndarray:
    """``value`` (a number or an array of them) as a float array of finite frequencies (or
    other numbers: ``what``), >= 0 unless ``signed``, or a ValueError naming it (and the
    first bad element)."""
    wrong = ValueError(f"{_prefix(where)}{name} must be {what} or an array of them, "
                       f"got {value!r}")
    try:
        if isinstance(value, str | bytes | bool) or np.asarray(value).dtype.kind not in "iuf":
            raise wrong
        # numpy makes [True, 2.0] floats: a list's own values are looked at
        if not isinstance(value, np.ndarray) and np.ndim(value) and any(
                isinstance(v, str | bytes | bool | np.bool_)
                for v in np.asarray(value, dtype=object).ravel()):
            raise wrong
    except ValueError:  # a ragged list
        raise wrong from None
    f = np.asarray(value, dtype=float)
    bad = np.flatnonzero(~np.isfinite(f) | (False if signed else f < 0))
    if bad.size:
        at = f" (element {bad[0]})" if f.ndim else ""
        rule = "finite" if signed else "finite and >= 0"
        raise ValueError(f"{_prefix(where)}{name} must be {rule}, got {f.flat[bad[0]]}{at}")
    return f


def time_vector(t, *, name: str = "t", min_len: int = 2) -> np.ndarray:
    """Check a time vector: 1-D, finite, strictly increasing, long enough. Checked without
    a copy of ``t`` (a long record's steps as one array would cost as much as ``t``)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of times (s), got shape {t.shape}")
    if t.size < min_len:
        raise ValueError(f"{name} needs at least {min_len} samples, got {t.size}")
    if not (np.isfinite(t.min()) and np.isfinite(t.max())):    # NaN and ±inf reach both
        bad = np.flatnonzero(~np.isfinite(t))[0]
        raise ValueError(f"{name}[{bad}] is {t[bad]}: times must be finite")
    if t.size > 1 and step_range(t)[0] <= 0:
        k = np.flatnonzero(np.diff(t) <= 0)[0]
        raise ValueError(
            f"{name} must be strictly increasing, but {name}[{k + 1}] = {t[k + 1]:g} s "
            f"follows {name}[{k}] = {t[k]:g} s"
        )
    return t


def uniform_step(t: np.ndarray, *, name: str = "t", rtol: float = 1e-6) -> float:
    """Return the sample time of a uniformly sampled time vector, or raise."""
    dt = (t[-1] - t[0]) / (t.size - 1)
    shortest, longest = step_range(t)
    if max(dt - shortest, longest - dt) > rtol * dt:
        steps = np.diff(t)
        worst = int(np.argmax(np.abs(steps - dt)))
        raise ValueError(
            f"{name} must be uniformly sampled: step {worst} is {steps[worst]:g} s "
            f"but the mean step is {dt:g} s"
        )
    return float(dt)


def step_range(t: np.ndarray) -> tuple[float, float]:
    """The shortest and the longest step of ``t`` (at least 2 samples), worked through one
    small buffer: the steps of a 7.6-million-sample recording as one array cost 0.2 s here,
    most of it the kernel handing out the 60 MB's pages, for two numbers."""
    buffer = np.empty(min(t.size - 1, 1 << 16))
    shortest, longest = np.inf, -np.inf
    for k in range(0, t.size - 1, buffer.size):
        m = min(buffer.size, t.size - 1 - k)
        steps = np.subtract(t[k + 1:k + 1 + m], t[k:k + m], out=buffer[:m])
        shortest, longest = min(shortest, steps.min()), max(longest, steps.max())
    return float(shortest), float(longest)


def signal(name: str, value, n: int) -> np.ndarray:
    """Broadcast a scalar or check a length-``n`` finite 1-D signal (numbers: not a string,
    nor a lone bool). A scalar becomes a read-only broadcast view: a constant signal costs no
    memory, whatever its length."""
    try:
        if isinstance(value, bool | np.bool_) or np.asarray(value).dtype.kind in "SUV":
            raise TypeError
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if x.ndim == 0:
        if not np.isfinite(x):
            raise ValueError(f"{name} is {float(x)}: signals must be finite")
        return np.broadcast_to(x, (n,))
    if x.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have one value per time sample ({n}), "
                         f"got shape {x.shape}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] is {x[bad[0]]}: signals must be finite")
    return x


def rows(name: str, value, columns, *, what: str = "", promote: bool = True) -> np.ndarray:
    """A (n, len(columns)) float array of parameter rows, or raise.

    With ``promote`` a single 1-D row is accepted as one row.

    The error names the array, the row and the column of the first non-finite value,
    e.g. ``gains[3] has a non-finite ki: nan``.
    """
    x = np.asarray(value, dtype=float)
    if promote and x.ndim == 1 and x.size == len(columns):
        x = x[None]
    if x.ndim != 2 or x.shape[1] != len(columns):
        label = f" {what}" if what else ""
        raise ValueError(f"{name} must have shape (n, {len(columns)}) for{label} "
                         f"({', '.join(columns)}), got {np.shape(value)}")
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"{name}[{i}] has a non-finite {columns[j]}: {x[i, j]}")
    return x


def _prefix(where: str) -> str:
    return f"{where}: " if where else ""
