"""Figures of generated patterns (:class:`~compliantctl.walking.two_stage.PatternTrajectory`).

``zmp_plot``: the ground plane with the footprints, the support polygons of the double-support
phases, the reference, cart-table and multibody ZMP of each stage (the deliverable's Fig. 3.2);
``com_plot``: COM and ZMP against time per axis; ``joint_plot``: joint angles and motor angles
against time; ``stick_figure_plot``: snapshots of the legs, side and front views.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle

from ..walking.reference import support_polygon
from ..walking.two_stage import PatternTrajectory
from .labels import new_figure, pretty

__all__ = ["zmp_plot", "com_plot", "joint_plot", "stick_figure_plot"]


def _footprints(traj: PatternTrajectory) -> list[tuple[float, float]]:
    """Distinct ground positions (x, y) of the sole frames."""
    seen: list[tuple[float, float]] = []
    for feet in (traj.right_foot, traj.left_foot):
        for p in feet[feet[:, 2] == 0.0]:
            key = (round(float(p[0]), 9), round(float(p[1]), 9))
            if key not in seen:
                seen.append(key)
    return seen


def zmp_plot(traj: PatternTrajectory, *, ax: Any = None) -> Figure:
    """Reference, cart-table and multibody ZMP on the ground with the footprints [m].

    Parameters
    ----------
    traj : PatternTrajectory
        The pattern: feet [m], phases, reference, cart-table and per-stage multibody ZMP [m].
    ax : matplotlib Axes, optional
        Axes to draw into; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig, axes = new_figure(None, 1, 1, size=(7.0, 4.5), sharex=False)
        ax = axes[0, 0]
    else:
        fig = ax.figure
    foot = traj.plans[0].reference.foot
    for x, y in _footprints(traj):
        ax.add_patch(Rectangle((x + foot.center_offset - foot.length / 2, y - foot.width / 2), foot.length, foot.width,
                               fill=False, edgecolor="0.4", linewidth=0.8))
    double = traj.phase == "double"
    for k in np.flatnonzero(double & ~np.roll(double, 1)):  # the first sample of each double-support phase
        poly = support_polygon(foot, [traj.right_foot[k], traj.left_foot[k]])
        ax.add_patch(Polygon(poly, closed=True, fill=True, facecolor="0.9", edgecolor="none", zorder=0))
    ax.plot(traj.zmp_reference[:, 0], traj.zmp_reference[:, 1], color="tab:red", label="reference")
    ax.plot(traj.cart_zmp[:, 0], traj.cart_zmp[:, 1], color="0.5", linestyle=":", label="cart-table (stage 1)")
    colours = ("tab:green", "tab:blue")
    for s, zmp in enumerate(traj.multibody_zmp):
        ax.plot(zmp[:, 0], zmp[:, 1], color=colours[s % 2],
                label=f"multibody, stage {s + 1} (peak error {traj.peak_zmp_errors[s] * 1e3:.1f} mm)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{traj.name}: ZMP")
    ax.legend(fontsize="small", loc="best")
    return fig


def com_plot(traj: PatternTrajectory, *, fig: Figure | None = None) -> Figure:
    """COM, reference and multibody ZMP against time, one panel per horizontal axis [m, s].

    Parameters
    ----------
    traj : PatternTrajectory
        The pattern: COM [m], reference ZMP [m] and the last stage's multibody ZMP [m] by time [s].
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (cleared first); default a new one.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (x, then y) against time.
    """
    fig, axes = new_figure(fig, 2, 1, size=(7.0, 4.5))
    for i, axis in enumerate("xy"):
        ax = axes[i, 0]
        ax.plot(traj.time, traj.com[:, i], color="k", label="COM")
        ax.plot(traj.time, traj.zmp_reference[:, i], color="tab:red", label="ZMP reference")
        ax.plot(traj.time, traj.multibody_zmp[-1][:, i], color="tab:blue", label="multibody ZMP (last stage)")
        ax.set_ylabel(f"{axis} [m]")
    axes[0, 0].legend(fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(f"{traj.name}: COM and ZMP")
    return fig


def joint_plot(traj: PatternTrajectory, *, fig: Figure | None = None, ncols: int = 2) -> Figure:
    """Joint angles (solid) and the motor angles in joint space (dashed) against time, one panel per joint [rad, s].

    Panel j shows θ_j and (R⁻¹ θ_m)_j = θ_j + (R⁻¹ δ)_j, the joint angle the motors imply
    through the model's transmission R (:attr:`PatternTrajectory.motor_angles_in_joint_space`;
    θ_m of the joint's own drive when R is the identity, a combination of the coupled drives for
    a cable-differential waist).

    Parameters
    ----------
    traj : PatternTrajectory
        The pattern: joint angles θ [rad] and motor angles θ_m [rad] by time [s].
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (cleared first); default a new one.
    ncols : int
        Number of columns of panels; the rows follow from the number of joints.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per joint, titled by its name; unused panels hidden.
    """
    n = len(traj.joint_names)
    nrows = int(np.ceil(n / ncols))
    motors = traj.motor_angles_in_joint_space
    fig, axes = new_figure(fig, nrows, ncols, size=(3.6 * ncols + 1.0, 1.6 * nrows + 1.0))
    for j, name in enumerate(traj.joint_names):
        ax = axes.flat[j]
        ax.plot(traj.time, traj.joint_angles[:, j], label="θ")
        ax.plot(traj.time, motors[:, j], linestyle="--", label="R⁻¹θm")
        ax.set_title(pretty(name), fontsize="small")
        ax.set_ylabel("rad")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig


def _leg_points(engine: Any, q: np.ndarray, prefix: str, sole: str) -> np.ndarray:
    """World positions (m, 3) of the base, the leg's joints in chain order and its sole."""
    pin, model = engine.pin, engine.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    joints = [model.getJointId(j) for j in engine.joint_names if j.startswith(prefix)]
    points = [np.array(data.oMi[1].translation)]  # the free-flyer: the base (pelvis) origin
    points += [np.array(data.oMi[j].translation) for j in sorted(joints)]
    points.append(np.array(data.oMf[model.getFrameId(sole)].translation))
    return np.array(points)


def stick_figure_plot(traj: PatternTrajectory, engine: Any, *, snapshots: int = 8, fig: Figure | None = None,
                      right_sole: str = "r_sole", left_sole: str = "l_sole") -> Figure:
    """Stick figures of the legs at evenly spaced times, side (x–z) and front (y–z) views [m].

    Parameters
    ----------
    traj : PatternTrajectory
        The pattern; its ``configurations`` (base placed in the world) are drawn.
    engine : PinocchioEngine
        The legs the pattern was generated for (:func:`compliantctl.legs.engine.load_engine`).
    snapshots : int
        Number of postures drawn, from the first to the last sample.
    fig : Figure, optional
        Figure to draw into (cleared first); default a new one.
    right_sole, left_sole : str
        Sole frames.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes; each posture is one line per leg from the pelvis through the joints to the sole.
    """
    fig, axes = new_figure(fig, 1, 2, size=(10.0, 4.0), sharex=False)
    picks = np.linspace(0, traj.time.size - 1, max(1, snapshots)).round().astype(int)
    shades = np.linspace(0.25, 0.9, picks.size)
    for shade, k in zip(shades, picks):
        for prefix, sole, colour in (("r_", right_sole, (shade, 0.2, 0.2)), ("l_", left_sole, (0.2, 0.2, shade))):
            pts = _leg_points(engine, traj.configurations[k], prefix, sole)
            axes[0, 0].plot(pts[:, 0], pts[:, 2], color=colour, marker="o", markersize=2, linewidth=1)
            axes[0, 1].plot(pts[:, 1], pts[:, 2], color=colour, marker="o", markersize=2, linewidth=1)
    for ax, (horizontal, title) in zip(axes[0], (("x [m]", "side view"), ("y [m]", "front view"))):
        ax.set_xlabel(horizontal)
        ax.set_ylabel("z [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{traj.name}: {title}, {picks.size} postures (light = later)", fontsize="small")
    return fig
