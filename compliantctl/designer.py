"""From a validated design file to a controller, its gains and a report (no file I/O here).

The pipeline, each step named in the design file (:mod:`compliantctl.io.design_file`):

1. the plant at the operating point is sampled at ``Ts`` (ZOH or Tustin) with the optional
   one-sample computation delay augmented (:func:`compliantctl.synthesis.discretize`);
2. the LQR weights are built by name: Bryson maxima ``1/max²`` and explicit weights on
   states, outputs (``Q += cᵀ w c``, ``N += cᵀ w d``, ``R += dᵀ w d`` for ``y = c x + d u``)
   and commands; integral action on named outputs; ``lqrd`` turns a continuous cost into
   its exact sampled equivalent first (Van Loan);
3. the observer: a steady-state Kalman filter from per-input process noise and per-sensor
   noise (noise on a delayed command enters the plant where the applied command does),
   or pole placement;
4. the controller is assembled (:func:`compliantctl.synthesis.assemble_controller`), the
   loop is closed with the discrete plant (with its delay) and checked: closed-loop poles
   (z, and ωn, ζ of ``s = ln z / Ts``), spectral radius < 1, margins of the loop broken at
   each command, tracking bandwidth against the plant's resonances.

Examples
--------
>>> from compliantctl.io.design_file import read_design
>>> from compliantctl.designer import design
>>> result = design(read_design("designs/ccub-knee-servo.toml"))     # doctest: +SKIP
>>> result.report.spectral_radius < 1                                # doctest: +SKIP
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any, Mapping

import control
import numpy as np
from scipy.linalg import expm

from . import __version__
from .errors import DesignError
from .io.design_file import DesignSpec
from .io.gain_file import GainSet
from .synthesis import (DELAY_STATE_PREFIX, assemble_controller, build_weights, bryson, discretize, kalman,
                        place_observer, servo_lqr)
from .synthesis.controller import ESTIMATE_PREFIX, INTEGRAL_PREFIX, REFERENCE_PREFIX, DiscreteController

__all__ = ["design", "DesignResult", "DesignReport", "PoleInfo", "LoopMargins", "design_weights",
           "continuous_cost_to_discrete", "closed_loop", "loop_margins", "flatten_parameters"]

#: Frequency points per decade of the margin and bandwidth grids (log-spaced up to Nyquist).
GRID_POINTS_PER_DECADE = 400
#: Lowest frequency of the grids [rad/s] (below every servo bandwidth of interest).
GRID_LOW = 1e-2
#: Relative weight on the new command when a continuous cost is moved onto the delayed
#: command state (``lqrd`` with ``delay_steps = 1``): keeps R > 0 without changing the cost.
_LQRD_DELAY_R = 1e-6


@dataclass(frozen=True)
class PoleInfo:
    """A closed-loop pole, z-plane and equivalent continuous ``s = ln(z) / Ts``.

    ``natural_frequency`` [rad/s] is |s|, ``damping_ratio`` is -Re(s)/|s| (1 for a real pole
    on (0, 1); z <= 0 has no continuous equivalent and gets the Nyquist frequency and
    ζ = -Re(s)/|s| of the principal logarithm).
    """

    z: complex
    magnitude: float
    natural_frequency: float
    damping_ratio: float


@dataclass(frozen=True)
class LoopMargins:
    """Margins of the loop broken at one command (the other loops closed).

    ``gain_margin`` [abs] is the smallest factor > 1 that destabilises, ``inf`` without a
    phase crossover; ``phase_margin`` [rad] is the smallest at any gain crossover, ``inf``
    without one; frequencies in rad/s (``nan`` when there is no crossover);
    ``disk_margin`` is the symmetric disk margin α = 1/max|S − 1/2| (gain range
    [(2−α)/(2+α), (2+α)/(2−α)], phase ±2 atan(α/2)); ``vector_margin`` = min|1 + L|.
    """

    command: str
    gain_margin: float
    gain_crossover_frequency: float
    phase_margin: float
    phase_crossover_frequency: float
    disk_margin: float
    vector_margin: float

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "command"}


@dataclass(frozen=True)
class DesignReport:
    """The checks of a design, for the summary and the gain file.

    Attributes
    ----------
    poles : tuple of PoleInfo
        Closed-loop poles (plant with delay + controller), sorted by decreasing |z|.
    spectral_radius : float
        max |z| (< 1).
    regulator_poles, observer_poles : ndarray
        Poles of the state-feedback loop (with integrators) and of the estimator.
    margins : tuple of LoopMargins
        One per command.
    bandwidth : mapping of str to float
        -3 dB frequency [rad/s] of each reference → tracked output (nan if never below).
    resonances : ndarray
        The plant's undamped natural frequencies [rad/s], rigid modes removed.
    nyquist : float
        π / Ts [rad/s].
    regulator_residual, observer_residual : float
        Relative Riccati residuals (nan for pole placement).
    """

    poles: tuple[PoleInfo, ...]
    spectral_radius: float
    regulator_poles: np.ndarray
    observer_poles: np.ndarray
    margins: tuple[LoopMargins, ...]
    bandwidth: Mapping[str, float]
    resonances: np.ndarray
    nyquist: float
    regulator_residual: float
    observer_residual: float


@dataclass(frozen=True)
class DesignResult:
    """A finished design.

    Attributes
    ----------
    spec : DesignSpec
        What the design file asked for.
    plant : control.StateSpace
        The discrete design model (with ``u_prev_*`` states when delayed).
    controller : DiscreteController
    regulator : ServoDesign
    observer : KalmanDesign or the pole-placement design
    gains : GainSet
        What the gain file holds.
    report : DesignReport
    """

    spec: DesignSpec
    plant: control.StateSpace
    controller: DiscreteController
    regulator: Any
    observer: Any
    gains: GainSet
    report: DesignReport


# ---------------------------------------------------------------------------- weights
def design_weights(spec: DesignSpec, sys_d: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, R, N) on the design model's states and commands from the named maxima and weights.

    Bryson maxima give ``1/max²`` and add to explicit weights of the same name; a command
    weighs R, any other name is an output ``y = c x + d u`` (states included) that adds
    ``w cᵀc`` to Q, ``w cᵀd`` to N and ``w dᵀd`` to R
    (:func:`compliantctl.synthesis.build_weights`).
    """
    commands = list(spec.model.command_names)
    total: dict[str, float] = {}
    for name, w in list(bryson(spec.regulator.maxima).items()) + list(spec.regulator.weights.items()):
        total[name] = total.get(name, 0.0) + float(w)
    weights = build_weights(sys_d, inputs=commands,
                            outputs={k: v for k, v in total.items() if k not in commands},
                            input_weights={k: v for k, v in total.items() if k in commands})
    return weights.Q, weights.R, weights.N


def continuous_cost_to_discrete(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, n: np.ndarray,
                                ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact sampled weights of ∫₀^Ts [x; u]ᵀ [[Q, N], [Nᵀ, R]] [x; u] dt with u held (ZOH).

    With ``F = [[A, B], [0, 0]]``, ``Φ(t) = e^{Ft}`` and ``W = [[Q, N], [Nᵀ, R]]`` the sampled
    weight is ``W_d = ∫₀^Ts Φ(t)ᵀ W Φ(t) dt`` (the ``lqrd`` construction; Franklin, Powell &
    Workman, *Digital Control of Dynamic Systems*, §9.4.4). Van Loan's block exponential
    ``expm([[-Fᵀ, W], [0, F]] h)`` gives it for a short step h; stiff drives (a cable mode at
    -2e5 rad/s) overflow ``e^{-Fᵀ Ts}``, so h = Ts/2^k with ``‖F‖ h ≤ 1/2`` and the integral is
    doubled k times: ``W(2h) = W(h) + Φ(h)ᵀ W(h) Φ(h)``, ``Φ(2h) = Φ(h)²``.

    Returns
    -------
    Qd, Rd, Nd : ndarray
        Shapes (n, n), (m, m), (n, m).
    """
    nx, m = b.shape
    k = nx + m
    f = np.zeros((k, k))
    f[:nx, :nx], f[:nx, nx:] = a, b
    w = np.block([[q, n], [n.T, r]])
    norm = float(np.linalg.norm(f, 1)) * ts
    doublings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    h = ts / 2 ** doublings
    big = np.zeros((2 * k, 2 * k))
    big[:k, :k], big[:k, k:], big[k:, k:] = -f.T, w, f
    e = expm(big * h)
    phi = e[k:, k:]
    wd = phi.T @ e[:k, k:]
    for _ in range(doublings):
        wd = wd + phi.T @ wd @ phi
        phi = phi @ phi
    wd = (wd + wd.T) / 2
    return wd[:nx, :nx], wd[nx:, nx:], wd[:nx, nx:]


def _lqrd_weights(spec: DesignSpec, sys_d: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights of method ``lqrd``: the continuous Bryson cost sampled exactly."""
    model = spec.model
    sys_c = model.ss(list(model.output_names))
    commands = list(model.command_names)
    cmd_idx = [list(sys_c.input_labels).index(c) for c in commands]
    qc, rc, nc = design_weights(spec, sys_c)  # names are read off the continuous model the same way
    a, b = np.array(sys_c.A, dtype=float), np.array(sys_c.B, dtype=float)[:, cmd_idx]
    qd, rd, nd = continuous_cost_to_discrete(a, b, qc, rc, nc, spec.sample_time)
    if spec.delay_steps == 0:
        return qd, rd, nd
    # the applied command is u_prev: the sampled cost weighs [x; u_prev]; u[k] = u_prev[k+1]
    nx, m = qd.shape[0], rd.shape[0]
    q = np.block([[qd, nd], [nd.T, rd]])
    return q, _LQRD_DELAY_R * rd, np.zeros((nx + m, m))


# ---------------------------------------------------------------------------- observer
def _noise_model(spec: DesignSpec, sys_d: control.StateSpace) -> tuple[control.StateSpace, dict[str, float]]:
    """The design model with noise inputs where a delayed command enters the plant.

    With a computation delay the command input only loads ``u_prev``, a state the controller
    knows exactly; noise on the applied command enters the plant states through the column
    of ``u_prev`` in A instead. Returns the model and the variances by noise input name.
    """
    states = list(sys_d.state_labels)
    inputs = list(sys_d.input_labels)
    a, b = np.array(sys_d.A, dtype=float), np.array(sys_d.B, dtype=float)
    extra_cols, extra_names, variances = [], [], {}
    for name, std in spec.observer.process_noise.items():
        delayed = DELAY_STATE_PREFIX + name
        if delayed in states:
            col = a[:, states.index(delayed)].copy()
            col[states.index(delayed)] = 0.0
            extra_cols.append(col)
            extra_names.append(f"noise_{name}")
            variances[f"noise_{name}"] = std ** 2
        else:
            variances[name] = std ** 2
    if not extra_cols:
        return sys_d, variances
    b2 = np.hstack([b, np.array(extra_cols).T])
    d2 = np.hstack([np.array(sys_d.D, dtype=float), np.zeros((sys_d.noutputs, len(extra_cols)))])
    sys_n = control.ss(a, b2, np.array(sys_d.C, dtype=float), d2, dt=sys_d.dt, states=states,
                       inputs=inputs + extra_names, outputs=list(sys_d.output_labels), name=f"{sys_d.name}_noise")
    return sys_n, variances


def _observer(spec: DesignSpec, sys_d: control.StateSpace, regulator_poles: np.ndarray) -> Any:
    sensors = list(spec.sensors)
    if spec.observer.type == "kalman":
        sys_n, variances = _noise_model(spec, sys_d)
        return kalman(sys_n, sensors=sensors, process_noise=variances,
                      measurement_noise={s: v ** 2 for s, v in spec.sensors.items()}, form=spec.observer.form)
    poles = np.array(spec.observer.poles, dtype=complex) if spec.observer.poles is not None else None
    return place_observer(sys_d, sensors=sensors, poles=poles, speed_factor=spec.observer.speed_factor,
                          regulator_poles=regulator_poles, form=spec.observer.form)


# ---------------------------------------------------------------------------- checks
def closed_loop(sys_d: control.StateSpace, controller: DiscreteController, commands: list[str]) -> np.ndarray:
    """A of the loop plant (all its states, delay included) + controller, shape (n + nc, n + nc).

    Plant ``x⁺ = A x + B_u u``, ``y = C_s x + D_s u``; controller ``ξ⁺ = A_c ξ + B_y y + B_r r``,
    ``u = C_c ξ + D_y y + D_r r``; the algebraic loop ``(I − D_y D_s) u = C_c ξ + D_y C_s x`` is solved.
    """
    a_p, b_p = np.array(sys_d.A, dtype=float), np.array(sys_d.B, dtype=float)
    inputs, outputs = list(sys_d.input_labels), list(sys_d.output_labels)
    cmd = [inputs.index(c) for c in commands]
    sens = [outputs.index(s) for s in controller.measurements]
    bu = b_p[:, cmd]
    cs, ds = np.array(sys_d.C, dtype=float)[sens], np.array(sys_d.D, dtype=float)[sens][:, cmd]
    p = len(sens)
    ac, bcy, cc, dcy = controller.A, controller.B[:, :p], controller.C, controller.D[:, :p]
    m = len(cmd)
    lhs = np.eye(m) - dcy @ ds
    gx = np.linalg.solve(lhs, dcy @ cs)  # u = gx x + gc ξ
    gc = np.linalg.solve(lhs, cc)
    top = np.hstack([a_p + bu @ gx, bu @ gc])
    y_x, y_c = cs + ds @ gx, ds @ gc
    bottom = np.hstack([bcy @ y_x, ac + bcy @ y_c])
    return np.vstack([top, bottom])


def _pole_info(z: complex, ts: float) -> PoleInfo:
    mag = abs(z)
    if mag == 0:
        return PoleInfo(z=complex(z), magnitude=0.0, natural_frequency=math.inf, damping_ratio=1.0)
    s = complex(np.log(complex(z))) / ts
    wn = abs(s)
    zeta = -s.real / wn if wn > 0 else 1.0
    return PoleInfo(z=complex(z), magnitude=float(mag), natural_frequency=float(wn), damping_ratio=float(zeta))


def _grid(ts: float) -> np.ndarray:
    nyquist = math.pi / ts
    decades = math.log10(nyquist / GRID_LOW)
    return np.geomspace(GRID_LOW, nyquist * (1 - 1e-9), int(decades * GRID_POINTS_PER_DECADE) + 1)


def _freq_response(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, z: np.ndarray) -> np.ndarray:
    """H(z) = C (zI − A)⁻¹ B + D for each z, shape (nz, ny, nu) (eigen-decomposition free)."""
    n = a.shape[0]
    out = np.empty((z.size, c.shape[0], b.shape[1]), dtype=complex)
    eye = np.eye(n)
    for k, zk in enumerate(z):
        out[k] = c @ np.linalg.solve(zk * eye - a, b) + d
    return out


def _crossings(x: np.ndarray, values: np.ndarray) -> list[tuple[float, int]]:
    """Linear-interpolated sign changes of ``values`` over ``x``: (x*, index before)."""
    s = np.sign(values)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    out = []
    for i in idx:
        t = values[i] / (values[i] - values[i + 1])
        out.append((float(x[i] + t * (x[i + 1] - x[i])), int(i)))
    return out


def loop_margins(sys_d: control.StateSpace, controller: DiscreteController, commands: list[str]) -> tuple[
        LoopMargins, ...]:
    """Margins of the loop broken at each command in turn, the others closed (z = e^{jωTs}).

    The loop transfer ``L_j`` is minus the response from a signal injected at command j to the
    controller's command j, with the loop opened there; evaluated on a log grid of
    :data:`GRID_POINTS_PER_DECADE` points per decade from :data:`GRID_LOW` to Nyquist, with
    crossovers linearly interpolated between grid points.
    """
    ts = float(controller.Ts)
    a_p, b_p = np.array(sys_d.A, dtype=float), np.array(sys_d.B, dtype=float)
    inputs, outputs = list(sys_d.input_labels), list(sys_d.output_labels)
    cmd = [inputs.index(c) for c in commands]
    sens = [outputs.index(s) for s in controller.measurements]
    bu = b_p[:, cmd]
    cs, ds = np.array(sys_d.C, dtype=float)[sens], np.array(sys_d.D, dtype=float)[sens][:, cmd]
    p, m = len(sens), len(cmd)
    ac, bcy, cc, dcy = controller.A, controller.B[:, :p], controller.C, controller.D[:, :p]
    omega = _grid(ts)
    zs = np.exp(1j * omega * ts)
    result = []
    for j, name in enumerate(commands):
        # plant input u = u_loop + e_j v (v injected at j); controller output w; u_loop = w with w_j removed
        keep = np.eye(m)
        keep[j, j] = 0.0
        e_j = np.zeros((m, 1))
        e_j[j, 0] = 1.0
        # closed other loops: u = keep w + e_j v, w = cc ξ + dcy y, y = cs x + ds u
        lhs = np.eye(m) - keep @ dcy @ ds
        gx = np.linalg.solve(lhs, keep @ dcy @ cs)
        gc = np.linalg.solve(lhs, keep @ cc)
        gv = np.linalg.solve(lhs, e_j)
        a_l = np.vstack([np.hstack([a_p + bu @ gx, bu @ gc]),
                         np.hstack([bcy @ (cs + ds @ gx), ac + bcy @ ds @ gc])])
        b_l = np.vstack([bu @ gv, bcy @ ds @ gv])
        w_x, w_c, w_v = dcy @ (cs + ds @ gx), cc + dcy @ ds @ gc, dcy @ ds @ gv
        c_l = np.hstack([w_x, w_c])[j:j + 1]
        d_l = w_v[j:j + 1]
        loop = -_freq_response(a_l, b_l, c_l, d_l, zs)[:, 0, 0]
        mag = np.abs(loop)
        gain_margin, phase_cross = math.inf, math.nan
        for w_pc, i in _crossings(omega, loop.imag):
            re = np.interp(w_pc, omega[i:i + 2], loop.real[i:i + 2])
            if re < 0:
                gm = -1.0 / re
                if 1.0 < gm < gain_margin:
                    gain_margin, phase_cross = gm, w_pc
        phase_margin, gain_cross = math.inf, math.nan
        for w_gc, i in _crossings(omega, np.log(np.maximum(mag, 1e-300))):
            val = np.interp(w_gc, omega[i:i + 2], loop.real[i:i + 2]) + 1j * np.interp(
                w_gc, omega[i:i + 2], loop.imag[i:i + 2])
            pm = abs(float(np.angle(-val)))
            if pm < phase_margin:
                phase_margin, gain_cross = pm, w_gc
        sens_fn = 1.0 / (1.0 + loop)
        disk = 1.0 / float(np.max(np.abs(sens_fn - 0.5)))
        result.append(LoopMargins(command=name, gain_margin=float(gain_margin), gain_crossover_frequency=gain_cross,
                                  phase_margin=float(phase_margin), phase_crossover_frequency=phase_cross,
                                  disk_margin=disk, vector_margin=float(np.min(np.abs(1.0 + loop)))))
    return tuple(result)


def _bandwidth(sys_d: control.StateSpace, controller: DiscreteController, commands: list[str],
               a_cl: np.ndarray) -> dict[str, float]:
    """-3 dB frequency of each reference → its tracked output in closed loop [rad/s]."""
    refs = list(controller.references)
    if not refs:
        return {}
    b_p = np.array(sys_d.B, dtype=float)
    inputs, outputs = list(sys_d.input_labels), list(sys_d.output_labels)
    cmd = [inputs.index(c) for c in commands]
    sens = [outputs.index(s) for s in controller.measurements]
    p, m = len(sens), len(cmd)
    bu = b_p[:, cmd]
    cs, ds = np.array(sys_d.C, dtype=float)[sens], np.array(sys_d.D, dtype=float)[sens][:, cmd]
    dcy, bcr, dcr = controller.D[:, :p], controller.B[:, p:], controller.D[:, p:]
    lhs = np.eye(m) - dcy @ ds
    gr = np.linalg.solve(lhs, dcr)  # u = ... + gr r
    b_cl = np.vstack([bu @ gr, bcr + controller.B[:, :p] @ ds @ gr])
    ry = [outputs.index(r) for r in refs]
    c_y, d_y = np.array(sys_d.C, dtype=float)[ry], np.array(sys_d.D, dtype=float)[ry][:, cmd]
    n_p = sys_d.nstates
    # y_ref = c_y x + d_y u, u = gx x + gc ξ + gr r
    gx = np.linalg.solve(lhs, dcy @ cs)
    gc = np.linalg.solve(lhs, controller.C)
    c_cl = np.hstack([c_y + d_y @ gx, d_y @ gc])
    d_cl = d_y @ gr
    assert c_cl.shape[1] == a_cl.shape[0] and n_p <= a_cl.shape[0]
    omega = _grid(float(controller.Ts))
    h = _freq_response(a_cl, b_cl, c_cl, d_cl, np.exp(1j * omega * float(controller.Ts)))
    out = {}
    for i, name in enumerate(refs):
        mag = np.abs(h[:, i, i])
        ref = mag[0]
        below = np.nonzero(mag < ref / math.sqrt(2))[0]
        out[name] = float(omega[below[0]]) if below.size else math.nan
    return out


# ---------------------------------------------------------------------------- gain set
def flatten_parameters(params: Any, prefix: str = "") -> tuple[dict[str, Any], dict[str, str]]:
    """SI parameters of a frozen parameter object by dotted name, and its text labels.

    Numbers (finite) and tuples of numbers go to the first dict; strings (names, winding,
    electrical model) and catalog part names to the second. Catalog part data (motor,
    gearbox) are identified by name only: the plant file and its SHA-256 pin them.
    """
    values: dict[str, Any] = {}
    labels: dict[str, str] = {}
    if not is_dataclass(params):
        return values, labels
    for f in fields(params):
        v = getattr(params, f.name)
        key = f"{prefix}{f.name}"
        if f.name in ("motor", "gearbox") and v is not None and hasattr(v, "name"):
            labels[key] = str(v.name)
        elif is_dataclass(v):
            sub_v, sub_l = flatten_parameters(v, key + ".")
            values.update(sub_v)
            labels.update(sub_l)
        elif isinstance(v, bool):
            labels[key] = str(v)
        elif isinstance(v, (int, float)):
            if math.isfinite(float(v)):
                values[key] = float(v)
        elif isinstance(v, str):
            labels[key] = v
        elif isinstance(v, tuple) and v and all(isinstance(x, (int, float)) for x in v):
            values[key] = [float(x) for x in v]
    return values, labels


def _units(spec: DesignSpec, sys_d: control.StateSpace, controller: DiscreteController) -> dict[str, str]:
    base = spec.model.signal_units()
    units: dict[str, str] = {}
    for s in sys_d.state_labels:
        units[s] = base.get(s[len(DELAY_STATE_PREFIX):], "") if s.startswith(DELAY_STATE_PREFIX) else base[s]
    for name in list(spec.model.command_names) + list(spec.sensors) + list(spec.references):
        units[name] = base[name]
    for r in spec.references:
        units[REFERENCE_PREFIX + r] = base[r]
    for s in controller.states:
        if s.startswith(ESTIMATE_PREFIX):
            units[s] = units[s[len(ESTIMATE_PREFIX):]]
        elif s.startswith(INTEGRAL_PREFIX):
            units[s] = f"{base[s[len(INTEGRAL_PREFIX):]]}*s"
    return units


def _gain_set(spec: DesignSpec, sys_d: control.StateSpace, servo: Any, observer: Any,
              controller: DiscreteController, poles: np.ndarray, margins: tuple[LoopMargins, ...]) -> GainSet:
    states = tuple(sys_d.state_labels)
    commands = tuple(servo.inputs)
    integ = tuple(INTEGRAL_PREFIX + o for o in servo.integral_outputs)
    sensors = tuple(observer.sensors)
    refs = tuple(servo.references)
    obs_gain = observer.M if controller.form == "current" else observer.L
    labels = {"K": (commands, states), "Ki": (commands, integ), "L": (states, sensors), "Nx": (states, refs),
              "Nu": (commands, refs)}
    values, text = flatten_parameters(spec.model.params)
    metadata = {
        "toolbox_version": __version__,
        "name": spec.name,
        "plant": {"name": spec.model.name, "builder": spec.plant.builder, "electrical": spec.model.electrical,
                  "parameters": values, "labels": text, "operating_point": dict(spec.operating_point)},
        "design": {"regulator": spec.regulator.method, "observer": spec.observer.type,
                   "observer_form": controller.form, "discretization": spec.discretization},
        "units": _units(spec, sys_d, controller),
    }
    return GainSet(controller=controller, plant_file=Path(spec.plant.path).resolve(), plant_sha256=spec.plant.sha256,
                   design_file=Path(spec.path).resolve(), design_sha256=spec.sha256, sensors=sensors,
                   references=refs, K=servo.K, Ki=servo.Ki, L=obs_gain, Nx=servo.Nx, Nu=servo.Nu,
                   closed_loop_poles=poles, margins={m.command: m.as_dict() for m in margins}, labels=labels,
                   metadata=metadata)


# ---------------------------------------------------------------------------- pipeline
def design(spec: DesignSpec) -> DesignResult:
    """Design the controller a design file describes.

    Parameters
    ----------
    spec : DesignSpec
        From :func:`compliantctl.io.design_file.read_design`.

    Returns
    -------
    DesignResult
        Controller, gain set and report.

    Raises
    ------
    DesignError
        Uncontrollable or undetectable modes (named), unholdable references, or an unstable
        closed loop (with the offending poles).
    """
    model = spec.model
    commands = list(model.command_names)
    try:
        sys_d = discretize(model, spec.sample_time, method=spec.discretization, delay_steps=spec.delay_steps)
        if spec.regulator.method == "lqrd":
            q, r, nn = _lqrd_weights(spec, sys_d)
        else:
            q, r, nn = design_weights(spec, sys_d)
        integral = {o: 1.0 / v ** 2 for o, v in spec.regulator.integral.items()}
        if spec.regulator.method == "lqrd":
            # a continuous cost weighs the integrator state over each sample: Ts w (rectangle rule,
            # the integrator state is itself piecewise constant), consistent with the sampled Q, R
            integral = {o: w * spec.sample_time for o, w in integral.items()}
        servo = servo_lqr(sys_d, q, r, inputs=commands, references=list(spec.references), integral=integral, N=nn)
        observer = _observer(spec, sys_d, servo.poles)
        controller = assemble_controller(sys_d, servo, observer, form=spec.observer.form, name=spec.name)
    except DesignError as exc:  # say which design file the control-theoretic problem belongs to
        raise DesignError(f"{spec.path}: {exc}") from None
    a_cl = closed_loop(sys_d, controller, commands)
    poles = np.linalg.eigvals(a_cl)
    rho = float(np.max(np.abs(poles)))
    if not rho < 1.0:
        bad = sorted((p for p in poles if abs(p) >= 1.0), key=abs, reverse=True)
        raise DesignError(f"{spec.path}: the closed loop is unstable (spectral radius {rho:.6g}); poles on or outside "
                          f"the unit circle: {[complex(round(p.real, 6), round(p.imag, 6)) for p in bad]}. "
                          "Check the observer form against delay_steps and the sensor choice")
    margins = loop_margins(sys_d, controller, commands)
    bandwidth = _bandwidth(sys_d, controller, commands, a_cl)
    freqs = model.natural_frequencies()
    order = np.argsort(-np.abs(poles), kind="stable")
    report = DesignReport(
        poles=tuple(_pole_info(p, spec.sample_time) for p in poles[order]), spectral_radius=rho,
        regulator_poles=np.asarray(servo.poles), observer_poles=np.asarray(observer.poles), margins=margins,
        bandwidth=bandwidth, resonances=freqs[freqs > 1e-6 * max(freqs.max(), 1.0)],
        nyquist=math.pi / spec.sample_time, regulator_residual=float(servo.regulator.residual),
        observer_residual=float(getattr(observer, "residual", math.nan)),
    )
    gains = _gain_set(spec, sys_d, servo, observer, controller, poles, margins)
    return DesignResult(spec=spec, plant=sys_d, controller=controller, regulator=servo, observer=observer,
                        gains=gains, report=report)
