"""The worst impact configuration of one joint (section 4.1, (4.1)).

For joint i, maximise the torque |τ_i| the drive must deliver while the arm moves and hits a
surface, over the configuration q, the end-effector velocity direction (α1, α2), the impact
force direction (β1, β2) and the joint speeds q':

.. math::

    \\tau = M(q) q''_0 + C(q, q') q' + g(q) + J(q)^\\top F\\, n(\\beta),
    \\qquad J(q) q' = v\\, n_v(\\alpha), \\quad |q'_j| \\le \\dot q_{max}, \\quad
    n(\\beta) \\cdot n_v(\\alpha) \\ge 0,

q within the joint ranges, α1, β1 ∈ [0, π] (polar angle from z0), α2, β2 ∈ [0, 2π] (azimuth in
x0y0 from x0); v the end-effector speed, q''_0 the given joint accelerations. n is the
direction of the force the end effector presses on the surface (the surface's reaction on the
arm, −F n, lies in the hemisphere opposite the velocity, the deliverable's n·n_v < 0 read for the
force on the arm: its published (α, β) of (4.2)–(4.3) give n·n_v = 0.70, 0.34, 0.65, 0.035, and
its J1 impact torque 1.029 N m = 10.927 N × (Jᵀn)_1 adds to the motion torque); F is a given constant, or the undamped peak force of the Hertz contact
(:meth:`~compliantctl.impact.hertz.HertzContact.peak_force`) for the arm's effective mass along n,
m_n = 1/(nᵀ J M⁻¹ Jᵀ n), meeting the surface at the normal speed v n_v·n.

Configurations where the arm's inertia degenerates are left out: q must keep the Hadamard
ratio det M(q) / Π M_jj(q) ≥ 1e-4 (:func:`inertia_condition`). Where it vanishes (plants/arm4.toml
at q2 = 0, the first and third shoulder axes aligned and the massless shoulder links free to turn
between their springs) the effective mass 1/(nᵀ J M⁻¹ Jᵀ n) is a 0/0 that round-off decides (two
libraries differ there by per cents) and the impact cannot be simulated (a mode of infinite
frequency); the bound excludes |q2| below ~0.01 rad there.

Why q' is searched for and not J⁺v: the arm is redundant (4 joints, 3 velocity components);
the deliverable's joint speeds (Tables 4.2–4.3, three of four at exactly ±10 rad/s) satisfy
J q' = v (to the rounding of its angles) and are not the minimum-norm J⁺v, so the worst case is
taken over the null space within the speed limit.

The search is global by multi-start: ``starts`` points drawn with ``numpy.random.default_rng(seed)``,
each polished by SLSQP (scipy) maximising |τ_i| (smooth away from τ_i = 0, where no maximum lies),
with the exact gradients of the compiled terms (:mod:`compliantctl.impact.search_terms`: adam's
rigid-body terms as CasADi code, differentiated and generated to C) or, without them, SLSQP's
finite differences of the Pinocchio values. The result is assembled from Pinocchio's values.
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy.optimize import minimize

from .._readonly import freeze_arrays
from ..compile_cache import CompileCacheWarning
from ..errors import CompileError, ParameterError
from ..legs.engine import MissingDependencyError
from ..validation import check_scalar
from .chain import SerialArm
from .hertz import HertzContact
from .search_terms import search_terms

__all__ = ["WorstConfiguration", "worst_configuration", "direction", "direction_angles", "joint_torques",
           "inertia_condition", "MIN_INERTIA_CONDITION"]


#: The deliverable's contact (k = 1e6, c = 250) with this package's exponent and depth.
DEFAULT_CONTACT = HertzContact()


def direction(polar: float, azimuth: float) -> np.ndarray:
    """Unit vector at a polar angle from z0 and an azimuth in x0y0 from x0.

    Parameters
    ----------
    polar, azimuth : float
        Angles [rad].

    Returns
    -------
    ndarray (3,)
        The unit vector [-].
    """
    s = math.sin(polar)
    return np.array([s * math.cos(azimuth), s * math.sin(azimuth), math.cos(polar)])


def direction_angles(unit: np.ndarray) -> tuple[float, float]:
    """The polar angle and azimuth of a non-zero vector (inverse of :func:`direction`).

    Parameters
    ----------
    unit : ndarray (3,)
        The vector (any length > 0) [-].

    Returns
    -------
    tuple of float
        (polar ∈ [0, π], azimuth ∈ [0, 2π)) [rad].
    """
    u = np.asarray(unit, float) / np.linalg.norm(unit)
    return float(math.acos(max(-1.0, min(1.0, u[2])))), float(math.atan2(u[1], u[0]) % (2 * math.pi))


@dataclass(frozen=True)
class WorstConfiguration:
    """The worst impact configuration of one joint (see the module docstring).

    Attributes
    ----------
    joint : int
        The joint whose torque is maximised, numbered from 1 as in the deliverable.
    joint_name : str
    q : ndarray (n,)
        Joint angles [rad].
    velocity_angles, force_angles : tuple of float
        (α1, α2) and (β1, β2) [rad].
    velocity_direction, force_direction : ndarray (3,)
        n_v and n, unit vectors in the base frame (n: the force the end effector presses on the
        surface with).
    end_effector_speed : float
        |v| [m/s].
    joint_velocities, joint_accelerations : ndarray (n,)
        q' [rad/s] (J q' = v) and the given q'' [rad/s^2].
    motion_torques, impact_torques, joint_torques : ndarray (n,)
        M q'' + C q' + g, Jᵀ F n and their sum [N m] (Tables 4.2–4.3 list the motion torques).
    torque : float
        joint_torques[joint − 1] [N m].
    force_magnitude : float
        F [N].
    force_model : str
        ``"hertz"`` or ``"constant"``.
    dominant : str
        ``"motion"`` or ``"impact"``: the larger contribution to ``torque``.
    starts, seed : int
        The multi-start's size and seed.
    """

    joint: int
    joint_name: str
    q: np.ndarray
    velocity_angles: tuple[float, float]
    force_angles: tuple[float, float]
    velocity_direction: np.ndarray
    force_direction: np.ndarray
    end_effector_speed: float
    joint_velocities: np.ndarray
    joint_accelerations: np.ndarray
    motion_torques: np.ndarray
    impact_torques: np.ndarray
    joint_torques: np.ndarray
    torque: float
    force_magnitude: float
    force_model: str
    dominant: str
    starts: int
    seed: int

    def __post_init__(self) -> None:
        freeze_arrays(self)

    def as_dict(self) -> dict[str, Any]:
        """Plain numbers and lists (metrics files).

        Returns
        -------
        dict
            Every attribute, arrays as lists (SI).
        """
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            out[key] = value.tolist() if isinstance(value, np.ndarray) else (list(value) if isinstance(value, tuple)
                                                                              else value)
        return out


def joint_torques(arm: SerialArm, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, force_direction: np.ndarray,
                  force: float | None = None, contact: HertzContact | None = None
                  ) -> tuple[np.ndarray, np.ndarray, float]:
    """(motion torques, impact torques, F): τ_motion = M q'' + C q' + g, τ_impact = Jᵀ F n [N m].

    Parameters
    ----------
    arm : SerialArm
    q, qd, qdd : ndarray (n,)
        Joint angles [rad], speeds [rad/s], accelerations [rad/s^2].
    force_direction : ndarray (3,)
        n, unit, the force the end effector presses on the surface with [-].
    force : float or None
        F [N]; None: the Hertz peak force of ``contact`` for the effective mass along n at the
        normal speed (J q')·n.
    contact : HertzContact, optional
        Default :data:`DEFAULT_CONTACT` (k = 1e6, c = 250, e = 1.5).

    Returns
    -------
    tuple
        (motion torques (n,) [N m], impact torques (n,) [N m], F [N]).
    """
    jac = arm.jacobian(q)
    n = np.asarray(force_direction, float)
    if force is None:
        contact = contact or DEFAULT_CONTACT
        speed = float((jac @ qd) @ n)
        mobility = float(n @ jac @ np.linalg.solve(arm.mass_matrix(q), jac.T @ n))
        force = contact.peak_force(1.0 / mobility, speed) if mobility > 0 else 0.0
    return arm.inverse_dynamics(q, qd, qdd), force * (jac.T @ n), float(force)


#: Smallest Hadamard ratio det M / Π M_jj of the configurations searched (module docstring).
MIN_INERTIA_CONDITION = 1e-4


def inertia_condition(mass: np.ndarray) -> float:
    """Hadamard ratio det M / Π M_jj ∈ (0, 1] of a mass matrix: 1 when M is diagonal, 0 when singular.

    Parameters
    ----------
    mass : ndarray (n, n)
        M(q) [kg m^2], symmetric positive (semi)definite.

    Returns
    -------
    float
        The ratio [-].
    """
    return float(np.linalg.det(mass) / np.prod(np.diag(mass)))


class _Problem:
    """The search variables x = [q, α1, α2, β1, β2, q'] and the functions of (4.1).

    With ``terms`` (the compiled :class:`~compliantctl.impact.search_terms.SearchTerms`) the
    functions come with their exact gradients; without, SLSQP differences them.
    """

    def __init__(self, arm, index, speed, limit, qdd, force, contact, terms=None):
        self.arm, self.i, self.speed, self.qdd, self.force, self.contact = arm, index, speed, qdd, force, contact
        n = arm.n_joints
        self.n = n
        self.bounds = ([(lo, hi) for lo, hi in zip(arm.lower_limits, arm.upper_limits)]
                       + [(0.0, math.pi), (0.0, 2 * math.pi), (0.0, math.pi), (0.0, 2 * math.pi)]
                       + [(-limit, limit)] * n)
        self.evaluations = 0
        self._cache: dict[bytes, tuple] = {}
        self.terms = terms
        wall = contact or DEFAULT_CONTACT
        self._p = np.concatenate([qdd, [speed, 1.0 if force is None else 0.0, 0.0 if force is None else force,
                                        wall.stiffness, wall.exponent]])

    def split(self, x):
        n = self.n
        return x[:n], direction(x[n], x[n + 1]), direction(x[n + 2], x[n + 3]), x[n + 4:]

    def _values(self, x) -> tuple:
        """(τ_i, J q' − v n_v, n·n_v[, their gradients]) at x, computed once per point (SLSQP asks for
        the objective, the constraints and their derivatives at the same points)."""
        key = x.tobytes()
        if key not in self._cache:
            if len(self._cache) > 256:  # the points of one iteration are enough
                self._cache.clear()
            self.evaluations += 1
            if self.terms is not None:
                tau, dtau, residual, dresidual, hemi, dhemi, cond, dcond = self.terms(x, self._p)
                self._cache[key] = (float(tau[self.i]), residual, hemi, dtau[self.i], dresidual, dhemi,
                                    cond - MIN_INERTIA_CONDITION, dcond)
            else:
                q, nv, nf, qd = self.split(x)
                motion, impact, _ = joint_torques(self.arm, q, qd, self.qdd, nf, self.force, self.contact)
                residual = self.arm.jacobian(q) @ qd - self.speed * nv
                self._cache[key] = (float(motion[self.i] + impact[self.i]), residual, float(nv @ nf), None, None, None,
                                    inertia_condition(self.arm.mass_matrix(q)) - MIN_INERTIA_CONDITION)
        return self._cache[key]

    def torque(self, x) -> float:
        return self._values(x)[0]

    def velocity_residual(self, x) -> np.ndarray:
        return self._values(x)[1]

    def hemisphere(self, x) -> float:
        return self._values(x)[2]

    def objective(self, x) -> float:
        return -abs(self._values(x)[0])

    def objective_gradient(self, x) -> np.ndarray:
        values = self._values(x)
        return -math.copysign(1.0, values[0]) * values[3]

    def velocity_residual_jacobian(self, x) -> np.ndarray:
        return self._values(x)[4]

    def hemisphere_gradient(self, x) -> np.ndarray:
        return self._values(x)[5]

    def inertia_margin(self, x) -> float:
        return self._values(x)[6]

    def inertia_margin_gradient(self, x) -> np.ndarray:
        return self._values(x)[7]

    def constraints(self) -> list[dict]:
        """SLSQP's constraints, with their Jacobians when compiled."""
        eq = {"type": "eq", "fun": self.velocity_residual}
        ineq = {"type": "ineq", "fun": self.hemisphere}
        inertia = {"type": "ineq", "fun": self.inertia_margin}
        if self.terms is not None:
            eq["jac"], ineq["jac"] = self.velocity_residual_jacobian, self.hemisphere_gradient
            inertia["jac"] = self.inertia_margin_gradient
        return [eq, ineq, inertia]

    def start(self, rng) -> np.ndarray:
        """A random feasible-looking start: q, α uniform, q' the least-squares speeds (clipped), n·n_v ≥ 0."""
        lo = np.array([b[0] for b in self.bounds])
        hi = np.array([b[1] for b in self.bounds])
        x = rng.uniform(lo, hi)
        q, nv, nf, _ = self.split(x)
        qd = np.linalg.lstsq(self.arm.jacobian(q), self.speed * nv, rcond=None)[0]
        x[self.n + 4:] = np.clip(qd, lo[self.n + 4:], hi[self.n + 4:])
        if nf @ nv < 0:
            x[self.n + 2], x[self.n + 3] = direction_angles(-nf)
        return x


def worst_configuration(arm: SerialArm, joint: int | str, *, end_effector_speed: float = 1.5,
                        joint_speed_limit: float = 10.0, joint_accelerations: Sequence[float] | None = None,
                        force: float | None = None, contact: HertzContact | None = None, starts: int = 64,
                        seed: int = 0, progress: bool = False, backend: str = "auto") -> WorstConfiguration:
    """The configuration, velocity and force directions that load one joint most (4.1).

    Parameters
    ----------
    arm : SerialArm
        E.g. ``compliantctl.load_plant("plants/arm4.toml")``.
    joint : int or str
        The joint, numbered from 1 (as in the deliverable) or by name.
    end_effector_speed : float
        |v| [m/s] (the deliverable: 1.5).
    joint_speed_limit : float
        Bound on every |q'_j| [rad/s] (the deliverable: 10).
    joint_accelerations : sequence of float, optional
        q''_0 (n,) [rad/s^2] of the motion (Table 4.1: 1, 2, 0.2, 1); default zero.
    force : float, optional
        A constant impact force F [N] (the deliverable's second study); default: the Hertz
        contact's peak force (module docstring).
    contact : HertzContact, optional
        The contact of the Hertz model (default: k = 1e6, c = 250, e = 1.5).
    starts : int
        Multi-start points.
    seed : int
        Seed of ``numpy.random.default_rng``: equal seeds give equal results.
    progress : bool
        Print one line per start on stderr.
    backend : {"auto", "compiled", "python"}
        ``compiled``: the terms and their exact gradients from generated C
        (:mod:`compliantctl.impact.search_terms`: adam + CasADi + a C compiler); ``python``: Pinocchio
        values, SLSQP's finite differences; ``auto``: compiled when available (a failed compile
        warns). The result is assembled from Pinocchio's values either way.

    Returns
    -------
    WorstConfiguration
        The best of the local optima by |τ_i|.

    Raises
    ------
    ParameterError
        On a joint that does not exist, non-physical speeds, or when no start reaches a
        configuration meeting the constraints.

    Examples
    --------
    >>> import compliantctl
    >>> from compliantctl.impact import worst_configuration
    >>> arm = compliantctl.load_plant("plants/arm4.toml")                       # doctest: +SKIP
    >>> w = worst_configuration(arm, 1, joint_accelerations=[1, 2, 0.2, 1])     # doctest: +SKIP
    >>> w.torque, w.dominant                                                    # doctest: +SKIP
    """
    n = arm.n_joints
    if isinstance(joint, str):
        if joint not in arm.joint_names:
            raise ParameterError(f"joint {joint!r}: not a joint of {arm.name}; joints are {list(arm.joint_names)}")
        index = arm.joint_names.index(joint)
    else:
        if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 1 <= joint <= n:
            raise ParameterError(f"joint {joint!r}: expected a joint number 1..{n} or a name of {list(arm.joint_names)}")
        index = int(joint) - 1
    check_scalar("end_effector_speed", end_effector_speed, unit="m/s", positive=True)
    check_scalar("joint_speed_limit", joint_speed_limit, unit="rad/s", positive=True)
    if force is not None:
        check_scalar("force", force, unit="N", nonnegative=True)
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise ParameterError(f"starts: expected a positive integer, got {starts!r}")
    qdd = np.zeros(n) if joint_accelerations is None else np.asarray(joint_accelerations, float)
    if qdd.shape != (n,) or not np.all(np.isfinite(qdd)):
        raise ParameterError(f"joint_accelerations: expected {n} finite values [rad/s^2], got {joint_accelerations!r}")

    if backend not in ("auto", "compiled", "python"):
        raise ParameterError(f"backend: expected auto, compiled or python, got {backend!r}")
    terms = None
    if backend != "python":
        try:
            terms = search_terms(arm)
        except (MissingDependencyError, CompileError) as exc:
            if backend == "compiled":
                raise
            if isinstance(exc, CompileError):
                warnings.warn(f"compliantctl: {exc}; searching with finite differences in Python instead",
                              CompileCacheWarning, stacklevel=2)
    prob = _Problem(arm, index, end_effector_speed, joint_speed_limit, qdd, force, contact, terms)
    rng = np.random.default_rng(seed)
    constraints = prob.constraints()
    gradient = prob.objective_gradient if terms is not None else None
    best, best_value = None, -np.inf
    for k in range(starts):
        x0 = prob.start(rng)
        res = minimize(prob.objective, x0, jac=gradient, method="SLSQP", bounds=prob.bounds,
                       constraints=constraints, options={"maxiter": 200, "ftol": 1e-10})
        x = np.clip(res.x, [b[0] for b in prob.bounds], [b[1] for b in prob.bounds])
        feasible = (np.linalg.norm(prob.velocity_residual(x)) <= 1e-6 * end_effector_speed
                    and prob.hemisphere(x) >= -1e-9 and prob.inertia_margin(x) >= -1e-9)
        value = abs(prob.torque(x)) if feasible else -np.inf
        if progress:
            print(f"worst configuration of joint {index + 1}: start {k + 1}/{starts}: "
                  f"|tau| = {value:.4g} N*m{'' if feasible else ' (infeasible)'}", file=sys.stderr)
        if value > best_value:
            best, best_value = x, value
    if best is None:
        raise ParameterError(f"worst configuration of joint {index + 1}: no start met J q' = v within the joint "
                             f"speed limit {joint_speed_limit} rad/s; raise the limit or lower the speed")
    q, nv, nf, qd = prob.split(best)
    motion, impact, f = joint_torques(arm, q, qd, qdd, nf, force, contact)
    total = motion + impact
    return WorstConfiguration(
        joint=index + 1, joint_name=arm.joint_names[index], q=q, velocity_angles=(float(best[n]), float(best[n + 1])),
        force_angles=(float(best[n + 2]), float(best[n + 3])), velocity_direction=nv, force_direction=nf,
        end_effector_speed=float(end_effector_speed), joint_velocities=qd, joint_accelerations=qdd,
        motion_torques=motion, impact_torques=impact, joint_torques=total, torque=float(total[index]),
        force_magnitude=f, force_model="hertz" if force is None else "constant",
        dominant="motion" if abs(motion[index]) >= abs(impact[index]) else "impact", starts=starts, seed=seed)
