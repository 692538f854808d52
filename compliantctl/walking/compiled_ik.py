"""The posture solver of :func:`compliantctl.legs.ik.solve_posture` with its iteration compiled to C.

A pattern solves the legs' inverse kinematics at every sample (thousands of times); in Python
each iteration costs a dozen Pinocchio calls and small numpy factorisations. Here one
iteration of the same damped least-squares Newton–Raphson is one CasADi function of the
kinematics (adam-robotics, from the URDF), generated to C once per URDF, joint list and
support and loaded through the private, digest-checked :mod:`compliantctl.compile_cache`:

* the task error e(θ) = [c* − c; p* − p; −log(R*ᵀ R)] of the COM and the other sole in the
  stance sole's frame, and the base-orientation error e_b(θ) = −log(R_b*ᵀ R_b);
* their Jacobians J = −∂e/∂θ, J_b = −∂e_b/∂θ by algorithmic differentiation (the same
  quantities ``solve_posture`` assembles from Pinocchio's frame Jacobians, N_1 and Jlog3);
* the damped step Δθ = Jᵀ (J Jᵀ + μ² I)⁻¹ e, the step with the base correction in the null space
  of J, and the task cost ‖e‖² at both clipped trial postures.

The accept/reject logic and μ's schedule stay in Python, line for line those of
``solve_posture``, so the iterates are the same up to rounding. The prioritised step uses the
closed form for the case this module accepts, m = n − 1 primary rows (COM and a full foot pose
on 10 joints): the null-space projector Z = I − J⁺ J has rank one, Z = z zᵀ, so J_b Z = a zᵀ
(a = J_b z) and the minimum-norm least-squares correction of J_b Z x = r is x = z (a·r)/‖a‖², written
without z as (J_b Z)ᵀ r / ‖J_b Z‖²_F — what ``numpy.linalg.lstsq`` returns for that rank-one
matrix.

The rotation logarithm: with v = (R − Rᵀ)^∨ = 2 sin φ u and c = (tr R − 1)/2 = cos φ,
log R = (φ / sin φ) v / 2, φ = atan2(‖v‖/2, c); below sin² φ = 10⁻⁶ the factor φ/sin φ is its
series 1 + s²/6 + 3 s⁴/40 in s² = sin² φ (error below 10⁻¹⁹), which keeps the derivative finite at
R = I.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np

from ..compile_cache import c_compiler, compiled_library, source_digest
from ..legs.engine import GRAVITY, MissingDependencyError, PinocchioEngine
from ..legs.fast_dynamics import CompiledFunction, adam_kinematics
from ..legs.support import Support, welded_configuration

__all__ = ["CompiledPostureSolver", "compiled_posture_solver", "casadi_ik_iteration"]

#: Rows of the primary task: COM (3), foot position (3), foot orientation (3).
PRIMARY_ROWS = 9

#: Layout of the target vector: COM (3) [m], foot position (3) [m], foot rotation (9, row-major),
#: base rotation (9, row-major) [-].
TARGET_SIZE = 24


def _log3(cs, rot):
    """log(R) (3,) of a CasADi 3 x 3 rotation [rad], smooth at R = I (module docstring)."""
    v = cs.vertcat(rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1])
    s2 = cs.sumsqr(v) / 4
    c = (rot[0, 0] + rot[1, 1] + rot[2, 2] - 1) / 2
    big = s2 >= 1e-6
    s_safe = cs.sqrt(cs.if_else(big, s2, 1.0))
    factor = cs.if_else(big, cs.atan2(s_safe, c) / s_safe, 1 + s2 / 6 + 3 * s2 ** 2 / 40)
    return factor * v / 2


def _spd_solve(cs, matrix, rhs):
    """matrix⁻¹ rhs for a symmetric positive definite CasADi matrix, by Cholesky (fewer operations than
    CasADi's general symbolic QR)."""
    size = matrix.shape[0]
    low = [[None] * size for _ in range(size)]
    for i in range(size):
        for j in range(i + 1):
            acc = matrix[i, j] - sum((low[i][k] * low[j][k] for k in range(j)), cs.SX(0))
            low[i][j] = cs.sqrt(acc) if i == j else acc / low[j][j]
    cols = []
    for c in range(rhs.shape[1]):
        y = []
        for i in range(size):
            y.append((rhs[i, c] - sum((low[i][k] * y[k] for k in range(i)), cs.SX(0))) / low[i][i])
        x = [None] * size
        for i in reversed(range(size)):
            x[i] = (y[i] - sum((low[k][i] * x[k] for k in range(i + 1, size)), cs.SX(0))) / low[i][i]
        cols.append(cs.vertcat(*x))
    return cs.horzcat(*cols)


#: Entries of one posture in the output: COM (3), base position (3), base rotation (9).
_POSTURE = 15


def _output_size(n: int) -> int:
    return 2 + _POSTURE + 2 * (n + 2 + _POSTURE)


def casadi_ik_iteration(urdf: str | Path, joint_names, support: Support):
    """CasADi function of one iteration of the posture solver for one support.

    Parameters
    ----------
    urdf : str or Path
        The legs URDF (read by adam, never executed); joints not in ``joint_names`` are fixed at 0 rad.
    joint_names : sequence of str
        The actuated joints, in θ order.
    support : Support
        Which sole is welded (the world frame) and which one the foot target is for (the swing
        sole in single support, the closing sole in double support).

    Returns
    -------
    casadi.Function
        ``ik_iteration(theta (n,) [rad], target (24,), mu [m, rad], limits (2n,) [rad]) -> out``
        with ``out`` = [‖e‖², max|e|, posture at θ, then for the prioritised and the plain trial:
        θ_trial (n), ‖e‖², max|e|, posture at θ_trial], a posture being the COM (3) [m], the base
        position (3) [m] and rotation (9, row-major) in the stance sole's frame; ``target`` as
        :data:`TARGET_SIZE` says, ``limits`` the lower then the upper joint limits [rad].

    Raises
    ------
    MissingDependencyError
        adam-robotics or CasADi is not installed (the ``legs`` extra).
    """
    cs, kd = adam_kinematics(urdf, joint_names)
    n = len(joint_names)
    foot = support.swing_frame or support.closing_frame
    theta, target, mu, limits = cs.SX.sym("theta", n), cs.SX.sym("target", TARGET_SIZE), cs.SX.sym("mu"), \
        cs.SX.sym("limits", 2 * n)
    com_ref, foot_ref = target[0:3], target[3:6]
    foot_rot_ref = cs.reshape(target[6:15], 3, 3).T  # row-major in the vector
    base_rot_ref = cs.reshape(target[15:24], 3, 3).T
    lo, hi = limits[:n], limits[n:]

    def kinematics(th):
        base_to_sole = kd.forward_kinematics(support.stance_frame, cs.SX.eye(4), th)
        rot, pos = base_to_sole[:3, :3], base_to_sole[:3, 3]
        base_rot, base_pos = rot.T, -rot.T @ pos
        h_base = cs.vertcat(cs.horzcat(base_rot, base_pos), cs.horzcat(cs.SX.zeros(1, 3), cs.SX.ones(1, 1)))
        com = kd.CoM_position(h_base, th)
        sole = kd.forward_kinematics(foot, h_base, th)
        err = cs.vertcat(com_ref - com, foot_ref - sole[:3, 3], -_log3(cs, foot_rot_ref.T @ sole[:3, :3]))
        base_err = -_log3(cs, base_rot_ref.T @ base_rot)
        return err, base_err, com, base_pos, base_rot

    err, base_err, com, base_pos, base_rot = kinematics(theta)
    jac = -cs.jacobian(err, theta)
    base_jac = -cs.jacobian(base_err, theta)
    gram = jac @ jac.T
    step = jac.T @ _spd_solve(cs, gram + mu ** 2 * cs.SX.eye(err.shape[0]), err)
    null = cs.SX.eye(n) - jac.T @ _spd_solve(cs, gram, jac)
    base_in_null = base_jac @ null
    correction = null @ (base_in_null.T @ (base_err - base_jac @ step)) / cs.sumsqr(base_in_null)
    parts = [cs.sumsqr(err), cs.mmax(cs.fabs(err)), com, base_pos, cs.reshape(base_rot.T, 9, 1)]
    for trial_step in (step + correction, step):
        trial = cs.fmin(cs.fmax(theta + trial_step, lo), hi)
        t_err, _, t_com, t_pos, t_rot = kinematics(trial)
        parts += [trial, cs.sumsqr(t_err), cs.mmax(cs.fabs(t_err)), t_com, t_pos, cs.reshape(t_rot.T, 9, 1)]
    out = cs.vertcat(*parts)
    return cs.Function(f"ik_iteration_{support.mode}", [theta, target, mu, limits], [out],
                       ["theta", "target", "mu", "limits"], ["out"], {"cse": True})


@functools.cache
def _sources() -> str:
    return source_digest("walking/compiled_ik.py", "legs/fast_dynamics.py")


class CompiledPostureSolver:
    """``solve_posture``'s damped Newton–Raphson on the compiled iteration, for the targets of a pattern.

    Every target has the COM, the other sole's position and orientation and the base orientation
    (the whole-body motion of :mod:`compliantctl.walking.whole_body`). Not thread-safe.

    Parameters
    ----------
    engine : PinocchioEngine
        The legs (joint order and limits).
    functions : mapping of support mode to CompiledFunction
        :func:`casadi_ik_iteration` compiled for each support mode.
    """

    def __init__(self, engine: PinocchioEngine, functions):
        self.engine = engine
        self._functions = dict(functions)
        self._limits = np.concatenate([engine.lower_limits, engine.upper_limits])
        n = engine.n_joints
        self._theta, self._target, self._mu = np.zeros(n), np.zeros(TARGET_SIZE), np.zeros(1)
        self._evaluate = {mode: fn.bound(self._theta, self._target, self._mu, self._limits)
                          for mode, fn in self._functions.items()}

    def solve(self, mode: str, target: np.ndarray, start: np.ndarray, *, tol: float = 1e-10, max_iter: int = 200,
              damping: float = 1e-2):
        """The posture meeting ``target``, by the iteration of ``solve_posture`` (same tolerances).

        Parameters
        ----------
        mode : {"single_right", "single_left", "double"}
            The support.
        target : array (24,)
            COM [m], foot position [m], foot rotation and base rotation (row-major) in the stance
            sole's frame.
        start : array (n,)
            Initial posture [rad] (clipped into the limits).
        tol : float
            Largest task error accepted [m, rad] (as :func:`compliantctl.legs.ik.solve_posture`).
        max_iter : int
            Most iterations [dimensionless].
        damping : float
            Initial μ [m, rad].

        Returns
        -------
        (theta, iterations, com, base_position, base_rotation) or None
            θ (n,) [rad], the iterations taken, and at θ the COM (3,) [m] and the base placement
            (3,) [m], (3, 3) in the stance sole's frame; None when the target was not met (the
            caller then asks ``solve_posture`` for its error message).
        """
        evaluate, limits, n = self._evaluate[mode], self._limits, self.engine.n_joints
        theta = np.clip(np.asarray(start, dtype=float), limits[:n], limits[n:])
        self._target[:] = target
        mu = damping

        def iteration():
            self._theta[:] = theta
            self._mu[0] = mu
            return evaluate()[0]
        out = iteration()
        cost, worst, posture = out[0], out[1], out[2:2 + _POSTURE].copy()
        first, second = 2 + _POSTURE, 2 + _POSTURE + n + 2 + _POSTURE  # where the two trials start
        it = 0
        for it in range(1, max_iter + 1):
            if worst < tol:
                break
            # the prioritised trial first, then the plain step (as solve_posture)
            for at in (first, second):
                if out[at + n] < cost:
                    theta, cost, worst = out[at:at + n].copy(), out[at + n], out[at + n + 1]
                    posture = out[at + n + 2:at + n + 2 + _POSTURE].copy()
                    mu = max(mu / 3.0, 1e-9)
                    break
            else:
                mu *= 4.0
                if mu > 1e4:
                    break
            if worst >= tol:  # the next iteration needs the step at the new posture (or the new mu)
                out = iteration()
        if not worst < tol:
            return None
        return theta, it, posture[:3], posture[3:6], posture[6:].reshape(3, 3)


def compiled_posture_solver(engine: PinocchioEngine, *, flags=("-O2",)) -> CompiledPostureSolver | None:
    """The compiled posture solver of ``engine``'s legs, or None where it cannot be used.

    It needs adam-robotics, CasADi and a C compiler, and legs whose unlisted joints are locked at
    0 rad (adam fixes them there). The library is compiled once (cached by the URDF's bytes, the
    joints, CasADi's version, the flags and this code) and checked by
    :func:`compliantctl.compile_cache.compiled_library` on every load.

    Parameters
    ----------
    engine : PinocchioEngine
        The legs (URDF, joints, locked joints).
    flags : sequence of str
        C compiler flags (part of the cache key).

    Returns
    -------
    CompiledPostureSolver or None
        None for legs of other than 10 joints (the prioritised step's closed form needs
        exactly one joint more than the 9 primary rows), without adam, CasADi or a compiler, or
        when its kinematics do not give Pinocchio's
        (COM and base placement within 1e-9 m at a posture inside the limits; e.g. a joint locked
        away from 0 rad, which adam cannot hold).

    Raises
    ------
    CompileError
        The compiler failed.
    """
    if engine.n_joints != PRIMARY_ROWS + 1:  # the closed-form prioritised step needs a one-dimensional null space
        return None
    cc = c_compiler()
    if cc is None:
        return None
    try:
        cs, _ = adam_kinematics(engine.urdf, engine.joint_names)  # adam and CasADi are optional
    except MissingDependencyError:
        return None
    modes = ("single_right", "single_left", "double")
    key = hashlib.sha256(engine.urdf.resolve().read_bytes() + repr((engine.joint_names, cs.__version__, GRAVITY,
                                                                    tuple(flags), _sources())).encode()).hexdigest()[:16]

    def build():
        return [casadi_ik_iteration(engine.urdf, engine.joint_names, Support(mode=m)) for m in modes]

    def write_source(folder: Path) -> Path:
        gen = cs.CodeGenerator("ik_iteration.c", {"with_header": False})
        for fn in build():
            gen.add(fn)
        gen.generate(str(folder) + "/")
        return folder / "ik_iteration.c"

    lib = compiled_library(f"legs_ik_{key}", write_source, compiler=cc, flags=tuple(flags))
    size = _output_size(engine.n_joints)
    solver = CompiledPostureSolver(engine, {m: CompiledFunction(lib, f"ik_iteration_{m}", n_in=4, out_sizes=(size,))
                                            for m in modes})
    return solver if _agrees_with_pinocchio(solver) else None


def _agrees_with_pinocchio(solver: CompiledPostureSolver) -> bool:
    """The compiled kinematics give Pinocchio's COM and base placement at a posture inside the limits
    (not so when the engine locks a joint away from 0 rad, which adam cannot)."""
    engine = solver.engine
    theta = 0.3 * engine.lower_limits + 0.7 * engine.upper_limits
    target = np.concatenate([np.zeros(6), np.eye(3).ravel(), np.eye(3).ravel()])
    for mode, fn in solver._functions.items():
        support = Support(mode=mode)
        out = fn(theta, target, 1.0, solver._limits)[2:2 + _POSTURE]
        q = welded_configuration(engine, theta, support.stance_frame)
        rot = engine.pin.Quaternion(q[3:7]).toRotationMatrix()
        gaps = (out[:3] - engine.com(q), out[3:6] - q[:3], out[6:] - rot.ravel())
        if max(float(np.max(np.abs(g))) for g in gaps) > 1e-9:
            return False
    return True

