"""The compiled closed-loop run: sensors, controller, m Lawson–RK4 steps, logging.

See :mod:`compliantctl.verify.simulate` for the method. CasADi builds the scalar pieces of a
sample from the plant's :class:`~compliantctl.verify.engine.dynamics.Split`: the measurement with its
quantiser (``cc_meas``), the logged nonlinear signals (``cc_log``), the terms frozen over a
step (``cc_aux``), the remainder g (``cc_rem``) and the end-of-step projection (``cc_proj``).
With a C compiler they are generated to C with a driver that runs the whole run in one call
through ``ctypes``: the dense linear algebra (exponentials, the controller) in plain loops,
with an AVX2/FMA copy chosen at run time where the CPU has it, the scalar pieces where the
physics is. Libraries are kept by :mod:`compliantctl.compile_cache` (private, digest-checked)
under a digest of the structure and of these modules' source;
plant values, the step and the exponentials are inputs, so sweeps and other sample times
reuse the code. Without a compiler CasADi's virtual machine evaluates the same arithmetic as
one SX function per sample over chunks of samples (``mapaccum``). Outputs that are linear rows
of the model (frames, centre of mass, ZMP) are not in the loop: one matrix product over the
logged run gives them (:class:`LinearRows`).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import expm

from ...compile_cache import CompileCacheWarning, c_compiler, compiled_library, source_digest
from ...errors import CompileError, ScenarioError, SignalNameError
from .dynamics import ParameterPack, actuator_split, output_rows
from .nonlinear_plant import NonlinearPlant
from .sensors import quantize
from .trajectory import COMPUTED_SUFFIX, MEASURED_PREFIX

__all__ = ["Program", "LinearRows", "build_program", "exponentials", "half_step_exponentials", "LOAD_POINTS"]

_CHUNK = 250
#: Up to this many substeps are inlined into one SX graph; more run as a compiled loop.
_INLINE_SUBSTEPS = 4
#: Points per substep of the load average.
LOAD_POINTS = 16


@dataclass(frozen=True)
class Program:
    """The compiled (or VM) chunk function and what its log rows are."""

    function: Any
    log_names: tuple[str, ...]
    chunk: int
    backend: str


@dataclass(frozen=True)
class LinearRows:
    """Outputs that are linear rows of the model: y = C x_model + D [u; d], computed after the run.

    One matrix product over the whole run (BLAS) instead of scalar code at every sample.
    """

    names: tuple[str, ...]
    c: np.ndarray
    d: np.ndarray

    def evaluate(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """The rows y = C x_model + D [u; d] at every logged sample.

        Parameters
        ----------
        states : ndarray, shape (N, ≥ nx_model)
            Logged states (SI); the first ``nx_model`` columns are the linear model's states.
        inputs : ndarray, shape (N, nu + nd)
            Logged commands and disturbances [u; d] (SI).

        Returns
        -------
        ndarray, shape (N, len(names))
            The outputs, in the order of :attr:`names` (SI).
        """
        out = states[:, :self.c.shape[1]] @ self.c.T
        if np.any(self.d):  # most rows have no feedthrough
            out = out + inputs @ self.d.T
        return out


def build_program(plant: NonlinearPlant, controller: Any, substeps: int, meas_names: tuple[str, ...],
                   quanta: np.ndarray, backend: str, dynamics: Any = None) -> tuple[Program, np.ndarray, "LinearRows"]:
    """The run of ``plant`` under ``controller`` with ``substeps`` steps per sample, and its values.

    ``dynamics`` is a :func:`~compliantctl.verify.engine.dynamics.actuator_split`-like builder of the
    plant's :class:`~compliantctl.verify.engine.dynamics.Split` (the full nonlinear legs, see
    :mod:`compliantctl.verify.legs.simulation`). Programs are kept in the process by a digest
    of the structure (not of the plant's values, which are an input). When the builder can
    (its ``values_only`` attribute, as :func:`~compliantctl.verify.engine.dynamics.actuator_split`),
    the plant's values are first collected by a values-only pass over the same builders
    (:class:`~compliantctl.verify.engine.dynamics.ParameterPack` with ``symbolic=False``: no
    CasADi graph); only when no program of that structure is at hand is the graph built. The
    linear part is re-discretised (one exponential, :func:`half_step_exponentials`) for every
    plant: the values of a sweep run change it.

    Parameters
    ----------
    plant : NonlinearPlant
        The plant with its step h = T_s/m [s] (:func:`~compliantctl.verify.engine.nonlinear_plant.nonlinear_plant`).
    controller : DiscreteController
        State-space controller (A, B, C, D, ``delay_steps``, ``measurements``, ``references``).
    substeps : int
        Plant steps m per controller sample.
    meas_names : tuple of str
        Plant outputs the controller measures, in its order.
    quanta : ndarray, shape (len(meas_names),)
        Quantisation step of each measurement (its SI unit; 0: none).
    backend : {"auto", "compiled", "casadi"}
        Generated C (``"auto"`` falls back to CasADi's VM without a compiler or when the
        build fails) or CasADi's virtual machine.
    dynamics : callable, optional
        Builder of the plant's split, ``(plant, pack, x, u, d) -> Split``; default
        :func:`~compliantctl.verify.engine.dynamics.actuator_split`.

    Returns
    -------
    program : Program
        The chunk function, the names of its log rows, the chunk length and the backend used.
    values : ndarray
        The numeric parameter vector the program reads (:meth:`ParameterPack.numeric`).
    linear_rows : LinearRows
        The outputs computed after the run by one matrix product.

    Raises
    ------
    SignalNameError
        When the controller measures a signal the plant does not output.
    ScenarioError
        With ``backend="compiled"`` and no C compiler, or a failed build.
    """
    builder = dynamics or actuator_split
    if REUSE_COMPILED_STEP and getattr(builder, "values_only", False):
        # the values-only pass: the same registrations, no graph; the program is at hand when
        # a plant of this structure ran before in this process (a sweep's later runs)
        pack = ParameterPack(symbolic=False)
        parts = _assemble(plant, controller, substeps, meas_names, quanta, builder, pack)
        program = _PROGRAMS.get((parts.key, backend))
        if program is not None:
            return program, pack.numeric(), parts.linear_rows
    pack = ParameterPack()
    parts = _assemble(plant, controller, substeps, meas_names, quanta, builder, pack)
    program = _PROGRAMS.get((parts.key, backend))
    if program is None:
        pieces, sizes = parts.pieces, parts.sizes
        runner, used = _compile(pieces, sizes, parts.key, backend, lambda: _sample_function(
            pieces, sizes, *parts.loop_symbols).mapaccum("chunk", _CHUNK, 3))
        program = Program(runner, parts.log_names, _CHUNK, used)
        _PROGRAMS[(parts.key, backend)] = program
    return program, pack.numeric(), parts.linear_rows


#: False: every run builds the CasADi graph again to collect its plant values (the path before
#: the values-only pass; tests compare the two bit for bit).
REUSE_COMPILED_STEP = True


@dataclass(frozen=True)
class _Assembly:
    """What one pass over a plant's builders gives: the program's key and, when symbolic, its pieces."""

    key: str
    log_names: tuple[str, ...]
    linear_rows: LinearRows
    sizes: dict
    pieces: dict
    loop_symbols: tuple


def _assemble(plant: NonlinearPlant, controller: Any, substeps: int, meas_names: tuple[str, ...],
              quanta: np.ndarray, builder: Any, pack: ParameterPack) -> _Assembly:
    """Register the run's values with ``pack`` and, with a symbolic pack, build the program's pieces."""
    import casadi  # casadi (~90 ms to import): its version keys the program (already imported by a sweep's first run)
    ca = pack.ca  # casadi, or the values-only stand-in (no graph)
    model = plant.model
    nx, nu, nd = len(plant.state_names), len(model.command_names), len(model.disturbance_names)
    nc, nm, nr = len(controller.states), len(meas_names), len(controller.references)
    n = model.n_coordinates
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    d = ca.SX.sym("d", nd)
    split = builder(plant, pack, x, u, d)
    sig = split.signals
    # stick-slip friction (see nonlinear_plant): while a motor slides, its Coulomb force
    # -F_c sign(v0) is constant over the step and goes into the RK4 part (4th order); when it
    # starts at rest or reverses, the step is corrected by the implicit impulse of `project`
    sticking = [j for j, dr in enumerate(plant.drives)
                if dr.coulomb_torque > 0 and plant.options.friction_model == "stick_slip"]
    signs = ca.SX.sym("sgn", len(sticking))
    slide = ca.SX(nx - n, 1)
    for k, j in enumerate(sticking):
        ci = plant.drives[j].coordinate
        col = pack.matrix(f"drive{j}_jinv_col", plant.inertia_inv[:, ci].reshape(-1, 1))
        force = -pack.scalar(f"drive{j}_Fc_slide", plant.drives[j].coulomb_torque) * signs[k]
        slide = slide + ca.vertcat(col * force, ca.SX(nx - 2 * n, 1))
    aux = ca.vertcat(signs, split.aux)
    x0 = ca.SX.sym("x0", nx)  # the step's start (the mid-point prediction is `x`)
    aux_value = ca.vertcat(*[ca.sign(x0[n + plant.drives[j].coordinate]) for j in sticking], split.aux_at)

    # linear rows only where the loop needs them (measured); the others come after the run
    outs = output_rows(plant, pack, x, u, d, sig, linear=set(meas_names))
    missing = [m for m in meas_names if m not in outs]
    if missing:
        raise SignalNameError(f"controller measures {missing}, which plant {model.name!r} does not output; "
                              f"outputs: {sorted(set(outs) | set(plant.model.signals()))}")
    linear_rows = linear_output_rows(plant, sig)
    logged = tuple(k for k in outs if k not in plant.state_names and k not in linear_rows.names)
    # sample function pieces
    xs = ca.SX.sym("xs", nx)
    up = ca.SX.sym("up", nu)
    w = ca.SX.sym("w", nm)
    d0 = ca.SX.sym("d0", nd)
    pack.flag("quanta", tuple(quanta > 0))
    qv = pack.matrix("quanta", quanta.reshape(-1, 1)) if nm else ca.SX(0, 1)
    pack.flag("delay", int(controller.delay_steps))
    p_now = pack.vector()
    y_fn = ca.Function("measured", [x, u, d, p_now], [ca.vertcat(*[outs[k] for k in meas_names]) if nm else ca.SX(0, 1)])
    y = y_fn(xs, up, d0, p_now) + w
    meas = ca.vertcat(*[quantize(y[i], qv[i], ca.floor) if quanta[i] > 0 else y[i] for i in range(nm)]) \
        if nm else ca.SX(0, 1)
    log_expr = ca.vertcat(*[outs[k] for k in logged]) if logged else ca.SX(0, 1)
    # the end-of-step projections (see nonlinear_plant): current limit, stick-slip impulse
    x1 = ca.SX.sym("x1", nx)
    x_proj = _projection(plant, pack, x0, x1, sticking)
    # the linear part's exponentials and the controller, dense and last in the values: the C
    # driver's loops read them there
    a_lin, b_lin = plant.linear_part()
    lin_offset = pack.offset()
    h, eh, p1, p2 = pack.group("linear_part", (a_lin.shape, b_lin.shape, a_lin.tobytes(), b_lin.tobytes(), plant.step),
                               lambda: _linear_part(pack, a_lin, b_lin, plant.step))
    shapes = (("ctrl_A", controller.A, nc, nc), ("ctrl_B", controller.B, nc, nm + nr),
              ("ctrl_C", controller.C, nu, nc), ("ctrl_D", controller.D, nu, nm + nr))
    ctrl_key = tuple((nm_, rows, cols, np.asarray(mat, dtype=float).tobytes()) for nm_, mat, rows, cols in shapes)
    ctrl = pack.group("controller", ctrl_key, lambda: tuple(
        pack.dense(nm_, np.reshape(mat, (rows, cols))) for nm_, mat, rows, cols in shapes))
    p_all = pack.vector()
    meas_fn = ca.Function("cc_meas", [xs, up, p_all, w, d0], [ca.densify(meas)])
    log_fn = ca.Function("cc_log", [x, u, p_all, d], [ca.densify(log_expr)])
    aux_fn = ca.Function("cc_aux", [x0, x, p_all], [ca.densify(aux_value)])
    g_fn = ca.Function("cc_rem", [x, u, d, p_all, aux], [ca.densify(split.remainder + slide)])
    proj = ca.Function("cc_proj", [x0, x1, p_all], [ca.densify(x_proj)])
    # (the sizes serve the compiler only: a values-only pass leaves the aux count open)
    sizes = {"NX": nx, "NQ": n, "NCX": nc, "NU": nu, "NR": nr, "NM": nm, "ND": nd,
             "NA": int(aux.numel()) if pack.symbolic else -1,
             "NNL": len(logged), "MSUB": int(substeps), "LIN_OFFSET": lin_offset,
             "DELAY": int(controller.delay_steps > 0)}
    sizes["NLOG"] = nx + 2 * nu + nm + len(logged)
    log_names = (plant.state_names + tuple(model.command_names) + logged
                 + tuple(MEASURED_PREFIX + m for m in meas_names)
                 + tuple(c + COMPUTED_SUFFIX for c in model.command_names))
    rest = (substeps, nm, nr, nc, nx, nu, nd, logged, linear_rows.names, meas_names, casadi.__version__, _CHUNK,
            _engine_source_hash())
    key = _structure_key(pack.signature, rest)
    pieces = {"meas": meas_fn, "log": log_fn, "aux": aux_fn, "rem": g_fn, "proj": proj}
    return _Assembly(key=key, log_names=log_names, linear_rows=linear_rows, sizes=sizes, pieces=pieces,
                     loop_symbols=(h, eh, p1, p2, ctrl, p_all))




#: Program keys by structure, in this process (a sweep's runs share one structure: its repr and
#: digest are computed once, not per run).
_KEYS: dict[tuple, str] = {}


#: The last structure keyed: (signature, rest, key). A sweep's runs have one structure, and their
#: signatures share most entries (the replayed value groups'): comparing with the last one is
#: mostly identity checks, where hashing a signature walks every entry.
_LAST_KEY: list[tuple[tuple, tuple, str]] = []


def _structure_key(signature: list, rest: tuple) -> str:
    """The program key: the first 20 hex digits of the SHA-256 of ``repr((signature, *rest))`` (stable across processes)."""
    signature_t = tuple(signature)
    try:
        if _LAST_KEY and _LAST_KEY[0][1] == rest and _LAST_KEY[0][0] == signature_t:
            return _LAST_KEY[0][2]
    except (TypeError, ValueError):  # an entry without a plain ==: digest it
        pass
    key = _digested_structure(signature_t, rest)
    _LAST_KEY[:] = [(signature_t, rest, key)]
    return key


def _digested_structure(signature: tuple, rest: tuple) -> str:
    try:
        known = _KEYS.get((signature, rest))
    except TypeError:  # an unhashable entry: digest it every time
        known = None
    if known is None:
        known = hashlib.sha256(repr((list(signature),) + rest).encode()).hexdigest()[:20]
        try:
            _KEYS[(signature, rest)] = known
        except TypeError:
            pass
    return known


def linear_output_rows(plant: NonlinearPlant, sig: dict) -> LinearRows:
    """The model outputs the nonlinear plant leaves linear (frames, COM, ZMP, ...; see ``output_rows``).

    Parameters
    ----------
    plant : NonlinearPlant
        The plant; its ``model.signals()`` gives each output's C and D rows.
    sig : dict
        The signals the nonlinear split computes (:attr:`Split.signals`): those and the
        states are left out.

    Returns
    -------
    LinearRows
        The remaining outputs with C (over the model's states) and D (over [u; d]).
    """
    model = plant.model
    names, cs, ds = [], [], []
    # only these rows are computed (a sweep run's changed model has none at hand)
    rows = model.signals([name for name in model.output_names if name not in sig and name not in plant.state_names])
    for name, s in rows.items():
        names.append(name)
        cs.append(np.asarray(s.c, dtype=float).ravel())
        ds.append(np.asarray(s.d, dtype=float).ravel())
    nxm, ncu = len(model.state_names), len(model.command_names) + len(model.disturbance_names)
    return LinearRows(tuple(names), np.array(cs).reshape(len(names), nxm), np.array(ds).reshape(len(names), ncu))


def _linear_part(pack: ParameterPack, a_lin: np.ndarray, b_lin: np.ndarray, step: float) -> tuple:
    """Register the step h and the exponentials e^{Ah/2}, Φ(h/2), Φ(h) (dense: the C driver's loops read them)."""
    ex_half, ph_half, ph_full = half_step_exponentials(a_lin, b_lin, step)
    h = pack.dense("step", [[step]])[0, 0]  # an input, not a constant: the code serves any T_s/m
    eh = pack.dense("exp_half", ex_half)
    return h, eh, pack.dense("phi_half", ph_half), pack.dense("phi_full", ph_full)


def _projection(plant: NonlinearPlant, pack: ParameterPack, x: Any, x_next: Any, sticking: list[int]) -> Any:
    """x at the end of a step after the current limit and the stick-slip impulse (see nonlinear_plant)."""
    ca = pack.ca  # casadi, or the values-only stand-in (no graph)
    n, nx = plant.model.n_coordinates, len(plant.state_names)
    limited = [j for j, dr in enumerate(plant.drives) if plant.has_currents and math.isfinite(dr.peak_current)]
    if not (limited or sticking):
        return x_next
    # the values first (a sweep run's drawn plant changes them: the holding currents, J^-1), then
    # the expressions, a group keyed by the structure alone (a values-only pass replays it)
    ipk = [pack.scalar(f"drive{j}_ipeak_projection", plant.drives[j].peak_current) for j in limited]
    # velocity change one step of Coulomb friction can make: h F_c (J^-1)_mm
    dv = [pack.scalar(f"drive{j}_friction_impulse",
                      plant.step * plant.drives[j].coulomb_torque * plant.inertia_inv[plant.drives[j].coordinate,
                                                                                       plant.drives[j].coordinate])
          for j in sticking]
    i0 = [pack.scalar(f"drive{j}_i0_projection", plant.drives[j].holding_current) for j in limited]
    hstep = pack.scalar("step_projection", plant.step)
    coordinates = tuple(plant.drives[j].coordinate for j in sticking)
    return pack.group("projection", (n, nx, tuple(limited), coordinates), lambda: _projected(
        ca, n, nx, x, x_next, limited, coordinates, ipk, dv, i0, hstep))


def _projected(ca: Any, n: int, nx: int, x: Any, x_next: Any, limited: list[int], coordinates: tuple[int, ...],
               ipk: list, dv: list, i0: list, hstep: Any) -> Any:
    """The expressions of :func:`_projection` from its registered values (reads no plant value)."""
    parts = [x_next[i] for i in range(nx)]
    # projection onto the current limit: the total i0 + Δi within ±i_peak (the state is Δi)
    for jj, lim, hold in zip(limited, ipk, i0):
        parts[2 * n + jj] = ca.fmin(ca.fmax(parts[2 * n + jj], -lim - hold), lim - hold)
    for ci, thr in zip(coordinates, dv):
        s0, v1 = ca.sign(x[n + ci]), parts[n + ci]
        sliding_on = ca.logic_and(s0 != 0, ca.sign(v1) == s0)
        # started at rest: the implicit impulse on the free velocity (no sliding force was
        # applied): stick, or slide slower by thr; a motor at rest at both ends did not move
        removed0 = ca.fmin(ca.fmax(v1, -thr), thr)
        v_rest = v1 - removed0
        q_rest = ca.if_else(v_rest == 0, x[ci], parts[ci] - 0.5 * hstep * removed0)
        # reversed: the velocity, linear over the step, crossed zero at the fraction
        # theta = v0/(v0 - v1); the motor stopped there (having moved v0 theta h/2), then
        # the rest of the step starts from rest with the implicit impulse over (1 - theta) h
        v0 = x[n + ci]
        theta = v0 / (v0 - v1 + (v0 == v1))
        q_stop = x[ci] + 0.5 * v0 * theta * hstep
        gain = (v1 + s0 * thr - v0) * (1 - theta)  # velocity the other forces add after the stop
        removed1 = ca.fmin(ca.fmax(gain, -thr * (1 - theta)), thr * (1 - theta))
        v_rev = gain - removed1
        q_rev = q_stop + 0.5 * v_rev * (1 - theta) * hstep
        parts[n + ci] = ca.if_else(sliding_on, v1, ca.if_else(s0 == 0, v_rest, v_rev))
        parts[ci] = ca.if_else(sliding_on, parts[ci], ca.if_else(s0 == 0, q_rest, q_rev))
    return ca.vertcat(*parts)


def _sample_function(pieces: dict, sizes: dict, h: Any, eh: Any, p1: Any, p2: Any, ctrl: tuple,
                     p_all: Any) -> Any:
    """One sample as a CasADi function (the VM backend): sensors, controller, m Lawson-RK4 steps, log.

    Lawson-RK4 on the remainder g = f - A x - B c, with the linear part exact:
    x(t+h) = e^{Ah} x + Φ(h) c + ∫ e^{A(t+h-s)} g ds, c = [u; d] held over the step. The
    compiled backend runs the same arithmetic in the C driver (:data:`_DRIVER`).
    """
    import casadi as ca  # casadi (~90 ms to import): only when a plant is built symbolically (start-up time)
    nx, nq, nu, nd, nm = sizes["NX"], sizes["NQ"], sizes["NU"], sizes["ND"], sizes["NM"]
    m = sizes["MSUB"]
    meas_fn, log_fn, aux_fn, g_fn, proj = (pieces[k] for k in ("meas", "log", "aux", "rem", "proj"))
    x, u, dd = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("d", nd)
    c = ca.vertcat(u, dd)
    zq = ca.SX(nq, 1)
    ex0 = ca.mtimes(eh, x)
    xm = ex0 + ca.mtimes(p1, c)
    a = aux_fn(x, xm, p_all)
    g1 = ca.vertcat(zq, g_fn(x, u, dd, p_all, a))
    eg1 = ca.mtimes(eh, g1)
    g2 = ca.vertcat(zq, g_fn(xm + h / 2 * eg1, u, dd, p_all, a))
    g3 = ca.vertcat(zq, g_fn(xm + h / 2 * g2, u, dd, p_all, a))
    forced_full = ca.mtimes(p2, c)
    g4 = ca.vertcat(zq, g_fn(ca.mtimes(eh, ex0 + h * g3) + forced_full, u, dd, p_all, a))
    x_next = ca.mtimes(eh, ex0 + h / 6 * eg1 + h / 3 * (g2 + g3)) + forced_full + h / 6 * g4
    sub = ca.Function("substep", [x, u, dd, p_all], [proj(x, x_next, p_all)])
    a_c, b_c, c_c, d_c = ctrl

    def pre(xs, xc, up, r, w, d0):
        meas = meas_fn(xs, up, p_all, w, d0)
        v = ca.vertcat(meas, r)
        u_new = ca.mtimes(c_c, xc) + ca.mtimes(d_c, v)
        ua = up if sizes["DELAY"] else u_new
        log = ca.vertcat(xs, ua, log_fn(xs, ua, p_all, d0), meas, u_new)
        return ca.mtimes(a_c, xc) + ca.mtimes(b_c, v), u_new, ua, log

    xs, xc, up = ca.SX.sym("xs", nx), ca.SX.sym("xc", sizes["NCX"]), ca.SX.sym("up", nu)
    r, w, dseq = ca.SX.sym("r", sizes["NR"]), ca.SX.sym("w", nm), ca.SX.sym("dseq", nd * m)
    if m <= _INLINE_SUBSTEPS:  # one flat SX graph: fastest in the VM
        xc_n, u_n, ua_n, log = pre(xs, xc, up, r, w, dseq[:nd])
        xk = xs
        for j in range(m):
            xk = sub(xk, ua_n, dseq[j * nd:(j + 1) * nd], p_all)
        return ca.Function("sample", [xs, xc, up, p_all, r, w, dseq], [ca.densify(o) for o in (xk, xc_n, u_n, log)])
    pre_fn = ca.Function("pre", [xs, xc, up, p_all, r, w, dseq], list(pre(xs, xc, up, r, w, dseq[:nd])))
    mx = [ca.MX.sym(nm_, sh.shape[0]) for nm_, sh in (("xs", xs), ("xc", xc), ("up", up), ("p", p_all),
                                                    ("r", r), ("w", w), ("dseq", dseq))]
    xc_n, u_n, ua_n, log = pre_fn(*mx)
    xk = sub.fold(m)(mx[0], ua_n, ca.reshape(mx[6], nd, m), mx[3])
    return ca.Function("sample", mx, [ca.densify(o) for o in (xk, xc_n, u_n, log)])


_PROGRAMS: dict[tuple[str, str], Program] = {}


@functools.cache
def _engine_source_hash() -> str:
    """Digest of the modules that shape the generated code (a changed engine never reuses a stale library)."""
    return source_digest("verify/engine/compiled_run.py", "verify/engine/dynamics.py", "verify/engine/nonlinear_plant.py", "verify/engine/sensors.py",
                         "verify/legs/simulation.py", "verify/legs/double_support.py", "verify/legs/adam.py",
                         "legs/fast_dynamics.py", "legs/actuators.py", "parts/stiffness.py", "parts/backlash.py",
                         "parts/cogging.py")


def exponentials(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """e^{A τ} and ∫₀^τ e^{A s} ds B from one exponential of [[A, B], [0, 0]] τ (Van Loan).

    Parameters
    ----------
    a : ndarray, shape (n, n)
        State matrix A (SI: its entries' units follow the states').
    b : ndarray, shape (n, m)
        Input matrix B (SI).
    tau : float
        Time step τ [s].

    Returns
    -------
    exp_a : ndarray, shape (n, n)
        e^{A τ} [-].
    phi : ndarray, shape (n, m)
        ∫₀^τ e^{A s} ds B (the zero-order-hold input matrix, SI).
    """
    n, m = b.shape
    block = np.zeros((n + m, n + m))  # [[A, B], [0, 0]] put in place (np.block's checks cost more than the fill)
    block[:n, :n] = a
    block[:n, n:] = b
    e = expm(block * tau)
    return e[:n, :n], e[:n, n:]


def half_step_exponentials(a: np.ndarray, b: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """e^{A h/2}, Φ(h/2) and Φ(h) of one integration step h from one matrix exponential.

    Φ(τ) = ∫₀^τ e^{A s} ds B. The half step comes from :func:`exponentials` (Van Loan); the
    full step's input matrix from it by the semigroup property,
    Φ(h) = Φ(h/2) + e^{A h/2} Φ(h/2) (the integral split at h/2): one squaring of the block
    exponential, as the scaling and squaring inside ``expm`` itself does, instead of a second
    exponential.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        State matrix A (SI: its entries' units follow the states').
    b : ndarray, shape (n, m)
        Input matrix B (SI).
    step : float
        Integration step h [s].

    Returns
    -------
    exp_half : ndarray, shape (n, n)
        e^{A h/2} [-].
    phi_half : ndarray, shape (n, m)
        Φ(h/2) (SI).
    phi_full : ndarray, shape (n, m)
        Φ(h) (SI).
    """
    exp_half, phi_half = exponentials(a, b, step / 2)
    return exp_half, phi_half, phi_half + exp_half @ phi_half


#: Put before the generated code: CasADi emits fmin/fmax, which are library calls in C (their
#: NaN rules keep the compiler from inlining them); inline comparisons instead (a NaN still
#: propagates to the state, where the driver stops the run).
_PRELUDE = r"""#include <math.h>
static inline double cc_fmin(double a, double b) { return a < b ? a : b; }
static inline double cc_fmax(double a, double b) { return a > b ? a : b; }
#define fmin cc_fmin
#define fmax cc_fmax
"""

_DRIVER = r"""
/* compliantctl driver: the whole run in C, one call from Python (no per-sample overhead).
   Per sample: cc_meas (sensors), the controller's dense products, cc_log (nonlinear signals); per step the Lawson-RK4 combination of
   _sample_function with the dense exponentials in plain loops, cc_aux (terms frozen over the
   step), four cc_rem (the remainder), cc_proj (current limit, stick-slip impulse). */
#pragma GCC optimize("O3")
#include <math.h>
#define NG (NX - NQ)
#define NCU (NU + ND)
#define NV (NM + NR)
#define TMP (NX > NCX ? (NX > NU ? NX : NU) : (NCX > NU ? NCX : NU))
#define CC_BLOCK 8
/* the block of samples k - k % CC_BLOCK .. k into the log */
#define CC_FLUSH(k) do { \
    long long k0_ = (k) - (k) % CC_BLOCK; int s_, c_ = (int)((k) - k0_) + 1, j_; \
    if (c_ == CC_BLOCK) { \
      for (s_ = 0; s_ < NLOG; ++s_) for (j_ = 0; j_ < CC_BLOCK; ++j_) log[s_ * n + k0_ + j_] = blk[j_ * NLOG + s_]; \
    } else { \
      for (s_ = 0; s_ < NLOG; ++s_) for (j_ = 0; j_ < c_; ++j_) log[s_ * n + k0_ + j_] = blk[j_ * NLOG + s_]; \
    } \
  } while (0)
/* y = A x, A (nr x nc) column-major with leading dimension lda, inlined where it is called: the
   sizes are the constants above, so each product is a loop of known length. The run is compiled
   twice, plain and (x86-64, GCC) for AVX2 + FMA with each y_i += a_ik x_k one fused multiply-add;
   the copy is picked at the start of a run when the CPU has both. The library is built with
   -ffp-contract=off: no other product is fused, in either copy. */
static inline __attribute__((always_inline)) void cc_mv_plain(int nr, int nc, const double* restrict a, int lda,
                                                             const double* restrict x, double* restrict y) {
  int i, k;
  for (i = 0; i < nr; ++i) y[i] = 0.0;
  for (k = 0; k < nc; ++k) {
    const double xk = x[k], *col = a + (long)k * lda;
    for (i = 0; i < nr; ++i) y[i] += col[i] * xk;
  }
}
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define CC_HAVE_AVX2 1
__attribute__((target("avx2,fma"))) static inline __attribute__((always_inline)) void cc_mv_avx2(
    int nr, int nc, const double* restrict a, int lda, const double* restrict x, double* restrict y) {
  int i, k;
  for (i = 0; i < nr; ++i) y[i] = 0.0;
  for (k = 0; k < nc; ++k) {
    const double xk = x[k], *col = a + (long)k * lda;
    for (i = 0; i < nr; ++i) y[i] = __builtin_fma(col[i], xk, y[i]);
  }
}
#endif
"""

#: One copy of the run; ``CC_TARGET`` and ``CC_COPY`` are its target attribute and name (:func:`_driver`).
_RUN_COPY = r"""
CC_TARGET static int cc_run_CC_COPY(long long n, const double* x0, const double* xc0, const double* up0,
                                   const double* p, const double* r, const double* w, const double* d, double* log) {
  double x[NX + 1], xc[NCX + 1], up[NU + 1], xcn[NCX + 1], un[NU + 1], ua[NU + 1], c[NCU + 1];
  double ex0[NX + 1], xm[NX + 1], X[NX + 1], eg1[NX + 1], ff[NX + 1], xn[NX + 1];
  double g1[NG + 1], g2[NG + 1], g3[NG + 1], g4[NG + 1], a[NA + 1], v[NV + 1];
  double tmp[TMP + 1];
  /* the log is signal by signal (signal s of sample k at log[s * n + k]); the samples are gathered
     CC_BLOCK at a time, sample by sample (signal s of sample k at blk[(k % CC_BLOCK) * NLOG + s]),
     and written out a block at a time: one store per signal and sample would touch NLOG pages per
     sample */
  double blk[NLOG * CC_BLOCK];
  const casadi_real* arg[SZ_ARG + 1]; casadi_real* res[SZ_RES + 1];
  casadi_int iw[SZ_IW + 1]; casadi_real wk[SZ_W + 1];
  const double h = p[LIN_OFFSET], *E = p + LIN_OFFSET + 1, *P1 = E + NX * NX, *P2 = P1 + NX * NCU;
  const double *Ac = P2 + NX * NCU, *Bc = Ac + NCX * NCX, *Cc = Bc + NCX * NV, *Dc = Cc + NU * NCX;
  long long k; int i, j;
  for (i = 0; i < NX; ++i) x[i] = x0[i];
  for (i = 0; i < NCX; ++i) xc[i] = xc0[i];
  for (i = 0; i < NU; ++i) up[i] = up0[i];
  for (k = 0; k < n; ++k) {
    double* row = blk + (k % CC_BLOCK) * NLOG;
    const double* d0 = d + k * ND * MSUB;
    arg[0] = x; arg[1] = up; arg[2] = p; arg[3] = w + k * NM; arg[4] = d0; res[0] = v;
    if (cc_meas(arg, res, iw, wk, 0)) return -1;
    for (i = 0; i < NR; ++i) v[NM + i] = r[k * NR + i];
    /* the controller: u = C xc + D v, xc+ = A xc + B v */
    cc_mv_CC_COPY(NU, NCX, Cc, NU, xc, un); cc_mv_CC_COPY(NU, NV, Dc, NU, v, tmp);
    for (i = 0; i < NU; ++i) un[i] += tmp[i];
    cc_mv_CC_COPY(NCX, NCX, Ac, NCX, xc, xcn); cc_mv_CC_COPY(NCX, NV, Bc, NCX, v, tmp);
    for (i = 0; i < NCX; ++i) xcn[i] += tmp[i];
    for (i = 0; i < NU; ++i) ua[i] = DELAY ? up[i] : un[i];
    for (i = 0; i < NX; ++i) row[i] = x[i];
    for (i = 0; i < NU; ++i) row[NX + i] = ua[i];
    arg[0] = x; arg[1] = ua; arg[2] = p; arg[3] = d0; res[0] = row + NX + NU;
    if (cc_log(arg, res, iw, wk, 0)) return -1;
    for (i = 0; i < NM; ++i) row[NX + NU + NNL + i] = v[i];
    for (i = 0; i < NU; ++i) row[NX + NU + NNL + NM + i] = un[i];
    for (j = 0; j < MSUB; ++j) {
      const double* dj = d + (k * MSUB + j) * ND;
      for (i = 0; i < NU; ++i) c[i] = ua[i];
      for (i = 0; i < ND; ++i) c[NU + i] = dj[i];
      cc_mv_CC_COPY(NX, NX, E, NX, x, ex0);
      cc_mv_CC_COPY(NX, NCU, P1, NX, c, xm);
      cc_mv_CC_COPY(NX, NCU, P2, NX, c, ff);
      for (i = 0; i < NX; ++i) xm[i] += ex0[i];
      if (NA > 0) {
        arg[0] = x; arg[1] = xm; arg[2] = p; res[0] = a;
        if (cc_aux(arg, res, iw, wk, 0)) return -1;
      }
      arg[1] = ua; arg[2] = dj; arg[3] = p; arg[4] = a;
      arg[0] = x; res[0] = g1; if (cc_rem(arg, res, iw, wk, 0)) return -1;
      cc_mv_CC_COPY(NX, NG, E + NQ * NX, NX, g1, eg1);
      for (i = 0; i < NX; ++i) X[i] = xm[i] + 0.5 * h * eg1[i];
      arg[0] = X; res[0] = g2; if (cc_rem(arg, res, iw, wk, 0)) return -1;
      for (i = 0; i < NX; ++i) X[i] = xm[i];
      for (i = 0; i < NG; ++i) X[NQ + i] += 0.5 * h * g2[i];
      arg[0] = X; res[0] = g3; if (cc_rem(arg, res, iw, wk, 0)) return -1;
      for (i = 0; i < NX; ++i) tmp[i] = ex0[i];
      for (i = 0; i < NG; ++i) tmp[NQ + i] += h * g3[i];
      cc_mv_CC_COPY(NX, NX, E, NX, tmp, X);
      for (i = 0; i < NX; ++i) X[i] += ff[i];
      arg[0] = X; res[0] = g4; if (cc_rem(arg, res, iw, wk, 0)) return -1;
      for (i = 0; i < NX; ++i) tmp[i] = ex0[i] + h / 6.0 * eg1[i];
      for (i = 0; i < NG; ++i) tmp[NQ + i] += h / 3.0 * (g2[i] + g3[i]);
      cc_mv_CC_COPY(NX, NX, E, NX, tmp, xn);
      for (i = 0; i < NX; ++i) xn[i] += ff[i];
      for (i = 0; i < NG; ++i) xn[NQ + i] += h / 6.0 * g4[i];
      arg[0] = x; arg[1] = xn; arg[2] = p; res[0] = X;
      if (cc_proj(arg, res, iw, wk, 0)) return -1;
      for (i = 0; i < NX; ++i) x[i] = X[i];
    }
    if (k % CC_BLOCK == CC_BLOCK - 1 || k == n - 1) CC_FLUSH(k);
    for (i = 0; i < NX; ++i) if (!isfinite(x[i])) { if (k % CC_BLOCK != CC_BLOCK - 1 && k != n - 1) CC_FLUSH(k); return (int)(k + 1); }
    for (i = 0; i < NCX; ++i) xc[i] = xcn[i];
    for (i = 0; i < NU; ++i) up[i] = un[i];
  }
  return (int)n;
}
"""

#: The entry point: the AVX2 + FMA copy where the CPU has both, else the plain one.
_DRIVER_ENTRY = r"""
int compliantctl_run(long long n, const double* x0, const double* xc0, const double* up0,
                     const double* p, const double* r, const double* w, const double* d, double* log) {
#ifdef CC_HAVE_AVX2
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return cc_run_avx2(n, x0, xc0, up0, p, r, w, d, log);
#endif
  return cc_run_plain(n, x0, xc0, up0, p, r, w, d, log);
}
"""


def _driver() -> str:
    """The driver's C: the products, the run's plain copy and (x86-64, GCC) its AVX2 + FMA copy, the entry point."""
    plain = _RUN_COPY.replace("CC_TARGET ", "").replace("CC_COPY", "plain")
    avx2 = _RUN_COPY.replace("CC_TARGET", '__attribute__((target("avx2,fma")))').replace("CC_COPY", "avx2")
    return _DRIVER + plain + "#ifdef CC_HAVE_AVX2" + avx2 + "#endif\n" + _DRIVER_ENTRY


class _CompiledRun:
    """The compiled run: ``run(x0, xc0, up0, p, r, w, d)`` → (log (nlog, N), samples done).

    The log is signal by signal (row s holds signal s at every sample, contiguous): the
    trajectory's columns and the metrics' reads are contiguous arrays.
    """

    def __init__(self, lib: Any, sizes: dict[str, int]) -> None:
        self._lib = lib  # a ctypes.CDLL checked and loaded by the compile cache
        self._fn = self._lib.compliantctl_run
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_longlong] + [ctypes.c_void_p] * 8
        self.sizes = sizes

    def __call__(self, x0, xc0, up0, p, r, w, d) -> tuple[np.ndarray, int]:
        n = r.shape[0]
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (x0, xc0, up0, p, r, w, d)]
        # one dummy element keeps every pointer valid for zero-size inputs
        arrays = [a if a.size else np.zeros(1) for a in arrays]
        log = np.empty((self.sizes["NLOG"], n))  # the driver writes every signal of the samples it completes
        done = self._fn(n, *[a.ctypes.data for a in arrays], log.ctypes.data)
        if done < 0:
            raise RuntimeError("compiled simulation step reported an error")
        return log, int(done)


#: The compiler flags of the run's library (see :func:`_compile`).
_FLAGS = ("-O2", "-fno-math-errno", "-fno-semantic-interposition", "-ffp-contract=off", "-Wl,-Bsymbolic")


def _compile(pieces: dict, sizes: dict, key: str, backend: str, vm_chunk: Any) -> tuple[Any, str]:
    """The run compiled to C with the driver loop (cached by ``key``), or the CasADi VM chunk."""
    import casadi as ca  # casadi (~90 ms to import): only when a plant is built symbolically (start-up time)
    compiler = c_compiler()
    if backend == "casadi" or (backend == "auto" and compiler is None):
        return vm_chunk(), "casadi"
    if compiler is None:
        raise ScenarioError("simulate(backend='compiled') needs a C compiler (gcc or $CC); "
                            "use backend='casadi' or 'auto'")

    def write_source(build: Path) -> Path:
        # ca.cse: the shared subexpressions the element formulas repeat (the dead zone's roots);
        # only when code is generated (a cached library needs none of it)
        fns = [ca.Function(f.name(), f.sx_in(), [ca.cse(o) for o in f.call(f.sx_in())]) for f in pieces.values()]
        full = dict(sizes, SZ_ARG=max(f.sz_arg() for f in fns), SZ_RES=max(f.sz_res() for f in fns),
                    SZ_IW=max(f.sz_iw() for f in fns), SZ_W=max(f.sz_w() for f in fns))
        cg = ca.CodeGenerator(f"run_{key}.c", {"with_header": False})
        for f in fns:
            cg.add(f)
        cg.generate(str(build) + os.sep)
        src = build / f"run_{key}.c"
        defines = "".join(f"#define {k} {v}\n" for k, v in full.items())
        src.write_text(_PRELUDE + src.read_text() + "\n" + defines + _driver())
        return src

    try:
        # -Bsymbolic: the driver calls this library's own functions even when another run's
        # library (same symbol names) is loaded in the process
        # -fno-math-errno: sqrt is one instruction (the code never reads errno)
        # -fno-semantic-interposition: the pieces are inlined into the driver (-Bsymbolic binds
        # them anyway), ~20 % of the run; -ffp-contract=off: no product fused unless the code says
        # so (the AVX2 copy's dense products), so both copies round as written (the flags are
        # part of the library's cache key)
        lib = compiled_library(f"run_{key}", write_source, compiler=compiler, flags=_FLAGS, link_flags=("-lm",))
    except CompileError as exc:
        if backend == "compiled":
            raise ScenarioError(f"simulate(backend='compiled'): {exc}") from None
        warnings.warn(f"compliantctl: {exc}; running the simulation on CasADi's virtual machine instead",
                      CompileCacheWarning, stacklevel=2)
        return vm_chunk(), "casadi"
    return _CompiledRun(lib.handle, sizes), "compiled"
