"""The terms of the worst-configuration problem (4.1) with their exact gradients, compiled.

:mod:`compliantctl.impact.worst` maximises one joint torque over x = [q, α1, α2, β1, β2, q'] (2n + 4)
subject to J(q) q' = v n_v(α) and n(β)·n_v(α) ≥ 0. This module writes the three functions as CasADi
expressions of adam's rigid-body terms at the fixed base and differentiates them by CasADi's
automatic differentiation, so SLSQP gets exact gradients in one call instead of 2n + 5 finite
differences:

.. math::

    \\tau(x) = M(q) q''_0 + h(q, q') + F\\, J(q)^\\top n, \\qquad
    F = F_c \\text{ (constant) or }
    k \\left(\\frac{e + 1}{2 k\\, \\mu}\\right)^{e/(e+1)} \\max(n \\cdot J q', 0)^{2e/(e+1)},

μ = nᵀ J M⁻¹ Jᵀ n the mobility along n (1/μ the effective mass), the second form the undamped
Hertz peak force of :meth:`~compliantctl.impact.hertz.HertzContact.peak_force` (exponent and
stiffness are inputs). The library is compiled once per URDF, joint list, end effector and gravity
and kept by :mod:`compliantctl.compile_cache` (private, digest-checked).
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..compile_cache import compiled_library, source_digest
from ..legs.fast_dynamics import CompiledFunction
from .compiled import arm_structure, kin_dyn

__all__ = ["SearchTerms", "search_terms", "casadi_search_terms"]


def _direction(cs, polar, azimuth):
    """The unit vector of :func:`compliantctl.impact.worst.direction` as a CasADi expression."""
    s = cs.sin(polar)
    return cs.vertcat(s * cs.cos(azimuth), s * cs.sin(azimuth), cs.cos(polar))


def casadi_search_terms(urdf: str | Path, joint_names: Sequence[str], end_effector: str, gravity: Sequence[float]):
    """CasADi function of (4.1)'s terms and their Jacobians in x (module docstring).

    Parameters
    ----------
    urdf : str or Path
        The arm's URDF (read by adam, never executed).
    joint_names : sequence of str
        The joints, base to tip (n).
    end_effector : str
        The URDF link where the impact happens.
    gravity : sequence of float
        Gravity in the base frame [m/s^2].

    Returns
    -------
    casadi.Function
        ``arm_search_terms(x (2n+4,), p (n+5,)) -> (tau (n,) [N m], dtau_dx (n, 2n+4),
        residual (3,) [m/s], dresidual_dx (3, 2n+4), hemisphere [-], dhemisphere_dx (1, 2n+4),
        inertia_condition [-], dinertia_condition_dx (1, 2n+4))``, the condition det M / Π M_jj
        with p = [q''_0 (n) [rad/s^2], v [m/s], hertz (1: the Hertz force, 0: the constant),
        F_c [N], k [N/m^e], e [-]].

    Raises
    ------
    MissingDependencyError
        adam-robotics or CasADi is not installed.
    CompileError
        adam cannot read the URDF.
    """
    cs, kd = kin_dyn(urdf, joint_names, gravity)
    n = len(joint_names)
    x, p = cs.SX.sym("x", 2 * n + 4), cs.SX.sym("p", n + 5)
    q, qd = x[:n], x[n + 4:]
    nv, nf = _direction(cs, x[n], x[n + 1]), _direction(cs, x[n + 2], x[n + 3])
    qdd, speed, hertz, constant, kc, ec = p[:n], p[n], p[n + 1], p[n + 2], p[n + 3], p[n + 4]
    base = cs.SX.eye(4)
    jac = cs.jacobian(kd.forward_kinematics(end_effector, base, q)[:3, 3], q)  # dp/dq (adam's own fails on 2 joints)
    mass = kd.mass_matrix(base, q)[6:, 6:]
    bias = kd.bias_force(base, q, cs.SX.zeros(6), qd)[6:]
    lever = jac.T @ nf
    mobility = cs.fmax(cs.dot(lever, cs.solve(mass, lever)), 1e-300)
    normal_speed = cs.fmax(cs.dot(nf, jac @ qd), 0.0)
    peak = kc * ((ec + 1) / (2 * kc * mobility)) ** (ec / (ec + 1)) * normal_speed ** (2 * ec / (ec + 1))
    force = hertz * peak + (1 - hertz) * constant
    tau = mass @ qdd + bias + force * lever
    residual = jac @ qd - speed * nv
    hemisphere = cs.dot(nv, nf)
    diagonal = mass[0, 0]
    for j in range(1, n):
        diagonal = diagonal * mass[j, j]
    condition = cs.det(mass) / diagonal
    return cs.Function("arm_search_terms", [x, p],
                       # dense outputs: the generated code writes a sparse result's nonzeros only
                       [cs.densify(e) for e in (tau, cs.jacobian(tau, x), residual, cs.jacobian(residual, x),
                                                hemisphere, cs.jacobian(hemisphere, x), condition,
                                                cs.jacobian(condition, x))],
                       ["x", "p"], ["tau", "dtau_dx", "residual", "dresidual_dx", "hemisphere", "dhemisphere_dx",
                                    "inertia_condition", "dinertia_condition_dx"],
                       {"cse": True})


class SearchTerms:
    """The compiled terms, called with numpy arrays (not thread-safe).

    Parameters
    ----------
    function : CompiledFunction
        The generated ``arm_search_terms``.
    n_joints : int
        n.
    """

    def __init__(self, function: CompiledFunction, n_joints: int):
        self.function, self.n_joints = function, n_joints

    def __call__(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """(τ (n,), ∂τ/∂x (n, 2n+4), residual (3,), ∂residual/∂x (3, 2n+4), n·n_v, ∂(n·n_v)/∂x (2n+4,),
        det M / Π M_jj, its gradient (2n+4,)).

        Parameters
        ----------
        x : ndarray (2n+4,)
            [q [rad], α1, α2, β1, β2 [rad], q' [rad/s]].
        p : ndarray (n+5,)
            See :func:`casadi_search_terms`.

        Returns
        -------
        tuple of ndarray
        """
        n, m = self.n_joints, 2 * self.n_joints + 4
        tau, dtau, res, dres, hemi, dhemi, cond, dcond = self.function(x, p)
        # CasADi's dense matrices are column-major
        return tau, dtau.reshape((m, n)).T, res, dres.reshape((m, 3)).T, float(hemi[0]), dhemi, float(cond[0]), dcond


@functools.cache
def _sources() -> str:
    """Digest of the modules whose code ends up in the library (part of its cache name)."""
    return source_digest("impact/search_terms.py", "impact/compiled.py")


@functools.lru_cache(maxsize=16)
def _load(urdf_path: str, urdf_digest: str, joint_names: tuple[str, ...], end_effector: str,
          gravity: tuple[float, float, float], compiler: str) -> SearchTerms:
    import casadi as cs  # casadi: the optional legs extra, present (search_terms checked)

    n = len(joint_names)
    key = hashlib.sha256(repr((urdf_digest, joint_names, end_effector, gravity, cs.__version__,
                               _sources())).encode()).hexdigest()[:16]

    def write_source(build: Path) -> Path:
        gen = cs.CodeGenerator("arm_search_terms.c", {"with_header": False})
        gen.add(casadi_search_terms(urdf_path, joint_names, end_effector, gravity))
        gen.generate(str(build) + os.sep)
        return build / "arm_search_terms.c"

    lib = compiled_library(f"impact_search_{key}", write_source, compiler=compiler, flags=("-O2",),
                           link_flags=("-lm",))
    m = 2 * n + 4
    return SearchTerms(CompiledFunction(lib, "arm_search_terms", n_in=2, out_sizes=(n, n * m, 3, 3 * m, 1, m, 1, m)), n)


def search_terms(arm) -> SearchTerms:
    """The compiled terms of an arm's worst-configuration problem (compiled once per structure; cached).

    Parameters
    ----------
    arm : SerialArm

    Returns
    -------
    SearchTerms

    Raises
    ------
    MissingDependencyError
        No C compiler, or adam-robotics / CasADi missing.
    CompileError
        adam cannot read the URDF, or the compiler failed.
    """
    return _load(*arm_structure(arm))
