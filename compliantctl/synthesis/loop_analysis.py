"""Closed-loop analysis of a discrete controller on its plant: loops, sensitivities, disk margins.

The loop is the sampled-data interconnection the design checks use
(:func:`compliantctl.synthesis.checks.sampled_plant`: the plant sampled with a zero-order hold
at the controller's Ts, with the one-sample computation delay when the controller has one),
evaluated on the unit circle ``z = e^{jωTs}``. With the controller ``u = K_y(z) y + K_r(z) r``
and the plant ``y = P(z) u`` (sensors from commands), in the negative-feedback convention:

.. math::

    L_i = -K_y P, \\quad S_i = (I + L_i)^{-1}, \\quad T_i = L_i (I + L_i)^{-1}
    \\qquad \\text{(at the plant input, } m \\times m)

    L_o = -P K_y, \\quad S_o = (I + L_o)^{-1}, \\quad T_o = L_o (I + L_o)^{-1}
    \\qquad \\text{(at the sensors, } p \\times p)

and at each actuator j, the loop broken there with the other loops closed,
``l_j = −(G_jj + G_jo (I − G_oo)⁻¹ G_oj)`` with ``G = K_y P``
(:func:`compliantctl.synthesis.checks.loop_broken_response`), ``s_j = 1/(1 + l_j)``,
``t_j = l_j/(1 + l_j)``.

Disk margins follow Seiler, Packard & Gahinet, "An introduction to disk margins", IEEE
Control Systems Magazine 40(5):78–95, 2020: the loop l_j stays stable for every
(simultaneous) gain and phase variation ``f`` in the disk

.. math::

    D(\\alpha, \\sigma) = \\Big\\{ \\frac{1 + \\frac{1-\\sigma}{2}\\delta}{1 - \\frac{1+\\sigma}{2}\\delta}
    : |\\delta| < \\alpha \\Big\\}, \\qquad
    \\alpha_{max} = \\frac{1}{\\max_\\omega \\big| s_j + \\frac{\\sigma - 1}{2} \\big|}

with skew σ (0: the symmetric, balanced disk, ``α = 1/‖s_j − 1/2‖∞ = 2/‖s_j − t_j‖∞``;
1: ``1/‖s_j‖∞``, the modulus margin; −1: ``1/‖t_j‖∞``). ``α(ω) = 1/|s_j(ω) + (σ−1)/2|`` is the
disk margin over frequency; its minimum is α_max. Everything is computed in rad/s, rad and
absolute magnitude; Hz, degrees and dB are display options of the plots and the CLI.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import control
import numpy as np

from ..errors import DesignError
from ..plants.statespace import as_statespace
from ._frozen import freeze_arrays
from .checks import (LoopMargins, closed_loop, loop_broken_response, loop_margins, sampled_plant,
                     transfer_matrices)
from .controller import REFERENCE_PREFIX, DiscreteController

__all__ = ["LoopAnalysis", "BrokenLoop", "ClosedLoopResponse", "analyze_loop", "disk_gain_phase",
           "sensitivity_bandwidth", "DEFAULT_POINTS", "command_disturbance_response",
           "COMMAND_DISTURBANCE_PREFIX"]

#: Log-spaced frequency points from 10⁻³/Ts to Nyquist (as the design's checks).
DEFAULT_POINTS = 2000
#: |S| level [abs] whose first crossing from below is the sensitivity bandwidth ω_B.
_BANDWIDTH_LEVEL = 1.0 / np.sqrt(2.0)


def disk_gain_phase(alpha: float, skew: float = 0.0) -> tuple[float, float, float]:
    """Gain interval and phase guaranteed by a disk margin α of skew σ (Seiler et al. 2020).

    The disk ``D(α, σ)`` meets the real axis at ``f(±α)`` with
    ``f(δ) = (1 + (1−σ)δ/2) / (1 − (1+σ)δ/2)``; the phase is where the unit circle leaves the
    disk, ``cos θ = (1 + x₁x₂)/(x₁ + x₂)`` for the boundary circle through ``x₁ = f(−α)`` and
    ``x₂ = f(α)`` (σ = 0: ``θ = 2 atan(α/2)``).

    Parameters
    ----------
    alpha : float
        Disk margin α ≥ 0, dimensionless.
    skew : float, optional
        Skew σ of the disk (0 symmetric).

    Returns
    -------
    gain_low : float
        Smallest gain factor of the disk [abs] (``(2 − α)/(2 + α)`` for σ = 0; 0 or below when
        the disk reaches the origin, then reported as 0).
    gain_high : float
        Largest gain factor [abs] (inf when ``α (1 + σ)/2 ≥ 1``).
    phase : float
        Phase variation [rad] tolerated at unit gain, in [0, π].

    Examples
    --------
    >>> low, high, phase = disk_gain_phase(1.0)
    >>> round(low, 4), round(high, 4), round(float(np.degrees(phase)), 2)
    (0.3333, 3.0, 53.13)
    """
    a, s = float(alpha), float(skew)
    if not (a >= 0 and np.isfinite(s)):
        raise DesignError(f"disk margin alpha must be >= 0 and the skew finite, got alpha = {alpha!r}, skew = {skew!r}")
    if not np.isfinite(a):
        return 0.0, float("inf"), float(np.pi)
    x1 = (1 - a * (1 - s) / 2) / (1 + a * (1 + s) / 2)
    den = 1 - a * (1 + s) / 2
    if den <= 0:
        x2 = float("inf") if den == 0 else (1 + a * (1 - s) / 2) / den
        high = float("inf")
    else:
        x2 = (1 + a * (1 - s) / 2) / den
        high = x2
    if np.isinf(x2):
        cos_theta = x1
    elif x1 + x2 == 0:
        cos_theta = 0.0 if x1 * x2 == -1 else -np.inf
    else:
        cos_theta = (1 + x1 * x2) / (x1 + x2)
    phase = float(np.arccos(np.clip(cos_theta, -1.0, 1.0)))
    return max(float(x1), 0.0), high, phase


def sensitivity_bandwidth(omega: np.ndarray, sensitivity: np.ndarray) -> float:
    """Bandwidth ω_B: the first frequency where |S| crosses 1/√2 from below.

    Skogestad & Postlethwaite, *Multivariable Feedback Control*, 2nd ed., Wiley 2005, §2.4.5:
    up to ω_B feedback reduces the effect of disturbances by at least 3 dB.

    Parameters
    ----------
    omega : ndarray, shape (nw,)
        Increasing angular frequencies [rad/s].
    sensitivity : ndarray of complex, shape (nw,)
        S at ``omega``, dimensionless.

    Returns
    -------
    float
        ω_B [rad/s], interpolated in log |S| and log ω between grid points; nan when |S| is
        not below 1/√2 at the first frequency or never reaches it.
    """
    mag = np.abs(np.asarray(sensitivity))
    w = np.asarray(omega, dtype=float)
    if mag.size == 0 or not mag[0] < _BANDWIDTH_LEVEL:
        return float("nan")
    above = np.nonzero(mag >= _BANDWIDTH_LEVEL)[0]
    if not above.size:
        return float("nan")
    i = int(above[0])
    l0, l1 = np.log(mag[i - 1]), np.log(mag[i])
    t = (np.log(_BANDWIDTH_LEVEL) - l0) / (l1 - l0) if l1 != l0 else 1.0
    return float(np.exp(np.log(w[i - 1]) + t * (np.log(w[i]) - np.log(w[i - 1]))))


@dataclass(frozen=True, eq=False)
class BrokenLoop:
    """The loop broken at one actuator, the other loops closed.

    Attributes
    ----------
    actuator : str
        Command name.
    loop : ndarray of complex, shape (nw,)
        ``l_j(e^{jωTs})``, negative-feedback loop gain, dimensionless (Nichols: ``|l_j|`` and
        the unwrapped ``arg l_j`` [rad], see :attr:`nichols`).
    sensitivity, complementary_sensitivity : ndarray of complex, shape (nw,)
        ``s_j = 1/(1 + l_j)`` and ``t_j = l_j/(1 + l_j)``.
    disk_margin_curve : ndarray, shape (nw,)
        ``α(ω) = 1/|s_j + (σ − 1)/2|``, dimensionless.
    disk_margin : float
        ``α_max = min_ω α(ω)`` for the analysis' skew.
    disk_margin_frequency : float
        Where the minimum is reached [rad/s].
    disk_gain_range : tuple of float
        Gain factors [abs] the disk guarantees (:func:`disk_gain_phase`).
    disk_phase_margin : float
        Phase [rad] the disk guarantees.
    margins : LoopMargins
        Classical gain and phase margins with their crossovers, modulus margin and the
        symmetric disk margin (:func:`compliantctl.synthesis.checks.loop_margins`).
    peak_sensitivity, peak_complementary_sensitivity : float
        ``max |s_j|``, ``max |t_j|`` over the grid [abs].
    bandwidth : float
        ω_B of ``s_j`` [rad/s] (:func:`sensitivity_bandwidth`).
    """

    actuator: str
    loop: np.ndarray
    sensitivity: np.ndarray
    complementary_sensitivity: np.ndarray
    disk_margin_curve: np.ndarray
    disk_margin: float
    disk_margin_frequency: float
    disk_gain_range: tuple[float, float]
    disk_phase_margin: float
    margins: LoopMargins
    peak_sensitivity: float
    peak_complementary_sensitivity: float
    bandwidth: float

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def nichols(self) -> tuple[np.ndarray, np.ndarray]:
        """Nichols data: ``(|l_j|`` [abs], unwrapped ``arg l_j`` [rad]``)``, each shape (nw,)."""
        return np.abs(self.loop), np.unwrap(np.angle(self.loop))


@dataclass(frozen=True, eq=False)
class ClosedLoopResponse:
    """Frequency response of the closed loop from one input to one output.

    Attributes
    ----------
    input : str
        ``ref_<output>`` or a disturbance input of the plant (``tau_L``).
    output : str
        A plant output.
    response : ndarray of complex, shape (nw,)
        In the output's SI unit per the input's (rad/rad, rad/(N m)...).
    """

    input: str
    output: str
    response: np.ndarray

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def magnitude(self) -> np.ndarray:
        """``|response|`` [output unit / input unit], shape (nw,)."""
        return np.abs(self.response)

    @property
    def phase(self) -> np.ndarray:
        """Unwrapped phase [rad], shape (nw,)."""
        return np.unwrap(np.angle(self.response))


@dataclass(frozen=True, eq=False)
class LoopAnalysis:
    """Closed-loop analysis of a discrete controller on its plant (:func:`analyze_loop`).

    Attributes
    ----------
    Ts : float
        Sample time [s].
    frequencies : ndarray, shape (nw,)
        Angular frequencies [rad/s] (up to Nyquist π/Ts); :attr:`frequency_hz` for display.
    skew : float
        Skew σ of the disk margins.
    commands, sensors : tuple of str
        The m actuators (rows and columns of the input-side matrices) and the p measurements
        (of the output-side ones).
    loops : tuple of BrokenLoop
        One per command.
    input_sensitivity, input_complementary_sensitivity : ndarray of complex, shape (nw, m, m)
        ``S_i``, ``T_i`` at the plant input.
    output_sensitivity, output_complementary_sensitivity : ndarray of complex, shape (nw, p, p)
        ``S_o``, ``T_o`` at the sensors.
    reference_responses : tuple of ClosedLoopResponse
        From each ``ref_<output>`` to its output.
    disturbance_responses : tuple of ClosedLoopResponse
        From each disturbance input of the plant (load torques) to each tracked output (to each
        sensor when nothing is tracked).
    poles : ndarray of complex
        Closed-loop poles, z-plane, sorted by |z| descending.
    tracking_bandwidths : mapping of str to float
        Reference → −3 dB frequency [rad/s] of its response against its value at z = 1 (nan
        when it stays above).
    """

    Ts: float
    frequencies: np.ndarray
    skew: float
    commands: tuple[str, ...]
    sensors: tuple[str, ...]
    loops: tuple[BrokenLoop, ...]
    input_sensitivity: np.ndarray
    input_complementary_sensitivity: np.ndarray
    output_sensitivity: np.ndarray
    output_complementary_sensitivity: np.ndarray
    reference_responses: tuple[ClosedLoopResponse, ...]
    disturbance_responses: tuple[ClosedLoopResponse, ...]
    poles: np.ndarray
    tracking_bandwidths: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        freeze_arrays(self)
        object.__setattr__(self, "tracking_bandwidths", MappingProxyType(dict(self.tracking_bandwidths)))

    @property
    def frequency_hz(self) -> np.ndarray:
        """:attr:`frequencies` [Hz] (display only), shape (nw,)."""
        return self.frequencies / (2 * np.pi)

    @property
    def stable(self) -> bool:
        """Every closed-loop pole inside the unit circle."""
        return bool(np.all(np.abs(self.poles) < 1.0))

    def loop(self, actuator: str) -> BrokenLoop:
        """The loop broken at ``actuator``.

        Parameters
        ----------
        actuator : str
            A name of :attr:`commands`.

        Returns
        -------
        BrokenLoop

        Raises
        ------
        DesignError
            For an unknown actuator (the message lists the commands).
        """
        for lp in self.loops:
            if lp.actuator == actuator:
                return lp
        raise DesignError(f"no loop at actuator {actuator!r}; the commands are {list(self.commands)}")


def _sensitivities(loop_gain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S = (I + L)⁻¹ and T = L (I + L)⁻¹, each by its own solve, for L of shape (nw, k, k)."""
    k = loop_gain.shape[-1]
    ipl = np.eye(k)[None] + loop_gain
    s = np.linalg.solve(ipl, np.broadcast_to(np.eye(k), ipl.shape))
    # T = L (I + L)^-1  <=>  (I + L)ᵀ Tᵀ = Lᵀ
    t = np.swapaxes(np.linalg.solve(np.swapaxes(ipl, 1, 2), np.swapaxes(loop_gain, 1, 2)), 1, 2)
    return s, t


def _broken_loop(name: str, omega: np.ndarray, l: np.ndarray, skew: float) -> BrokenLoop:
    s = 1.0 / (1.0 + l)
    t = l / (1.0 + l)
    curve = 1.0 / np.abs(s + (skew - 1.0) / 2.0)
    i = int(np.argmin(curve))
    alpha = float(curve[i])
    low, high, phase = disk_gain_phase(alpha, skew)
    return BrokenLoop(actuator=name, loop=l, sensitivity=s, complementary_sensitivity=t, disk_margin_curve=curve,
                      disk_margin=alpha, disk_margin_frequency=float(omega[i]), disk_gain_range=(low, high),
                      disk_phase_margin=phase, margins=loop_margins(name, omega, l),
                      peak_sensitivity=float(np.max(np.abs(s))), peak_complementary_sensitivity=float(np.max(np.abs(t))),
                      bandwidth=sensitivity_bandwidth(omega, s))


def _closed_loop_responses(cl: Any, controller: DiscreteController, omega: np.ndarray
                           ) -> tuple[tuple[ClosedLoopResponse, ...], tuple[ClosedLoopResponse, ...], dict]:
    a, b, c, d = (np.array(x, dtype=float) for x in (cl.A, cl.B, cl.C, cl.D))
    ins, outs = list(cl.input_labels), list(cl.output_labels)
    z = np.exp(1j * omega * controller.Ts)
    refs = [r for r in controller.references if r in outs]
    targets = refs or [s for s in controller.measurements if s in outs]
    disturbances = [u for u in ins if not u.startswith(REFERENCE_PREFIX)]
    rows = [outs.index(o) for o in targets]
    h = transfer_matrices(a, b, c[rows], d[rows], z) if rows else np.zeros((z.size, 0, len(ins)), complex)
    h_dc = transfer_matrices(a, b, c[rows], d[rows], np.array([1.0 + 0j]))[0] if rows else None
    ref_resp, bandwidths = [], {}
    for r in refs:
        k, j = ins.index(REFERENCE_PREFIX + r), targets.index(r)
        ref_resp.append(ClosedLoopResponse(input=REFERENCE_PREFIX + r, output=r, response=h[:, j, k]))
        below = np.nonzero(np.abs(h[:, j, k]) < abs(h_dc[j, k]) / np.sqrt(2))[0]
        bandwidths[r] = float(omega[below[0]]) if below.size else float("nan")
    dist_resp = [ClosedLoopResponse(input=w, output=o, response=h[:, j, ins.index(w)])
                 for w in disturbances for j, o in enumerate(targets)]
    return tuple(ref_resp), tuple(dist_resp), bandwidths


def analyze_loop(plant: Any, controller: DiscreteController, *, omega: Sequence[float] | None = None,
                 skew: float = 0.0) -> LoopAnalysis:
    """Loops, sensitivities, disk and classical margins and closed-loop responses (module docstring).

    Parameters
    ----------
    plant : CompliantModel or control.StateSpace
        Continuous (sampled with a zero-order hold at ``controller.Ts``, the one-sample delay
        inserted when the controller has one) or already discrete with ``dt = Ts``, as for
        :func:`compliantctl.synthesis.check_design`.
    controller : DiscreteController
        As designed or as loaded from a gain file (``compliantctl.load_gains(path).controller``).
    omega : sequence of float, optional
        Increasing angular frequencies [rad/s], at most Nyquist π/Ts; default
        :data:`DEFAULT_POINTS` log-spaced from 10⁻³/Ts to π/Ts.
    skew : float, optional
        Skew σ of the disk margins (default 0: the symmetric disk).

    Returns
    -------
    LoopAnalysis

    Raises
    ------
    DesignError
        A frequency grid that is not increasing, positive and below Nyquist, a non-finite
        skew, or a controller whose signals the plant does not have.

    Examples
    --------
    >>> import control
    >>> from compliantctl.synthesis import DiscreteController
    >>> plant = control.ss([[0.9]], [[0.1]], [[1.0]], [[0.0]], dt=1e-3, inputs=["u"], outputs=["y"])
    >>> ctrl = DiscreteController(Ts=1e-3, A=[[0.0]], B=[[0.0, 0.0]], C=[[0.0]], D=[[-4.0, 4.0]],
    ...                           states=("x",), inputs=("y", "ref_y"), outputs=("u",))
    >>> result = analyze_loop(plant, ctrl)        # l = 0.4 / (z - 0.9): S = (z - 0.9) / (z - 0.5)
    >>> round(result.loops[0].disk_margin, 4)     # 1 / max |S - 1/2|, reached at z = -1: 2 / (2.3 / 1.5)
    1.3043
    """
    ts = controller.Ts
    if not np.isfinite(skew):
        raise DesignError(f"disk margin skew must be finite, got {skew!r}")
    if omega is None:
        w = np.logspace(np.log10(1e-3 / ts), np.log10(np.pi / ts), DEFAULT_POINTS)
    else:
        w = np.asarray(omega, dtype=float).reshape(-1)
        if w.size < 2 or not np.all(np.isfinite(w)) or w[0] <= 0 or np.any(np.diff(w) <= 0) \
                or w[-1] > np.pi / ts * (1 + 1e-12):
            raise DesignError(f"frequency grid: expected at least two increasing frequencies in (0, {np.pi / ts:.6g}] "
                              f"rad/s (Nyquist at Ts = {ts:g} s), got {w.size} from {w[:1]} to {w[-1:]}")
    p = sampled_plant(plant, controller)
    cl = closed_loop(p, controller)  # also checks that the plant has the controller's signals
    in_labels, out_labels = list(p.input_labels), list(p.output_labels)
    iu = [in_labels.index(u) for u in controller.outputs]
    isens = [out_labels.index(s) for s in controller.measurements]
    ny = len(isens)
    z = np.exp(1j * w * ts)
    pz = transfer_matrices(np.array(p.A), np.array(p.B)[:, iu], np.array(p.C)[isens], np.array(p.D)[np.ix_(isens, iu)], z)
    kz = transfer_matrices(np.array(controller.A), np.array(controller.B)[:, :ny], np.array(controller.C),
                           np.array(controller.D)[:, :ny], z)
    s_in, t_in = _sensitivities(-(kz @ pz))
    s_out, t_out = _sensitivities(-(pz @ kz))
    broken = loop_broken_response(p, controller, w)
    loops = tuple(_broken_loop(u, w, broken[j], float(skew)) for j, u in enumerate(controller.outputs))
    ref_resp, dist_resp, bandwidths = _closed_loop_responses(cl, controller, w)
    poles = np.linalg.eigvals(np.array(cl.A, dtype=float))
    poles = poles[np.argsort(-np.abs(poles), kind="stable")]
    return LoopAnalysis(Ts=ts, frequencies=w, skew=float(skew), commands=tuple(controller.outputs),
                        sensors=tuple(controller.measurements), loops=loops, input_sensitivity=s_in,
                        input_complementary_sensitivity=t_in, output_sensitivity=s_out,
                        output_complementary_sensitivity=t_out, reference_responses=ref_resp,
                        disturbance_responses=dist_resp, poles=poles, tracking_bandwidths=bandwidths)


#: Prefix of the disturbance inputs :func:`command_disturbance_response` adds beside the commands.
COMMAND_DISTURBANCE_PREFIX = "d_"


def command_disturbance_response(plant: Any, controller: DiscreteController, commands: Sequence[str],
                                 outputs: Sequence[str], omega: Sequence[float]) -> np.ndarray:
    """Closed-loop response from a disturbance added to commands, at the plant input, to plant outputs.

    The disturbance d_j enters where command j does, but without the controller's computation
    delay and through the same zero-order hold (a torque the drive itself makes, such as its
    friction, written as the command that would make it): the plant's input columns of the
    commands are repeated as inputs ``d_<command>`` and the loop closed as
    :func:`compliantctl.synthesis.checks.closed_loop` closes it.

    Parameters
    ----------
    plant : CompliantModel or control.StateSpace
        Continuous (sampled with a zero-order hold at ``controller.Ts``).
    controller : DiscreteController
        The controller closing the loop (its delay applies to its commands, not to d).
    commands : sequence of str
        Commands of the controller at which the disturbances enter.
    outputs : sequence of str
        Plant outputs.
    omega : sequence of float
        Angular frequencies [rad/s], in (0, π/Ts].

    Returns
    -------
    ndarray of complex, shape (nw, len(outputs), len(commands))
        Output unit per command unit (rad/s per V for a velocity and a voltage).

    Raises
    ------
    DesignError
        A discrete plant, an unknown command or output, or a frequency outside (0, π/Ts].
    """
    sys_c = as_statespace(plant)
    if sys_c.isdtime(strict=True):
        raise DesignError("command_disturbance_response: expected a continuous plant (the disturbance is sampled "
                          "without the controller's delay), got a discrete one")
    in_labels, out_labels = list(sys_c.input_labels), list(sys_c.output_labels)
    unknown = [u for u in commands if u not in controller.outputs or u not in in_labels]
    missing = [y for y in outputs if y not in out_labels]
    if unknown or missing:
        raise DesignError(f"command_disturbance_response: commands {unknown} are not commands of the controller and "
                          f"inputs of the plant, or outputs {missing} not outputs of the plant")
    w = np.asarray(omega, dtype=float).reshape(-1)
    if w.size == 0 or np.any(~np.isfinite(w)) or np.any(w <= 0) or np.any(w > np.pi / controller.Ts * (1 + 1e-12)):
        raise DesignError(f"command_disturbance_response: frequencies must lie in (0, {np.pi / controller.Ts:.6g}] rad/s")
    cols = [in_labels.index(u) for u in commands]
    b, d = np.asarray(sys_c.B, dtype=float), np.asarray(sys_c.D, dtype=float)
    augmented = control.ss(sys_c.A, np.hstack([b, b[:, cols]]), sys_c.C, np.hstack([d, d[:, cols]]),
                           states=list(sys_c.state_labels), outputs=out_labels, name=sys_c.name,
                           inputs=in_labels + [COMMAND_DISTURBANCE_PREFIX + u for u in commands])
    cl = closed_loop(augmented, controller)
    ins, outs = list(cl.input_labels), list(cl.output_labels)
    ii = [ins.index(COMMAND_DISTURBANCE_PREFIX + u) for u in commands]
    io = [outs.index(y) for y in outputs]
    a_cl, b_cl, c_cl, d_cl = (np.asarray(x, dtype=float) for x in (cl.A, cl.B, cl.C, cl.D))
    return transfer_matrices(a_cl, b_cl[:, ii], c_cl[io], d_cl[np.ix_(io, ii)], np.exp(1j * w * controller.Ts))
