"""The compass-gait walker of Goswami, Thuilot and Espiau (1998): swing dynamics, heel strike, impact.

Two rigid massless legs of length :math:`l = a + b` joined at the hip, a point mass ``hip_mass``
:math:`m_H` at the hip and a point mass ``leg_mass`` :math:`m` on each leg at :math:`a` from the
foot (:math:`b` from the hip), on a plane of slope :math:`\\phi` that descends in the walking
direction (+x). Coordinates are the angles of the foot→hip vectors from the upward vertical,
positive counter-clockwise, as Goswami's: the stance leg :math:`\\theta_{st}` (its foot is the
pivot) and the swing leg :math:`\\theta_{sw}`. Just after heel strike the new stance leg leans
forward (:math:`\\theta_{st} > 0`) and falls clockwise (:math:`\\dot\\theta_{st} < 0`).

Swing phase (Goswami's (1) with the rows in the order stance, swing, and a hip torque :math:`u`
on the swing leg, its reaction on the stance leg):

.. math::

    M(\\theta)\\ddot\\theta + N(\\theta, \\dot\\theta)\\dot\\theta + g(\\theta) = S u,\\qquad
    M = \\begin{bmatrix} (m_H + m) l^2 + m a^2 & -m l b \\cos\\Delta \\\\
        -m l b \\cos\\Delta & m b^2 \\end{bmatrix},\\quad \\Delta = \\theta_{st} - \\theta_{sw},

    N = m l b \\sin\\Delta \\begin{bmatrix} 0 & -\\dot\\theta_{sw} \\\\ \\dot\\theta_{st} & 0 \\end{bmatrix},\\quad
    g = \\mathrm{g}\\begin{bmatrix} -(m_H l + m a + m l) \\sin\\theta_{st} \\\\ m b \\sin\\theta_{sw}\\end{bmatrix},\\quad
    S = \\begin{bmatrix} -1 \\\\ 1 \\end{bmatrix}.

Heel strike: the swing foot, ahead of the stance foot (:math:`\\theta_{sw} > \\theta_{st}`), reaches
the slope, :math:`\\theta_{st} + \\theta_{sw} + 2\\phi = 0` (the other root of the foot height,
:math:`\\theta_{sw} = \\theta_{st}`, is the scuffing of mid-stance, ignored as in the paper).
Impact (Goswami's transition equations): instantaneous and plastic, the old stance foot leaves
the ground without interaction; the angular momentum of the whole walker about the impact point
and of the trailing leg about the hip are conserved, :math:`Q^+(\\alpha)\\dot\\theta^+ =
Q^-(\\alpha)\\dot\\theta^-`, and the legs swap, :math:`\\theta^+ = (\\theta_{sw}^-, \\theta_{st}^-)`.
Here :math:`Q^\\pm` are computed from the point masses (rows :math:`\\sum m_i (r_i - p) \\times
\\partial v_i/\\partial\\dot\\theta`), which gives Goswami's closed forms.

Reference: A. Goswami, B. Thuilot, B. Espiau, "A study of the passive gait of a compass-like
biped robot: symmetry and chaos", Int. J. Robotics Research 17(12), 1282–1301, 1998.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import WalkerParameterError
from ..validation import check_scalar
from .poincare import GaitFixedPoint, HybridStep, find_fixed_point, integrate_step

__all__ = ["CompassGait", "COMPASS_GAIT_STATES"]

#: The state of the compass gait, in this order [rad, rad, rad/s, rad/s].
COMPASS_GAIT_STATES = ("theta_stance", "theta_swing", "theta_stance_dot", "theta_swing_dot")

def _direction(angle):
    """The unit vector at ``angle`` from the upward vertical, counter-clockwise: (−sin, cos)."""
    return -np.sin(angle), np.cos(angle)


def _cross(u, v):
    return u[0] * v[1] - u[1] * v[0]


@dataclass(frozen=True)
class CompassGait:
    """The compass-gait walker (Goswami et al. 1998), SI units.

    Parameters
    ----------
    leg_mass : float
        m, the point mass of each leg [kg], > 0.
    hip_mass : float
        m_H, the point mass at the hip [kg], >= 0.
    a : float
        Distance of the leg mass from the foot [m], > 0.
    b : float
        Distance of the leg mass from the hip [m], > 0 (leg length l = a + b).
    slope : float
        φ, the slope angle [rad], descending in the walking direction; |φ| < π/2 (a slope
        without a gait is a valid walker: :meth:`fixed_point` says it does not walk).
    gravity : float, optional
        g [m/s^2], > 0.

    Raises
    ------
    WalkerParameterError
        If a mass or length is not positive (the hip mass may be 0), the slope is not in
        (−π/2, π/2) or a value is not a finite number; the message names the parameter.

    Examples
    --------
    >>> walker = CompassGait(leg_mass=5.0, hip_mass=10.0, a=0.5, b=0.5, slope=math.radians(3.0))
    >>> walker.leg_length
    1.0
    """

    leg_mass: float
    hip_mass: float
    a: float
    b: float
    slope: float
    gravity: float = 9.81

    def __post_init__(self) -> None:
        err = WalkerParameterError
        for name, value, unit, positive in (("leg_mass m", self.leg_mass, "kg", True),
                                            ("hip_mass m_H", self.hip_mass, "kg", False),
                                            ("a (leg mass to foot)", self.a, "m", True),
                                            ("b (leg mass to hip)", self.b, "m", True),
                                            ("gravity", self.gravity, "m/s^2", True)):
            object.__setattr__(self, name.split()[0], check_scalar(
                f"compass gait {name}", value, unit=unit, positive=positive, nonnegative=not positive, error=err))
        object.__setattr__(self, "slope", check_scalar("compass gait slope φ", self.slope, unit="rad",
                                                       low=-math.pi / 2 + 1e-9, high=math.pi / 2 - 1e-9, error=err))

    # ------------------------------------------------------------------ geometry
    @property
    def leg_length(self) -> float:
        """l = a + b [m]."""
        return self.a + self.b

    @property
    def total_mass(self) -> float:
        """2 m + m_H [kg]."""
        return 2.0 * self.leg_mass + self.hip_mass

    @property
    def state_names(self) -> tuple[str, ...]:
        """The names of the state (:data:`COMPASS_GAIT_STATES`)."""
        return COMPASS_GAIT_STATES

    @property
    def default_step_size(self) -> float:
        """The Runge–Kutta step used unless told [s]: 20 ms puts the gait within 1e-9 of DOP853 at 1e-13."""
        return 0.02

    def points(self, state) -> dict[str, np.ndarray]:
        """Positions of the stance foot, stance-leg mass, hip, swing-leg mass and swing foot [m].

        Parameters
        ----------
        state : array_like, shape (..., 2) or (..., 4)
            Angles (θ_st, θ_sw) [rad] first; velocities, if given, are ignored.

        Returns
        -------
        dict of str to ndarray, shape (..., 2)
            ``"stance_foot"`` (the origin), ``"stance_mass"``, ``"hip"``, ``"swing_mass"``,
            ``"swing_foot"``: (x, y) in a frame with y up and x horizontal in the walking direction.
        """
        s = np.asarray(state)
        th_st, th_sw = s[..., 0], s[..., 1]
        e_st, e_sw = np.stack(_direction(th_st), -1), np.stack(_direction(th_sw), -1)
        hip = self.leg_length * e_st
        return {"stance_foot": np.zeros_like(hip), "stance_mass": self.a * e_st, "hip": hip,
                "swing_mass": hip - self.b * e_sw, "swing_foot": hip - self.leg_length * e_sw}

    def step_length(self, state) -> float:
        """Distance between the feet along the slope at heel strike, 2 l |sin((θ_st − θ_sw)/2)| [m].

        Parameters
        ----------
        state : array_like, shape (4,) or (2,)
            A state with both feet on the ground (just before or after impact) [rad].

        Returns
        -------
        float
            The step length [m].
        """
        s = np.asarray(state, dtype=float)
        return float(2.0 * self.leg_length * abs(math.sin((s[0] - s[1]) / 2.0)))

    # ------------------------------------------------------------------ swing dynamics
    def mass_matrix(self, angles) -> np.ndarray:
        """The mass matrix M(θ), rows and columns (stance, swing).

        Parameters
        ----------
        angles : array_like, shape (..., 2)
            (θ_st, θ_sw) [rad].

        Returns
        -------
        ndarray, shape (..., 2, 2)
            M [kg m^2].
        """
        q = np.asarray(angles)
        m, l, a, b = self.leg_mass, self.leg_length, self.a, self.b
        c = -m * l * b * np.cos(q[..., 0] - q[..., 1])
        m11 = np.full_like(c, (self.hip_mass + m) * l * l + m * a * a)
        m22 = np.full_like(c, m * b * b)
        return np.stack([np.stack([m11, c], -1), np.stack([c, m22], -1)], -2)

    def accelerations(self, state, hip_torque=0.0):
        """θ'' [rad/s^2], shape (..., 2), of the swing phase: M⁻¹ (S u − N θ' − g).

        Parameters
        ----------
        state : array_like, shape (..., 4)
            (θ_st, θ_sw, θ'_st, θ'_sw) [rad, rad/s]; may be complex (complex-step derivatives).
        hip_torque : float or array_like, optional
            u, the hip torque on the swing leg [N m] (its reaction on the stance leg).

        Returns
        -------
        ndarray, shape (..., 2)
            (θ''_st, θ''_sw) [rad/s^2].
        """
        x = np.asarray(state)
        th_st, th_sw, w_st, w_sw = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
        m, mh, l, a, b, g = self.leg_mass, self.hip_mass, self.leg_length, self.a, self.b, self.gravity
        delta = th_st - th_sw
        m11 = (mh + m) * l * l + m * a * a
        m12 = -m * l * b * np.cos(delta)
        m22 = m * b * b
        s = m * l * b * np.sin(delta)
        r1 = -hip_torque + s * w_sw * w_sw + (mh * l + m * a + m * l) * g * np.sin(th_st)
        r2 = hip_torque - s * w_st * w_st - m * b * g * np.sin(th_sw)
        det = m11 * m22 - m12 * m12
        return np.stack([(m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det], -1)

    def vector_field(self, state, hip_torque=0.0):
        """dx/dt = (θ', θ'') of the swing phase, shape (..., 4) [rad/s, rad/s^2].

        Parameters
        ----------
        state : array_like, shape (..., 4)
            The state [rad, rad/s].
        hip_torque : float or array_like, optional
            u [N m].

        Returns
        -------
        ndarray, shape (..., 4)
            (θ'_st, θ'_sw, θ''_st, θ''_sw) [rad/s, rad/s^2].
        """
        x = np.asarray(state)
        return np.concatenate([x[..., 2:4], self.accelerations(x, hip_torque)], -1)

    def vector_field_and_jacobian(self, state, hip_torque: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """f(x, u) and A = ∂f/∂x (4, 4) at one state, in closed form.

        :math:`\\partial\\ddot\\theta/\\partial x = M^{-1}(\\partial r/\\partial x - (\\partial M/\\partial x)
        \\ddot\\theta)` with :math:`r = S u - N\\dot\\theta - g`; checked against complex steps of
        :meth:`vector_field` and finite differences in the tests.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s].
        hip_torque : float, optional
            u [N m].

        Returns
        -------
        f : ndarray, shape (4,)
            [rad/s, rad/s^2].
        A : ndarray, shape (4, 4)
            The swing phase's state Jacobian [1/s, 1/s^2].
        """
        th_st, th_sw, w_st, w_sw = np.asarray(state, dtype=float).tolist()
        m, mh, l, a, b, g = self.leg_mass, self.hip_mass, self.leg_length, self.a, self.b, self.gravity
        delta = th_st - th_sw
        cos_d, sin_d = math.cos(delta), math.sin(delta)
        m11, m22, m12 = (mh + m) * l * l + m * a * a, m * b * b, -m * l * b * cos_d
        s, c = m * l * b * sin_d, m * l * b * cos_d
        g1, g2 = (mh * l + m * a + m * l) * g, m * b * g
        r1 = -hip_torque + s * w_sw * w_sw + g1 * math.sin(th_st)
        r2 = hip_torque - s * w_st * w_st - g2 * math.sin(th_sw)
        det = m11 * m22 - m12 * m12
        acc_st, acc_sw = (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det
        # rows ∂r1, ∂r2 and (∂M/∂x) θ'' (∂M12/∂θ_st = s = −∂M12/∂θ_sw), columns θ_st, θ_sw, θ'_st, θ'_sw
        d1 = (c * w_sw * w_sw + g1 * math.cos(th_st) - s * acc_sw, -c * w_sw * w_sw + s * acc_sw, 0.0, 2.0 * s * w_sw)
        d2 = (-c * w_st * w_st - s * acc_st, c * w_st * w_st - g2 * math.cos(th_sw) + s * acc_st, -2.0 * s * w_st, 0.0)
        k11, k12, k22 = m22 / det, -m12 / det, m11 / det  # M⁻¹
        jac = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                        [k11 * d1[0] + k12 * d2[0], k11 * d1[1] + k12 * d2[1], k12 * d2[2], k11 * d1[3]],
                        [k12 * d1[0] + k22 * d2[0], k12 * d1[1] + k22 * d2[1], k22 * d2[2], k12 * d1[3]]])
        return np.array([w_st, w_sw, acc_st, acc_sw]), jac

    def input_matrix(self, state) -> np.ndarray:
        """The input matrix B = ∂f/∂u = (0, 0, M⁻¹ S) of the hip torque.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s].

        Returns
        -------
        ndarray, shape (4,)
            B [rad/s^2 per N m].
        """
        x = np.asarray(state, dtype=float)
        return np.concatenate([[0.0, 0.0], np.linalg.solve(self.mass_matrix(x[:2]), [-1.0, 1.0])])

    def energy(self, state) -> float:
        """Kinetic + potential energy [J], the potential measured from the stance foot's height.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s].

        Returns
        -------
        float
            The energy [J] (constant in the swing phase without hip torque).
        """
        return self.kinetic_energy(state) + self.potential_energy(state)

    def kinetic_energy(self, state) -> float:
        """The kinetic energy ½ θ'ᵀ M(θ) θ'.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s].

        Returns
        -------
        float
            The kinetic energy [J].
        """
        x = np.asarray(state, dtype=float)
        return float(0.5 * x[2:] @ self.mass_matrix(x[:2]) @ x[2:])

    def potential_energy(self, state) -> float:
        """The potential energy Σ m_i g y_i, y up and the stance foot at 0.

        Parameters
        ----------
        state : array_like, shape (4,) or (2,)
            The state or the angles [rad, rad/s].

        Returns
        -------
        float
            The potential energy [J].
        """
        p = self.points(np.asarray(state, dtype=float)[:2])
        g = self.gravity
        return float(g * (self.leg_mass * (p["stance_mass"][1] + p["swing_mass"][1]) + self.hip_mass * p["hip"][1]))

    # ------------------------------------------------------------------ heel strike
    def guard(self, state) -> float:
        """The heel-strike guard θ_st + θ_sw + 2φ: zero when the swing foot is on the slope.

        Its other zero, θ_sw = θ_st (mid-stance scuffing), is not a heel strike (:meth:`guard_armed`).

        Parameters
        ----------
        state : array_like, shape (..., 4)
            The state [rad, rad/s].

        Returns
        -------
        float or ndarray
            The guard [rad], positive while the swing foot ahead is above the slope.
        """
        x = np.asarray(state)
        return x[..., 0] + x[..., 1] + 2.0 * self.slope

    def guard_gradient(self, state) -> np.ndarray:
        """The gradient of :meth:`guard`.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s] (the gradient is constant).

        Returns
        -------
        ndarray, shape (4,)
            ∂(guard)/∂x [-].
        """
        return np.array([1.0, 1.0, 0.0, 0.0])

    def guard_armed(self, state) -> bool:
        """Whether a zero of the guard is a heel strike: the swing foot ahead, θ_sw > θ_st.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s].

        Returns
        -------
        bool
        """
        x = np.asarray(state, dtype=float)
        return bool(x[1] > x[0])

    def fall_reason(self, state) -> str:
        """Why ``state`` is a fall (the hip at the slope's height), or "" if it is not.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state [rad, rad/s].

        Returns
        -------
        str
        """
        x = np.asarray(state, dtype=float)
        if abs(x[0] + self.slope) >= math.pi / 2:
            return (f"the walker fell: the stance leg reached θ_st = {x[0]:.3f} rad, "
                    "the hip at the slope's height")
        return ""

    def impact_matrices(self, angles) -> tuple[np.ndarray, np.ndarray]:
        """Q⁻ and Q⁺ (2, 2) [kg m^2] of the impact at the pre-impact angles (θ_st⁻, θ_sw⁻).

        Rows: the angular momentum of the walker about the impact point (the swing foot) and of
        the trailing leg (old stance, new swing) about the hip. Q⁻ multiplies the pre-impact
        velocities in the old coordinates, Q⁺ the post-impact ones in the new coordinates
        (stance and swing swapped).

        Parameters
        ----------
        angles : array_like, shape (2,)
            (θ_st⁻, θ_sw⁻) [rad]; may be complex.

        Returns
        -------
        q_minus, q_plus : ndarray, shape (2, 2)
        """
        q = np.asarray(angles)
        m, mh, l, a, b = self.leg_mass, self.hip_mass, self.leg_length, self.a, self.b
        # before: velocity of each mass = ∂v/∂θ'_st · θ'_st + ∂v/∂θ'_sw · θ'_sw; ∂e(θ)/∂θ = (−cos, −sin)
        d_st = (-np.cos(q[0]), -np.sin(q[0]))
        d_sw = (-np.cos(q[1]), -np.sin(q[1]))
        e_st, e_sw = _direction(q[0]), _direction(q[1])
        hip = (l * e_st[0], l * e_st[1])
        foot = (hip[0] - l * e_sw[0], hip[1] - l * e_sw[1])
        stance_mass = (a * e_st[0], a * e_st[1])
        swing_mass = (hip[0] - b * e_sw[0], hip[1] - b * e_sw[1])
        zero = 0.0 * q[0]

        def rows(point, ref, v_st, v_sw, mass):
            r = (point[0] - ref[0], point[1] - ref[1])
            return mass * _cross(r, v_st), mass * _cross(r, v_sw)

        def scaled(k, d):
            return (k * d[0], k * d[1])

        z = (zero, zero)
        before_total = [rows(stance_mass, foot, scaled(a, d_st), z, m), rows(hip, foot, scaled(l, d_st), z, mh),
                        rows(swing_mass, foot, scaled(l, d_st), scaled(-b, d_sw), m)]
        before_trailing = rows(stance_mass, hip, scaled(a, d_st), z, m)
        # after: the new stance leg is the old swing leg (angle q[1]), pivot at the old swing foot
        n_st, n_sw = (-np.cos(q[1]), -np.sin(q[1])), (-np.cos(q[0]), -np.sin(q[0]))
        new_hip = (l * e_sw[0], l * e_sw[1])
        new_stance_mass = (a * e_sw[0], a * e_sw[1])
        new_swing_mass = (new_hip[0] - b * e_st[0], new_hip[1] - b * e_st[1])
        origin = (zero, zero)
        after_total = [rows(new_stance_mass, origin, scaled(a, n_st), z, m),
                       rows(new_hip, origin, scaled(l, n_st), z, mh),
                       rows(new_swing_mass, origin, scaled(l, n_st), scaled(-b, n_sw), m)]
        after_trailing = rows(new_swing_mass, new_hip, scaled(l, n_st), scaled(-b, n_sw), m)
        q_minus = np.array([[sum(r[0] for r in before_total), sum(r[1] for r in before_total)],
                            [before_trailing[0], before_trailing[1]]])
        q_plus = np.array([[sum(r[0] for r in after_total), sum(r[1] for r in after_total)],
                           [after_trailing[0], after_trailing[1]]])
        return q_minus, q_plus

    def impact(self, state) -> np.ndarray:
        """The post-impact state (legs swapped), shape (4,), from the pre-impact one.

        Parameters
        ----------
        state : array_like, shape (4,)
            The state at heel strike [rad, rad/s]; may be complex.

        Returns
        -------
        ndarray, shape (4,)
            (θ_sw⁻, θ_st⁻, θ'⁺) with Q⁺ θ'⁺ = Q⁻ θ'⁻.
        """
        x = np.asarray(state)
        q_minus, q_plus = self.impact_matrices(x[:2])
        rhs = q_minus @ x[2:]
        det = q_plus[0, 0] * q_plus[1, 1] - q_plus[0, 1] * q_plus[1, 0]
        w_st = (q_plus[1, 1] * rhs[0] - q_plus[0, 1] * rhs[1]) / det
        w_sw = (q_plus[0, 0] * rhs[1] - q_plus[1, 0] * rhs[0]) / det
        return np.array([x[1], x[0], w_st, w_sw])

    def default_guess(self) -> np.ndarray:
        """A starting point for Newton: a symmetric step of half inter-leg angle 0.27 rad.

        Returns
        -------
        ndarray, shape (4,)
            (α − φ, −α − φ, −0.35 ω₀, −0.12 ω₀) [rad, rad/s] with ω₀ = √(g/l): near the gait of
            Goswami's walker on small slopes (the velocities scale with √(g/l)).
        """
        alpha, omega = 0.27, math.sqrt(self.gravity / self.leg_length)
        return np.array([alpha - self.slope, -alpha - self.slope, -0.35 * omega, -0.12 * omega])

    # ------------------------------------------------------------------ the gait
    def step(self, state, *, step_size: float = 0.02, variational: bool = False) -> HybridStep:
        """One step (the Poincaré map) from the post-impact ``state``.

        Parameters
        ----------
        state : array_like, shape (4,)
            (θ_st, θ_sw, θ'_st, θ'_sw) just after an impact [rad, rad/s].
        step_size : float, optional
            Runge–Kutta step [s].
        variational : bool, optional
            Also integrate the variational equation (transition matrix, Poincaré Jacobian).

        Returns
        -------
        HybridStep
            ``final_state`` is P(state); ``impacted`` False with a reason if the walker fell.
        """
        return integrate_step(self, state, step_size=step_size, variational=variational)

    def fixed_point(self, guess=None, *, step_size: float = 0.02, tolerance: float = 1e-10,
                    max_iterations: int = 25) -> GaitFixedPoint:
        """The period-one passive gait: Newton on the Poincaré map P(x) − x.

        Parameters
        ----------
        guess : array_like, shape (4,), optional
            A post-impact state near the gait [rad, rad/s]; default :meth:`default_guess`.
        step_size : float, optional
            Runge–Kutta step [s] (the event is located inside the step); 20 ms puts the
            gait within 1e-9 of DOP853 at tolerance 1e-13.
        tolerance : float, optional
            ‖P(x) − x‖∞ below which Newton stops [rad, rad/s].
        max_iterations : int, optional
            Newton iterations before giving up.

        Returns
        -------
        GaitFixedPoint
            ``state`` (θ_st, θ_sw, θ'_st, θ'_sw) just after impact, ``period`` [s],
            ``step_length`` [m], ``jacobian`` (4, 4), ``eigenvalues``; on a slope without a gait
            ``converged`` is False with ``reason`` and the last ``residual`` (no exception).

        Examples
        --------
        >>> gait = CompassGait(5.0, 10.0, 0.5, 0.5, math.radians(3.0)).fixed_point()
        >>> gait.converged, round(gait.period, 3), gait.stable
        (True, 0.734, True)
        """
        start = self.default_guess() if guess is None else np.asarray(guess, dtype=float)
        found = find_fixed_point(self, start, step_size=step_size, tolerance=tolerance, max_iterations=max_iterations)
        if found.converged and not found.step_length > 1e-6 * self.leg_length:
            return replace(found, converged=False,
                           reason=f"Newton converged to standing with the legs together (step length "
                                  f"{found.step_length:.3g} m): no walking gait on the slope {self.slope:.4g} rad")
        return found
