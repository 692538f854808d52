"""One validation helper for physical quantities and matrix shapes.

Messages name the quantity, the value, what was expected and the unit, so that a user can
fix the input without reading the code (cf. ``scipy.signal.abcd_normalize``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ParameterError

__all__ = ["check_scalar", "check_matrix"]


def check_scalar(
    name: str,
    value: Any,
    *,
    unit: str = "",
    positive: bool = False,
    nonnegative: bool = False,
    nonzero: bool = False,
    low: float | None = None,
    high: float | None = None,
    error: type[Exception] = ParameterError,
) -> float:
    """Return ``value`` as a finite float, or raise ``error`` naming the quantity.

    Parameters
    ----------
    name : str
        Human-readable quantity name used in the message (e.g. ``"load inertia J_L"``).
    value : object
        The value to check; booleans are refused.
    unit : str, optional
        SI unit shown in the message.
    positive, nonnegative, nonzero : bool, optional
        Sign constraints.
    low, high : float, optional
        Inclusive bounds.
    error : type, optional
        Exception class to raise (``ParameterError`` by default).
    """
    suffix = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{name}: expected a number{(' in ' + unit) if unit else ''}, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise error(f"{name}: expected a finite number, got {x!r}{suffix}")
    if positive and not x > 0:
        raise error(f"{name}: expected a value > 0{suffix}, got {x!r}{suffix}")
    if nonnegative and not x >= 0:
        raise error(f"{name}: expected a value >= 0{suffix}, got {x!r}{suffix}")
    if nonzero and x == 0:
        raise error(f"{name}: expected a non-zero value{suffix}, got 0")
    if low is not None and x < low:
        raise error(f"{name}: expected a value >= {low}{suffix}, got {x!r}{suffix}")
    if high is not None and x > high:
        raise error(f"{name}: expected a value <= {high}{suffix}, got {x!r}{suffix}")
    return x


def check_matrix(
    name: str,
    value: Any,
    shape: tuple[int | None, ...],
    *,
    error: type[Exception] = ParameterError,
) -> np.ndarray:
    """Return ``value`` as a finite float array of ``shape`` (``None`` = any size).

    Raises ``error`` with the expected and actual shapes.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f"{name}: expected a numeric array of shape {_fmt(shape)}, got {value!r}") from exc
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise error(f"{name}: expected shape {_fmt(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name}: expected finite entries, got {arr!r}")
    return arr


def _fmt(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
