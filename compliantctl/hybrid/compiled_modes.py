"""The hybrid simulator's support modes as generated C: one RK4 step per call (CasADi, adam).

The Python path (:class:`~compliantctl.legs.nonlinear.LegsDynamics` over Pinocchio) spends a
step's time in Python around the rigid-body calls (docs/hybrid.md, "Speed"). Here each support
mode is one CasADi graph of x = [θ, θm, θ', θm'] and the command u (the plant's joint order):

* the drives as :func:`~compliantctl.legs.fast_dynamics.casadi_legs_dynamics`: τ_s = φ(δ) + B δ',
  τ = Rᵀ τ_s − b ∘ θ', J_m θm'' = T_m − τ_s − B_mm θm', T_m = u or (N K_t / R_m)(u − N K_b θm');
  with :class:`~compliantctl.legs.actuator_effects.ActuatorEffects` the gearbox backlash in τ_s
  and the cogging τ_c on the motors, as :class:`~compliantctl.legs.nonlinear.LegsDynamics`;
* the welded chain through adam (:func:`~compliantctl.legs.fast_dynamics.welded_expressions`):
  M₁ a_f = N₁ᵀ(Sᵀτ − h − M [a_b; 0]), M₁ = N₁ᵀ M N₁ by its Cholesky factor (fewer operations than
  CasADi's generic symbolic QR);
* in double support the closing sole's wrench eliminated as :meth:`LegsDynamics.joint_accelerations`,
  θ'' = a_f − M₁⁻¹ J₂ᵀ (J₂ M₁⁻¹ J₂ᵀ)⁻¹ (J₂ a_f + γ₂), with J₂ and γ₂ differentiated from the
  closing sole's placement in the stance frame (its twist in its own axes, Pinocchio's LOCAL,
  and the time derivative of that twist: Pinocchio's spatial acceleration), so no Jacobian
  convention is shared with the Python path;
* a sample: the pelvis and both soles' positions in the stance frame [m], the spring torques
  [N m], the ground's wrench on the stance sole (the base rows of M ν' + h = Σ J_cᵀ λ_c) and
  on the closing sole (λ₂ = −(J₂ M₁⁻¹ J₂ᵀ)⁻¹ (J₂ a_f + γ₂)), each [N; N m] in the sole's axes
  about its origin, and the swing sole's guard (its lowest corner's height [m]).

The **step** is one RK4 step of h with the command law of the controller at the stage times
after the step's start: u = a_mid + K_mid x at t + h/2 (stages 2 and 3), u = a_end + K_end x at
t + h (stage 4) and u = a_next + K_next x at the next grid time (the end's rate and sample; the
same instant as t + h up to its rounding, which can put it on the other side of a controller's
knot). A controller whose command at an instant is affine
in the state (the demo's PD; a held command is K = 0) is so reproduced exactly, stage by stage;
the first stage's rate f0 comes in (the previous step's end). One call per step returns x1, its
rate f1, the command u1 and the sample.

A **held chunk** (a sampled controller's command between two samples) holds u over N grid
steps and passes it through the drive law of :mod:`~compliantctl.hybrid.drive_law` (supply,
current limit, Coulomb friction, its parameters an input) at every stage: a controller sample
is one call; it computes its first rate itself (the command changed at the sample). With
``windings`` the held chunks carry the winding currents as states, x = [θ, θm, θ', θm', i]: the
drive law :func:`~compliantctl.hybrid.drive_law.winding_commands` and one exponential RK4 step
(:mod:`~compliantctl.hybrid.exponential_rk4`) per grid step, exact on each current's decay −(R_m/L) i.

The C is generated once per plant, support and sole outline, compiled and loaded through the
private, digest-checked :mod:`compliantctl.compile_cache`; without a C compiler CasADi's virtual
machine evaluates the same functions (slower, same numbers).
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import warnings
from pathlib import Path

import numpy as np

from ..compile_cache import CompileCacheWarning, c_compiler, compiled_library, source_digest
from ..errors import CompileError, ParameterError
from ..legs.actuators import damping_transmission_matrix, transmission_matrix
from ..legs.engine import GRAVITY
from ..legs.fast_dynamics import CompiledFunction, adam_kinematics, casadi_closing_placement, welded_expressions
from .drive_law import DRIVE_LAW_ROWS, equivalent_commands, limited_currents, winding_commands, winding_decay, \
    winding_forcing
from .exponential_rk4 import exponential_rk4

__all__ = ["sample_layout", "casadi_mode_functions", "ModeFunctions", "mode_functions", "mode_key", "compile_flags"]

def sample_layout(n: int) -> dict[str, slice]:
    """Where each quantity sits in a sample vector of :func:`casadi_mode_functions` (n joints).

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    dict of str to slice
        ``pelvis``, ``stance_sole``, ``other_sole`` (3 each, stance frame [m]), ``spring`` (n
        [N m]), ``stance_wrench``, ``other_wrench`` (6 each, [N; N m] in the sole's axes about
        its origin; the other one zero in single support), ``guard`` (1 [m]).
    """
    sizes = (("pelvis", 3), ("stance_sole", 3), ("other_sole", 3), ("spring", n), ("stance_wrench", 6),
             ("other_wrench", 6), ("guard", 1))
    out, at = {}, 0
    for name, size in sizes:
        out[name] = slice(at, at + size)
        at += size
    return out


def _sample_size(n: int) -> int:
    return 22 + n


@functools.cache
def compile_flags() -> tuple[str, ...]:
    """The C compiler's flags for the hybrid chunks: vector instructions of this CPU, the same numbers as ``-O2``.

    On x86-64, ``-O3 -march=native`` (AVX: 15-17 % less time per RK4 step of the verified walk's
    servo chunks than ``-O2``, docs/hybrid.md) with ``-ffp-contract=off`` (no fused multiply-adds,
    so every operation rounds as at ``-O2``: the chunks' numbers are bit for bit those of ``-O2``)
    and ``-fno-math-errno`` (``sqrt`` inlined; it is correctly rounded either way). Elsewhere
    ``-O2``. The compile cache keys the libraries by these flags and, for native code, by this CPU
    (:func:`compliantctl.compile_cache.compiled_library`).

    Returns
    -------
    tuple of str
    """
    if platform.machine().lower() in ("x86_64", "amd64"):
        return ("-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno")
    return ("-O2",)


@functools.cache
def _sources() -> str:
    return source_digest("hybrid/compiled_modes.py", "hybrid/drive_law.py", "hybrid/exponential_rk4.py", "legs/fast_dynamics.py",
                         "legs/actuators.py", "legs/actuator_effects.py", "parts/stiffness.py", "parts/backlash.py",
                         "parts/cogging.py")


def casadi_mode_functions(params, double: bool, corners: np.ndarray, effects=None, windings: bool = False) -> dict:
    """The CasADi functions of one support mode (module docstring).

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support: its stance sole is welded; with ``double`` its swing sole
        closes the chain.
    double : bool
        Double support (the swing sole held where it is).
    corners : ndarray, shape (m, 3)
        The sole's corners in its own frame [m] (the guard: the lowest one's height).
    effects : ActuatorEffects, optional
        The drives' backlash and cogging (:mod:`compliantctl.legs.actuator_effects`); default none.
    windings : bool, optional
        The winding currents are states (a voltage drive): the held functions' state is
        x = [θ, θm, θ', θm', i] (5n) and their drive law
        :func:`~compliantctl.hybrid.drive_law.winding_commands`, one exponential RK4 step
        (:func:`~compliantctl.hybrid.exponential_rk4.exponential_rk4`) per grid step, exact on the currents' decay
        −(R_m/L) i, the currents projected onto ±i_pk after it; default False (quasi-static).

    Returns
    -------
    dict of str to casadi.Function
        ``rate(x, u) -> x_dot`` (4n); ``sample(x, u) -> sample`` (:func:`sample_layout`);
        ``guard(x) -> g`` [m]; ``step(x0, f0, a_mid, k_mid, a_end, k_end, a_next, k_next, h) ->
        (x1, f1, u1, sample)`` with ``k_*`` (n, 4n) [command per state unit]; ``chunk_<N>(x0, f0,
        t, k, origin, H, switches, seg_start_0, seg_end_0, a_lo_0, a_hi_0, seg_start_1, ..., K) ->
        (X, F, U, S)``: N steps on the grid t_{j+1} = origin + (k + j + 1) H from t, the command
        a(τ) + K x with a linear from a_lo at seg_start to a_hi at seg_end (clipped) on piece i
        from ``switches[i - 1]`` to ``switches[i]`` (:data:`PIECES` pieces); each column one step's
        x1, f1, u1, sample; ``held_chunk_<N>(x0, t, k, origin, H, u, drive) -> (X, F, S)``: N steps
        with the command u held and seen by the drives as
        :func:`~compliantctl.hybrid.drive_law.equivalent_commands` (parameters ``drive`` (7, n)) at
        every stage, the first rate computed from x0; ``held_rate(x, u, drive) -> x_dot``: the held
        functions' rate (5n with ``windings``); with ``windings`` also ``held_current_rate(x, u, drive)
        -> i'`` (n), the currents' entries of that rate alone (the only ones the command u enters).

    Raises
    ------
    ParameterError
        An electrical model other than ``torque`` or ``voltage``, or ``windings`` on a torque drive.
    MissingDependencyError
        adam-robotics or CasADi is not installed.
    """
    if params.electrical not in ("torque", "voltage"):
        raise ParameterError(f"hybrid compiled modes: the plant {params.name!r} has electrical = "
                             f"{params.electrical!r}; expected 'torque' or 'voltage' (as LegsDynamics)")
    if windings and params.electrical != "voltage":
        raise ParameterError(f"hybrid compiled modes: the plant {params.name!r} is a torque drive; winding currents "
                             "as states need electrical = 'voltage'")
    cs, kd = adam_kinematics(params.urdf, params.joint_names)
    names = tuple(params.joint_names)
    n = len(names)
    stance, other = params.support.stance_frame, params.support.swing_frame
    acts = params.actuators
    x, u = cs.SX.sym("x", 4 * n), cs.SX.sym("u", n)
    th, thm, thd, thmd = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
    r = transmission_matrix(acts, names)
    # the spring damping acts on θm' − R̄ θ' (seed 2.43; R̄ = R unless a drive has a damping_coupling row)
    delta, delta_rate = thm - r @ th, thmd - damping_transmission_matrix(acts, names) @ thd
    effects = effects.for_joints(names) if effects is not None and effects.active else None
    if effects is None:
        spring = cs.vertcat(*[a.spring_torque(delta[j], ops=cs) + a.damping * delta_rate[j]
                              for j, a in enumerate(acts)])
    else:  # behind each gearbox's backlash (legs.actuator_effects)
        spring = cs.vertcat(*[effects.spring_torque(j, a, delta[j], delta_rate[j], ops=cs) for j, a in enumerate(acts)])
    tau = r.T @ spring - np.array([a.joint_damping for a in acts]) * thd
    drives = [a.drive for a in acts]
    if params.electrical == "torque":
        motor = u
    else:
        motor = np.array([d.voltage_gain for d in drives]) * u - np.array([d.back_emf_damping for d in drives]) * thmd
    if effects is not None:
        motor = motor - effects.cogging(thm, thmd, ops=cs)
    w = welded_expressions(cs, kd, stance, th, thd)
    n1, mass, bias, base_acc = w["n1"], w["mass"], w["bias"], w["base_acc"]
    rhs = n1.T @ (cs.vertcat(cs.SX.zeros(6), tau) - bias - mass[:, :6] @ base_acc)
    mass_reduced = n1.T @ mass @ n1
    # M₁ = Rᵀ R (Cholesky: M₁ is symmetric positive definite) and triangular solves: ~700 operations
    # on 10 joints where CasADi's generic symbolic solve (QR) takes ~2500, as impact.compiled
    upper = cs.chol(mass_reduced)
    scaled_rhs = cs.solve(upper.T, rhs)  # R⁻ᵀ rhs
    rot2, pos2 = casadi_closing_placement(params.urdf, names, stance, other)(th)
    jac2 = kd.jacobian(other, w["h_base"], th)  # mixed: [ṗ; ω] of the other sole in world axes
    if double:
        # J₂ and γ₂ in the closing sole's own axes (Pinocchio LOCAL): B = diag(R₂ᵀ, R₂ᵀ) on the
        # mixed twist; the time derivative of the local twist adds −ω_L × v_L to the linear part
        nu = w["nu"]
        local = cs.diagcat(rot2.T, rot2.T)
        twist = local @ (jac2 @ nu)
        j2 = local @ jac2 @ n1
        acc = local @ (jac2[:, :6] @ base_acc + kd.jacobian_dot(other, w["h_base"], th, nu[:6], thd) @ nu)
        gamma = acc - cs.vertcat(cs.cross(twist[3:], twist[:3]), cs.SX.zeros(3))
        # with Y = R⁻ᵀ J₂ᵀ: J₂ M₁⁻¹ J₂ᵀ = YᵀY, J₂ a_f = Yᵀ R⁻ᵀ rhs, θ'' = R⁻¹ (R⁻ᵀ rhs − Y λ)
        scaled_j2t = cs.solve(upper.T, j2.T)
        delassus = cs.chol(scaled_j2t.T @ scaled_j2t)
        lam = cs.solve(delassus, cs.solve(delassus.T, scaled_j2t.T @ scaled_rhs + gamma))
        thdd = cs.solve(upper, scaled_rhs - scaled_j2t @ lam)
        other_wrench = -lam
    else:
        thdd = cs.solve(upper, scaled_rhs)
        other_wrench = cs.SX.zeros(6)
    thmdd = (motor - spring - np.array([d.viscous_damping for d in drives]) * thmd) / \
        np.array([d.rotor_inertia for d in drives])
    xdot = cs.vertcat(thd, thmd, thdd, thmdd)
    # the stance sole's wrench: the base rows of M ν' + h = Sᵀ τ + Σ J_cᵀ λ_c (adam's mixed
    # representation: the stance sole's axes are the world's; the closing sole's wrench in world axes)
    nu_dot = cs.vertcat(n1[:6, :] @ thdd + base_acc, thdd)
    base_rows = mass[:6, :] @ nu_dot + bias[:6]
    if double:
        world_wrench = cs.vertcat(rot2 @ other_wrench[:3], rot2 @ other_wrench[3:])
        base_rows = base_rows - jac2[:, :6].T @ world_wrench
    stance_wrench = cs.solve(w["jacobian"][:, :6].T, base_rows)
    pelvis = w["h_base"][:3, 3]
    guard = cs.mmin(pos2[2] + cs.DM(np.asarray(corners, dtype=float)) @ rot2[2, :].T)
    sample = cs.vertcat(pelvis, cs.SX.zeros(3), pos2, spring, stance_wrench, other_wrench, guard)
    cse = {"cse": True}  # common subexpressions merged: 15-25 % fewer operations
    rate = cs.Function("hybrid_rate", [x, u], [xdot], ["x", "u"], ["x_dot"], cse)
    sample_fn = cs.Function("hybrid_sample", [x, u], [sample], ["x", "u"], ["sample"], cse)
    both = cs.Function("hybrid_rate_sample", [x, u], [xdot, sample], ["x", "u"], ["x_dot", "sample"], cse)
    guard_fn = cs.Function("hybrid_guard", [x], [guard], ["x"], ["guard"], cse)
    # the step: an MX graph calling rate/sample, so the C holds the dynamics once
    x0, f0, h = cs.MX.sym("x0", 4 * n), cs.MX.sym("f0", 4 * n), cs.MX.sym("h")
    a_mid, a_end = cs.MX.sym("a_mid", n), cs.MX.sym("a_end", n)
    k_mid, k_end = cs.MX.sym("k_mid", n, 4 * n), cs.MX.sym("k_end", n, 4 * n)
    a_next, k_next = cs.MX.sym("a_next", n), cs.MX.sym("k_next", n, 4 * n)
    x1 = _rk4(x0, f0, h, lambda y: rate(y, a_mid + k_mid @ y), lambda y: rate(y, a_end + k_end @ y))
    u1 = a_next + k_next @ x1
    f1, sample1 = both(x1, u1)
    step = cs.Function("hybrid_step", [x0, f0, a_mid, k_mid, a_end, k_end, a_next, k_next, h], [x1, f1, u1, sample1],
                       ["x0", "f0", "a_mid", "k_mid", "a_end", "k_end", "a_next", "k_next", "h"],
                       ["x1", "f1", "u1", "sample"])
    # a chunk: steps on the run's grid with a command law linear in time on a segment (held
    # command: a_lo = a_hi); t1 = origin + (k + 1) H as the simulator's grid, h = t1 − t
    t, k, origin, grid = cs.MX.sym("t"), cs.MX.sym("k"), cs.MX.sym("origin"), cs.MX.sym("H")
    switches, gain = cs.MX.sym("switches", PIECES - 1), cs.MX.sym("K", n, 4 * n)
    pieces = [(cs.MX.sym(f"seg_start_{p}"), cs.MX.sym(f"seg_end_{p}"), cs.MX.sym(f"a_lo_{p}", n),
               cs.MX.sym(f"a_hi_{p}", n)) for p in range(PIECES)]

    def offset(time):
        values = []
        for seg0, seg1, a_lo, a_hi in pieces:
            frac = cs.fmin(cs.fmax((time - seg0) / (seg1 - seg0), 0.0), 1.0)
            values.append(a_lo + frac * (a_hi - a_lo))
        value = values[-1]
        for i in reversed(range(PIECES - 1)):
            value = cs.if_else(time < switches[i], values[i], value)
        return value
    t1 = origin + (k + 1) * grid
    hk = t1 - t
    law_mid, law_end, law_next = offset(t + hk / 2), offset(t + hk), offset(t1)
    x1 = _rk4(x0, f0, hk, lambda y: rate(y, law_mid + gain @ y), lambda y: rate(y, law_end + gain @ y))
    u1 = law_next + gain @ x1
    f1, sample1 = both(x1, u1)
    law = [origin, grid, switches, *[a for piece in pieces for a in piece], gain]
    segment_step = cs.Function("hybrid_segment_step", [x0, f0, t, k, *law], [x1, f1, t1, u1, sample1])
    functions = {"rate": rate, "sample": sample_fn, "guard": guard_fn, "step": step}
    for size in CHUNKS:
        xs, fs, ts, ks = cs.MX.sym("x0", 4 * n), cs.MX.sym("f0", 4 * n), cs.MX.sym("t"), cs.MX.sym("k")
        inputs = [xs, fs, ts, ks, *law]
        cols = {"x": [], "f": [], "u": [], "s": []}
        for _ in range(size):
            xs, fs, ts, u_k, s_k = segment_step(xs, fs, ts, ks, *law)
            ks = ks + 1
            for key, value in zip("xfus", (xs, fs, u_k, s_k)):
                cols[key].append(value)
        functions[f"chunk_{size}"] = cs.Function(f"hybrid_chunk_{size}", inputs,
                                                 [cs.horzcat(*cols[key]) for key in "xfus"])
    # held chunks: a command held over the chunk through the drive law (supply, current limit,
    # Coulomb friction: hybrid.drive_law, its parameters an input), the first rate computed here
    u_held, drive = cs.MX.sym("u", n), cs.MX.sym("drive", len(DRIVE_LAW_ROWS), n)
    w_sym, u_sym, p_sym = cs.SX.sym("w", n), cs.SX.sym("u", n), cs.SX.sym("p", len(DRIVE_LAW_ROWS), n)
    seen_fn = cs.Function("hybrid_drive_law", [u_sym, w_sym, p_sym], [equivalent_commands(
        u_sym, w_sym, [p_sym[i, :].T for i in range(len(DRIVE_LAW_ROWS))],
        torque_drive=params.electrical == "torque", ops=cs)], cse)

    t, k, origin, grid = cs.MX.sym("t"), cs.MX.sym("k"), cs.MX.sym("origin"), cs.MX.sym("H")
    t1 = origin + (k + 1) * grid
    hk = t1 - t
    if not windings:
        def held_rate(state):
            return rate(state, seen_fn(u_held, state[3 * n:], drive))
        x1 = _rk4(x0, f0, hk, held_rate, held_rate)
        f1, sample1 = both(x1, seen_fn(u_held, x1[3 * n:], drive))
        held_step = cs.Function("hybrid_held_step", [x0, f0, t, k, origin, grid, u_held, drive],
                                [x1, f1, t1, sample1])
        held_rate_fn = cs.Function("hybrid_held_rate", [x0, u_held, drive], [held_rate(x0)])
    else:
        # the winding currents as states (hybrid.drive_law.winding_commands): x = [θ, θm, θ', θm', i],
        # one step of RK4 with the currents integrated exponentially (hybrid.exponential_rk4), exact on their
        # decay −(R/L) i, the currents projected onto ±i_pk after it
        i_sym = cs.SX.sym("i", n)
        law_rows = [p_sym[i, :].T for i in range(len(DRIVE_LAW_ROWS))]
        winding_fn = cs.Function("hybrid_winding_law", [u_sym, w_sym, i_sym, p_sym],
                                 list(winding_commands(u_sym, w_sym, i_sym, law_rows, ops=cs)), cse)
        decay_fn = cs.Function("hybrid_winding_decay", [p_sym], [winding_decay(law_rows)], cse)
        forcing_fn = cs.Function("hybrid_winding_forcing", [u_sym, w_sym, p_sym],
                                 [winding_forcing(u_sym, w_sym, law_rows, ops=cs)], cse)
        limit_fn = cs.Function("hybrid_winding_limit", [i_sym, p_sym], [limited_currents(i_sym, law_rows, ops=cs)],
                               cse)
        xw, fw = cs.MX.sym("x0", 5 * n), cs.MX.sym("f0", 5 * n)

        def held_parts(state):
            seen, current_rate = winding_fn(u_held, state[3 * n:4 * n], state[4 * n:], drive)
            return seen, current_rate

        def held_rate(state):
            seen, current_rate = held_parts(state)
            return cs.vertcat(rate(state[:4 * n], seen), current_rate)
        def forcing(mechanics):
            return forcing_fn(u_held, mechanics[3 * n:], drive)
        x1 = exponential_rk4(xw, fw, hk, held_rate, held_rate, decay_fn(drive), 4 * n, forcing, forcing, ops=cs)
        x1 = cs.vertcat(x1[:4 * n], limit_fn(x1[4 * n:], drive))
        seen1, current_rate1 = held_parts(x1)
        f_mech, sample1 = both(x1[:4 * n], seen1)
        f1 = cs.vertcat(f_mech, current_rate1)
        held_step = cs.Function("hybrid_held_step", [xw, fw, t, k, origin, grid, u_held, drive],
                                [x1, f1, t1, sample1])
        held_rate_fn = cs.Function("hybrid_held_rate", [xw, u_held, drive], [held_rate(xw)])
        # the motor torque the legs see depends on the current state, not on the command: a new
        # command changes only the currents' rates (the servo chunk's update, hybrid.compiled_servo)
        functions["held_current_rate"] = cs.Function("hybrid_held_current_rate", [xw, u_held, drive],
                                                     [held_parts(xw)[1]])
    functions["held_rate"] = held_rate_fn
    functions["held_step"], functions["drive_law"] = held_step, seen_fn
    for size in HELD_CHUNKS:
        xs, ts, ks = cs.MX.sym("x0", (5 if windings else 4) * n), cs.MX.sym("t"), cs.MX.sym("k")
        inputs = [xs, ts, ks, origin, grid, u_held, drive]
        fs = held_rate_fn(xs, u_held, drive)
        cols = {"x": [], "f": [], "s": []}
        for _ in range(size):
            xs, fs, ts, s_k = held_step(xs, fs, ts, ks, origin, grid, u_held, drive)
            ks = ks + 1
            for key, value in zip("xfs", (xs, fs, s_k)):
                cols[key].append(value)
        functions[f"held_chunk_{size}"] = cs.Function(f"hybrid_held_chunk_{size}", inputs,
                                                      [cs.horzcat(*cols[key]) for key in "xfs"])
    return functions


def _rk4(x0, f0, h, mid_rate, end_rate):
    """One classical RK4 step from x0 with its rate f0 known: x0 + h/6 (f0 + 2 k2 + 2 k3 + k4).

    ``mid_rate(x)`` is the rate at the step's middle (k2, k3), ``end_rate(x)`` at its end (k4) —
    each with the command law of that instant; any of numpy or CasADi arithmetic.
    """
    k2 = mid_rate(x0 + h / 2 * f0)
    k3 = mid_rate(x0 + h / 2 * k2)
    k4 = end_rate(x0 + h * k3)
    return x0 + h / 6 * (f0 + 2 * k2 + 2 * k3 + k4)


#: Chunk sizes compiled (a chunk of k steps is made of these, largest first).
CHUNKS = (16, 4, 1)
#: Pieces of a chunk's command law (three: a chunk from one knot of a piecewise-linear reference
#: to the next-but-one ends on a knot, where the end's command belongs to the third).
PIECES = 3
#: Sizes of the held-command chunks (a controller sample of P steps is made of these, largest first).
HELD_CHUNKS = (8, 4, 2, 1)
_NAMES = ("hybrid_rate", "hybrid_sample", "hybrid_guard", "hybrid_step") + tuple(f"hybrid_chunk_{c}" for c in CHUNKS) \
    + tuple(f"hybrid_held_chunk_{c}" for c in HELD_CHUNKS)


def mode_key(params, double: bool, corners: np.ndarray, effects=None, windings: bool = False) -> str:
    """The cache key of one mode's generated code: every number it depends on and the URDF's bytes.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
    double : bool
    corners : ndarray, shape (m, 3)
        As :func:`casadi_mode_functions` [m].
    effects : ActuatorEffects, optional
        As :func:`casadi_mode_functions`.
    windings : bool, optional
        As :func:`casadi_mode_functions`.

    Returns
    -------
    str
        16 hex digits (also covers this room's sources and CasADi's version).
    """
    import casadi as cs  # casadi: imported when the expressions are built (start-up time)
    parts = [tuple(params.joint_names), params.support.stance_frame, params.support.swing_frame, double,
             params.electrical, params.locked_joints, params.lock_unlisted, np.asarray(corners, float).tolist(),
             cs.__version__, GRAVITY, _sources(),
             effects.for_joints(params.joint_names).key() if effects is not None and effects.active else None]
    if windings:  # appended only when on: the quasi-static modes keep their keys
        parts.append("windings")
    for a in params.actuators:
        curve = (a.curve.stiffnesses, a.curve.break_torques) if a.curve is not None else None
        d = a.drive
        parts.append((a.joint, a.kind, a.stiffness, a.damping, a.transmission, a.coupling, a.damping_coupling,
                      a.tangent_at_equilibrium,
                      curve, a.joint_damping, d.rotor_inertia, d.viscous_damping, d.voltage_gain, d.back_emf_damping))
    return hashlib.sha256(repr(parts).encode() + Path(params.urdf).read_bytes()).hexdigest()[:16]


class ModeFunctions:
    """One support mode's functions, called on numpy arrays (compiled C or CasADi's VM).

    Parameters
    ----------
    functions : dict of str to casadi.Function
        :func:`casadi_mode_functions`.
    library : CompiledLibrary or None
        The compiled library of those functions (None: evaluate them in CasADi's VM).
    n : int
        Number of joints.
    windings : bool, optional
        The held chunks' state has the winding currents (5n; :func:`casadi_mode_functions`).

    Attributes
    ----------
    compiled : bool
        True when the C library is used.
    """

    def __init__(self, functions: dict, library, n: int, windings: bool = False):
        self.n = n
        self.windings = windings
        nx = (5 if windings else 4) * n
        self.compiled = library is not None
        self.layout = sample_layout(n)
        m = _sample_size(n)
        if library is None:
            self._vm = functions
            return
        self._rate_in = (np.zeros(4 * n), np.zeros(n))
        self._rate = CompiledFunction(library, "hybrid_rate", 2, (4 * n,)).bound(*self._rate_in)
        self._sample_in = (np.zeros(4 * n), np.zeros(n))
        self._sample = CompiledFunction(library, "hybrid_sample", 2, (m,)).bound(*self._sample_in)
        self._guard_in = np.zeros(4 * n)
        self._guard = CompiledFunction(library, "hybrid_guard", 1, (1,)).bound(self._guard_in)
        self._step_in = (np.zeros(4 * n), np.zeros(4 * n), np.zeros(n), np.zeros(4 * n * n), np.zeros(n),
                         np.zeros(4 * n * n), np.zeros(n), np.zeros(4 * n * n), np.zeros(1))
        self._step = CompiledFunction(library, "hybrid_step", 9, (4 * n, 4 * n, n, m)).bound(*self._step_in)
        self._gains = [None, None, None]
        pieces = [a for _ in range(PIECES) for a in (np.zeros(1), np.zeros(1), np.zeros(n), np.zeros(n))]
        self._chunk_in = (np.zeros(4 * n), np.zeros(4 * n), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                          np.zeros(PIECES - 1), *pieces, np.zeros(4 * n * n))
        self._chunks = {c: CompiledFunction(library, f"hybrid_chunk_{c}", len(self._chunk_in),
                                            (4 * n * c, 4 * n * c, n * c, m * c)).bound(*self._chunk_in)
                        for c in CHUNKS}
        self._chunk_gain = None
        rows = len(DRIVE_LAW_ROWS)
        self._held_in = (np.zeros(nx), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(n),
                         np.zeros(rows * n))
        self._held = {c: CompiledFunction(library, f"hybrid_held_chunk_{c}", len(self._held_in),
                                          (nx * c, nx * c, m * c)).bound(*self._held_in)
                      for c in HELD_CHUNKS}
        self._held_law = None

    def rate(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x' = f(x, u) of the mode.

        Parameters
        ----------
        x : ndarray, shape (4n,)
            [θ, θm, θ', θm'] [rad, rad/s] in the plant's joint order.
        u : ndarray, shape (n,)
            The commands [N m or V].

        Returns
        -------
        ndarray, shape (4n,)
            [θ', θm', θ'', θm''] [rad/s, rad/s^2].
        """
        if not self.compiled:
            return np.asarray(self._vm["rate"](x, u)).ravel()
        self._rate_in[0][:] = x
        self._rate_in[1][:] = u
        return self._rate()[0].copy()

    def sample(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The sample vector at a state and command.

        Parameters
        ----------
        x : ndarray, shape (4n,)
            [θ, θm, θ', θm'] [rad, rad/s].
        u : ndarray, shape (n,)
            The commands [N m or V].

        Returns
        -------
        ndarray, shape (22 + n,)
            Positions [m], spring torques [N m], wrenches [N, N m], guard [m] as :func:`sample_layout`.
        """
        if not self.compiled:
            return np.asarray(self._vm["sample"](x, u)).ravel()
        self._sample_in[0][:] = x
        self._sample_in[1][:] = u
        return self._sample()[0].copy()

    def guard(self, x: np.ndarray) -> float:
        """The touchdown guard at a state.

        Parameters
        ----------
        x : ndarray, shape (4n,)
            [θ, θm, θ', θm'] [rad, rad/s].

        Returns
        -------
        float
            The swing sole's lowest corner's height above the stance sole's plane [m].
        """
        if not self.compiled:
            return float(self._vm["guard"](x))
        self._guard_in[:] = x
        return float(self._guard()[0][0])

    def step(self, x0, f0, laws, h: float):
        """One RK4 step (module docstring): returns x1, f1 (4n each), u1 (n) and the sample at x1.

        Parameters
        ----------
        x0, f0 : ndarray, shape (4n,)
            The state at the step's start [rad, rad/s] and its rate [rad/s, rad/s^2].
        laws : tuple of three (ndarray (n,), ndarray (n, 4n))
            The command law (a [N m or V], K [N m or V per rad, per rad/s]), u = a + K x, at
            t + h/2, t + h and the next grid time. Passing the same K objects as in the previous
            call skips copying them.
        h : float
            The step [s].

        Returns
        -------
        x1, f1 : ndarray, shape (4n,)
            The state at the step's end [rad, rad/s] and its rate [rad/s, rad/s^2].
        u1 : ndarray, shape (n,)
            The command at the end [N m or V].
        sample : ndarray, shape (22 + n,)
            The sample at the end (:func:`sample_layout`) [m, N m, N].
        """
        if not self.compiled:
            (a_mid, k_mid), (a_end, k_end), (a_next, k_next) = laws
            out = self._vm["step"](x0, f0, a_mid, k_mid, a_end, k_end, a_next, k_next, h)
            return tuple(np.asarray(o).ravel() for o in out)
        s = self._step_in
        s[0][:] = x0
        s[1][:] = f0
        for i, (a, k) in enumerate(laws):
            s[2 + 2 * i][:] = a
            if k is not self._gains[i]:
                s[3 + 2 * i][:] = np.asarray(k).ravel(order="F")
                self._gains[i] = k
        s[8][0] = h
        return tuple(o.copy() for o in self._step())


    def chunk(self, x0, f0, t: float, k: int, origin: float, grid: float, segment, steps: int):
        """``steps`` RK4 steps on the grid with a command law linear in time (module docstring).

        Parameters
        ----------
        x0, f0 : ndarray, shape (4n,)
            The state at t [rad, rad/s] and its rate [rad/s, rad/s^2].
        t : float
            The start [s].
        k : int
            The grid index: the first step ends at origin + (k + 1) H.
        origin, grid : float
            The grid's origin and step H [s].
        segment : tuple
            (switches (PIECES − 1) [s], pieces, K (n, 4n)) with each of the :data:`PIECES` pieces
            (seg_start [s], seg_end [s], a_lo (n,), a_hi (n,)): the command a(τ) + K x, a linear in
            τ between a_lo and a_hi over the piece (clipped), piece i from ``switches[i − 1]`` to
            ``switches[i]``; the same K object as before skips its copy.
        steps : int
            How many steps (made of the compiled chunk sizes).

        Returns
        -------
        X, F : ndarray, shape (steps, 4n)
            Each step's end state [rad, rad/s] and rate [rad/s, rad/s^2].
        U : ndarray, shape (steps, n)
            The command at each end [N m or V].
        S : ndarray, shape (steps, 22 + n)
            The samples at each end (:func:`sample_layout`) [m, N m, N].
        """
        switches, pieces, gain = segment
        flat = [a for piece in pieces for a in piece]
        parts = []
        if not self.compiled:
            while steps > 0:
                size = next(c for c in CHUNKS if c <= steps)
                out = self._vm[f"chunk_{size}"](x0, f0, t, k, origin, grid, switches, *flat, gain)
                parts.append([np.asarray(o).T for o in out])
                x0, f0, k, steps = parts[-1][0][-1], parts[-1][1][-1], k + size, steps - size
                t = origin + k * grid
        else:
            c = self._chunk_in
            c[4][0], c[5][0] = origin, grid
            c[6][:] = switches
            for i, piece in enumerate(pieces):
                at = 7 + 4 * i
                c[at][0], c[at + 1][0] = piece[0], piece[1]
                c[at + 2][:] = piece[2]
                c[at + 3][:] = piece[3]
            if gain is not self._chunk_gain:
                c[-1][:] = np.asarray(gain).ravel(order="F")
                self._chunk_gain = gain
            c[0][:] = x0
            c[1][:] = f0
            while steps > 0:
                size = next(s for s in CHUNKS if s <= steps)
                c[2][0], c[3][0] = t, k
                outs = self._chunks[size]()
                parts.append([o.reshape(size, -1).copy() for o in outs])
                c[0][:] = parts[-1][0][-1]
                c[1][:] = parts[-1][1][-1]
                k, steps = k + size, steps - size
                t = origin + k * grid
        if len(parts) == 1:
            return tuple(parts[0])
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))


    def held_chunk(self, x0, t: float, k: int, origin: float, grid: float, command, drive_law, steps: int):
        """``steps`` RK4 steps on the grid with a held command through the drive law (module docstring).

        Parameters
        ----------
        x0 : ndarray, shape (4n,) or (5n,)
            The state at t [rad, rad/s; A: the winding currents with ``windings``] (its rate is
            computed with the held command).
        t : float
            The start [s].
        k : int
            The grid index: the first step ends at origin + (k + 1) H.
        origin, grid : float
            The grid's origin and step H [s].
        command : ndarray, shape (n,)
            The held command [V or N m].
        drive_law : ndarray, shape (8, n)
            The parameters of :func:`compliantctl.hybrid.drive_law.equivalent_commands` (rows
            :data:`~compliantctl.hybrid.drive_law.DRIVE_LAW_ROWS`); the same object as before
            skips its copy.
        steps : int
            How many steps (made of :data:`HELD_CHUNKS`).

        Returns
        -------
        X, F : ndarray, shape (steps, 4n) or (steps, 5n)
            Each step's end state [rad, rad/s, A] and rate [rad/s, rad/s^2, A/s].
        S : ndarray, shape (steps, 22 + n)
            The samples at each end (:func:`sample_layout`) [m, N m, N].
        """
        parts = []
        if not self.compiled:
            while steps > 0:
                size = next(c for c in HELD_CHUNKS if c <= steps)
                out = self._vm[f"held_chunk_{size}"](x0, t, k, origin, grid, command, drive_law)
                parts.append([np.asarray(o).T for o in out])
                x0, k, steps = parts[-1][0][-1], k + size, steps - size
                t = origin + k * grid
        else:
            c = self._held_in
            c[3][0], c[4][0] = origin, grid
            c[5][:] = command
            if drive_law is not self._held_law:
                c[6][:] = np.asarray(drive_law, dtype=float).ravel(order="F")
                self._held_law = drive_law
            c[0][:] = x0
            while steps > 0:
                size = next(s for s in HELD_CHUNKS if s <= steps)
                c[1][0], c[2][0] = t, k
                parts.append([o.reshape(size, -1).copy() for o in self._held[size]()])
                c[0][:] = parts[-1][0][-1]
                k, steps = k + size, steps - size
                t = origin + k * grid
        if len(parts) == 1:
            return tuple(parts[0])
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


def mode_functions(params, double: bool, corners: np.ndarray, *, compile_c: bool = True,
                   effects=None, windings: bool = False) -> ModeFunctions:
    """The functions of one support mode, compiled to C through the compile cache when possible.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support (:func:`casadi_mode_functions`).
    double : bool
        Double support.
    corners : ndarray, shape (m, 3)
        The sole's corners in its own frame [m].
    compile_c : bool, optional
        Compile to C when a compiler is available (default); else, or when the compile fails,
        CasADi's virtual machine.
    effects : ActuatorEffects, optional
        The drives' backlash and cogging (:func:`casadi_mode_functions`); default none.
    windings : bool, optional
        The winding currents as states in the held chunks (:func:`casadi_mode_functions`).

    Returns
    -------
    ModeFunctions

    Raises
    ------
    MissingDependencyError
        adam-robotics or CasADi is not installed.
    """
    n = len(params.joint_names)
    cc = c_compiler() if compile_c else None
    if cc is not None:
        try:
            lib = compiled_library(f"hybrid_mode_{mode_key(params, double, corners, effects, windings)}",
                                   lambda build: _write_source(build, params, double, corners, effects, windings),
                                   compiler=cc, flags=compile_flags())
            return ModeFunctions({}, lib, n, windings)
        except CompileError as exc:  # the VM below computes the same numbers
            warnings.warn(f"compliantctl: {exc}; the hybrid simulator uses CasADi's virtual machine instead",
                          CompileCacheWarning, stacklevel=2)
    return ModeFunctions(casadi_mode_functions(params, double, corners, effects, windings), None, n, windings)


def _write_source(build: Path, params, double: bool, corners: np.ndarray, effects=None, windings: bool = False) -> Path:
    """The compile cache's ``write_source``: C for the mode's four functions in one file."""
    import casadi as cs  # casadi: imported when the expressions are built (start-up time)
    functions = casadi_mode_functions(params, double, corners, effects, windings)
    gen = cs.CodeGenerator("hybrid_mode.c", {"with_header": False})
    for name in _NAMES:
        gen.add(functions[name.removeprefix("hybrid_")])
    gen.generate(str(build) + os.sep)
    return build / "hybrid_mode.c"

