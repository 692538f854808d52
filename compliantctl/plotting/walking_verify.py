"""Report plots of a verified walk (a hybrid walking run of ``compliantctl verify``).

Each function takes the :class:`~compliantctl.verify.runner.ScenarioRun` of a walking scenario
(its ``trajectory`` a :class:`~compliantctl.verify.walking_run.WalkingTrajectory`) and returns a
matplotlib Figure: the support phases on a timeline with the touchdowns and contact events, the
multibody ZMP in the support polygons, the soles' normal forces, the gearbox torques after each
touchdown against the catalog peaks, and how far each sole would turn, slide and tilt in double
support (the quasi-static estimates of :mod:`compliantctl.verify.walk_sole_relief`).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..walking.patterns import FootGeometry
from ..walking.reference import support_polygon

__all__ = ["plot_walk_phases", "plot_walk_zmp", "plot_walk_forces", "plot_walk_touchdowns", "plot_walk_sole_motion"]

_COLOURS = {"double": "#8c8c8c", "single_right": "#1f77b4", "single_left": "#d62728"}


def _figure(rows: int = 1, height: float = 3.2):
    fig, axes = plt.subplots(rows, 1, figsize=(9, height * rows), squeeze=False)
    return fig, axes[:, 0]


def plot_walk_phases(run):
    """The support phases on a timeline, the touchdowns and the contact events (time [s]).

    Parameters
    ----------
    run : ScenarioRun
        A walking scenario's run.

    Returns
    -------
    matplotlib.figure.Figure
    """
    h = run.trajectory.hybrid
    fig, (ax,) = _figure(1, 2.6)
    for p in h.phases:
        ax.barh(0, p.end - p.start, left=p.start, color=_COLOURS.get(p.phase, "k"), edgecolor="white", height=0.6)
        ax.text(0.5 * (p.start + p.end), 0, p.phase.replace("single_", ""), ha="center", va="center", fontsize=7,
                color="white")
    for td in h.touchdowns:
        ax.axvline(td.time, color="k", lw=0.8, ls="--")
    kinds = {"lift_off": 0.55, "rotation": 0.7, "slip": 0.85}
    for e in h.events:
        ax.plot(e.time, kinds.get(e.kind, 1.0), "v", color="#ff7f0e", ms=4)
    if h.fall is not None:
        ax.axvline(h.fall.time, color="r", lw=2)
    ax.set_yticks([0, 0.55, 0.7, 0.85], ["phase", "lift", "rotation", "slip"])
    ax.set_ylim(-0.5, 1.0)
    ax.set_xlabel("time [s]")
    ax.set_title(f"{run.definition.name}: support phases, touchdowns (dashed), contact events (triangles)")
    fig.tight_layout()
    return fig


def plot_walk_zmp(run):
    """The multibody ZMP from the simulated soles' wrenches over the support polygons (world x, y [m]).

    Parameters
    ----------
    run : ScenarioRun

    Returns
    -------
    matplotlib.figure.Figure
    """
    tr = run.trajectory
    h = tr.hybrid
    pattern = run.definition.trajectory_pattern
    foot = getattr(pattern[1], "foot", None) if pattern is not None else None
    foot = foot if isinstance(foot, FootGeometry) else FootGeometry()
    fig, (ax,) = _figure(1, 4.0)
    drawn = set()
    for i in range(0, len(h.time), max(1, len(h.time) // 400)):
        soles = [p for f, p in ((h.right_force[i], h.right_sole[i]), (h.left_force[i], h.left_sole[i]))
                 if np.isfinite(f[2])]
        key = tuple(np.round(np.concatenate(soles), 4)) if soles else ()
        if not soles or key in drawn:
            continue
        drawn.add(key)
        poly = support_polygon(foot, soles)
        ax.fill(poly[:, 0], poly[:, 1], color="#1f77b4" if len(soles) == 1 else "#cccccc", alpha=0.15, lw=0.5,
                edgecolor="#555555")
    ax.plot(tr.zmp[:, 0], tr.zmp[:, 1], color="#d62728", lw=0.8, label="multibody ZMP (simulated wrenches)")
    ok = np.isfinite(tr.zmp_margin)
    if np.any(ok):
        i = int(np.flatnonzero(ok)[np.argmin(tr.zmp_margin[ok])])
        ax.plot(*tr.zmp[i], "ko", ms=4, label=f"smallest margin {tr.zmp_margin[i] * 1e3:.1f} mm at {h.time[i]:.3f} s")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("ZMP in the support polygons (single: blue, double: grey)")
    fig.tight_layout()
    return fig


def plot_walk_forces(run):
    """Each sole's normal force and tangential force over μ f_z (time [s]).

    Parameters
    ----------
    run : ScenarioRun

    Returns
    -------
    matplotlib.figure.Figure
    """
    h = run.trajectory.hybrid
    fig, (a1, a2) = _figure(2, 2.6)
    for name, f, c in (("right", h.right_force, "#1f77b4"), ("left", h.left_force, "#d62728")):
        a1.plot(h.time, f[:, 2], color=c, lw=0.8, label=f"{name} sole f_z")
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.hypot(f[:, 0], f[:, 1]) / f[:, 2]
        a2.plot(h.time, np.where(f[:, 2] > 1.0, ratio, np.nan), color=c, lw=0.8, label=name)
    mu = run.definition.spec.friction_coefficient
    if mu is not None:
        a2.axhline(mu, color="k", ls="--", lw=0.8, label=f"mu = {mu:g}")
    for td in h.touchdowns:
        for ax in (a1, a2):
            ax.axvline(td.time, color="k", lw=0.5, ls=":")
    a1.set_ylabel("normal force [N]")
    a2.set_ylabel("|f_t| / f_z [-]")
    a2.set_ylim(0, 1.5 * (mu or 1.0))
    a2.set_xlabel("time [s]")
    a1.legend(fontsize=7)
    a2.legend(fontsize=7)
    a1.set_title("ground forces on the soles (touchdowns dotted)")
    fig.tight_layout()
    return fig


def plot_walk_touchdowns(run):
    """Per touchdown, each drive's peak gearbox torque after it over the catalog peak [-].

    Parameters
    ----------
    run : ScenarioRun

    Returns
    -------
    matplotlib.figure.Figure
    """
    h = run.trajectory.hybrid
    fig, (ax,) = _figure(1, 3.4)
    names = h.joint_names
    x = np.arange(len(names))
    width = 0.8 / max(1, len(h.touchdowns))
    for i, td in enumerate(h.touchdowns):
        ax.bar(x + i * width, np.abs(td.peak_spring_torque) / td.gearbox_peak_torque, width,
               label=f"{td.sole} at {td.time:.3f} s")
    limit = run.definition.spec.max_touchdown_torque_fraction
    if limit is not None:
        ax.axhline(limit, color="r", ls="--", lw=1, label=f"limit {limit:g}")
    ax.set_xticks(x + 0.4 - width / 2, names, rotation=45, ha="right", fontsize=7)
    ax.set_ylabel("peak |tau_s| / catalog peak [-]")
    ax.set_title("gearbox torques after each touchdown")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_walk_sole_motion(run):
    """How far each sole would move where the welded run overloads it in double support (time [s]).

    Three panels, right and left sole: the turn about its normal as the distance its rim has slid
    so far (its path times the rim radius), the slide's path so far, the tilt's lift of the rim, each
    against the spec's limit (``max_spin_slip``, ``max_sole_slip``, ``max_sole_lift``; dashed) [mm].

    Parameters
    ----------
    run : ScenarioRun
        A walking scenario's run (its trajectory's ``reliefs``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    tr = run.trajectory
    h = tr.hybrid
    spec = run.definition.spec
    fig, axes = _figure(3, 2.2)
    colours = {"right": "#1f77b4", "left": "#d62728"}
    for side, relief in zip(("right", "left"), tr.reliefs):
        spin = relief.spin
        rim = np.cumsum(np.abs(np.diff(np.append(0.0, spin.angle)) * (spin.angle != 0))) * spin.rim_radius
        slide = np.cumsum(np.append(0.0, np.hypot(*np.diff(relief.slide.displacement, axis=0).T))
                          * np.any(relief.slide.displacement != 0, axis=1))
        for ax, values in zip(axes, (rim, slide, relief.tilt.lift)):
            ax.plot(h.time, values * 1e3, color=colours[side], lw=0.8, label=f"{side} sole")
    for ax, limit, label in zip(axes, (spec.max_spin_slip, spec.max_sole_slip, spec.max_sole_lift),
                                ("turn at the rim, so far", "slide, so far", "lift of the rim by a tilt")):
        if limit:
            ax.axhline(limit * 1e3, color="k", ls="--", lw=0.8, label=f"limit {limit * 1e3:g} mm")
        for td in h.touchdowns:
            ax.axvline(td.time, color="k", lw=0.5, ls=":")
        ax.set_ylabel(f"{label} [mm]", fontsize=7)
        ax.legend(fontsize=7, loc="upper left")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title("the soles' estimated motion in double support (quasi-static, through the chain's stiffness)")
    fig.tight_layout()
    return fig
