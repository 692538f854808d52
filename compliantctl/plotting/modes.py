"""Mode-shape bar charts: one panel per mode, one bar per coordinate."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..errors import ParameterError
from .labels import new_figure, pretty

__all__ = ["mode_shape_plot"]


def _modes_of(modes: Any, include_rigid: bool) -> list[Any]:
    if hasattr(modes, "natural_modes"):  # a ModalAnalysis
        chosen = list(modes.natural_modes) or [m for m in modes.damped_modes if m.oscillatory]
    else:
        chosen = list(modes)
    return [m for m in chosen if include_rigid or not getattr(m, "rigid", False)]


def _frequency_label(mode: Any) -> str:
    if hasattr(mode, "damping_ratio"):
        return f"{mode.natural_frequency_hz:.3g} Hz, ζ = {mode.damping_ratio:.3g}"
    return "rigid" if getattr(mode, "rigid", False) else f"{mode.frequency_hz:.3g} Hz"


def mode_shape_plot(modes: Any, *, which: Sequence[int] | None = None, include_rigid: bool = False,
                    ncols: int = 3, title: str | None = None, fig: Figure | None = None) -> Figure:
    """Bar charts of mode shapes, labelled by coordinate name.

    Parameters
    ----------
    modes : ModalAnalysis or sequence of NaturalMode / DampedMode
        From :mod:`compliantctl.analysis.modes`. A ``ModalAnalysis`` shows its undamped
        natural modes (its oscillatory damped modes for a bare state-space model).
    which : sequence of int, optional
        Indices into the (filtered) list of modes; default all.
    include_rigid : bool
        Also draw rigid-body modes (ω = 0), left out by default.
    ncols : int
        Panels per row.
    title : str, optional
        Figure title.
    fig : Figure, optional
        Figure to draw into (cleared first).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per mode; amplitudes normalised to the largest (= 1). Damped modes are
        complex: the bars show the real part of the shape normalised to its largest entry,
        i.e. the component in phase with it (exact for proportional damping).
    """
    chosen = _modes_of(modes, include_rigid)
    if which is not None:
        chosen = [chosen[i] for i in which]
    if not chosen:
        raise ParameterError("mode_shape_plot: no mode to draw (all rigid? pass include_rigid=True)")
    cols = max(1, min(ncols, len(chosen)))
    rows = math.ceil(len(chosen) / cols)
    fig, axes = new_figure(fig, rows, cols, size=(3.6 * cols + 0.5, 2.9 * rows + 0.8), sharex=False)
    for k, mode in enumerate(chosen):
        ax = axes[k // cols, k % cols]
        names = list(mode.shape)
        values = np.real(np.array([mode.shape[n] for n in names], dtype=complex))
        colors = ["C0" if v >= 0 else "C3" for v in values]
        ax.bar(range(len(names)), values, color=colors)
        ax.set_xticks(range(len(names)), [pretty(n) for n in names], rotation=45, ha="right")
        ax.axhline(0.0, color="k", linewidth=0.8)
        ax.set_ylim(-1.15, 1.15)
        ax.set_ylabel("amplitude [-] (largest = 1)")
        ax.set_title(f"mode {k + 1}: {_frequency_label(mode)}", fontsize="medium")
        ax.grid(True, axis="y", alpha=0.3)
    for k in range(len(chosen), rows * cols):
        axes[k // cols, k % cols].set_visible(False)
    name = getattr(modes, "name", "")
    fig.suptitle(title if title is not None else f"Mode shapes{': ' + name if name else ''}")
    return fig
