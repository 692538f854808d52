"""The nonlinear plant of a :class:`~compliantctl.plants.model.CompliantModel`.

The linear model ``J q'' + B q' + K q = G u + G_d d`` is kept for everything it describes
exactly (inertias, grounded and spring damping, linear springs) and the effects it drops are
added, each switchable (:class:`~compliantctl.verify.scenarios.scenario.NonlinearOptions`) and
parameterised from the catalog parts of ``model.drives[i]``:

.. math::

    J \\ddot q = -K_r q - B_r \\dot q - \\sum_s c_s \\tau_s(c_s^T q, c_s^T \\dot q)
                 + E(\\tau_m - \\tau_f - \\tau_c) + G_d d

with K_r, B_r the linear springs and dampers, E the drive selector and, per drive
(joint side, ratio N):

- **spring** s (deflection δ = c·q about the operating deflection x₀, total x = x₀ + δ):
  ``τ_s = T(z(x)) − T(z(x₀)) + b_s z'(x) δ'`` with T the harmonic-drive torque–deflection
  curve (odd, piecewise linear, Table 2.3) or the tangent k·z, and z the backlash dead zone.
  x₀ solves T(z(x₀)) = T₀, the operating torque, so small motion about it sees exactly the
  tangent stiffness of the linear model. A gearbox in series with a cable (the waist's
  reduced springs) gets the series curve: segment stiffnesses K_i k_c/(K_i + k_c).
- **backlash**: ``z(x) = ½[(x−h) + √((x−h)²+ε²)] + ½[(x+h) − √((x+h)²+ε²)]``, h half the
  catalog backlash, ε = ``backlash_smoothing``·h: a C∞ dead zone whose slope never exceeds
  1, so contact adds no stiffness beyond the spring's own and a fixed-step integrator sees
  no impact chattering (the gap is crossed smoothly, not by an event).
- **friction** F_c = |N|(static friction of the motor + no-load starting torque of the
  gearbox) on the motor coordinate, or |N| static friction + the gearbox's no-load
  backdriving torque (output side) when the drive says ``gearbox_friction =
  "backdriving_torque"`` (:func:`friction_torque`), two models (``friction_model``):

  * ``stick_slip`` (default): the set-valued Coulomb law τ_f ∈ F_c Sign(q'_m). While the
    motor slides, −F_c sign(v₀) (v₀ the velocity at the start of the step) is a constant
    force inside the smooth RK4 part. When the motor starts the step at rest, the step is
    corrected implicitly (Moreau's time stepping): the backward-Euler friction impulse
    v⁺ = v_free − Δv with Δv = clip(v_free, ±h F_c/J_m), the position moving by the matching
    −h Δv/2; a motor at rest at both ends of a step keeps its position. When its velocity
    would reverse, the stop is located in the step (velocity linear over the step, zero at
    θ = v₀/(v₀ − v₁)) and the rest of the step starts from rest with the impulse over (1 − θ)h. It sticks exactly
    (a held load below F_c does not creep), it is unconditionally stable (the impulse only
    removes kinetic energy, never reverses the velocity), it has no regularisation
    parameter and gives no chattering; its error is first order in h at breakaway and stops
    only (``friction_velocity`` bounds the step for a finer timing).
  * ``tanh``: ``τ_f = F_c tanh(q'_m/v_s)`` inside the smooth remainder (4th order). Its
    largest slope F_c/v_s acts as a damper on J_m; v_s is chosen so that
    h F_c/(J_m v_s) ≤ 1/2, inside RK4's stability region. It creeps at v_s·atanh(τ/F_c)
    under a load τ < F_c.
- **cogging** ``τ_c = N (T_pp/2) sin(p N q_m)``: T_pp the catalog peak-to-peak, p the cogging
  periods per motor revolution; the motor shaft turns N q_m, the torque reflects with N.
  At speed the cogging frequency p N q'_m exceeds what a step h resolves, and sampling the
  sine at the RK4 stages would alias it into a spurious slow torque. With
  ``cogging_average`` (default) the integrator sees the mean of the torque over its step
  along the current motion, ``sin(p N q_m) sinc(p N q'_m h/2)``: exact at rest and at low
  speed (the detents), smoothly vanishing where the cogging averages out anyway.
- **holding effort**: the plant starts at its trim: the drives hold the springs' operating
  torques with the currents i₀ = τ_m0/(N K_t) (voltages V₀ = R i₀, no back-EMF at rest) and
  the controller's commands are deviations added to them: V = V₀ + ΔV (τ = τ_m0 + Δτ). The
  currents, voltages and limits below are the totals; the signals ``i_<drive>``,
  ``V_motor_<drive>`` are the deviations (as the linear model's), ``i_<drive>_total``,
  ``V_motor_<drive>_total`` the totals, and the winding-current state is the deviation.
- **electrical**: ``voltage``: i = (sat(V) − N K_b q'_m)/R; ``voltage_inductance`` (or the
  ``inductance`` option on a voltage plant): states i with L i' = sat(V) − R i − N K_b q'_m;
  ``torque``: i = τ_cmd/(N K_t). The amplifier's current limit clips the current that makes
  torque at the peak current; with inductance the current state is projected back onto
  [−i_peak, i_peak] after every integration step (the amplifier's current regulator holds
  the current at the limit; projection adds no stiffness, unlike a penalty term). τ_m = N K_t i.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, is_dataclass, replace
from typing import Any

import numpy as np

from ..._readonly import field_names
from ...errors import ParameterError
from ...parts.drive import Drive, friction_torque
from ...parts.backlash import dead_zone, dead_zone_and_slope, dead_zone_slope, gap_curve_torque
from ...parts.stiffness import StiffnessCurve
from ...plants.model import CompliantModel, Spring
from ...plants.trim import holding_currents
from ..scenarios.scenario import NonlinearOptions

__all__ = ["SpringLaw", "DriveLaw", "NonlinearPlant", "nonlinear_plant", "dead_zone", "dead_zone_slope",
           "gap_curve_torque", "BACKLASH_RATE_WEIGHT"]

#: Share of a backlash spring's mode in the step bound (see :meth:`NonlinearPlant.remainder_rate`).
BACKLASH_RATE_WEIGHT = 0.2


@dataclass(frozen=True, kw_only=True)
class SpringLaw:
    """One nonlinear compliant element (a spring the linear part does not carry).

    Attributes
    ----------
    name : str
        The model's spring name.
    coefficients : ndarray, shape (n,)
        δ = c·q.
    stiffness, damping : float
        Tangent stiffness k [N m/rad] of the linear model and parallel damping b [N m s/rad].
    curve : StiffnessCurve or None
        The torque–deflection curve (None: the tangent line k z).
    half_gap, corner : float
        Backlash half width h and corner radius ε [rad] (0: no backlash).
    operating_torque, operating_deflection : float
        T₀ [N m] and x₀ [rad] with T(z(x₀)) = T₀.
    """

    name: str
    coefficients: np.ndarray
    stiffness: float
    damping: float
    curve: StiffnessCurve | None = None
    half_gap: float = 0.0
    corner: float = 0.0
    operating_torque: float = 0.0
    operating_deflection: float = 0.0
    output_name: str = ""

    @property
    def segment_stiffnesses(self) -> tuple[float, ...]:
        """Curve segments K₁..K_m [N m/rad] (``(k,)``: the tangent line)."""
        return self.curve.stiffnesses if self.curve is not None else (self.stiffness,)

    @property
    def break_deflections(self) -> tuple[float, ...]:
        """Deflections φ₁..φ_(m−1) [rad] where the segments meet."""
        return tuple(float(p) for p in self.curve.break_deflections) if self.curve is not None else ()

    @property
    def gap(self) -> tuple[float, float] | None:
        """(h, ε) of the backlash, None without."""
        return (self.half_gap, self.corner) if self.half_gap > 0 else None

    def segment(self, torque: float) -> int:
        """Index of the curve segment carrying the torque (0 for the tangent line).

        Parameters
        ----------
        torque : float
            Transmitted torque T [N m].

        Returns
        -------
        int
            0-based index into :attr:`segment_stiffnesses`
            (:meth:`~compliantctl.parts.stiffness.StiffnessCurve.segment`).
        """
        return self.curve.segment(torque) if self.curve is not None else 0

    def total_torque(self, x: Any, ops: Any = np) -> Any:
        """T(z(x)) [N m] for the total deflection x [rad] (numpy or casadi ``ops``).

        Parameters
        ----------
        x : float, ndarray or casadi expression
            Total deflection x = x₀ + δ [rad].
        ops : module
            ``numpy`` or ``casadi`` (the functions the expression is built with).

        Returns
        -------
        float, ndarray or casadi expression
            Total spring torque T(z(x)) [N m], the operating torque included.
        """
        return gap_curve_torque(x, self.segment_stiffnesses, self.break_deflections, self.gap, ops)[0]

    def contact(self, x: Any, ops: Any = np) -> Any:
        """Fraction in contact z'(x) (1 without backlash).

        Parameters
        ----------
        x : float, ndarray or casadi expression
            Total deflection x [rad].
        ops : module
            ``numpy`` or ``casadi`` (the functions the expression is built with).

        Returns
        -------
        float, ndarray or casadi expression
            z'(x) [-] in [0, 1]; the float 1.0 without backlash.
        """
        return dead_zone_slope(x, self.half_gap, self.corner, ops.sqrt) if self.half_gap > 0 else 1.0

    def torque(self, deflection: Any, rate: Any, ops: Any = np) -> Any:
        """Transmitted torque about the operating point τ_s(δ, δ') [N m].

        τ_s = T(z(x₀ + δ)) − T₀ + b z'(x₀ + δ) δ'.

        Parameters
        ----------
        deflection : float, ndarray or casadi expression
            Deflection δ = c·q about the operating deflection x₀ [rad].
        rate : float, ndarray or casadi expression
            Deflection rate δ' [rad/s].
        ops : module
            ``numpy`` or ``casadi`` (the functions the expression is built with).

        Returns
        -------
        float, ndarray or casadi expression
            τ_s [N m] (0 at δ = δ' = 0).
        """
        x = self.operating_deflection + deflection
        return self.total_torque(x, ops) - self.operating_torque + self.damping * self.contact(x, ops) * rate


@dataclass(frozen=True, kw_only=True)
class DriveLaw:
    """Joint-side nonlinear data of one drive (inf/0 where an effect is off or has no data).

    ``holding_current`` is i₀ [A], the winding current that holds the springs' operating
    torques at rest (:func:`compliantctl.plants.trim.holding_currents`): the plant's currents,
    voltages and limits are totals i₀ + Δi, V₀ + ΔV with V₀ = R_m i₀.
    """

    name: str
    coordinate: int
    ratio: float
    torque_constant: float
    back_emf_constant: float
    resistance: float
    inductance: float
    supply_voltage: float
    peak_current: float
    coulomb_torque: float
    friction_velocity: float
    cogging_amplitude: float
    cogging_wavenumber: float
    holding_current: float = 0.0


@dataclass(frozen=True, kw_only=True)
class NonlinearPlant:
    """The nonlinear plant built from a model and its options (see the module docstring).

    Attributes
    ----------
    model : CompliantModel
        The linear model it extends.
    options : NonlinearOptions
        The effects that are on.
    electrical : {"torque", "voltage", "voltage_inductance"}
        The electrical model simulated (``voltage`` becomes ``voltage_inductance`` with the
        ``inductance`` option).
    state_names : tuple of str
        ``model.state_names`` plus the winding currents the inductance option adds.
    inertia_inv, stiffness_rest, damping_rest : ndarray, shape (n, n)
        J⁻¹ and the linear K_r, B_r (model K, B without the nonlinear springs).
    springs : tuple of SpringLaw
        The nonlinear springs.
    drives : tuple of DriveLaw
        Per drive: electrical data, limits, friction, cogging.
    step : float
        Integration step h [s] the plant was regularised for (friction velocity, current limiter).
    """

    model: CompliantModel
    options: NonlinearOptions
    electrical: str
    state_names: tuple[str, ...]
    inertia_inv: np.ndarray
    stiffness_rest: np.ndarray
    damping_rest: np.ndarray
    springs: tuple[SpringLaw, ...]
    drives: tuple[DriveLaw, ...]
    step: float

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the model's generalised coordinates q (``model.coordinates``)."""
        return self.model.coordinates

    @property
    def command_names(self) -> tuple[str, ...]:
        """Names of the commands u (``model.command_names``)."""
        return self.model.command_names

    @property
    def disturbance_names(self) -> tuple[str, ...]:
        """Names of the disturbance inputs d (``model.disturbance_names``)."""
        return self.model.disturbance_names

    @property
    def has_currents(self) -> bool:
        """True when the winding currents are states (``electrical == "voltage_inductance"``)."""
        return self.electrical == "voltage_inductance"

    def operating_torques(self) -> dict[str, float]:
        """Spring name → operating torque T₀ [N m] of the nonlinear springs.

        Returns
        -------
        dict of str to float
            T₀ [N m] of each spring of :attr:`springs`.
        """
        return {s.name: s.operating_torque for s in self.springs}

    def at_step(self, step: float) -> "NonlinearPlant":
        """This plant regularised for another integration step h (what :func:`nonlinear_plant` gives for it).

        Only the automatic tanh friction velocity (h F_c/(J_m v_s) = 1/2) depends on h; the
        springs, the currents that hold them and J⁻¹ are kept, not computed again (a run chooses
        its step on the plant at h = T_s, then runs at h = T_s/m).

        Parameters
        ----------
        step : float
            Integration step h [s], > 0.

        Returns
        -------
        NonlinearPlant
            Equal, field by field, to ``nonlinear_plant(self.model, self.options, step=step)``.

        Raises
        ------
        ParameterError
            For a step that is not > 0.
        """
        if not step > 0:
            raise ParameterError(f"nonlinear plant: integration step must be > 0 s, got {step!r}")
        if float(step) == self.step:
            return self
        jdiag = np.diag(self.model.inertia)
        velocities = [_friction_velocity(self.options, d.coulomb_torque, jdiag[d.coordinate], step)
                      for d in self.drives]
        # a drive law is copied only where its friction velocity changes (the tanh model's automatic one)
        drives = tuple(d if v == d.friction_velocity else replace(d, friction_velocity=v)
                       for d, v in zip(self.drives, velocities))
        return replace(self, drives=drives, step=float(step))

    def linear_part(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the tangent linear plant with this plant's states, inputs ``[u; d]``.

        The engine integrates ``ẋ = A x + B [u; d]`` exactly (matrix exponentials) and only
        the remainder f(x, u, d) − A x − B [u; d] by RK4; with every effect off the remainder
        is zero. With the model's own electrical model this is ``model.abcd_states()``; with
        the inductance option the winding currents i are appended as states
        (L i' = V − R i − K_b q'_m, τ_m = K_t i, reflected to the joint).

        Returns
        -------
        a : ndarray, shape (nx, nx)
            State matrix A (SI, states :attr:`state_names`).
        b : ndarray, shape (nx, nu + nd)
            Input matrix B over the commands and then the disturbances (SI).
        """
        model = self.model
        if self.electrical == model.electrical:
            return model.abcd_states()
        n, nd = model.n_coordinates, len(model.drives)
        nc, nw = len(model.command_names), len(model.disturbance_names)
        e = np.zeros((n, nd))
        for j, c in enumerate(model.drive_coordinates):
            e[c, j] = 1.0
        jinv = self.inertia_inv
        inv_l = np.diag([1.0 / d.inductance for d in self.drives])
        # the blocks [[0, I, 0], [-J⁻¹K, -J⁻¹B, J⁻¹E K_t], [0, -L⁻¹K_b Eᵀ, -L⁻¹R]] put in place (np.block's checks
        # cost a sweep run more than the products)
        a = np.zeros((2 * n + nd, 2 * n + nd))
        a[:n, n:2 * n] = np.eye(n)
        a[n:2 * n, :n] = -jinv @ model.stiffness
        a[n:2 * n, n:2 * n] = -jinv @ model.damping
        a[n:2 * n, 2 * n:] = jinv @ e @ np.diag([d.torque_constant for d in self.drives])
        a[2 * n:, n:2 * n] = -inv_l @ np.diag([d.back_emf_constant for d in self.drives]) @ e.T
        a[2 * n:, 2 * n:] = -inv_l @ np.diag([d.resistance for d in self.drives])
        b = np.zeros((2 * n + nd, nc + nw))
        b[2 * n:, :nc] = inv_l @ model.command_map
        b[n:2 * n, nc:] = jinv @ model.disturbance_matrix
        return a, b

    def remainder_rate(self, *, friction: bool = True) -> float:
        """Largest rate [1/s] of the nonlinear remainder (what the RK4 part must resolve).

        Spring modes √(ΔK cᵀJ⁻¹c) of the curve's stiffest-segment change and of the backlash
        gap (inside it the whole tangent stiffness is removed), the friction slope
        F_c/(J_m v_s), the cogging stiffness √(|a k|/J_m), and with a current limit and no
        inductance the back-EMF rate N²K_tK_b/(R J_m) it removes while clipping.

        Parameters
        ----------
        friction : bool
            Count the ``tanh`` friction slope (the stick-slip model adds no rate).

        Returns
        -------
        float
            The largest of those rates [1/s] (0 with every effect off).
        """
        rates = [0.0]
        jinv = self.inertia_inv
        for s in self.springs:
            mob = float(s.coefficients @ jinv @ s.coefficients)
            dk = max(abs(k - s.stiffness) for k in s.segment_stiffnesses)
            rates.append(math.sqrt(max(dk, 0.0) * mob))
            if s.half_gap > 0:
                # inside the gap the remainder cancels the whole spring: its mode ω = √(k cᵀJ⁻¹c)
                # must stay inside RK4's stability region (ωh ≤ 2.8); the gap is crossed in a
                # few steps of a preloaded joint, so ωh ≤ 0.5 (weight 0.2 on the 0.1 accuracy
                # bound) rather than the accuracy bound of the smooth effects
                rates.append(BACKLASH_RATE_WEIGHT * math.sqrt(s.stiffness * mob))
        for d in self.drives:
            jm = 1.0 / jinv[d.coordinate, d.coordinate]
            if d.coulomb_torque > 0 and friction and self.options.friction_model == "tanh":
                rates.append(d.coulomb_torque / (jm * d.friction_velocity))
            if d.cogging_amplitude:
                rates.append(math.sqrt(abs(d.cogging_amplitude * d.cogging_wavenumber) / jm))
            if math.isfinite(d.peak_current) and self.electrical == "voltage":
                rates.append(abs(d.torque_constant * d.back_emf_constant) / (d.resistance * jm))
        return max(rates)


# ---------------------------------------------------------------------- construction
def _actuator_of(model: CompliantModel, drive: Drive) -> Any:
    """The cable actuator (parameter object with ``drive``, ``gear_stiffness``...) of ``drive``."""
    params = model.params
    if params is None or not is_dataclass(params):
        return None
    for name in field_names(type(params)):
        value = getattr(params, name)
        if getattr(value, "drive", None) is drive and hasattr(value, "gear_stiffness"):
            return value
    return None


def _spring_curve(model: CompliantModel, spring: Spring) -> StiffnessCurve | None:
    """The torque–deflection curve of a spring: its own, or gearbox-in-series-with-cable."""
    if spring.curve is not None:
        return spring.curve
    if spring.linear:
        return None
    for j, ci in enumerate(model.drive_coordinates):
        others = [model.drive_coordinates[k] for k in range(len(model.drives)) if k != j]
        if spring.coefficients[ci] != 1.0 or any(spring.coefficients[o] != 0.0 for o in others):
            continue
        drive = model.drives[j]
        act = _actuator_of(model, drive)
        if drive.gearbox is None or act is None or getattr(act, "cable_stiffness", None) is None:
            return None
        curve = act.gear_curve or drive.gearbox.stiffness_curve
        return _series_curve(curve, act.cable_stiffness * act.wheel_radius ** 2)
    return None


@functools.lru_cache(maxsize=1024)
def _series_curve(curve: StiffnessCurve, cable: float) -> StiffnessCurve:
    """The gearbox curve in series with a cable of ``cable`` [N m/rad] (cached: sweeps ask again; curves are immutable)."""
    return curve.in_series(cable)


def _default_operating_torque(curve: StiffnessCurve, tangent: float) -> float:
    """Middle of the curve segment whose stiffness is closest to the model's tangent stiffness."""
    ks = np.array(curve.stiffnesses)
    seg = int(np.argmin(np.abs(ks - tangent) / ks))
    edges = (0.0,) + tuple(curve.break_torques)
    if seg < len(edges) - 1:
        return 0.5 * (edges[seg] + edges[seg + 1])
    return 1.5 * edges[-1] if edges[-1] > 0 else 0.0


def _solve_deflection(law: SpringLaw, torque: float) -> float:
    """x₀ with T(z(x₀)) = torque: the curve's inverse, then the dead zone's."""
    if torque == 0.0:
        return 0.0
    if law.curve is not None:
        z0 = law.curve.deflection(torque)
    elif law.stiffness > 0:
        z0 = torque / law.stiffness
    else:
        z0 = math.inf
    x0 = _dead_zone_inverse(float(z0), law.half_gap, law.corner) if law.gap is not None else float(z0)
    if not abs(x0) <= 10.0:
        raise ParameterError(f"spring {law.name!r}: operating torque {torque} N*m not reached within 10 rad")
    return x0


@functools.lru_cache(maxsize=4096)
def _dead_zone_inverse(z: float, half_gap: float, corner: float) -> float:
    """x with z(x) = z for the dead zone of :func:`dead_zone` (bisection; cached: sweeps and reruns ask again).

    z is odd and increasing with z(x) >= x − h − ε/2 for x >= 0: the root of z(x) = |z| lies in
    [0, |z| + h + ε]. The bisection stops when the midpoint equals an end of the bracket (two
    adjacent doubles, ≈ 53 halvings): every later step would compute that midpoint again and
    keep the bracket, so the result is the one of all 64 steps, bit for bit.
    """
    if not math.isfinite(z):
        return z
    lo, hi = 0.0, abs(z) + half_gap + corner
    target = abs(z)
    if corner > 0:
        # z(mid) as dead_zone_and_slope computes it, operation for operation (bit for bit),
        # inlined without its slope; math.sqrt is IEEE-rounded as numpy's
        e2, sqrt = corner * corner, math.sqrt
        for _ in range(64):  # the bracket shrinks to hi / 2^64: below double resolution
            mid = 0.5 * (lo + hi)
            if mid == lo or mid == hi:  # adjacent ends: the later steps keep the bracket
                break
            a, b = mid - half_gap, mid + half_gap
            if 0.5 * (a + sqrt(a * a + e2)) + 0.5 * (b - sqrt(b * b + e2)) < target:
                lo = mid
            else:
                hi = mid
        return math.copysign(0.5 * (lo + hi), z)
    for _ in range(64):  # a sharp corner: numpy's sqrt (the slope's 0/0 gives nan instead of raising)
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        if dead_zone_and_slope(mid, half_gap, corner, np.sqrt)[0] < target:
            lo = mid
        else:
            hi = mid
    return math.copysign(0.5 * (lo + hi), z)


def _friction_velocity(options: NonlinearOptions, coulomb: float, inertia: float, step: float) -> float:
    """v_s [rad/s] of a drive's tanh friction: the option's, else h F_c/(J_m v_s) = 1/2 (1 without friction)."""
    vs = options.friction_velocity
    if coulomb > 0 and vs == 0.0 and options.friction_model == "tanh":
        vs = 2.0 * step * coulomb / inertia  # h F_c/(J v_s) = 1/2
    return vs if coulomb > 0 else 1.0


def nonlinear_plant(model: CompliantModel, options: NonlinearOptions | None = None, *,
                    step: float) -> NonlinearPlant:
    """Build the nonlinear plant of ``model`` for the integration step ``step`` [s].

    Parameters
    ----------
    model : CompliantModel
        The linear model (its catalog parts give the nonlinear parameters).
    options : NonlinearOptions, optional
        Effects to add (default: all).
    step : float
        Fixed integration step h [s]; sets the automatic friction velocity and the current
        limiter's rate (see the module docstring).

    Returns
    -------
    NonlinearPlant
    """
    options = options or NonlinearOptions()
    if not step > 0:
        raise ParameterError(f"nonlinear plant: integration step must be > 0 s, got {step!r}")
    k_rest = np.array(model.stiffness)
    b_rest = np.array(model.damping)
    laws: list[SpringLaw] = []
    for sp in model.springs:
        curve = _spring_curve(model, sp) if options.stiffness_curve else None
        half = 0.5 * sp.backlash if options.backlash else 0.0
        if curve is None and half == 0.0:
            continue
        c = np.array(sp.coefficients)
        k_rest -= sp.stiffness * np.outer(c, c)
        b_rest -= sp.damping * np.outer(c, c)
        corner = options.backlash_smoothing * half
        law = SpringLaw(name=sp.name, coefficients=c, stiffness=sp.stiffness, damping=sp.damping, curve=curve,
                        half_gap=half, corner=corner, output_name=sp.output_name)
        if sp.name in options.operating_torques:
            t0 = float(options.operating_torques[sp.name])
        elif sp.operating_torque is not None:  # the torque the plant file states
            t0 = float(sp.operating_torque)
        else:
            ref_curve = curve or _spring_curve(model, sp)
            t0 = _default_operating_torque(ref_curve, sp.stiffness) if ref_curve is not None else 0.0
        x0 = _solve_deflection(law, t0)
        laws.append(SpringLaw(name=sp.name, coefficients=c, stiffness=sp.stiffness, damping=sp.damping, curve=curve,
                              half_gap=half, corner=corner, output_name=sp.output_name,
                              operating_torque=float(law.total_torque(x0)), operating_deflection=x0))
    unknown = sorted(set(options.operating_torques) - {s.name for s in model.springs})
    if unknown:
        raise ParameterError(f"nonlinear option operating_torques names unknown spring(s) {unknown}; "
                             f"springs of {model.name!r}: {[s.name for s in model.springs]}")
    # the subtraction leaves round-off where the springs were: make those exact (structural) zeros
    for arr, ref in ((k_rest, model.stiffness), (b_rest, model.damping)):
        arr[np.abs(arr) <= 1e-12 * max(float(np.max(np.abs(ref))), 1e-300)] = 0.0
    electrical = model.electrical
    if electrical == "voltage" and options.inductance and all(d.inductance > 0 for d in model.drives):
        electrical = "voltage_inductance"
    jdiag = np.diag(model.inertia)
    # the currents that hold the operating torques (the nonlinear springs' T0, the others' stated ones)
    held = holding_currents(model, {law.name: law.operating_torque for law in laws})
    drives = []
    for j, d in enumerate(model.drives):
        ci = model.drive_coordinates[j]
        fc = friction_torque(d) if options.friction else 0.0
        cog = 0.5 * d.ratio * d.motor.cogging_torque_pp if (options.cogging and d.motor) else 0.0
        drives.append(DriveLaw(
            name=d.name, coordinate=ci, ratio=d.ratio, torque_constant=d.torque_constant,
            back_emf_constant=d.back_emf_constant, resistance=d.resistance, inductance=d.inductance,
            supply_voltage=d.supply_voltage if options.voltage_saturation else math.inf,
            peak_current=d.peak_current if options.current_limit else math.inf,
            coulomb_torque=fc, friction_velocity=_friction_velocity(options, fc, jdiag[ci], step),
            cogging_amplitude=cog,
            cogging_wavenumber=options.cogging_periods_per_revolution * d.ratio,
            holding_current=float(held[j])))
    states = model.state_names
    if electrical == "voltage_inductance" and model.electrical == "voltage":
        states = states + model.current_names
    return NonlinearPlant(
        model=model, options=options, electrical=electrical, state_names=tuple(states),
        inertia_inv=np.linalg.inv(model.inertia), stiffness_rest=k_rest, damping_rest=b_rest,
        springs=tuple(laws), drives=tuple(drives), step=float(step))
