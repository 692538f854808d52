"""The legs' welded forward dynamics as CasADi expressions (adam-robotics), optionally compiled to C.

This is the second rigid-body library behind the engine interface: adam builds the floating-base
mass matrix M, bias forces h, the stance sole's Jacobian J_c = [J_b J_j] and its drift J_c' ν as
CasADi expressions (mixed velocity representation), all with :data:`~compliantctl.legs.engine.GRAVITY`.
Eliminating the welded stance sole (J_c ν' + J_c' ν = 0) gives, with N_1 = [−J_b⁻¹ J_j; I],

.. math::

    N_1^\\top M N_1 \\, \\theta'' = N_1^\\top\\left(S^\\top \\tau - h
        - M \\begin{bmatrix} -J_b^{-1} J_c' \\nu \\\\ 0 \\end{bmatrix}\\right)

the same dynamics as :meth:`PinocchioEngine.welded_dynamics` (independent implementation, used
in the tests as the second library). :func:`compiled_welded_dynamics` generates C once per URDF,
joint list and stance sole, compiles it with the system C compiler into a cache directory and
loads it; :func:`welded_dynamics_function` falls back to Pinocchio when adam or a compiler is missing.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import ParameterError
from .engine import GRAVITY, MissingDependencyError, load_engine
from .support import stance_basis, welded_configuration

__all__ = ["casadi_welded_dynamics", "compiled_welded_dynamics", "welded_dynamics_function", "cache_dir"]


def cache_dir() -> Path:
    """Where compiled dynamics are kept (``$COMPLIANTCTL_CACHE`` or ``~/.cache/compliantctl``)."""
    return Path(os.environ.get("COMPLIANTCTL_CACHE", Path.home() / ".cache" / "compliantctl"))


def casadi_welded_dynamics(urdf: str | Path, joint_names: Sequence[str], stance_frame: str):
    """CasADi function ``theta_ddot = f(theta, theta_dot, tau)`` (each (n,)) built with adam.

    Joints of the URDF not in ``joint_names`` are fixed at zero by adam (lock them at 0 in the
    Pinocchio model too when comparing).
    """
    try:
        import casadi as cs
        from adam.casadi import KinDynComputations
    except ImportError:
        raise MissingDependencyError("the CasADi legs dynamics need adam-robotics[casadi]: "
                                     "pip install 'compliantctl[legs]'") from None
    kd = KinDynComputations(str(urdf), list(joint_names), gravity=np.array([0.0, 0.0, -GRAVITY, 0.0, 0.0, 0.0]))
    n = len(joint_names)
    theta, theta_dot, tau = cs.SX.sym("theta", n), cs.SX.sym("theta_dot", n), cs.SX.sym("tau", n)
    base_to_sole = kd.forward_kinematics(stance_frame, cs.SX.eye(4), theta)
    rot, pos = base_to_sole[:3, :3], base_to_sole[:3, 3]
    h_base = cs.vertcat(cs.horzcat(rot.T, -rot.T @ pos), cs.horzcat(cs.SX.zeros(1, 3), cs.SX.ones(1, 1)))
    jac = kd.jacobian(stance_frame, h_base, theta)
    jb, jj = jac[:, :6], jac[:, 6:]
    n1 = cs.vertcat(-cs.solve(jb, jj), cs.SX.eye(n))
    v_base = n1[:6, :] @ theta_dot
    nu = cs.vertcat(v_base, theta_dot)
    mass = kd.mass_matrix(h_base, theta)
    bias = kd.bias_force(h_base, theta, v_base, theta_dot)
    drift = kd.jacobian_dot(stance_frame, h_base, theta, v_base, theta_dot) @ nu
    base_acc = -cs.solve(jb, drift)
    rhs = n1.T @ (cs.vertcat(cs.SX.zeros(6), tau) - bias - mass[:, :6] @ base_acc)
    theta_ddot = cs.solve(n1.T @ mass @ n1, rhs)
    return cs.Function("legs_welded_dynamics", [theta, theta_dot, tau], [theta_ddot],
                       ["theta", "theta_dot", "tau"], ["theta_ddot"])


def compiled_welded_dynamics(urdf: str | Path, joint_names: Sequence[str], stance_frame: str, *,
                             compiler: str | None = None, flags: Sequence[str] = ("-O2",)):
    """The CasADi dynamics compiled to a shared library (cached), loaded with ``casadi.external``.

    Raises
    ------
    MissingDependencyError
        No C compiler (``cc``/``gcc``) on the PATH.
    """
    import casadi as cs
    cc = compiler or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise MissingDependencyError("no C compiler found (cc/gcc); use welded_dynamics_function(backend='pinocchio')")
    urdf = Path(urdf).resolve()
    key = hashlib.sha256(urdf.read_bytes() + repr((tuple(joint_names), stance_frame, cs.__version__, GRAVITY,
                                                   tuple(flags))).encode()).hexdigest()[:16]
    out = cache_dir() / f"legs_dyn_{key}.so"
    if not out.is_file():
        fn = casadi_welded_dynamics(urdf, joint_names, stance_frame)
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
            src = Path(tmp) / "legs_dyn.c"
            gen = cs.CodeGenerator(src.name, {"with_header": False})
            gen.add(fn)
            gen.generate(str(tmp) + os.sep)
            lib = Path(tmp) / out.name
            result = subprocess.run([cc, *flags, "-fPIC", "-shared", str(src), "-o", str(lib)],
                                    capture_output=True, text=True)
            if result.returncode != 0:
                raise ParameterError(f"compiling the legs dynamics failed ({cc}): {result.stderr[-2000:]}")
            os.replace(lib, out)  # atomic: a concurrent reader sees the old or the new file, never half
    return cs.external("legs_welded_dynamics", str(out))


def welded_dynamics_function(urdf: str | Path, joint_names: Sequence[str], stance_frame: str, *,
                             backend: str = "auto") -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """θ'' = f(θ, θ', τ) with the stance sole welded, from the fastest available backend.

    Parameters
    ----------
    backend : {"auto", "compiled", "casadi", "pinocchio"}
        ``auto``: compiled CasADi if adam and a C compiler are present, else Pinocchio.
    """
    if backend not in ("auto", "compiled", "casadi", "pinocchio"):
        raise ParameterError(f"backend: expected auto, compiled, casadi or pinocchio, got {backend!r}")
    if backend in ("auto", "compiled"):
        try:
            fn = compiled_welded_dynamics(urdf, joint_names, stance_frame)
            return lambda th, thd, tau: np.asarray(fn(th, thd, tau)).ravel()
        except MissingDependencyError:
            if backend == "compiled":
                raise
    if backend == "casadi":
        fn = casadi_welded_dynamics(urdf, joint_names, stance_frame)
        return lambda th, thd, tau: np.asarray(fn(th, thd, tau)).ravel()
    eng = load_engine(urdf, joint_names)

    def pinocchio_dynamics(th, thd, tau):
        q = welded_configuration(eng, th, stance_frame)
        n1 = stance_basis(eng, q, stance_frame)
        return eng.welded_dynamics(q, n1 @ thd, tau, stance_frame)[eng.idx_v]
    return pinocchio_dynamics
