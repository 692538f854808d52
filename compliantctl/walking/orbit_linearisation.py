"""The linearisation of a walker about its periodic gait: A(t), B(t), transition and monodromy.

Along the gait :math:`x^*(t)`, :math:`0 \\le t \\le T`, a small deviation :math:`\\delta x` and
a hip torque :math:`u` (zero on the passive gait) obey the time-varying linear model

.. math::

    \\dot{\\delta x} = A(t)\\,\\delta x + B(t)\\,u,\\qquad
    A(t) = \\frac{\\partial f}{\\partial x}(x^*(t), 0),\\quad B(t) = \\frac{\\partial f}{\\partial u}(x^*(t), 0),

between impacts, and at the heel strike the jump :math:`\\delta x^+ = D\\Delta\\, S\\, \\delta x^-`
(the impact's Jacobian and the saltation matrix). The transition matrices
:math:`\\Phi(t, 0)` solve :math:`\\dot\\Phi = A\\Phi`; the monodromy of the hybrid orbit,
:math:`D\\Delta\\, S\\, \\Phi(T, 0)`, is the Poincaré Jacobian. These are the data of a periodic
(or time-varying) LQR through the gait: sample :math:`A, B` at the nodes, or use the
transitions for a discrete design over the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._readonly import readonly
from .poincare import GaitFixedPoint, impact_jacobian

__all__ = ["GaitLinearisation", "linearise_gait"]


@dataclass(frozen=True)
class GaitLinearisation:
    """A walker linearised along one step of its periodic gait.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Nodes along the step [s], 0 to the period.
    states : ndarray, shape (k, n)
        x*(t) at the nodes [rad, rad/s].
    A : ndarray, shape (k, n, n)
        ∂f/∂x at the nodes [1/s, 1/s^2].
    B : ndarray, shape (k, n, 1)
        ∂f/∂u at the nodes [rad/s^2 per N m] (u the hip torque).
    transitions : ndarray, shape (k, n, n)
        Φ(t, 0) at the nodes [-].
    saltation : ndarray, shape (n, n)
        I − f(x⁻)∇g / (∇g f(x⁻)) at the heel strike [-].
    impact_jacobian : ndarray, shape (n, n)
        ∂Δ/∂x at x⁻ [-].
    monodromy : ndarray, shape (n, n)
        ∂Δ/∂x · saltation · Φ(T, 0): the Poincaré Jacobian of the gait [-].
    state_names : tuple of str
        The state entries.
    input_names : tuple of str
        ``("hip_torque",)``.
    """

    times: np.ndarray
    states: np.ndarray
    A: np.ndarray
    B: np.ndarray
    transitions: np.ndarray
    saltation: np.ndarray
    impact_jacobian: np.ndarray
    monodromy: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...] = ("hip_torque",)

    @property
    def period(self) -> float:
        """The step period T [s]."""
        return float(self.times[-1])


def linearise_gait(walker, gait: GaitFixedPoint, *, step_size: float | None = None) -> GaitLinearisation:
    """A(t), B(t), Φ(t, 0) and the jump at impact along the periodic gait of ``walker``.

    Parameters
    ----------
    walker : CompassGait
        The walker (``step``, ``vector_field_and_jacobian``, ``input_matrix``, ``impact``,
        ``guard_gradient``).
    gait : GaitFixedPoint
        Its converged fixed point.
    step_size : float, optional
        Runge–Kutta step [s] (default the walker's own); the nodes are its multiples and the heel strike.

    Returns
    -------
    GaitLinearisation
        The time-varying model at the nodes, its transition matrices and the monodromy.

    Raises
    ------
    ValueError
        If ``gait`` did not converge (there is no orbit to linearise about).
    """
    if not gait.converged:
        raise ValueError(f"linearise_gait: the gait did not converge ({gait.reason}); nothing to linearise about")
    step_size = walker.default_step_size if step_size is None else step_size
    step = walker.step(gait.state, step_size=step_size, variational=True)
    a = np.array([walker.vector_field_and_jacobian(x)[1] for x in step.states])
    b = np.array([walker.input_matrix(x)[:, None] for x in step.states])
    pre = step.pre_impact_state
    _, d_impact = impact_jacobian(walker, pre)
    f, grad = walker.vector_field(pre), walker.guard_gradient(pre)
    saltation = np.eye(f.size) - np.outer(f, grad) / float(grad @ f)
    return GaitLinearisation(step.times, step.states, readonly(a), readonly(b), step.transitions, readonly(saltation),
                             readonly(d_impact), readonly(d_impact @ saltation @ step.transition),
                             tuple(walker.state_names))
