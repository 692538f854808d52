"""A sampled linear servo and the legs' support mode in one generated C chunk (many samples per call).

A held chunk (:mod:`~compliantctl.hybrid.compiled_modes`) runs one controller sample per call;
the controller's update stays in Python between calls, and at a 1 ms sample that Python costs
more than the C. A controller that is linear between quantised measurements (the verified
walk's joint servo, :class:`compliantctl.verify.walking_run.JointServo`) is moved into the chunk
as well (:class:`LinearServo`): at the end of every grid step flagged as a sample instant t_k,
on the step's end state x(t_k) (the mode's slot order)::

    y   = S x − y_op + n_k                       (the measurements, noise n_k)
    y_q = q ⌊y / q + ½⌋      (quantum q > 0; else y)
    v   = y_q − r_k                              (the error from the reference r_k)
    z⁺  = A z + B v,   u_k = C z + D v           (DiscreteController.step)
    applied = p (delay 1: p ← u_k) or u_k        (the computation delay)
    held = f_k + applied                         (the feed-forward f_k)

and the command held on [t_k, t_{k+1}) goes through the drive law
(:mod:`~compliantctl.hybrid.drive_law`) at every RK4 stage. The rate after an update is
computed with the new command (a conditional branch in the C: only on sample steps; with the
winding currents as states the command enters only the currents' rates, so the step's own
mechanical rate is kept and the currents' rates alone are recomputed). A, B, C, D and S are
generated with the servo's sparsity (``structure``: a per-joint servo's A is block-diagonal,
270 of 3600 entries on the verified walk; S selects 20 of 50 entries), so the C multiplies by
their nonzeros only — the same sums in the same order as the dense product. The
signals n_k, r_k, f_k come per step as inputs (the controller computes them for the sample
instants, they do not depend on the state). One call of ``servo_chunk_<N>`` is N grid steps;
its outputs per step are the state, the rate, the held command, the sample
(:func:`~compliantctl.hybrid.compiled_modes.sample_layout`) and the servo's state (z, p), so the
simulator can cut the chunk at any step and hand over to its Python loop.

Generated once per mode and controller size (n_c states, n_y measurements), compiled and loaded
through the private, digest-checked :mod:`compliantctl.compile_cache`; without a compiler
CasADi's virtual machine evaluates the same functions.
"""

from __future__ import annotations

import functools
import hashlib
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ..compile_cache import CompileCacheWarning, c_compiler, compiled_library, source_digest
from ..errors import CompileError, ParameterError
from ..legs.fast_dynamics import CompiledFunction
from .compiled_modes import casadi_mode_functions, compile_flags, mode_key, sample_layout
from .drive_law import DRIVE_LAW_ROWS

__all__ = ["LinearServo", "LinearSampledController", "SERVO_CHUNKS", "casadi_servo_functions", "ServoFunctions",
           "servo_functions", "servo_patterns", "dense_patterns"]

#: Chunk sizes compiled, in grid steps (a chunk is made of these, largest first).
SERVO_CHUNKS = (32, 8, 2, 1)


@dataclass(frozen=True, eq=False)
class LinearServo:
    """The constant part of a sampled linear servo (module docstring), in the run's joint order.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes (n_c, n_c), (n_c, n_y), (n, n_c), (n, n_y): the controller on the errors v
        (its other inputs zero) [SI: commands V or N m per rad].
    rows : ndarray of int, shape (n_y,)
        Which entries of the state [θ, θm, θ', θm'] (run order) are measured.
    offset : ndarray, shape (n_y,)
        y_op, subtracted from them (the operating point) [rad].
    quanta : ndarray, shape (n_y,)
        The quantum q of each measurement [rad] (0: not quantised).
    delay_steps : int
        0 or 1: the command computed at t_k is applied from t_k or from t_{k+1}.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    rows: np.ndarray
    offset: np.ndarray
    quanta: np.ndarray
    delay_steps: int

    def __post_init__(self) -> None:
        nc, ny, n = self.A.shape[0], len(self.rows), self.C.shape[0]
        for name, value, shape in (("A", self.A, (nc, nc)), ("B", self.B, (nc, ny)), ("C", self.C, (n, nc)),
                                   ("D", self.D, (n, ny)), ("offset", self.offset, (ny,)),
                                   ("quanta", self.quanta, (ny,))):
            if np.shape(value) != shape:
                raise ParameterError(f"LinearServo: {name} must have shape {shape}, got {np.shape(value)}")
        if self.delay_steps not in (0, 1):
            raise ParameterError(f"LinearServo: delay_steps must be 0 or 1, got {self.delay_steps!r}")


@runtime_checkable
class LinearSampledController(Protocol):
    """A :class:`~compliantctl.hybrid.SampledController` whose update is a :class:`LinearServo`.

    Besides ``sample_time`` and ``update``, it offers what the compiled chunk needs; its
    ``update`` must compute the same as the module docstring's law (the simulator runs either).
    """

    sample_time: float

    def update(self, time: float, state: np.ndarray) -> np.ndarray:
        """One controller update, as :class:`~compliantctl.hybrid.SampledController`.

        Parameters
        ----------
        time : float
            The sample instant [s].
        state : ndarray, shape (4n,)
            The plant state at it (run order) [rad, rad/s].

        Returns
        -------
        ndarray, shape (n,)
            The command held until the next sample [V or N m].
        """

    def linear_servo(self) -> LinearServo:
        """The servo's constant part.

        Returns
        -------
        LinearServo
            Its matrices, measured rows, offsets, encoder quanta and delay.
        """

    def servo_signals(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The time-varying inputs of the updates at the sample instants.

        Parameters
        ----------
        times : ndarray, shape (N,)
            Sample instants [s].

        Returns
        -------
        tuple of ndarray
            The noise n_k (N, n_y) [rad], references r_k (N, n_y) [rad] and feed-forward f_k (N, n)
            [V or N m].
        """

    def servo_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The controller's state now.

        Returns
        -------
        tuple of ndarray
            The controller state z (n_c,) [dimensionless: the design's units] and the pending
            command p (n,) (run order) [V or N m].
        """

    def set_servo_state(self, state: np.ndarray, pending: np.ndarray) -> None:
        """Continue from z and p (after a compiled chunk's updates).

        Parameters
        ----------
        state : ndarray, shape (n_c,)
            The controller state z [dimensionless: the design's units].
        pending : ndarray, shape (n,)
            The pending command p (run order) [V or N m].
        """


@functools.cache
def _sources() -> str:
    return source_digest("hybrid/compiled_servo.py")


def casadi_servo_functions(params, double: bool, corners: np.ndarray, nc: int, ny: int, effects=None,
                           windings: bool = False, patterns=None) -> dict:
    """The CasADi functions ``servo_chunk_<N>`` of one support mode and servo size (module docstring).

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support (:func:`~compliantctl.hybrid.compiled_modes.casadi_mode_functions`).
    double : bool
        Double support.
    corners : ndarray, shape (m, 3)
        The sole's corners in its own frame [m].
    nc, ny : int
        The servo's states and measurements.
    effects : ActuatorEffects, optional
        The drives' backlash and cogging (:func:`~compliantctl.hybrid.compiled_modes.casadi_mode_functions`).
    windings : bool, optional
        The winding currents as states (x has 5n entries; the plant step of
        :func:`~compliantctl.hybrid.compiled_modes.casadi_mode_functions`).
    patterns : tuple of ndarray of bool, optional
        Where A, B, C, D and S may be nonzero (:func:`servo_patterns`): the C multiplies by those
        entries only (a per-joint servo's A is block-diagonal: 270 of its 3600 entries on the
        walk); default dense.

    Returns
    -------
    dict of str to casadi.Function
        ``servo_chunk_<N>(x0, t, k, origin, H, u0, drive, z0, p0, A, B, C, D, S, y_op, q, q_on, delay,
        flags, noise, refs, ff) -> (X, F, U, S, Z, P)`` for N in :data:`SERVO_CHUNKS`: N grid steps
        from t (the first ends at origin + (k + 1) H), each flagged one (``flags`` (N,)) followed by
        the servo's update with column j of ``noise`` (n_y, N), ``refs`` (n_y, N) and ``ff``
        (n, N); C, D, S, p0 and u0 in the mode's slot order, A to S with the sparsity of
        ``patterns``; each output column one step's end.
    """
    import casadi as cs  # casadi: imported when the expressions are built (start-up time)
    modes = casadi_mode_functions(params, double, corners, effects, windings)
    held_step, held_rate = modes["held_step"], modes["held_rate"]  # the plant step (its state nx: 4n or 5n)
    n = len(params.joint_names)
    nx = held_rate.size1_in(0)
    sym = cs.MX.sym
    x, f, t, k, origin, grid = sym("x", nx), sym("f", nx), sym("t"), sym("k"), sym("origin"), sym("H")
    u, drive, z, p = sym("u", n), sym("drive", len(DRIVE_LAW_ROWS), n), sym("z", nc), sym("p", n)
    if patterns is None:
        patterns = dense_patterns(n, nc, ny, nx)
    a, b, c, d, select = (sym(name, _sparsity(cs, mask)) for name, mask in zip("ABCDS", patterns))
    y_op, quanta, q_on, delay = sym("y_op", ny), sym("q", ny), sym("q_on", ny), sym("delay")
    flag, noise, ref, ff = sym("flag"), sym("noise", ny), sym("ref", ny), sym("ff", n)
    xe, fe = sym("x_end", nx), sym("f_end", nx)  # a step's end state and its rate under the held command
    y = cs.densify(select @ xe) - y_op + noise
    y = cs.if_else(q_on > 0, cs.floor(y / quanta + 0.5) * quanta, y)
    v = y - ref
    z_new, u_new = cs.densify(a @ z + b @ v), cs.densify(c @ z + d @ v)
    applied = cs.if_else(delay > 0, p, u_new)
    p_new = cs.if_else(delay > 0, u_new, p)
    u_next = ff + applied
    if windings:  # the new command moves only the currents' rates: the mechanics' rate is the step's own
        f_new = cs.vertcat(fe[:4 * n], modes["held_current_rate"](xe, u_next, drive))
    else:
        f_new = held_rate(xe, u_next, drive)
    constant = [a, b, c, d, select, y_op, quanta, q_on, delay]
    branch_in = [xe, fe, z, p, u, *constant, noise, ref, ff, drive]
    updated = cs.Function("servo_update", branch_in, [f_new, u_next, z_new, p_new])
    kept = cs.Function("servo_kept", branch_in, [fe, u, z, p])
    branch = cs.Function.conditional("servo_branch", [kept], updated)  # only a sample step pays the update
    x1, f1, t1, sample = held_step(x, f, t, k, origin, grid, u, drive)
    f_out, u_out, z_out, p_out = branch(flag, x1, f1, z, p, u, *constant, noise, ref, ff, drive)
    step = cs.Function("servo_step", [x, f, t, k, origin, grid, u, drive, z, p, *constant, flag, noise, ref, ff],
                       [x1, f_out, t1, u_out, sample, z_out, p_out])
    functions = {}
    for size in SERVO_CHUNKS:
        x0, t0, k0, u0, z0, p0 = sym("x0", nx), sym("t"), sym("k"), sym("u0", n), sym("z0", nc), sym("p0", n)
        flags, noises, refs, ffs = sym("flags", size), sym("noise", ny, size), sym("refs", ny, size), sym("ff", n, size)
        inputs = [x0, t0, k0, origin, grid, u0, drive, z0, p0, *constant, flags, noises, refs, ffs]
        xs, ts, ks, us, zs, ps = x0, t0, k0, u0, z0, p0
        fs = held_rate(x0, u0, drive)
        cols: dict[str, list] = {key: [] for key in "xfuszp"}
        for j in range(size):
            xs, fs, ts, us, s_j, zs, ps = step(xs, fs, ts, ks, origin, grid, us, drive, zs, ps, *constant, flags[j],
                                               noises[:, j], refs[:, j], ffs[:, j])
            ks = ks + 1
            for key, value in zip("xfuszp", (xs, fs, us, s_j, zs, ps)):
                cols[key].append(value)
        functions[f"servo_chunk_{size}"] = cs.Function(f"hybrid_servo_chunk_{size}", inputs,
                                                       [cs.horzcat(*cols[key]) for key in "xfuszp"])
    return functions


def dense_patterns(n: int, nc: int, ny: int, nx: int) -> tuple[np.ndarray, ...]:
    """Every entry of A, B, C, D and S possibly nonzero (:func:`casadi_servo_functions`' default).

    Parameters
    ----------
    n, nc, ny, nx : int
        Joints, servo states, measurements, plant states.

    Returns
    -------
    tuple of ndarray of bool
        Shapes (n_c, n_c), (n_c, n_y), (n, n_c), (n, n_y), (n_y, nx).
    """
    return tuple(np.ones(shape, dtype=bool) for shape in ((nc, nc), (nc, ny), (n, nc), (n, ny), (ny, nx)))


def servo_patterns(constants: tuple) -> tuple[np.ndarray, ...]:
    """Where the servo's A, B, C, D and S are nonzero (the sparsity the chunks are generated for).

    Parameters
    ----------
    constants : tuple
        :func:`servo_constants` [the servo's units].

    Returns
    -------
    tuple of ndarray of bool
        The nonzero entries of A, B, C, D, S.
    """
    return tuple(np.asarray(value, dtype=float) != 0 for value in constants[:5])


def _sparsity(cs, mask: np.ndarray):
    """A CasADi sparsity with the True entries of ``mask`` as its nonzeros."""
    rows, cols = np.nonzero(mask)
    return cs.Sparsity.triplet(mask.shape[0], mask.shape[1], rows.tolist(), cols.tolist())


def _nonzeros(value, mask: np.ndarray, name: str) -> np.ndarray:
    """The entries of ``value`` at ``mask`` in CasADi's order (column by column), checked: nothing nonzero outside."""
    value = np.asarray(value, dtype=float)
    if value.shape != mask.shape or np.any(value[~mask] != 0):
        raise ParameterError(f"servo chunk: {name} has shape {value.shape} or nonzero entries outside the sparsity the "
                             f"chunks were generated for ({mask.shape}, {int(mask.sum())} nonzeros): generate them for "
                             "this servo (servo_functions(..., structure=its constants))")
    return value.ravel(order="F")[mask.ravel(order="F")]


class ServoFunctions:
    """One mode's ``servo_chunk`` functions on numpy arrays (compiled C or CasADi's VM).

    Parameters
    ----------
    functions : dict of str to casadi.Function
        :func:`casadi_servo_functions` (used without a library).
    library : CompiledLibrary or None
        Their compiled library.
    n, nc, ny : int
        Joints, servo states, measurements.
    nx : int, optional
        Plant states (default 4n).
    patterns : tuple of ndarray of bool, optional
        The sparsity of A, B, C, D, S the functions were generated for (:func:`servo_patterns`;
        default dense).
    """

    def __init__(self, functions: dict, library, n: int, nc: int, ny: int, nx: int | None = None, patterns=None):
        self.n, self.nc, self.ny = n, nc, ny
        nx = 4 * n if nx is None else nx
        self.compiled = library is not None
        self._vm = functions
        self._constant_of = {}
        self._patterns = dense_patterns(n, nc, ny, nx) if patterns is None else tuple(patterns)
        if library is None:
            return
        m = sample_layout(n)["guard"].stop
        self._inputs = {}
        self._calls = {}
        nonzeros = [int(mask.sum()) for mask in self._patterns]
        for size in SERVO_CHUNKS:
            shapes = (nx, 1, 1, 1, 1, n, len(DRIVE_LAW_ROWS) * n, nc, n, *nonzeros, ny, ny, ny, 1, size, ny * size,
                      ny * size, n * size)
            bufs = tuple(np.zeros(s) for s in shapes)
            self._inputs[size] = bufs
            self._calls[size] = CompiledFunction(library, f"hybrid_servo_chunk_{size}", len(bufs),
                                                 (nx * size, nx * size, n * size, m * size, nc * size,
                                                  n * size)).bound(*bufs)

    def chunk(self, x0, t: float, k: int, origin: float, grid: float, command, drive_law, servo, constant, flags,
              noise, refs, ff):
        """``len(flags)`` grid steps with the servo's updates in C (module docstring).

        Parameters
        ----------
        x0 : ndarray, shape (4n,) or (5n,)
            The state at t (mode order) [rad, rad/s].
        t : float
            The start [s].
        k : int
            The grid index of the first step (it ends at origin + (k + 1) H).
        origin, grid : float
            The grid's origin and step H [s].
        command : ndarray, shape (n,)
            The command held from t (mode order) [V or N m].
        drive_law : ndarray, shape (7, n)
            The drive law's parameters (mode order).
        servo : tuple of ndarray
            (z (n_c,), p (n,) mode order): the servo's state and pending command.
        constant : tuple of ndarray
            [dimensionless: the servo's matrices; y_op [rad], q [rad]]
            (A, B, C, D, S, y_op, q, q_on, delay) with C, D, S in the mode's order
            (:meth:`constants`); the same object as before skips its copy.
        flags : ndarray, shape (N,)
            1.0 where the step ends on a sample instant (the servo updates there), else 0.
        noise, refs : ndarray, shape (N, n_y)
            Each step's n_k and r_k [rad] (used on flagged steps).
        ff : ndarray, shape (N, n)
            Each step's f_k (mode order) [V or N m].

        Returns
        -------
        X, F : ndarray, shape (N, 4n) or (N, 5n)
            The states and the rates (after the update) at each step's end.
        U : ndarray, shape (N, n)
            The command held after each step's end (mode order).
        S : ndarray, shape (N, 22 + n)
            The samples (the command held during the step).
        Z, P : ndarray, shape (N, n_c) and (N, n)
            The servo's state and pending command after each step.
        """
        steps = len(flags)
        z, p = servo
        parts, at = [], 0
        while at < steps:
            size = next(c for c in SERVO_CHUNKS if c <= steps - at)
            cut = slice(at, at + size)
            if not self.compiled:
                if self._constant_of.get(0) is not constant:
                    import casadi as cs  # casadi: the VM path only
                    self._vm_constant = [cs.DM(_sparsity(cs, mask), _nonzeros(value, mask, name))
                                         for name, value, mask in zip("ABCDS", constant, self._patterns)] + \
                        list(constant[5:])
                    self._constant_of[0] = constant
                out = self._vm[f"servo_chunk_{size}"](x0, t, k, origin, grid, command, drive_law, z, p,
                                                      *self._vm_constant, flags[cut], noise[cut].T, refs[cut].T,
                                                      ff[cut].T)
                part = [np.asarray(o).T for o in out]
            else:
                c = self._inputs[size]
                c[0][:], c[1][0], c[2][0], c[3][0], c[4][0], c[5][:] = x0, t, k, origin, grid, command
                c[7][:], c[8][:] = z, p
                if self._constant_of.get(size) is not constant:
                    c[6][:] = np.asarray(drive_law, dtype=float).ravel(order="F")
                    for i, (name, value, mask) in enumerate(zip("ABCDS", constant, self._patterns)):
                        c[9 + i][:] = _nonzeros(value, mask, name)
                    for i, value in enumerate(constant[5:]):
                        c[14 + i][:] = np.asarray(value, dtype=float).ravel(order="F")
                    self._constant_of[size] = constant
                c[18][:] = flags[cut]
                c[19][:] = noise[cut].ravel()
                c[20][:] = refs[cut].ravel()
                c[21][:] = ff[cut].ravel()
                part = [o.reshape(size, -1).copy() for o in self._calls[size]()]
            parts.append(part)
            x0, command, z, p = part[0][-1], part[2][-1], part[4][-1], part[5][-1]
            at += size
            k += size
            t = origin + k * grid
        if len(parts) == 1:
            return tuple(parts[0])
        return tuple(np.concatenate([q[i] for q in parts]) for i in range(6))


def servo_constants(servo: LinearServo, slots: np.ndarray, columns: np.ndarray) -> tuple:
    """The servo's constant inputs for one mode (:meth:`ServoFunctions.chunk`).

    Parameters
    ----------
    servo : LinearServo
    slots : ndarray of int, shape (n,)
        The run-order joint of each of the mode's joints.
    columns : ndarray of int, shape (4n,) or (5n,)
        The run-order state entry of each of the mode's state entries.

    Returns
    -------
    tuple
        (A, B, C, D, S, y_op, q, q_on, delay): C and D in the mode's command order, S (n_y, 4n or 5n)
        selecting the measured entries of the mode's state, q with 1 where not quantised.
    """
    where = np.empty(len(columns), dtype=int)
    where[columns] = np.arange(len(columns))
    select = np.zeros((len(servo.rows), len(columns)))
    select[np.arange(len(servo.rows)), where[np.asarray(servo.rows)]] = 1.0
    quanta = np.asarray(servo.quanta, dtype=float)
    on = (quanta > 0).astype(float)
    return (np.asarray(servo.A, float), np.asarray(servo.B, float), np.asarray(servo.C, float)[slots],
            np.asarray(servo.D, float)[slots], select, np.asarray(servo.offset, float), np.where(on > 0, quanta, 1.0),
            on, np.array([float(servo.delay_steps)]))


def servo_functions(params, double: bool, corners: np.ndarray, nc: int, ny: int, *,
                    compile_c: bool = True, effects=None, windings: bool = False, structure=None) -> ServoFunctions:
    """One mode's servo chunks, compiled to C through the compile cache when possible.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
    double : bool
    corners : ndarray, shape (m, 3)
        As :func:`casadi_servo_functions`.
    nc, ny : int
        The servo's states and measurements.
    compile_c : bool, optional
        Compile when a compiler is available (default); else, or when the compile fails, CasADi's VM.
    effects : ActuatorEffects, optional
        As :func:`casadi_servo_functions`.
    windings : bool, optional
        As :func:`casadi_servo_functions`.
    structure : tuple, optional
        The servo's constants in this mode (:func:`servo_constants`): the chunks are generated for
        the sparsity of their A, B, C, D and S (:func:`servo_patterns`; the C multiplies by their
        nonzeros only, the same numbers) and accept only constants inside it; default dense.

    Returns
    -------
    ServoFunctions
    """
    n = len(params.joint_names)
    nx = (5 if windings else 4) * n
    patterns = dense_patterns(n, nc, ny, nx) if structure is None else servo_patterns(structure)
    cc = c_compiler() if compile_c else None
    if cc is not None:
        shape = hashlib.sha256(b"".join(np.packbits(mask).tobytes() + repr(mask.shape).encode()
                                        for mask in patterns)).hexdigest()
        key = hashlib.sha256(f"{mode_key(params, double, corners, effects, windings)} {nc} {ny} {shape} "
                             f"{_sources()}".encode()).hexdigest()[:16]
        try:
            lib = compiled_library(f"hybrid_servo_{key}",
                                   lambda build: _write_source(build, params, double, corners, nc, ny, effects, windings,
                                                               patterns),
                                   compiler=cc, flags=compile_flags())
            return ServoFunctions({}, lib, n, nc, ny, nx, patterns)
        except CompileError as exc:  # the VM below computes the same numbers
            warnings.warn(f"compliantctl: {exc}; the hybrid servo chunks use CasADi's virtual machine instead",
                          CompileCacheWarning, stacklevel=2)
    return ServoFunctions(casadi_servo_functions(params, double, corners, nc, ny, effects, windings, patterns), None, n,
                          nc, ny, nx, patterns)


def _write_source(build: Path, params, double: bool, corners: np.ndarray, nc: int, ny: int, effects=None,
                  windings: bool = False, patterns=None) -> Path:
    """The compile cache's ``write_source``: C for the servo chunks in one file."""
    import casadi as cs  # casadi: imported when the expressions are built (start-up time)
    functions = casadi_servo_functions(params, double, corners, nc, ny, effects, windings, patterns)
    gen = cs.CodeGenerator("hybrid_servo.c", {"with_header": False})
    for size in SERVO_CHUNKS:
        gen.add(functions[f"servo_chunk_{size}"])
    gen.generate(str(build) + os.sep)
    return build / "hybrid_servo.c"
