"""Eager configuration checks with messages that say what was wrong and what is allowed.

These run in constructors and in :func:`jpgpe.optimize` on concrete Python/NumPy values,
before anything is traced.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


def positive_int(name: str, value) -> int:
    """Return ``value`` as an int, or raise if it is not an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= 1, got {value!r} ({type(value).__name__})")
    if value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value}")
    return int(value)


def as_numbers(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number (or an array of them), got {value!r}") from None
    return arr


def scalar(name: str, value) -> float:
    """A constructor number as a float (per-run values go through ``hyperparams``)."""
    arr = as_numbers(name, value)
    if arr.shape != ():
        raise TypeError(f"{name} must be one number in the constructor, got shape {arr.shape}; "
                        "pass per-run values as optimize(..., hyperparams=strategy."
                        f"default_hyperparams()._replace({name}=values))")
    return float(arr)


def positive(name: str, value):
    """Check a real number (or an array of per-run values) is finite and > 0."""
    arr = as_numbers(name, value)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


def non_negative(name: str, value):
    arr = as_numbers(name, value)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return value


def in_unit_interval(name: str, value, *, closed_right: bool = False):
    """Check 0 <= value < 1 (or <= 1 when ``closed_right``)."""
    arr = as_numbers(name, value)
    ok = (arr >= 0) & ((arr <= 1) if closed_right else (arr < 1))
    if not np.all(np.isfinite(arr)) or not np.all(ok):
        bound = "[0, 1]" if closed_right else "[0, 1)"
        raise ValueError(f"{name} must lie in {bound}, got {value!r}")
    return value


def interval(name: str, value) -> tuple[float, float]:
    """Check ``value`` is a pair ``(low, high)`` of finite reals with low < high."""
    try:
        low, high = value
        low, high = float(low), float(high)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a pair (low, high) of real numbers, got {value!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if not low < high:
        raise ValueError(
            f"{name} must satisfy low < high (a non-empty, non-reversed interval), got {value!r}"
        )
    return low, high


def one_of(name: str, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} must be one of {sorted(allowed)}, got {value!r}")
    return value
