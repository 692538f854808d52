"""Checks and masks shared by the quasi-static estimates of a welded sole's motion (spin, slide, tilt)."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError


def check_nondecreasing(where: str, time: np.ndarray) -> None:
    """Refuse sample times that decrease anywhere.

    Parameters
    ----------
    where : str
        The estimate, for the message (``"yaw slip"``).
    time : ndarray, shape (N,)
        Sample times [s].

    Raises
    ------
    ParameterError
        Naming ``where``.
    """
    if time.size > 1 and np.any(np.diff(time) < 0):
        raise ParameterError(f"{where}: the sample times decrease; expected nondecreasing times [s]")


def check_positive_stiffness(what: str, time: np.ndarray, stiffness: np.ndarray, unit: str) -> None:
    """Refuse a stiffness that is not > 0 (``inf``, a rigid chain, is allowed), naming the first such sample.

    Parameters
    ----------
    what : str
        The estimate and the quantity, for the message (``"yaw slip: the twist stiffness"``).
    time : ndarray, shape (N,)
        Sample times [s].
    stiffness : ndarray, shape (N,) or (N, E)
        The stiffness per sample (rows) [``unit``].
    unit : str
        Its unit, for the message.

    Raises
    ------
    ParameterError
        With the time and the value.
    """
    bad = ~(stiffness > 0)
    if np.any(bad):
        j = tuple(np.argwhere(bad)[0])
        raise ParameterError(f"{what} at t = {time[j[0]]:.6g} s is {stiffness[j]!r} {unit}; "
                             "expected > 0 (inf for a rigid chain)")


def pressed_samples(force: np.ndarray, held=None) -> np.ndarray:
    """The samples where the sole presses the ground, within ``held`` when given.

    Parameters
    ----------
    force : ndarray, shape (N, 3)
        The ground's force on the sole [N] (NaN off the ground).
    held : array_like of bool, shape (N,), optional
        The samples the caller's estimate applies to [-].

    Returns
    -------
    ndarray of bool, shape (N,)
        f_z finite and > 0 (and ``held``) [-].
    """
    with np.errstate(invalid="ignore"):
        pressed = np.isfinite(force[:, 2]) & (force[:, 2] > 0)
    return pressed if held is None else np.asarray(held, dtype=bool) & pressed
