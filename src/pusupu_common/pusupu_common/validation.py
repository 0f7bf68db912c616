"""Input validation at the boundaries where values enter pusupu.

Every check raises :class:`InputError`, whose message names the quantity, the
value that was given and what is allowed, so a user can fix the input without
reading the code. These are the only validation helpers: packages call them
rather than writing their own checks.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np


class InputError(ValueError):
    """A value given to pusupu is not allowed.

    Attributes:
        quantity: the name of the value (with unit), e.g. ``"link_length_m"``.
        value: what was given.
        allowed: what would have been accepted, in words.
    """

    def __init__(self, quantity: str, value: Any, allowed: str, where: str | None = None):
        self.quantity = quantity
        self.value = value
        self.allowed = allowed
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(f"{prefix}{quantity} = {_short(value)} is not allowed; allowed: {allowed}")


def _short(value: Any) -> str:
    text = np.array2string(value, threshold=12, precision=6) if isinstance(value, np.ndarray) else repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


def finite_array(quantity: str, value: Any, shape: tuple[int | None, ...] | None = None,
                 where: str | None = None) -> np.ndarray:
    """Return ``value`` as a float array after checking shape and finiteness.

    ``shape`` may hold ``None`` for free dimensions and may start with ``...``
    semantics by being matched against the trailing dimensions. Booleans are
    refused: ``true`` in a YAML list of times is a mistake, not 1.0.
    """
    if _holds_bool(value):
        raise InputError(quantity, value, "an array of real numbers (true/false are not numbers)", where)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(quantity, value, "an array of real numbers", where) from None
    if shape is not None:
        trailing = arr.shape[len(arr.shape) - len(shape):] if len(arr.shape) >= len(shape) else None
        ok = trailing is not None and all(s is None or s == t for s, t in zip(shape, trailing))
        if not ok:
            want = "(..., " + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise InputError(quantity, f"array of shape {arr.shape}", f"shape {want}", where)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(quantity, f"{arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}",
                         "finite numbers (no NaN or Inf)", where)
    return arr


def _holds_bool(value: Any) -> bool:
    """Whether ``value`` is or holds (in nested lists and tuples) a boolean."""
    if isinstance(value, np.ndarray):
        return value.dtype == bool or (value.dtype == object and any(_holds_bool(v) for v in value.flat))
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    return False


def finite(quantity: str, value: Any, where: str | None = None) -> float:
    """Return ``value`` as a finite float."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(quantity, value, "a finite real number", where)
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):      # OverflowError: an int such as 10**400
        raise InputError(quantity, value, "a finite real number", where) from None
    if not math.isfinite(x):
        raise InputError(quantity, value, "a finite real number (no NaN or Inf)", where)
    return x


def positive(quantity: str, value: Any, where: str | None = None) -> float:
    """Return ``value`` as a finite float > 0."""
    x = finite(quantity, value, where)
    if x <= 0.0:
        raise InputError(quantity, value, "a finite number > 0", where)
    return x


def non_negative(quantity: str, value: Any, where: str | None = None) -> float:
    """Return ``value`` as a finite float >= 0."""
    x = finite(quantity, value, where)
    if x < 0.0:
        raise InputError(quantity, value, "a finite number >= 0", where)
    return x


def in_range(quantity: str, value: Any, low: float, high: float, where: str | None = None,
             low_open: bool = False, high_open: bool = False) -> float:
    """Return ``value`` as a float inside [low, high] (ends open where asked)."""
    x = finite(quantity, value, where)
    too_low = x <= low if low_open else x < low
    too_high = x >= high if high_open else x > high
    if too_low or too_high:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise InputError(quantity, value, f"a number in {lo}{low}, {high}{hi}", where)
    return x


def integer(quantity: str, value: Any, low: int | None = None, high: int | None = None,
            where: str | None = None) -> int:
    """Return ``value`` as an int within optional bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if not (isinstance(value, float) and value.is_integer()):
            raise InputError(quantity, value, "a whole number", where)
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        bounds = f"{'-inf' if low is None else low} .. {'inf' if high is None else high}"
        raise InputError(quantity, value, f"a whole number in {bounds}", where)
    return n


def one_of(quantity: str, value: Any, choices: Iterable[str], where: str | None = None) -> str:
    """Return ``value`` if it is one of ``choices``."""
    options = list(choices)
    if value not in options:
        raise InputError(quantity, value, "one of " + ", ".join(repr(c) for c in options), where)
    return value


def located(where: str, make):
    """Call ``make()``; an InputError it raises (or a TypeError from unknown
    keyword arguments) is raised again with ``where`` (a file and section) named."""
    try:
        return make()
    except InputError as exc:
        raise InputError(exc.quantity, exc.value, exc.allowed, where) from None
    except TypeError as exc:
        raise InputError("keys", str(exc), "the documented keys", where) from None
