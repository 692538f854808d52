"""Modal analysis of a legs model: eigenvalues of the linear model and the mode shapes.

In single support with the motors free (torque or voltage input, no feedback) the legs fall:
gravity's negative stiffness has no counterpart to the ground on the motor side, so the model
has real eigenvalues s > 0. :func:`leg_modes` lists every mode with its shape on the
coordinates (position part of the eigenvector, normalised to the largest entry = 1) and
:func:`unstable_modes` those with Re s > 0, as the deliverable's modal analysis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..plants.model import CompliantModel

__all__ = ["LegMode", "leg_modes", "unstable_modes", "format_modes"]


@dataclass(frozen=True)
class LegMode:
    """One eigenvalue of the linear model and its shape.

    Attributes
    ----------
    eigenvalue : complex
        s [1/s] (continuous time).
    shape : dict
        Coordinate name → complex amplitude (largest |.| = 1, made real-positive).
    dominant : tuple of str
        Coordinates with |amplitude| > 0.3, largest first.
    """

    eigenvalue: complex
    shape: dict[str, complex]
    dominant: tuple[str, ...]

    @property
    def unstable(self) -> bool:
        return self.eigenvalue.real > 0

    @property
    def time_constant(self) -> float:
        """1/Re(s) [s] (e-folding time of an unstable mode; inf for Re s = 0)."""
        return float("inf") if self.eigenvalue.real == 0 else 1.0 / abs(self.eigenvalue.real)


def leg_modes(model: CompliantModel) -> tuple[LegMode, ...]:
    """All modes of ``model`` sorted by decreasing real part."""
    a, _ = model.abcd_states()
    vals, vecs = np.linalg.eig(a)
    n = model.n_coordinates
    modes = []
    for k in np.argsort(-vals.real, kind="stable"):
        v = vecs[:n, k]
        big = np.argmax(np.abs(v))
        v = v / v[big] if abs(v[big]) > 0 else v
        order = np.argsort(-np.abs(v))
        dom = tuple(model.coordinates[i] for i in order if abs(v[i]) > 0.3)
        modes.append(LegMode(complex(vals[k]), dict(zip(model.coordinates, map(complex, v))), dom))
    return tuple(modes)


def unstable_modes(model: CompliantModel) -> tuple[LegMode, ...]:
    """Modes with Re s > 0 (one entry per conjugate pair kept as computed)."""
    return tuple(m for m in leg_modes(model) if m.unstable)


def format_modes(modes: tuple[LegMode, ...]) -> str:
    """Text table of modes: eigenvalue, time constant and dominant coordinates with amplitudes."""
    lines = [f"{'s [1/s]':>22}  {'tau [s]':>9}  shape (|amplitude| > 0.3)"]
    for m in modes:
        parts = ", ".join(f"{c} {m.shape[c].real:+.2f}" for c in m.dominant)
        lines.append(f"{m.eigenvalue.real:>+11.4f}{m.eigenvalue.imag:>+10.4f}j  {m.time_constant:>9.3f}  {parts}")
    return "\n".join(lines)
