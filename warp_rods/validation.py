"""Input checks that fail early with a ``ValueError`` naming the parameter, its value and the valid range."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _fmt(value) -> str:
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=6, threshold=6)
    return repr(value)


def _as_float_array(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {value!r}") from None


def _as_float(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def check_finite(name: str, value) -> None:
    arr = _as_float_array(name, value)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or Inf), got {_fmt(value)}")


def check_positive(name: str, value, unit: str = "") -> float:
    """A finite scalar > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0{(' ' + unit) if unit else ''}, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0{(' ' + unit) if unit else ''}, got {value!r}")
    return v


def check_nonnegative(name: str, value, unit: str = "") -> float:
    v = _as_float(name, value)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"{name} must be finite and >= 0{(' ' + unit) if unit else ''}, got {value!r}")
    return v


def check_range(name: str, value, low: float, high: float, *, low_open=False, high_open=False) -> float:
    v = _as_float(name, value)
    lo_ok = v > low if low_open else v >= low
    hi_ok = v < high if high_open else v <= high
    if not math.isfinite(v) or not (lo_ok and hi_ok):
        lb = "(" if low_open else "["
        rb = ")" if high_open else "]"
        raise ValueError(f"{name} must be in {lb}{low}, {high}{rb}, got {value!r}")
    return v


def check_int_at_least(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_vector(name: str, value, length: int = 3, *, nonzero: bool = False) -> np.ndarray:
    arr = _as_float_array(name, value)
    if arr.shape != (length,):
        raise ValueError(f"{name} must have {length} components, got shape {arr.shape} ({_fmt(value)})")
    check_finite(name, arr)
    if nonzero and float(np.max(np.abs(arr))) == 0.0:
        raise ValueError(f"{name} must have nonzero length (a direction), got {_fmt(arr)}")
    return arr


def check_device(device) -> str:
    """Resolve a Warp device name, raising ``ValueError`` listing the valid devices."""
    import warp as wp

    wp.init()
    name = str(device)
    valid: Sequence[str] = [d.alias for d in wp.get_devices()]
    if name not in valid and not (name == "cuda" and any(v.startswith("cuda") for v in valid)):
        raise ValueError(f"device must be one of {list(valid)}, got {device!r}")
    return name
