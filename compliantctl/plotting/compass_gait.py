"""Figures of the compass-gait walker: the slope sweep and an animation of a run.

``slope_sweep_plot``: the period-one gait's post-impact angles, its step period and the moduli
of the Poincaré eigenvalues against the slope, with the unit circle's radius and the
period-doubling slope marked; ``animate_walk``: a run
(:class:`~compliantctl.walking.compass_walk.CompassGaitRun`) as a GIF (matplotlib's
``FuncAnimation`` and its pillow writer).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure

from ..walking.compass_walk import CompassGaitRun
from ..walking.gait_sweep import SlopeSweep
from .labels import new_figure

__all__ = ["slope_sweep_plot", "animate_walk", "WalkAnimation"]


def slope_sweep_plot(sweep: SlopeSweep, *, degrees: bool = True, fig: Any = None) -> Figure:
    """Post-impact angles, step period and eigenvalue moduli of the period-one gait against the slope.

    Parameters
    ----------
    sweep : SlopeSweep
        Fixed points along the slope (angles [rad], periods [s], eigenvalues [-]).
    degrees : bool, optional
        Show the slope and the angles in degrees (display only; the sweep stays in rad).
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (cleared); default a new one.

    Returns
    -------
    matplotlib.figure.Figure
        Three axes sharing the slope axis; where the gait is unstable (some |λ| > 1) the marks
        are hollow; the period-doubling slope is a dashed vertical line.
    """
    fig, axes = new_figure(fig, 3, 1, size=(6.5, 7.5), sharex=True)
    scale = 180.0 / math.pi if degrees else 1.0
    unit = "deg" if degrees else "rad"
    slopes = sweep.slopes * scale
    stable = sweep.stable
    ax = axes[0, 0]
    for k, label in ((0, "stance"), (1, "swing")):
        line, = ax.plot(slopes, sweep.states[:, k] * scale, "-", label=f"θ_{label}⁺")
        ax.plot(slopes[~stable], sweep.states[~stable, k] * scale, "o", mfc="none", color=line.get_color())
    ax.set_ylabel(f"post-impact angle [{unit}]")
    ax.legend(loc="best", fontsize="small")
    axes[1, 0].plot(slopes, sweep.periods, "-k")
    axes[1, 0].set_ylabel("step period [s]")
    ax = axes[2, 0]
    moduli = np.abs(sweep.eigenvalues)
    for k in range(moduli.shape[1] - 1):  # the last one is the structural zero
        ax.plot(slopes, moduli[:, k], ".-", label=f"|λ{k + 1}|")
    ax.axhline(1.0, color="0.5", linewidth=0.8)
    ax.set_ylabel("|eigenvalue| [-]")
    ax.set_xlabel(f"slope [{unit}]")
    ax.legend(loc="best", fontsize="small")
    if np.isfinite(sweep.period_doubling_slope):
        for row in axes[:, 0]:
            row.axvline(sweep.period_doubling_slope * scale, color="tab:red", linestyle="--", linewidth=0.8)
        ax.annotate("period doubling", (sweep.period_doubling_slope * scale, 1.0), xytext=(4, 6),
                    textcoords="offset points", color="tab:red", fontsize="small")
    return fig


@dataclass(frozen=True)
class WalkAnimation:
    """What :func:`animate_walk` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The GIF file.
    frames : int
        Number of frames written.
    fps : float
        Frame rate [1/s].
    """

    path: Path
    frames: int
    fps: float


def _frame_times(run: CompassGaitRun, fps: float) -> np.ndarray:
    return np.arange(math.floor(float(run.times[-1]) * fps + 1e-9) + 1) / fps


def animate_walk(run: CompassGaitRun, slope: float, path: str | Path, *, fps: float = 25.0,
                 dpi: float = 72.0) -> WalkAnimation:
    """Write the walk as a GIF: the slope, the legs and the hip, one frame every 1/``fps`` s.

    Parameters
    ----------
    run : CompassGaitRun
        The run (world positions [m] against time [s]).
    slope : float
        φ [rad], to draw the ground.
    path : str or pathlib.Path
        Where to write the GIF; replaced atomically (written beside it, then renamed).
    fps : float, optional
        Frames per second of simulated time [1/s] (also the GIF's playback rate).
    dpi : float, optional
        Resolution of the frames [dots per inch] (the figure is 7 x 3.5 inch).

    Returns
    -------
    WalkAnimation
        The path and the number of frames, ``floor(duration · fps) + 1``.

    Raises
    ------
    RuntimeError
        If matplotlib's pillow writer is not available (install Pillow).
    """
    if not animation.writers.is_available("pillow"):
        raise RuntimeError("animate_walk needs matplotlib's pillow writer: install Pillow (pip install pillow)")
    target = Path(path)
    times = _frame_times(run, fps)
    rows = np.minimum(np.searchsorted(run.times, times, side="right") - 1, run.times.size - 1)
    fig, axes = new_figure(None, 1, 1, size=(7.0, 3.5), sharex=False)
    ax = axes[0, 0]
    points = np.concatenate([run.stance_foot, run.hip, run.swing_foot])
    x_low, x_high = float(points[:, 0].min()) - 0.3, float(points[:, 0].max()) + 0.3
    ground = np.array([x_low, x_high])
    ax.plot(ground, -np.tan(slope) * ground, color="0.3", linewidth=1.5)
    ax.set_xlim(x_low, x_high)
    ax.set_ylim(float(points[:, 1].min()) - 0.2, float(points[:, 1].max()) + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    stance, = ax.plot([], [], "-", color="tab:blue", linewidth=2.5)
    swing, = ax.plot([], [], "-", color="tab:orange", linewidth=2.5)
    hip, = ax.plot([], [], "o", color="k", markersize=8)
    label = ax.text(0.02, 0.92, "", transform=ax.transAxes)

    def draw(i: int):
        r = rows[i]
        stance.set_data([run.stance_foot[r, 0], run.hip[r, 0]], [run.stance_foot[r, 1], run.hip[r, 1]])
        swing.set_data([run.swing_foot[r, 0], run.hip[r, 0]], [run.swing_foot[r, 1], run.hip[r, 1]])
        hip.set_data([run.hip[r, 0]], [run.hip[r, 1]])
        label.set_text(f"t = {times[i]:.2f} s, step {int(run.step_index[r]) + 1}")
        return stance, swing, hip, label

    fig.canvas.draw()  # lay the axes out once, then keep them: every frame only moves the legs
    fig.set_layout_engine("none")
    movie = animation.FuncAnimation(fig, draw, frames=times.size, blit=False)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".gif", dir=target.parent)
    os.close(handle)
    try:
        movie.save(temporary, writer=animation.PillowWriter(fps=fps), dpi=dpi)
        os.replace(temporary, target)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)
    return WalkAnimation(target, int(times.size), float(fps))
