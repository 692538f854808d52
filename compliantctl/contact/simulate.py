"""A rigid body on flat ground under gravity and pushes, stepped by a contact law, with its contact report.

:func:`simulate_contact` runs a fixed step with a contact law (:class:`RigidContact`, the
default of the toolbox, or :class:`CompliantContact`), records the state and the contact
forces, and reports every change of the sole's support mode (:mod:`compliantctl.contact.events`)
with its cause. The cause of a mode change is read from the **holding wrench**: the ground
wrench that would keep the body at rest at the start of that step (it cancels gravity, the
pushes and the gyroscopic torque), tested by :func:`~compliantctl.contact.wrench.admissibility`
— a push above the threshold shows as "centre of pressure … beyond edge …" or "tangential
force … exceeds μ f_z"; when the holding wrench is admissible, the body's own motion (an initial
velocity, an impact) caused it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from .._readonly import readonly
from ..validation import check_scalar
from .body import BodyState, Push, RigidBody, cross_rows, tilt_angle
from .compliant import CompliantContact
from .events import (FLAT, LIFT_OFF, LIFTED, ROTATION, SLIP, STICK, TOUCHDOWN, FLAT_AGAIN, ContactEvent,
                     FallCriterion, FallReport, SupportMode, support_mode)
from .rigid_stepping import RigidContact
from .wrench import CENTRE_OF_PRESSURE, FRICTION_CONE, NORMAL_FORCE, ContactWrench, admissibility

__all__ = ["ContactLaw", "ContactRun", "simulate_contact", "holding_wrench"]

ContactLaw = Union[RigidContact, CompliantContact]


@dataclass(frozen=True, eq=False)  # arrays inside: compare by identity, not elementwise
class ContactRun:
    """A simulated body on the ground (N + 1 samples, world axes).

    Attributes
    ----------
    body : RigidBody
        The body.
    law : RigidContact or CompliantContact
        The contact law.
    time : ndarray, shape (N + 1,)
        [s].
    position : ndarray, shape (N + 1, 3)
        Centre of mass [m].
    rotation : ndarray, shape (N + 1, 3, 3)
        Body-to-world rotation [-].
    velocity, angular_velocity : ndarray, shape (N + 1, 3)
        [m/s], [rad/s].
    forces : ndarray, shape (N + 1, m, 3)
        Ground force on each sole vertex [N]: row k ≥ 1 over the step ending at sample k, row 0
        that of the first step.
    iterations : ndarray of int, shape (N,)
        Solver sweeps per step (0 for the explicit compliant law).
    initial_mode : SupportMode
        How the sole rests at t = 0 (flat, on an edge...), from which the events start.
    events : tuple of ContactEvent
        The contact transitions, in time order.
    fall : FallReport or None
        The first sample past the fall criterion.
    """

    body: RigidBody
    law: ContactLaw
    time: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    forces: np.ndarray
    iterations: np.ndarray
    initial_mode: SupportMode
    events: tuple[ContactEvent, ...]
    fall: FallReport | None

    @property
    def tilt(self) -> np.ndarray:
        """Angle of the body's z axis from the vertical [rad], shape (N + 1,)."""
        return tilt_angle(self.rotation)

    @property
    def total_force(self) -> np.ndarray:
        """Sum of the vertex forces [N], world axes, shape (N + 1, 3)."""
        return self.forces.sum(axis=1)

    @property
    def centre_of_pressure(self) -> np.ndarray:
        """Centre of pressure of the vertex forces in the sole frame [m], shape (N + 1, 2); NaN without load."""
        normal = np.einsum("kij,kj->ki", self.forces, self.rotation[:, :, 2])  # along the sole's z
        total = normal.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cop = normal @ self.body.sole.vertices / total[:, None]
        cop[~(total > 0)] = np.nan
        return cop

    def events_of(self, kind: str) -> tuple[ContactEvent, ...]:
        """The events of one kind.

        Parameters
        ----------
        kind : str
            ``"rotation"``, ``"slip"``, ``"lift_off"``, ``"touchdown"``, ``"flat"``, ``"stick"``.

        Returns
        -------
        tuple of ContactEvent
            Those events, in time order.
        """
        return tuple(e for e in self.events if e.kind == kind)


def holding_wrench(body: RigidBody, rotation: np.ndarray, angular_velocity: np.ndarray, force: np.ndarray,
                   torque: np.ndarray) -> ContactWrench:
    """The ground wrench that keeps the body at zero acceleration, in its sole frame.

    Parameters
    ----------
    body : RigidBody
        The body.
    rotation : ndarray, shape (3, 3)
        Body-to-world rotation [-].
    angular_velocity : ndarray, shape (3,)
        [rad/s], world axes.
    force, torque : ndarray, shape (3,)
        External force (gravity included) [N] and torque about the centre of mass [N m], world axes.

    Returns
    -------
    ContactWrench
        f = −F, and about the sole frame's origin o the moment ω × Iω − τ + (c − o) × f, both
        in sole axes [N, N m].
    """
    inertia = rotation @ body.inertia @ rotation.T
    f = -np.asarray(force, dtype=float)
    arm = -(rotation @ body.sole_origin)  # from the sole origin to the centre of mass
    moment = cross_rows(angular_velocity, inertia @ angular_velocity) - torque + cross_rows(arm, f)
    return ContactWrench(force=tuple(rotation.T @ f), moment=tuple(rotation.T @ moment))


def _external(body: RigidBody, pushes: tuple[Push, ...], t: float, rotation: np.ndarray,
              gravity: float) -> tuple[np.ndarray, np.ndarray]:
    force = np.array([0.0, 0.0, -body.mass * gravity])
    torque = np.zeros(3)
    for p in pushes:
        f = p.at(t)
        if f is not None:
            force = force + f
            torque = torque + cross_rows(rotation @ p.point, f)
    return force, torque


def simulate_contact(body: RigidBody, law: ContactLaw, initial: BodyState, *, step: float, duration: float,
                     pushes: tuple[Push, ...] = (), gravity: float = 9.81, fall: FallCriterion | None = None,
                     slip_velocity: float = 1e-6) -> ContactRun:
    """Step a rigid body on flat ground with a contact law, and report its contact transitions.

    Parameters
    ----------
    body : RigidBody
        The body and its sole.
    law : RigidContact or CompliantContact
        The contact law (``RigidContact(mu=...)``: rigid, time stepping).
    initial : BodyState
        The state at t = 0 (world axes, ground at z = 0).
    step : float
        Fixed step h [s].
    duration : float
        Simulated time [s]; round(duration / step) steps.
    pushes : tuple of Push, optional
        External forces (each constant over its window, sampled at the start of a step).
    gravity : float, optional
        g [m/s^2], along −z.
    fall : FallCriterion, optional
        When the run has fallen (its first such sample is the run's ``fall``).
    slip_velocity : float, optional
        A touching vertex moving faster than this along the ground slides [m/s] (the report's
        threshold; it does not change the dynamics).

    Returns
    -------
    ContactRun
        The trajectory, the vertex forces, the events and the fall.

    Raises
    ------
    ParameterError
        A non-positive step, duration or slip velocity.
    """
    h = check_scalar("contact step", step, unit="s", positive=True)
    check_scalar("contact duration", duration, unit="s", positive=True)
    check_scalar("contact slip_velocity", slip_velocity, unit="m/s", positive=True)
    g = check_scalar("gravity", gravity, unit="m/s^2", nonnegative=True)
    n = max(1, int(round(duration / h)))
    m = body.contact_points.shape[0]
    time = h * np.arange(n + 1)
    pos = np.empty((n + 1, 3))
    rot = np.empty((n + 1, 3, 3))
    vel = np.empty((n + 1, 3))
    omega = np.empty((n + 1, 3))
    forces = np.zeros((n + 1, m, 3))
    iterations = np.zeros(n, dtype=int)
    pos[0], rot[0], vel[0], omega[0] = initial.position, initial.rotation, initial.velocity, initial.angular_velocity
    events: list[ContactEvent] = []
    arms = body.contact_points @ rot[0].T
    u0 = vel[0] + cross_rows(omega[0], arms)
    touching = law.touching(pos[0, 2] + arms[:, 2], np.zeros((m, 3)), u0)
    mode = initial_mode = support_mode(body.sole, touching)
    sliding = bool(np.any(touching & (np.hypot(u0[:, 0], u0[:, 1]) > slip_velocity)))
    first_fall = fall.check(0.0, body.name, tilt_angle(rot[0]), float(pos[0, 2])) if fall else None
    warm = None
    for k in range(n):
        force, torque = _external(body, pushes, time[k], rot[k], g)
        res = law.step(body, pos[k], rot[k], vel[k], omega[k], force, torque, h, warm)
        warm = res.forces
        pos[k + 1], rot[k + 1] = res.position, res.rotation
        vel[k + 1], omega[k + 1] = res.velocity, res.angular_velocity
        forces[k + 1] = res.forces
        iterations[k] = res.iterations
        arms = body.contact_points @ res.rotation.T
        touching = law.touching(res.position[2] + arms[:, 2], res.forces, res.point_velocities)
        new_mode = support_mode(body.sole, touching)
        speed = np.hypot(res.point_velocities[:, 0], res.point_velocities[:, 1])
        new_sliding = bool(np.any(touching & (speed > slip_velocity)))
        if new_mode != mode or new_sliding != sliding:
            hold = admissibility(holding_wrench(body, rot[k], omega[k], force, torque), body.sole, law.mu)
            events.extend(_transitions(body, time[k + 1], mode, new_mode, sliding, new_sliding, hold,
                                       float(np.max(speed, initial=0.0)), vel[k], omega[k]))
        mode, sliding = new_mode, new_sliding
        if fall and first_fall is None:
            first_fall = fall.check(float(time[k + 1]), body.name, tilt_angle(rot[k + 1]), float(pos[k + 1, 2]))
    forces[0] = forces[min(1, n)]
    return ContactRun(body=body, law=law, time=readonly(time), position=readonly(pos), rotation=readonly(rot),
                      velocity=readonly(vel), angular_velocity=readonly(omega), forces=readonly(forces),
                      iterations=readonly(iterations, dtype=int), initial_mode=initial_mode, events=tuple(events),
                      fall=first_fall)


def _transitions(body, t, old, new, sliding, new_sliding, hold, speed, velocity, angular_velocity):
    """The events of one step's change of mode and/or sliding, each with its cause."""

    def cause(conditions):
        broken = tuple(v for v in hold.violations if v.condition in conditions)
        if broken:
            return "; ".join(v.detail for v in broken), broken
        margin = "no pressure" if hold.centre_of_pressure is None else f"{hold.cop_margin * 1000:.3g} mm"
        return (f"the body's motion (the load alone could be held: centre-of-pressure margin "
                f"{margin}, friction margin {hold.friction_margin:.4g} N; velocity "
                f"{np.linalg.norm(velocity):.3g} m/s, angular velocity {np.linalg.norm(angular_velocity):.3g} "
                "rad/s)"), ()

    out = []
    if new != old:
        if new.kind == LIFTED:
            out.append(ContactEvent(t, body.name, LIFT_OFF, "the sole left the ground", *cause({NORMAL_FORCE})))
        elif old.kind == LIFTED:
            out.append(ContactEvent(t, body.name, TOUCHDOWN, new.describe(body.sole), "impact on the ground"))
        elif new.kind == FLAT:
            out.append(ContactEvent(t, body.name, FLAT_AGAIN, "the sole is flat on the ground", "the body came down"))
        else:
            out.append(ContactEvent(t, body.name, ROTATION, new.describe(body.sole),
                                    *cause({NORMAL_FORCE, CENTRE_OF_PRESSURE})))
    if new_sliding != sliding:
        if new_sliding:
            out.append(ContactEvent(t, body.name, SLIP, f"sliding at {speed:.3g} m/s", *cause({FRICTION_CONE})))
        else:
            out.append(ContactEvent(t, body.name, STICK, "the sole sticks", "friction stopped the sliding"))
    return out
