"""The multi-step hybrid simulator of the legs: single → double → single support, by fixed-step RK4.

Phases (deliverable D2.2 2.6.2):

1. **single support** — the stance sole welded (:class:`~compliantctl.legs.nonlinear.LegsDynamics`
   in ``single_right``/``single_left``); the swing sole's guard (its lowest corner's height,
   :func:`~compliantctl.legs.hybrid_events.touchdown_guard`) is watched once the sole has risen
   above ``arm_height``;
2. **touchdown** — located inside the RK4 step on its cubic Hermite interpolant
   (:func:`~compliantctl.legs.hybrid_events.locate_crossing`); the impact map (2.48,
   :func:`~compliantctl.legs.impact_map.touchdown_state`, the stance sole holding) makes the
   link rates jump and keeps the motor states; the step's remainder runs in double support, so
   the time grid stays the fixed one;
3. **double support** — the closed chain at acceleration level (the old stance sole welded, the
   landed one closing);
4. **lift-off** — at the planned time, or earlier at a sample where the lifting sole's normal
   force is negative (within ``early_lift_off`` of the plan). A lift-off is split into the step
   (the grid point before, the lift-off instant, then the grid again); one planned before the
   touchdown happens at the touchdown. Lifting the closing sole returns to single support on the
   welded one; lifting the welded one is an **exchange of support** (2.49,
   :func:`~compliantctl.legs.support_exchange.exchange_support`, encoder signs carried by joint)
   after the joint rates are projected onto the closure (the acceleration-level closure drifts
   without stabilisation, 2e-12 m on the walks; the projection removes its velocity part so the new
   stance sole is at rest).

The controller is either

- **continuous**: a callback ``controller(time, state) → commands`` with state [θ, θm, θ', θm']
  and commands in the *initial* plant's joint order whatever the support (the simulator
  permutes), evaluated at every RK4 stage; or
- **sampled** (:class:`SampledController`: an object with ``sample_time`` and
  ``update(time, state) → commands``): updated at the sample instants t_k = start_time + k T_s
  only, each on the state x(t_k) of the completed step that ends there (after any event inside
  that step: a touchdown's impact, a lift-off or an exchange at t_k has been applied), and its
  commands held (zero-order hold) on [t_k, t_{k+1}) through every RK4 stage and any event
  inside. Its first update is at start_time. A computation delay, sensors and filters are
  the controller's own business (it returns what the amplifier applies from t_k on). The RK4
  step must divide T_s, so every sample instant is a grid point.

``drive_effects(commands, theta_m_dot) → commands`` (optional, run order, every stage) maps the
held commands to the ones the drives' equations see — e.g. voltage saturation, the current
limit and motor friction expressed as the voltage that gives the same motor torque
(:mod:`compliantctl.verify.hybrid_drives`).

**Winding currents** (``drive_effects.windings``, a voltage plant: the drive effects' inductance,
:class:`~compliantctl.verify.hybrid_drives.DriveEffects`): each drive's current is a state, the
run's state [θ, θm, θ', θm', i] (5n; a controller still sees [θ, θm, θ', θm']), L i' = clip(V) −
R_m i − N K_b θm' with T_m = N K_t clip(i, ±i_pk) − F_c tanh(θm'/v_s)
(:func:`~compliantctl.hybrid.drive_law.winding_commands`). Each step is classical RK4 on the
mechanics with the currents integrated exponentially (:mod:`compliantctl.hybrid.exponential_rk4`:
exact on their decay R_m/L, which the 0.5 ms step does not resolve; as L → 0 the quasi-static
model), the currents projected onto ±i_pk after it, as the verification engine does; compiled
held and servo chunks alike. The currents start at the quasi-static current of the first command
(a 4n initial state) or as given (5n). The impact map keeps them (with the motor states); the
exchange of support moves each with its motor (by joint, so nothing jumps in the run's order);
``HybridRun.currents`` records them.

**Compiled path** (``HybridSettings.dynamics``, default ``auto``): each support mode's dynamics,
its samples (positions, spring torques, both soles' wrenches) and the touchdown guard are
generated C (:mod:`compliantctl.hybrid.compiled_modes`). A controller that also offers
``affine_segment(time) → (valid_until, seg_start, seg_end, a_lo, a_hi, K)`` — from ``time`` until
``valid_until`` its command is a(τ) + K x, a linear in τ from a_lo at seg_start to a_hi at
seg_end (clipped), as :class:`~compliantctl.hybrid.pattern_drive.PatternPD`; a held command is
K = 0, a_lo = a_hi; None where the command is not known yet, e.g. a sampled controller's beyond
its next sample: the simulator calls the controller then — is evaluated inside the RK4 stages in
C, so a chunk of grid steps (up to three such segments with the same K) is one call; the chunk stops before the first step that
needs the loop: a possible touchdown, a low pelvis, a stance wrench not clearly admissible, a
lifting sole pulling, a planned lift-off, the end. A plain callback is called at every stage as
before, with the compiled rates. A **sampled** controller's held command runs in held chunks
(one call per sample) when ``drive_effects`` is None or states its law
(``law_parameters``, ``electrical``, ``joint_names``: :mod:`~compliantctl.hybrid.drive_law`,
evaluated in C at every stage, as :class:`~compliantctl.verify.hybrid_drives.DriveEffects`);
one that is also a :class:`~compliantctl.hybrid.compiled_servo.LinearSampledController` runs
with its updates inside the chunks too (:mod:`~compliantctl.hybrid.compiled_servo`: many
samples per call; the chunk stops as above, and the controller continues from the servo state
of the last step kept). Any other drive-effects callable: the steps one by one, as before. All
give the Python path's numbers to round-off (tested).

Every sample's holding soles' wrenches (:mod:`compliantctl.hybrid.wrenches`) are judged after
the run by :func:`~compliantctl.contact.welded_contact_events` (normal force ≥ 0, centre of
pressure inside the sole, friction cone μ) per stretch a sole holds. A fall ends the run: the
pelvis below ``min_pelvis_height``, a sole landing tilted beyond ``max_sole_tilt``, or the
stance sole's wrench inadmissible for longer than ``max_inadmissible_time`` in single support
(the real foot would have rotated or slid off: ``FallReport.quantity == "contact"``).
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, replace
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from ..compile_cache import c_compiler
from ..contact import ContactWrench, FallReport, SolePolygon, admissibility, check_friction_coefficient, \
    contact_wrench_cone, welded_contact_events
from ..errors import ParameterError
from ..legs.hybrid_events import CubicHermite, locate_crossing, touchdown_guard
from ..legs.impact_map import touchdown_state
from ..legs.actuator_effects import ActuatorEffects
from ..legs.nonlinear import LegsDynamics
from ..legs.support import Support, closure_jacobian, stance_basis, welded_configuration
from ..legs.engine import MissingDependencyError
from ..legs.support_exchange import exchange_support
from ..legs.touchdown_load import drive_periods
from ..validation import check_scalar
from .compiled_modes import PIECES, mode_functions
from .compiled_servo import LinearSampledController, servo_constants, servo_functions
from .recorded_rows import RecordedRows
from .drive_law import DRIVE_LAW_ROWS, identity_parameters, limited_currents, quasi_static_currents, \
    winding_commands, winding_decay, winding_forcing
from .exponential_rk4 import exponential_rk4
from .pattern_drive import LiftOff
from .result import ExchangeRecord, HybridRun, PhaseRecord, TouchdownRecord
from .wrenches import full_acceleration, sole_wrenches

__all__ = ["HybridSettings", "SampledController", "simulate_hybrid"]


@runtime_checkable
class SampledController(Protocol):
    """A discrete controller the hybrid simulator samples (module docstring: timing).

    Attributes
    ----------
    sample_time : float
        T_s [s]; the RK4 step must divide it.

    Notes
    -----
    A controller may also close a slower loop on the soles' wrenches: with an attribute
    ``wrench_sample_time`` (a whole number of T_s [s], or None) and a method
    ``observe_wrenches(time, double, right_wrench, left_wrench)``, the simulator calls the method
    at every multiple of that period, after the update there, with the wrenches recorded at that
    instant (the ground's force [N] and moment [N m] on each sole in its axes about its origin;
    NaN for a sole off the ground) on either path; the compiled chunks stop at those instants
    (what the controller computes from them is known over the next period:
    :class:`compliantctl.verify.walking_run.JointServo`'s wrench loop). With a method
    ``next_wrench_instant(time)`` as well, it calls ``observe_wrenches`` only at the multiples that
    method names (asked after each call and after each touchdown; the first call is at the
    start), and the chunks stop only there. With a method
    ``observe_touchdown(time, sole)`` the simulator reports each located touchdown to it as the landed
    sole's contact switch (after the impact, before any later update; a compiled chunk ends before it).
    """

    sample_time: float

    def update(self, time: float, state: np.ndarray) -> np.ndarray:
        """The commands to hold from ``time`` on, given the state x(time) [θ, θm, θ', θm'] (run order).

        Parameters
        ----------
        time : float
            A sample instant t_k [s].
        state : ndarray, shape (4n,)
            x(t_k) in the run's joint order [rad, rad/s].

        Returns
        -------
        ndarray, shape (n,)
            Commands [V or N m], held until t_{k+1}.
        """


@dataclass(frozen=True, kw_only=True)
class HybridSettings:
    """Options of :func:`simulate_hybrid`.

    Parameters
    ----------
    step : float
        RK4 step [s] (default 0.25 ms).
    sole : SolePolygon
        Both soles' outline in their frames [m] (default the cCub's 0.14 × 0.07 m, centre 2 cm
        ahead of the sole frame).
    mu : float
        Friction coefficient [-].
    arm_height : float
        The swing sole's lowest corner must rise above this before a touchdown counts [m].
    min_pelvis_height : float
        Fall: the pelvis below this height [m].
    max_sole_tilt : float
        Fall: a sole landing farther than this from level [rad].
    max_inadmissible_time : float
        Fall: the stance sole's wrench inadmissible this long in single support [s].
    early_lift_off : float
        How long before its planned time a lift-off happens already when the lifting sole's
        normal force goes negative [s] (0: only at the plan).
    load_window : float or None
        The window after each touchdown for its peak gearbox torques [s] (default half the
        longest drive period, as :func:`~compliantctl.legs.touchdown_load.touchdown_gearbox_load`).
    dynamics : {"auto", "compiled", "python"}
        How the modes' dynamics and samples are evaluated: ``python`` — Pinocchio through
        :class:`~compliantctl.legs.nonlinear.LegsDynamics` and :mod:`~compliantctl.hybrid.wrenches`;
        ``compiled`` — the generated C of :mod:`~compliantctl.hybrid.compiled_modes` (CasADi's
        virtual machine if it cannot be compiled); ``auto`` (default) — compiled when adam and a C
        compiler are present, else python. The same equations (tested to round-off on a walk).
    """

    step: float = 2.5e-4
    sole: SolePolygon = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02, name="sole")
    mu: float = 0.8
    arm_height: float = 2e-3
    min_pelvis_height: float = 0.15
    max_sole_tilt: float = 0.2
    max_inadmissible_time: float = 0.05
    early_lift_off: float = 0.05
    load_window: float | None = None
    dynamics: str = "auto"

    def __post_init__(self) -> None:
        check_scalar("hybrid step", self.step, unit="s", positive=True)
        check_friction_coefficient(self.mu)
        check_scalar("hybrid arm_height", self.arm_height, unit="m", nonnegative=True)
        check_scalar("hybrid min_pelvis_height", self.min_pelvis_height, unit="m")
        check_scalar("hybrid max_sole_tilt", self.max_sole_tilt, unit="rad", positive=True)
        check_scalar("hybrid max_inadmissible_time", self.max_inadmissible_time, unit="s", positive=True)
        check_scalar("hybrid early_lift_off", self.early_lift_off, unit="s", nonnegative=True)
        if self.load_window is not None:
            check_scalar("hybrid load_window", self.load_window, unit="s", positive=True)
        if self.dynamics not in ("auto", "compiled", "python"):
            raise ParameterError(f"hybrid dynamics: expected 'auto', 'compiled' or 'python', got {self.dynamics!r}")


class _Mode:
    """One support: the plant, its dynamics, and where its slots sit in the run's joint order.

    ``fast`` is the mode's generated code (:func:`~compliantctl.hybrid.compiled_modes.mode_functions`)
    or None (the Pinocchio path).
    """

    def __init__(self, params, double: bool, canonical: tuple[str, ...], corners: np.ndarray, compiled: bool,
                 effects=None, winding_law: np.ndarray | None = None):
        sup = params.support
        self.params = params
        self.stance, self.other = sup.stance_frame, sup.swing_frame
        self.double = double
        dyn_params = params if not double else replace(
            params, support=Support(mode="double", right_sole=self.stance, left_sole=self.other),
            independent=None, saved_operating_point=None)
        self.dyn = LegsDynamics(dyn_params, effects=effects)
        self.effects = effects
        self.engine = params.engine()
        self.n = len(params.joint_names)
        self.slots = np.array([canonical.index(j) for j in params.joint_names])
        self.label = "double" if double else sup.mode
        windings = winding_law is not None
        self.fast = mode_functions(params, double, corners, effects=effects, windings=windings) if compiled else None
        n = self.n
        # the state's blocks [θ, θm, θ', θm'] and with the winding currents as states [.., i]
        self._columns = np.concatenate([b * n + self.slots for b in range(5 if windings else 4)])
        self.winding_law = None if not windings else np.ascontiguousarray(winding_law[:, self.slots])
        if windings:  # the currents' decay R/L, exact in the exponential RK4 step (hybrid.exponential_rk4)
            self.decay = winding_decay(self.winding_law)
        self._gain = (None, None)

    def rate(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x' (4n,) at the mode's mechanical state x (4n) and the command u the drives see (its slot order)."""
        if self.fast is not None:
            return self.fast.rate(x, u)
        n = self.n
        thdd, thmdd = self.dyn.accelerations(x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:], u)
        return np.concatenate([x[2 * n:], thdd, thmdd])

    def law(self, affine: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """A command law u = a + K x of the run's joint order in this mode's slots (K cached by identity)."""
        offset, gain = affine
        if gain is not self._gain[0]:
            self._gain = (gain, np.asarray(gain, dtype=float)[np.ix_(self.slots, self._columns)])
        return np.asarray(offset, dtype=float)[self.slots], self._gain[1]

    def to_canonical(self, x: np.ndarray) -> np.ndarray:
        """The mode's state (4n, or 5n with the currents) in the run's joint order."""
        out = np.empty_like(x)
        out[self._columns[:len(x)]] = x
        return out


def _rk4(rate, t, x, h, f0):
    k2 = rate(t + h / 2, x + h / 2 * f0)
    k3 = rate(t + h / 2, x + h / 2 * k2)
    k4 = rate(t + h, x + h * k3)
    return x + h / 6 * (f0 + 2 * k2 + 2 * k3 + k4)


def _onto_closure(mode: _Mode, x: np.ndarray, closing_target) -> tuple[np.ndarray, float]:
    """Joint rates projected (M₁-orthogonally) onto J₂ θ' = 0, and the closing sole's drift [m or rad]."""
    n, eng = mode.n, mode.engine
    q = welded_configuration(eng, x[:n], mode.stance)
    err = eng.pin.log6(eng.pin.SE3(*closing_target).inverse() * eng.pin.SE3(*eng.frame_placement(q, mode.other)))
    n1 = stance_basis(eng, q, mode.stance)
    j2 = closure_jacobian(eng, q, mode.dyn.support, n1)
    m1 = n1.T @ eng.mass_matrix(q) @ n1
    minv_j2t = np.linalg.solve(m1, j2.T)
    out = x.copy()
    out[2 * n:3 * n] -= minv_j2t @ np.linalg.pinv(j2 @ minv_j2t, rcond=1e-10) @ (j2 @ x[2 * n:3 * n])
    return out, float(np.max(np.abs(err.vector)))


#: Steps in one compiled chunk at most.
_MAX_CHUNK = 64


def _law_at(segments, time: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The controller's command law (a, K) at ``time`` from its ``affine_segment`` (None: not known)."""
    segment = segments(time)
    if segment is None:
        return None
    _, seg_start, seg_end, a_lo, a_hi, gain = segment
    frac = min(max((time - seg_start) / (seg_end - seg_start), 0.0), 1.0)
    return a_lo + frac * (a_hi - a_lo), gain


def _compiled_drive_law(drive_effects, params, canonical: tuple[str, ...]) -> np.ndarray | None:
    """The drive law's parameters (7, n) in run order for the held chunks, or None (the Python path).

    ``drive_effects`` None: the law's identity; an object with ``law_parameters`` (8, n), ``electrical``
    matching the plant's and ``joint_names`` the run's: those (it states that its call is
    :func:`~compliantctl.hybrid.drive_law.equivalent_commands` with them, as
    :class:`~compliantctl.verify.hybrid_drives.DriveEffects`); any other callable: None."""
    if drive_effects is None:
        return identity_parameters(len(canonical))
    law = getattr(drive_effects, "law_parameters", None)
    electrical = "torque" if params.electrical == "torque" else "voltage"
    if law is None or getattr(drive_effects, "electrical", None) != electrical \
            or tuple(getattr(drive_effects, "joint_names", ())) != canonical:
        return None
    law = np.array(law, dtype=float)
    if law.shape != (len(DRIVE_LAW_ROWS), len(canonical)):
        raise ParameterError(f"hybrid simulation: drive_effects.law_parameters must have shape "
                             f"({len(DRIVE_LAW_ROWS)}, {len(canonical)}) (rows {', '.join(DRIVE_LAW_ROWS)}), "
                             f"got {law.shape}")
    return law


def _use_compiled(dynamics: str) -> bool:
    """Whether the modes run the generated code (``HybridSettings.dynamics``)."""
    if dynamics == "python":
        return False
    if dynamics == "auto" and c_compiler() is None:
        return False
    if importlib.util.find_spec("adam") is None:  # adam: the optional legs extra (with pinocchio)
        if dynamics == "compiled":
            raise MissingDependencyError("hybrid dynamics 'compiled' needs adam-robotics[casadi]: "
                                         "pip install 'compliantctl[legs]'")
        return False
    return True


_NAN3 = np.full(3, np.nan)
_NAN3.flags.writeable = False


class _Admissible:
    admissible = True


def _admissible_screen(sole: SolePolygon, mu: float) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``screen(force (N, 3), moment (N, 3)) -> (N,) bool``: the wrenches [N, N m] that are admissible
    with margin — a positive normal force, the centre of pressure more than 1 nm inside every edge
    (:meth:`SolePolygon.edge_distances`), the tangential force more than 1e-9 f_z inside the cone,
    and the yaw moment about the centre of pressure |τ_p| below d (μ f_z − |f_t|), d the centre of
    pressure's distance inside the sole (sufficient: the normal force spread evenly on the circle of
    radius d about it, each point's friction f_t/k plus τ_p/(k d) along the circle, holds any such
    wrench; ``screen.one``, the per-step test) or, for a series, inside the sole's contact wrench
    cone's yaw limits with margin. Every other wrench is left to the contact room's
    :func:`~compliantctl.contact.admissibility`."""
    vertices = np.asarray(sole.vertices, dtype=float)
    edges = np.roll(vertices, -1, axis=0) - vertices
    inward = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    offsets = np.einsum("ij,ij->i", vertices, inward)
    wrench_cone = contact_wrench_cone(sole, mu)

    normals, levels = inward.tolist(), offsets.tolist()

    def screen_one(w: np.ndarray) -> bool:
        fx, fy, fz, mx, my, mz = (float(w[0]), float(w[1]), float(w[2]), float(w[3]), float(w[4]),
                                  float(w[5]))
        if not fz > 0.0:
            return False
        x, y = -my / fz, mx / fz
        inside = min(a * x + b * y - c for (a, b), c in zip(normals, levels))
        spare = mu * fz - math.hypot(fx, fy)
        return inside > 1e-9 and spare > 1e-9 * fz and abs(mz - (x * fy - y * fx)) < inside * spare

    def screen(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
        fz = force[:, 2]
        pressed = fz > 0.0
        safe_fz = np.where(pressed, fz, 1.0)
        cop = np.column_stack([-moment[:, 1] / safe_fz, moment[:, 0] / safe_fz])
        distance = np.min(cop @ inward.T - offsets, axis=1)
        spare = mu * fz - np.hypot(force[:, 0], force[:, 1])
        yaw = np.abs(moment[:, 2] - (cop[:, 0] * force[:, 1] - cop[:, 1] * force[:, 0]))
        held = pressed & (distance > 1e-9) & (spare > 1e-9 * np.abs(fz))
        clear = held & (yaw < distance * spare)
        # the rest of the held ones by the cone itself, with margin (a series: the cost is one product)
        rest = np.flatnonzero(held & ~clear)
        if rest.size:
            lo, hi = wrench_cone.yaw_limits(force[rest], moment[rest])
            margin = wrench_cone.yaw_margin(force[rest], moment[rest], limits=(lo, hi))
            clear[rest] = margin > 1e-9 * (np.abs(lo) + np.abs(hi) + 1e-12)
        return clear

    def signature(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
        """(N, 4): each of admissibility's conditions (normal force, centre of pressure, friction, yaw)
        1 failing, 0 holding, −1 too close to call here (within 1e-12 of its limit)."""
        fz = force[:, 2]
        out = np.zeros((len(fz), 4), dtype=np.int8)
        out[:, 0] = fz < 0
        pressed = fz > 0
        safe_fz = np.where(pressed, fz, 1.0)
        cop = np.column_stack([-moment[:, 1] / safe_fz, moment[:, 0] / safe_fz])
        margin = np.min(cop @ inward.T - offsets, axis=1)
        out[:, 1] = np.where(pressed, margin < 0, (fz == 0) & ((moment[:, 0] != 0) | (moment[:, 1] != 0)))
        out[pressed & (np.abs(margin) <= 1e-12), 1] = -1
        tangential = np.hypot(force[:, 0], force[:, 1])
        friction = mu * np.maximum(fz, 0.0) - tangential
        out[:, 2] = (friction < 0) & (fz >= 0) & (tangential > 0)
        out[np.abs(friction) <= 1e-12 * np.maximum(1.0, mu * np.abs(fz) + tangential), 2] = -1
        lo, hi = wrench_cone.yaw_limits(force, moment)
        yaw_margin = wrench_cone.yaw_margin(force, moment, limits=(lo, hi))
        out[:, 3] = yaw_margin < 0           # NaN (no limits: another condition fails) compares False
        out[np.abs(yaw_margin) <= 1e-12 * np.maximum(1.0, np.abs(lo) + np.abs(hi)), 3] = -1
        return out

    def keep(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
        """The samples :func:`~compliantctl.contact.welded_contact_events` must see for the same events:
        every sample whose conditions differ from the one before (or are too close to call), and the
        sample before each (its margins locate the crossing); a sample inside a run of samples with
        the same certain conditions changes no event."""
        sig = signature(force, moment)
        unsure = np.any(sig < 0, axis=1)
        change = np.ones(len(sig), dtype=bool)
        change[1:] = np.any(sig[1:] != sig[:-1], axis=1) | unsure[1:] | unsure[:-1]
        out = change.copy()
        out[:-1] |= change[1:]
        return out
    screen.one = screen_one
    screen.keep = keep
    return screen


def _admissibility(wrench: np.ndarray, screen, sole: SolePolygon, mu: float):
    """:func:`~compliantctl.contact.admissibility` of a wrench [f; m] (6,), skipped where ``screen``
    (:func:`_admissible_screen`) finds it admissible with margin."""
    if screen.one(wrench):
        return _Admissible
    return admissibility(ContactWrench(force=tuple(wrench[:3]), moment=tuple(wrench[3:])), sole, mu)


def _compose(a, b):
    return a[0] @ b[0], a[0] @ b[1] + a[1]


def simulate_hybrid(params, initial_state: np.ndarray,
                    controller: Callable[[float, np.ndarray], np.ndarray] | SampledController, *,
                    start_time: float, end_time: float, lift_offs: tuple[LiftOff, ...] = (),
                    initial_double: bool = True, world_from_stance=None,
                    settings: HybridSettings = HybridSettings(),
                    drive_effects: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                    actuator_effects: ActuatorEffects | None = None) -> HybridRun:
    """Run the legs through their support phases (module docstring).

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The plant in single support (``single_right`` or ``single_left``), joints stance leg
        first: its stance sole is welded first.
    initial_state : ndarray, shape (4n,) or (5n,)
        x(start) = [θ, θm, θ', θm'] in ``params``' joint order [rad, rad/s]; in double support
        the other sole must be on the ground (its joint rates are projected onto J₂ θ' = 0). With
        winding currents as states (module docstring) optionally followed by the currents [A].
    controller : callable or SampledController
        ``controller(time, state) → commands`` (n,), state and commands in ``params``' joint order,
        evaluated at every stage, optionally with ``affine_segment(time)`` (module docstring), which
        lets the compiled path evaluate the command inside its RK4 stages; or a
        :class:`SampledController`, updated at its sample instants and held in between (module
        docstring: held chunks, or with a linear servo its updates in the chunks too).
    start_time, end_time : float
        The run [s].
    lift_offs : tuple of LiftOff
        The planned lift-offs (:func:`~compliantctl.hybrid.pattern_drive.planned_lift_offs`).
    initial_double : bool, optional
        Start in double support (default) or in single support on the stance sole.
    world_from_stance : tuple of (ndarray, ndarray), optional
        The first stance sole's placement in the run's world (R, p [m]); default identity.
    settings : HybridSettings, optional
    drive_effects : callable, optional
        ``drive_effects(commands, theta_m_dot) → commands`` (each (n,), run order): what the
        drives' equations see for the controller's commands at the motor rates θm' [rad/s];
        default the commands themselves. With ``windings`` true (and ``law_parameters``,
        ``electrical``, ``joint_names``: :class:`~compliantctl.verify.hybrid_drives.DriveEffects`)
        the winding currents are states (module docstring).
    actuator_effects : ActuatorEffects, optional
        The drives' gearbox backlash and motor cogging in the springs and on the motors
        (:mod:`compliantctl.legs.actuator_effects`), in every support, compiled and Python paths
        alike; default ``drive_effects.actuator_effects`` when it has one
        (:class:`~compliantctl.verify.hybrid_drives.DriveEffects`), else none.

    Returns
    -------
    HybridRun

    Raises
    ------
    ParameterError
        A plant not in single support, a state of the wrong size, end_time ≤ start_time, or a
        sampled controller whose sample time the RK4 step does not divide.
    """
    if params.support.swing_frame is None:
        raise ParameterError(f"hybrid simulation: the plant {params.name!r} is in {params.support.mode!r}; expected "
                             "single_right or single_left (its stance sole is welded first)")
    canonical = tuple(params.joint_names)
    n = len(canonical)
    x = np.array(initial_state, dtype=float)
    if not end_time > start_time:
        raise ParameterError(f"hybrid simulation: end_time {end_time} s must be after start_time {start_time} s")
    s = settings
    h = s.step
    if actuator_effects is None:
        actuator_effects = getattr(drive_effects, "actuator_effects", None)
    sampled = isinstance(controller, SampledController)
    if sampled:
        ratio = float(controller.sample_time) / h
        if not (ratio >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio):
            raise ParameterError(f"hybrid simulation: the RK4 step {h} s must divide the controller's sample time "
                                 f"{controller.sample_time} s (a whole number of steps per sample)")
        per_sample = int(round(ratio))
    held = None
    window = s.load_window if s.load_window is not None else 0.5 * float(np.max(drive_periods(params)))
    corners = np.column_stack([s.sole.vertices, np.zeros(len(s.sole.vertices))])
    sides = {params.support.right_sole: "right", params.support.left_sole: "left"}
    modes: dict[tuple[str, bool], _Mode] = {}
    compiled = _use_compiled(s.dynamics)
    screen = _admissible_screen(s.sole, s.mu)
    # a command evaluated inside the compiled stages needs the law there: not for a sampled controller
    # (updated in the loop) nor with drive effects (Python callbacks of the stage's state)
    segments = getattr(controller, "affine_segment", None) if compiled and not sampled and drive_effects is None \
        else None
    # a sampled controller's held command runs in held chunks when the drive effects are the
    # drive law's (hybrid.drive_law; none: its identity parameters)
    drive_law = _compiled_drive_law(drive_effects, params, canonical) if compiled and sampled else None
    # the winding currents as states (drive_effects.windings: hybrid.drive_law.winding_commands), the
    # state [θ, θm, θ', θm', i] (5n), each step exact on the currents' decay (hybrid.exponential_rk4)
    windings = bool(getattr(drive_effects, "windings", False))
    winding_law = None
    if windings:
        winding_law = _compiled_drive_law(drive_effects, params, canonical)
        if winding_law is None or params.electrical != "voltage":
            raise ParameterError(f"hybrid simulation: winding currents as states need a voltage plant (the plant "
                                 f"{params.name!r} has electrical = {params.electrical!r}) and drive_effects with "
                                 f"law_parameters in the run's joint order {list(canonical)}")
    nx = 5 * n if windings else 4 * n
    if x.shape != (4 * n,) and not (windings and x.shape == (5 * n,)):
        raise ParameterError(f"hybrid simulation: initial_state must have shape ({4 * n},)"
                             + (f" or ({5 * n},) with the winding currents" if windings else "") + f", got {x.shape}")
    # a linear servo runs inside the chunks too (many samples per call)
    servo = controller.linear_servo() if drive_law is not None and isinstance(controller, LinearSampledController) \
        else None
    # a sampled controller may close a slower loop on the soles' wrenches (observe_wrenches at the
    # multiples of its wrench_sample_time, after the update there)
    wrench_period = getattr(controller, "wrench_sample_time", None) if sampled else None
    per_wrench = None
    if wrench_period is not None:
        ratio = float(wrench_period) / float(controller.sample_time)
        if not (ratio >= 1 and abs(ratio - round(ratio)) < 1e-9 * ratio):
            raise ParameterError(f"hybrid simulation: the controller's wrench_sample_time {wrench_period} s must be a "
                                 f"whole number of its sample time {controller.sample_time} s")
        per_wrench = int(round(ratio)) * per_sample
    wanted_wrench = getattr(controller, "next_wrench_instant", None) if per_wrench is not None else None

    def next_wrench_index(t):
        """The grid index of the next wrench call after ``t`` (the controller's choice, or the next multiple)."""
        if wanted_wrench is None:
            return (round((t - start_time) / h) // per_wrench + 1) * per_wrench
        index = int(round((float(wanted_wrench(t)) - start_time) / h))
        if index % per_wrench or index * h <= t - start_time - 1e-9 * h:
            raise ParameterError(f"hybrid simulation: the controller's next wrench instant {wanted_wrench(t)!r} s after "
                                 f"{t!r} s is not a later multiple of its wrench_sample_time {wrench_period} s")
        return index

    def mode_for(p, double):
        key = (p.support.stance_frame, double)
        if key not in modes:
            modes[key] = _Mode(p, double, canonical, corners, compiled, actuator_effects, winding_law)
            m = modes[key]
            if drive_law is not None:
                m.drive_law = np.ascontiguousarray(drive_law[:, m.slots])
            if servo is not None:
                m.servo_constants = servo_constants(servo, m.slots, m._columns)
                m.servo = servo_functions(p, double, corners, servo.A.shape[0], len(servo.rows),
                                          effects=actuator_effects, windings=windings, structure=m.servo_constants)
        return modes[key]

    def guard_of(m):
        if m.fast is None:
            return touchdown_guard(m.params, corners)
        return lambda xs: m.fast.guard(xs[:4 * n])

    mode = mode_for(params, initial_double)
    world = (np.eye(3), np.zeros(3)) if world_from_stance is None else (np.asarray(world_from_stance[0], float),
                                                                          np.asarray(world_from_stance[1], float))
    pending = sorted(lift_offs, key=lambda e: e.time)
    pending = [e for e in pending if e.time > start_time]
    pin = mode.engine.pin
    data = mode.engine.model.createData()
    frames = {f: mode.engine.frame_id(f) for f in ("pelvis", params.support.right_sole, params.support.left_sole)}
    rows: dict[str, RecordedRows] = {k: RecordedRows() for k in ("time", "phase", "x", "tau_s", "u", "pelvis",
                                                                 "right_sole", "left_sole", "rf", "rm", "lf", "lm")}
    phases: list[list] = [[mode.label if not mode.double else "double", mode.stance, start_time]]
    touchdowns, exchanges = [], []
    fall = None
    inadmissible_since = None
    guard = None if mode.double else guard_of(mode)
    armed = guard is not None and guard(x) > s.arm_height
    closing_target = None
    if mode.double:
        q0 = welded_configuration(mode.engine, x[:n], mode.stance)
        closing_target = mode.engine.frame_placement(q0, mode.other)
        x, _ = _onto_closure(mode, x, closing_target)

    def controller_commands(t, m, xs):
        """The controller's commands in run order at (t, xs) of mode m (held, or the callback's on [θ, θm, θ', θm'])."""
        return held if sampled else np.asarray(controller(t, m.to_canonical(xs[:4 * n])), dtype=float)

    def commands_at(t, m, xs):
        """The commands in run order the drives see at (t, xs) of mode m."""
        u = controller_commands(t, m, xs)
        if drive_effects is None:
            return u
        if windings:
            seen = np.empty(n)
            seen[m.slots] = winding_commands(u[m.slots], xs[3 * n:4 * n], xs[4 * n:], m.winding_law)[0]
            return seen
        rates = np.empty(n)
        rates[m.slots] = xs[3 * n:]
        return np.asarray(drive_effects(u, rates), dtype=float)

    def rate_of(m):
        if windings:
            def rate(t, xs):
                u = controller_commands(t, m, xs)[m.slots]
                seen, current_rate = winding_commands(u, xs[3 * n:4 * n], xs[4 * n:], m.winding_law)
                return np.concatenate([m.rate(xs[:4 * n], seen), current_rate])
            return rate

        def rate(t, xs):
            return m.rate(xs, commands_at(t, m, xs)[m.slots])
        return rate

    def with_currents(m, xs):
        """The state with the winding currents projected onto ±i_pk (after a step or an interpolation)."""
        if windings:
            xs[4 * n:] = limited_currents(xs[4 * n:], m.winding_law)
        return xs

    def record(t, xs, f, sample=None, command=None):
        """One sample: state, commands, world positions, the holding soles' wrenches [N; N m] by frame.

        ``sample`` and ``command`` (the run's joint order) come from a compiled step; else they
        are computed here (the compiled mode's sample function, or Pinocchio)."""
        m = mode
        xc = m.to_canonical(xs)
        holding = (m.stance, m.other) if m.double else (m.stance,)
        if command is None:
            command = held.copy() if sampled else np.asarray(controller(t, xc[:4 * n]), dtype=float)
        if m.fast is not None:
            if sample is None:
                seen = command if drive_effects is None else commands_at(t, m, xs)
                sample = m.fast.sample(xs[:4 * n], seen[m.slots])
            at = m.fast.layout
            places = {"pelvis": sample[at["pelvis"]], m.stance: sample[at["stance_sole"]],
                      m.other: sample[at["other_sole"]]}
            positions = [places[f] for f in ("pelvis", params.support.right_sole, params.support.left_sole)]
            spring = sample[at["spring"]]
            wrenches = {m.stance: sample[at["stance_wrench"]]}
            if m.double:
                wrenches[m.other] = sample[at["other_wrench"]]
        else:
            th, thd = xs[:n], xs[2 * n:3 * n]
            q = welded_configuration(m.engine, th, m.stance)
            pin.framesForwardKinematics(m.engine.model, data, q)
            positions = [np.array(data.oMf[frames[f]].translation)
                         for f in ("pelvis", params.support.right_sole, params.support.left_sole)]
            spring = m.dyn.spring_torques(xs[:n], xs[n:2 * n], thd, xs[3 * n:4 * n])
            tau = m.dyn.transmission.T @ spring - np.array([a.joint_damping for a in m.params.actuators]) * thd
            v, a = full_acceleration(m.engine, q, thd, f[2 * n:3 * n], m.stance)
            wrenches = {frame: np.concatenate([w.force, w.moment])
                        for frame, w in zip(holding, sole_wrenches(m.engine, q, v, a, tau, holding))}
        placed = np.array(positions) @ world[0].T + world[1]
        for key, position in zip(("pelvis", "right_sole", "left_sole"), placed):
            rows[key].append(position)
        tau_s = np.empty(n)
        tau_s[m.slots] = spring
        for side, frame in (("r", params.support.right_sole), ("l", params.support.left_sole)):
            w = wrenches.get(frame)
            rows[side + "f"].append(_NAN3 if w is None else w[:3])
            rows[side + "m"].append(_NAN3 if w is None else w[3:])
        rows["time"].append(t)
        rows["phase"].append(m.label)
        rows["x"].append(xc)
        rows["tau_s"].append(tau_s)
        rows["u"].append(command)
        return wrenches

    def advance(t, xs, f, t_next, rate):
        """One RK4 step from t to t_next: (x1, f1, sample, command) — the last two None on the Python path."""
        m = mode
        h = t_next - t
        laws = None if segments is None else [_law_at(segments, tau) for tau in (t + h / 2, t + h, t_next)]
        if windings:  # RK4 on the mechanics, the currents exponentially (hybrid.exponential_rk4)
            def forcing(time):
                return lambda y: winding_forcing(controller_commands(time, m, y)[m.slots], y[3 * n:], m.winding_law)
            x1 = with_currents(m, exponential_rk4(xs, f, h, lambda y: rate(t + h / 2, y), lambda y: rate(t + h, y),
                                          m.decay, 4 * n, forcing(t + h / 2), forcing(t + h)))
            return x1, rate(t_next, x1), None, None
        if laws is None or None in laws:
            x1 = _rk4(rate, t, xs, h, f)
            return x1, rate(t_next, x1), None, None
        x1, f1, u1, sample = m.fast.step(xs, f, tuple(m.law(law) for law in laws), h)
        command = np.empty(n)
        command[m.slots] = u1
        return x1, f1, sample, command

    def chunk(t, x, f, k):
        """As many grid steps as can run in one compiled call: (steps taken, x, f, armed); 0 when none.

        The chunk ends before the first step that needs the loop below: a step past the end, the
        controller's segment or a planned lift-off, or one whose sample shows a possible touchdown,
        a low pelvis, a stance wrench the screen does not clear or a lifting sole pulling."""
        nonlocal held, last_sample
        m = mode
        if servo is not None:
            # the servo's updates are in the chunk; its signals are known up to the next wrench instant
            until = math.inf if per_wrench is None else start_time + due_wrench * h + h / 2
        elif drive_law is not None:
            # the held command: up to the step that ends on the next sample instant
            until = start_time + (last_sample + per_sample) * h + h / 2
        else:
            # the law from the first instant it is evaluated at (the first step's mid-point) on, and
            # the segments after it with the same gain
            first = segments(t + (start_time + (k + 1) * h - t) / 2)
            if first is None:
                return 0, x, f, armed
            until, seg_start, seg_end, a_lo, a_hi, gain = first
            pieces, switches = [(seg_start, seg_end, a_lo, a_hi)], []
            while len(pieces) < PIECES and math.isfinite(until):
                nxt = segments(until)
                if nxt is None or nxt[5] is not gain:
                    break
                switches.append(until)
                until = nxt[0]
                pieces.append(nxt[1:5])
            switches += [math.inf] * (PIECES - len(pieces))
            pieces += [pieces[-1]] * (PIECES - len(pieces))
            pieces = [(p0, p1, np.asarray(lo, dtype=float)[m.slots], np.asarray(hi, dtype=float)[m.slots])
                      for p0, p1, lo, hi in pieces]
        lift_at = pending[0].time if (m.double and pending) else math.inf
        steps, t_j = 0, t
        while steps < _MAX_CHUNK:
            t_next = start_time + (k + 1 + steps) * h
            if t_next > end_time or t_next + 1e-12 >= lift_at or not (max(t_j + (t_next - t_j), t_next) < until):
                break
            steps, t_j = steps + 1, t_next
        if steps == 0:
            return 0, x, f, armed
        if servo is not None:
            index = k + 1 + np.arange(steps)
            flags = (index % per_sample == 0) & (index != last_sample)
            noise, refs, ff = controller.servo_signals(start_time + index[flags] * h)
            step_noise, step_refs, step_ff = np.zeros((steps, noise.shape[1])), np.zeros((steps, refs.shape[1])), \
                np.zeros((steps, n))
            step_noise[flags], step_refs[flags], step_ff[flags] = noise, refs, ff[:, m.slots]
            z, pend = controller.servo_state()
            xs, fs, us, samples, zs, ps = m.servo.chunk(x, t, k, start_time, h, held[m.slots], m.drive_law,
                                                        (z, pend[m.slots]), m.servo_constants, flags.astype(float),
                                                        step_noise, step_refs, step_ff)
        elif drive_law is not None:
            command = held[m.slots]
            xs, fs, samples = m.fast.held_chunk(x, t, k, start_time, h, command, m.drive_law, steps)
            us = np.broadcast_to(command, (steps, n))
        else:
            gain_m = m.law((a_lo, gain))[1]
            xs, fs, us, samples = m.fast.chunk(x, f, t, k, start_time, h, (switches, pieces, gain_m), steps)
        at = m.fast.layout
        pelvis = samples[:, at["pelvis"]] @ world[0].T + world[1]
        bad = pelvis[:, 2] < s.min_pelvis_height
        stance_w, other_w = samples[:, at["stance_wrench"]], samples[:, at["other_wrench"]]
        if not m.double:
            g = samples[:, at["guard"]][:, 0]
            armed_before = armed | np.concatenate([[False], np.cumsum(g[:-1] > s.arm_height) > 0])
            bad |= (armed_before & (g <= 0.0)) | ~screen(stance_w[:, :3], stance_w[:, 3:])
        elif pending:
            lifting = params.support.right_sole if pending[0].side == "right" else params.support.left_sole
            pull = (stance_w if lifting == m.stance else other_w)[:, 2] < 0
            times = start_time + (k + 1 + np.arange(steps)) * h
            bad |= pull & (times >= pending[0].time - s.early_lift_off)
        taken = int(np.argmax(bad)) if bad.any() else steps
        if taken == 0:
            return 0, x, f, armed
        now_armed = armed or (not m.double and bool(np.any(g[:taken] > s.arm_height)))
        if servo is not None:  # the servo continues from the last step kept
            held = np.empty(n)
            held[m.slots] = us[taken - 1]
            pend = np.empty(n)
            pend[m.slots] = ps[taken - 1]
            controller.set_servo_state(zs[taken - 1], pend)
            if flags[:taken].any():
                last_sample = int(index[:taken][flags[:taken]][-1])
        rows["time"].extend(start_time + (k + 1 + j) * h for j in range(taken))
        rows["phase"].extend([m.label] * taken)
        xc = np.empty((taken, nx))
        xc[:, m._columns] = xs[:taken]
        rows["x"].extend(xc)
        tau_s = np.empty((taken, n))
        tau_s[:, m.slots] = samples[:taken, at["spring"]]
        rows["tau_s"].extend(tau_s)
        uc = np.empty((taken, n))
        uc[:, m.slots] = us[:taken]
        rows["u"].extend(uc)
        places = {m.stance: samples[:taken, at["stance_sole"]], m.other: samples[:taken, at["other_sole"]]}
        rows["pelvis"].extend(pelvis[:taken])
        for key, frame in (("right_sole", params.support.right_sole), ("left_sole", params.support.left_sole)):
            rows[key].extend(places[frame] @ world[0].T + world[1])
        wrenches = {m.stance: stance_w[:taken]}
        if m.double:
            wrenches[m.other] = other_w[:taken]
        for side, frame in (("r", params.support.right_sole), ("l", params.support.left_sole)):
            w = wrenches.get(frame)
            rows[side + "f"].extend([_NAN3] * taken if w is None else w[:, :3])
            rows[side + "m"].extend([_NAN3] * taken if w is None else w[:, 3:])
        return taken, xs[taken - 1], fs[taken - 1], now_armed

    if sampled:
        held = np.array(controller.update(start_time, mode.to_canonical(x[:4 * n])), dtype=float)
    if windings and len(x) == 4 * n:  # the windings start at the quasi-static current of the first command
        x = np.concatenate([x, quasi_static_currents(controller_commands(start_time, mode, x)[mode.slots],
                                                     x[3 * n:4 * n], mode.winding_law)])
    last_sample = 0
    due_wrench = 0
    rate = rate_of(mode)
    f = rate(start_time, x)
    t = start_time
    k = 0
    record(t, x, f)
    while t < end_time - 1e-12 and fall is None:
        if sampled:
            # a sample instant reached (and every event at it applied): update, hold from here
            index = round((t - start_time) / h)
            if index != last_sample and index % per_sample == 0 and abs(t - (start_time + index * h)) <= 1e-9 * h:
                held = np.array(controller.update(t, mode.to_canonical(x[:4 * n])), dtype=float)
                last_sample = index
                f = rate(t, x) if drive_law is None else None  # a held chunk computes its own first rate
                if rows["time"][-1] == t:
                    rows["u"][-1] = held.copy()  # the sample at t_k shows the command held from t_k
        if per_wrench is not None:
            index = round((t - start_time) / h)
            if index == due_wrench and abs(t - (start_time + index * h)) <= 1e-9 * h:
                # the wrenches recorded at t (the last sample: after any event at t)
                controller.observe_wrenches(t, mode.double, np.concatenate([rows["rf"][-1], rows["rm"][-1]]),
                                            np.concatenate([rows["lf"][-1], rows["lm"][-1]]))
                due_wrench = next_wrench_index(t)
        grid = start_time + (k + 1) * h
        while grid <= t + 1e-12:
            k += 1
            grid = start_time + (k + 1) * h
        if (segments is not None or drive_law is not None) and inadmissible_since is None:
            taken, x_c, f_c, armed = chunk(t, x, f, k)
            if taken:
                t, x, f = rows["time"][-1], x_c, f_c
                k += taken
                continue
        if f is None:
            f = rate(t, x)
        t_next = min(grid, end_time)
        lift = pending[0] if pending and mode.double and pending[0].time <= t_next + 1e-12 else None
        if lift is not None:
            t_next = max(lift.time, t)
        if t_next > t:
            x1, f1, sample, command = advance(t, x, f, t_next, rate)
            # a compiled step's sample holds the guard at x1: no crossing unless it is at or below 0
            possible = sample is None or sample[mode.fast.layout["guard"]][0] <= 0.0
            if not mode.double and guard is not None and armed and possible:
                cross = locate_crossing(guard, CubicHermite(t0=t, t1=t_next, x0=x, x1=x1, f0=f, f1=f1), t, t_next)
                if cross is not None:
                    step_start = t
                    t, x = cross.time, with_currents(mode, np.array(cross.state))
                    f = rate(t, x)
                    record(t, x, f)
                    landed = mode.other
                    x_after, impact = touchdown_state(mode.params, x[:4 * n])
                    x_after = np.concatenate([x_after, x[4 * n:]])  # the impact keeps the currents
                    q = welded_configuration(mode.engine, x[:n], mode.stance)
                    rot, pos = mode.engine.frame_placement(q, landed)
                    tilt = float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))
                    touchdowns.append(dict(time=t, sole=landed, step_start=step_start,
                                           state_before=mode.to_canonical(x), state_after=mode.to_canonical(x_after),
                                           impact=impact, tilt=tilt))
                    notify = getattr(controller, "observe_touchdown", None)  # the landed sole's contact switch
                    if notify is not None:
                        notify(t, landed)
                        if wanted_wrench is not None:  # the controller may want its wrenches sooner now
                            due_wrench = min(due_wrench, next_wrench_index(t))
                    phases[-1].append(t)
                    mode = mode_for(mode.params, True)
                    phases.append(["double", mode.stance, t])
                    closing_target = (rot, pos)
                    rate = rate_of(mode)
                    x = x_after
                    f = rate(t, x)
                    record(t, x, f)
                    if tilt > s.max_sole_tilt:
                        fall = FallReport(time=t, body=landed, quantity="tilt", value=tilt, limit=s.max_sole_tilt,
                                          cause=f"{landed} landed {tilt:.3g} rad ({math.degrees(tilt):.1f} deg) from "
                                                f"level, past the limit {s.max_sole_tilt:.3g} rad")
                    continue
            t, x, f = t_next, x1, f1
            wrenches = record(t, x, f, sample, command)
        else:
            wrenches = {}
        pelvis_z = rows["pelvis"][-1][2]
        if pelvis_z < s.min_pelvis_height:
            fall = FallReport(time=t, body="pelvis", quantity="height", value=float(pelvis_z),
                              limit=s.min_pelvis_height, cause=f"pelvis at {pelvis_z:.4g} m, below the limit "
                                                               f"{s.min_pelvis_height:.4g} m")
            break
        if not mode.double:
            if not armed and guard(x) > s.arm_height:
                armed = True
            verdict = _admissibility(wrenches[mode.stance], screen, s.sole, s.mu) if mode.stance in wrenches else None
            if verdict is not None and not verdict.admissible:
                inadmissible_since = t if inadmissible_since is None else inadmissible_since
                if t - inadmissible_since >= s.max_inadmissible_time:
                    fall = FallReport(time=t, body=mode.stance, quantity="contact", value=t - inadmissible_since,
                                      limit=s.max_inadmissible_time,
                                      cause=f"the stance sole {mode.stance} could not hold for "
                                            f"{t - inadmissible_since:.3g} s: "
                                            + "; ".join(v.detail for v in verdict.violations))
            else:
                inadmissible_since = None
            continue
        # double support: lift-off at the plan, or early on tension of the sole that lifts next
        if not pending:
            continue
        lifting = params.support.right_sole if pending[0].side == "right" else params.support.left_sole
        early = lifting in wrenches and wrenches[lifting][2] < 0 and t >= pending[0].time - s.early_lift_off
        if not (lift is not None and t >= lift.time - 1e-12) and not early:
            continue
        pending.pop(0)
        phases[-1].append(t)
        if lifting == mode.other:
            mode = mode_for(mode.params, False)
        else:
            single = mode.params
            x, residual = _onto_closure(mode, x, closing_target)
            ex = exchange_support(single, x[:4 * n], speed_tol=1e-6)
            new_world = _compose(world, ex.world_from_new)
            # the currents move with their motors
            swapped = np.concatenate([ex.state, ex.permutation @ x[4 * n:]]) if windings else np.array(ex.state)
            exchanges.append(dict(time=t, params_before=single, params_after=ex.params, state_before=x,
                                  state_after=swapped, world_before=world, world_after=new_world,
                                  closure_residual=residual))
            world = new_world
            mode = mode_for(ex.params, False)
            x = swapped
        phases.append([mode.label, mode.stance, t])
        guard = guard_of(mode)
        armed = guard(x) > s.arm_height
        inadmissible_since = None
        rate = rate_of(mode)
        f = rate(t, x)
        record(t, x, f)
    phases[-1].append(t)
    return _result(canonical, rows, phases, touchdowns, exchanges, fall, params, s, window, sides, screen)


def _result(canonical, rows, phases, touchdowns, exchanges, fall, params, s, window, sides, screen) -> HybridRun:
    n = len(canonical)
    time = rows["time"].array()
    xs = rows["x"].array()
    tau_s = rows["tau_s"].array()
    gearbox = np.array([a.drive.gearbox.peak_torque if a.drive.gearbox is not None else np.inf
                        for a in params.actuators])
    records = []
    for td in touchdowns:
        inside = np.flatnonzero((time >= td["time"]) & (time <= td["time"] + window))
        inside = inside[1:] if len(inside) > 1 else inside  # the pre-impact sample shares the instant
        at = inside[np.argmax(np.abs(tau_s[inside]), axis=0)]
        records.append(TouchdownRecord(peak_spring_torque=tau_s[at, np.arange(n)], peak_time=time[at] - td["time"],
                                       gearbox_peak_torque=gearbox, **td))
    force = {"right": rows["rf"].array(), "left": rows["lf"].array()}
    moment = {"right": rows["rm"].array(), "left": rows["lm"].array()}
    events = []
    for frame, side in sides.items():
        sole = replace(s.sole, name=frame)      # the events' messages name the foot's sole
        holds = np.isfinite(force[side][:, 2])
        i = 0
        while i < len(time):
            if not holds[i]:
                i += 1
                continue
            j = i
            while j + 1 < len(time) and holds[j + 1]:
                j += 1
            idx = np.arange(i, j + 1)
            keep = np.append(np.diff(time[idx]) > 0, True)  # an instant recorded twice: keep the later sample
            idx = idx[keep]
            # a stretch's events start at samples with a violation, their times from the sample before:
            # judge the runs of samples the screen does not clear, each with the sample before it
            unclear = ~screen(force[side][idx], moment[side][idx])
            for run in np.split(np.flatnonzero(unclear), np.flatnonzero(np.diff(np.flatnonzero(unclear)) > 1) + 1):
                if len(run):
                    window = idx[max(run[0] - 1, 0):run[-1] + 1]
                    window = window[screen.keep(force[side][window], moment[side][window])]
                    events.extend(welded_contact_events(time[window], force[side][window], moment[side][window],
                                                        sole, s.mu, body=frame))
            i = j + 1
    events.sort(key=lambda e: e.time)
    return HybridRun(joint_names=canonical, time=time, phase=rows["phase"].array(), theta=xs[:, :n],
                     theta_m=xs[:, n:2 * n], theta_dot=xs[:, 2 * n:3 * n], theta_m_dot=xs[:, 3 * n:4 * n],
                     currents=xs[:, 4 * n:] if xs.shape[1] == 5 * n else None,
                     spring_torques=tau_s, commands=rows["u"].array(), pelvis=rows["pelvis"].array(),
                     right_sole=rows["right_sole"].array(), left_sole=rows["left_sole"].array(),
                     right_force=force["right"], right_moment=moment["right"], left_force=force["left"],
                     left_moment=moment["left"], phases=tuple(PhaseRecord(*p) for p in phases),
                     touchdowns=tuple(records), exchanges=tuple(ExchangeRecord(**e) for e in exchanges),
                     events=tuple(events), fall=fall, step=s.step)
