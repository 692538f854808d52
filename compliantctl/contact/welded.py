"""When a welded sole would have come loose: the contact wrench of a welded run, sample by sample.

A run with the stance sole welded to the ground (today's legs verification) knows the ground
wrench the weld carried at every sample. Where that wrench is not admissible
(:func:`~compliantctl.contact.wrench.admissibility`) the real foot would have lifted, rotated
about an edge or slid: :func:`welded_contact_events` reports the first sample of each such
stretch as a :class:`~compliantctl.contact.events.ContactEvent`, its time located between the
samples where the condition's margin crosses zero (linear in the margin), so that a check can
fail a welded run that relied on a weld the ground cannot give.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..validation import check_matrix
from .events import LIFT_OFF, ROTATION, SLIP, SPIN, ContactEvent
from .sole import SolePolygon, check_friction_coefficient
from .wrench import CENTRE_OF_PRESSURE, FRICTION_CONE, NORMAL_FORCE, YAW_FRICTION, ContactWrench, admissibility
from .wrench_cone import contact_wrench_cone

__all__ = ["welded_contact_events"]

_KIND = {NORMAL_FORCE: LIFT_OFF, CENTRE_OF_PRESSURE: ROTATION, FRICTION_CONE: SLIP, YAW_FRICTION: SPIN}


def welded_contact_events(time, force, moment, sole: SolePolygon, mu: float, *,
                          body: str | None = None) -> tuple[ContactEvent, ...]:
    """The moments a welded sole's wrench leaves the admissible set, and why.

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s], increasing.
    force, moment : array_like, shape (N, 3)
        The ground's force [N] on the foot and its moment [N m] about the sole frame's origin,
        in the sole frame, at each sample.
    sole : SolePolygon
        The sole [m].
    mu : float
        Friction coefficient [-] (≥ 0).
    body : str, optional
        The foot's name in the events (default the sole's name).

    Returns
    -------
    tuple of ContactEvent
        In time order, one per start of a stretch of samples where a condition fails:
        ``lift_off`` (normal force < 0), ``rotation`` (the centre of pressure outside, about
        the edge it crossed), ``slip`` (outside the friction cone), ``spin`` (a yaw moment beyond
        what friction over the sole holds beside its force). The time is where the
        condition's margin crosses zero between the last good sample and the first bad one
        (the first sample's time if it starts bad); the violations are those of the first bad
        sample.

    Raises
    ------
    ParameterError
        Mismatched shapes, non-finite values or times that do not increase.
    FrictionCoefficientError
        μ < 0.
    """
    mu = check_friction_coefficient(mu)
    t = check_matrix("welded contact time", time, (None,))
    f = check_matrix("welded contact force", force, (t.size, 3))
    m = check_matrix("welded contact moment", moment, (t.size, 3))
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ParameterError("welded contact time: expected increasing sample times [s]")
    name = body or sole.name
    cone = contact_wrench_cone(sole, mu)
    results = [admissibility(ContactWrench(force=tuple(f[k]), moment=tuple(m[k])), sole, mu, cone=cone)
               for k in range(t.size)]
    margins = {
        NORMAL_FORCE: np.array([r.normal_force for r in results]),
        CENTRE_OF_PRESSURE: np.array([r.cop_margin if r.centre_of_pressure is not None else np.nan for r in results]),
        FRICTION_CONE: np.array([r.friction_margin for r in results]),
        YAW_FRICTION: np.array([r.yaw_margin for r in results]),
    }
    events = []
    for condition, margin in margins.items():
        failing = np.array([any(v.condition == condition for v in r.violations) for r in results])
        starts = np.flatnonzero(failing & ~np.concatenate([[False], failing[:-1]]))
        for k in starts:
            when = float(t[k])
            if k > 0 and np.isfinite(margin[k - 1]) and np.isfinite(margin[k]) and margin[k - 1] >= 0 > margin[k]:
                when = float(t[k - 1] + (t[k] - t[k - 1]) * margin[k - 1] / (margin[k - 1] - margin[k]))
            broken = tuple(v for v in results[k].violations if v.condition == condition)
            detail = {LIFT_OFF: "the sole would lift", SLIP: "the sole would slide",
                      SPIN: "the sole would turn about its normal",
                      ROTATION: f"about {sole.describe_edge(results[k].nearest_edge)}"}[_KIND[condition]]
            events.append(ContactEvent(when, name, _KIND[condition], detail, "; ".join(v.detail for v in broken),
                                       broken))
    return tuple(sorted(events, key=lambda e: e.time))
