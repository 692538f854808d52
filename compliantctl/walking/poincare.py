"""One step of a hybrid walker and the Poincaré map on the section just after impact.

A walker (:class:`~compliantctl.walking.compass_gait.CompassGait` and its series-elastic variant)
is a smooth swing phase :math:`\\dot x = f(x)`, a guard :math:`g(x) = 0` (heel strike, when armed)
and an impact map :math:`x^+ = \\Delta(x^-)`. One step from a post-impact state :math:`x_0`
integrates the swing phase with a fixed-step explicit Runge–Kutta scheme of order 6 (Butcher's
seven-stage method); the heel strike is located inside the step that crosses the guard (Newton
on the length of a last, partial step, safeguarded by the bracket), so the event time is as
accurate as the scheme, not the sample. The Poincaré map is :math:`P(x_0) = \\Delta(\\varphi(t^*(x_0), x_0))`.

Its Jacobian comes from the variational equation :math:`\\dot\\Phi = A(x)\\Phi`, integrated with
the state, and the saltation at impact (the event time moves with the initial state):

.. math::

    \\frac{\\partial P}{\\partial x_0} = \\frac{\\partial\\Delta}{\\partial x}\\Big|_{x^-}
    \\Big(I - \\frac{f(x^-)\\,\\nabla g(x^-)}{\\nabla g(x^-)\\, f(x^-)}\\Big)\\,\\Phi(t^*).

A fixed point :math:`P(x^*) = x^*` is a period-one gait; Newton on :math:`P(x) - x` with this
Jacobian finds it, and the eigenvalues of :math:`\\partial P/\\partial x_0` at :math:`x^*` are its
stability (one is 0: the post-impact states lie on the image of the guard).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._readonly import readonly
from ..errors import SignalNameError

__all__ = ["HybridStep", "GaitFixedPoint", "integrate_step", "find_fixed_point", "runge_kutta_step",
           "complex_step_jacobian", "impact_jacobian"]

_COMPLEX_STEP = 1e-30


def complex_step_jacobian(function, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``function(x)`` and its Jacobian by complex steps (exact to rounding, no step-size trade-off).

    Parameters
    ----------
    function : callable
        Maps a batch of states, shape (k, n), real or complex, to shape (k, p); analytic in x
        (built from +, -, *, /, sin, cos).
    x : ndarray, shape (n,)
        The point.

    Returns
    -------
    value : ndarray, shape (p,)
        ``function(x)``.
    jacobian : ndarray, shape (p, n)
        :math:`\\partial f/\\partial x = \\mathrm{Im} f(x + i h e_j) / h` with h = 1e-30.
    """
    x = np.asarray(x, dtype=float)
    batch = x[None, :] + 1j * _COMPLEX_STEP * np.eye(x.size)
    values = function(batch)
    return values[0].real.copy(), values.imag.T / _COMPLEX_STEP


def impact_jacobian(system: Any, state) -> tuple[np.ndarray, np.ndarray]:
    """The post-impact state of ``system`` and its impact map's Jacobian, by complex steps.

    Parameters
    ----------
    system : walker
        Has ``impact(x)``, analytic in x (it is evaluated at complex states).
    state : array_like, shape (n,)
        The state at heel strike [rad, rad/s].

    Returns
    -------
    post : ndarray, shape (n,)
        ``system.impact(state)`` [rad, rad/s].
    jacobian : ndarray, shape (n, n)
        ∂(impact)/∂x [-, s, 1/s].
    """
    return complex_step_jacobian(lambda xs: np.stack([system.impact(x) for x in xs]), state)


@dataclass(frozen=True)
class HybridStep:
    """One step of a walker from a post-impact state.

    Attributes
    ----------
    initial_state : ndarray, shape (n,)
        x₀ [rad, rad/s].
    impacted : bool
        True if the heel strike was reached; False if the walker fell or no heel strike came.
    reason : str
        Why the step did not end in a heel strike ("" when it did).
    duration : float
        t*, the step period [s] (the time of the fall or of the give-up otherwise).
    pre_impact_state, final_state : ndarray, shape (n,)
        x⁻ at the heel strike and x⁺ = Δ(x⁻) (the last state reached if ``impacted`` is False).
    times : ndarray, shape (k,)
        Integrator nodes [s], the event last.
    states : ndarray, shape (k, n)
        The swing phase at ``times`` (before the impact).
    transition : ndarray, shape (n, n) or None
        Φ(t*) = ∂x(t*)/∂x₀ of the swing phase, when the variational equation was integrated.
    jacobian : ndarray, shape (n, n) or None
        ∂P/∂x₀ with the saltation at impact, when the variational equation was integrated.
    transitions : ndarray, shape (k, n, n) or None
        Φ(t, 0) at ``times``, when the variational equation was integrated.
    """

    initial_state: np.ndarray
    impacted: bool
    reason: str
    duration: float
    pre_impact_state: np.ndarray
    final_state: np.ndarray
    times: np.ndarray
    states: np.ndarray
    transition: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    transitions: np.ndarray | None = None


#: Butcher's seven-stage explicit Runge–Kutta method of order 6 (J. C. Butcher, "On Runge-Kutta
#: processes of high order", J. Austral. Math. Soc. 4, 1964; the tableau of his book's sixth-order
#: example); its order is checked by the tests against DOP853.
_A = ((),
      (1 / 3,),
      (0.0, 2 / 3),
      (1 / 12, 1 / 3, -1 / 12),
      (-1 / 16, 9 / 8, -3 / 16, -3 / 8),
      (0.0, 9 / 8, -3 / 8, -3 / 4, 1 / 2),
      (9 / 44, -9 / 11, 63 / 44, 18 / 11, 0.0, -16 / 11))
_B = (11 / 120, 0.0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120)
_A_MATRIX = np.array([list(row) + [0.0] * (len(_B) - len(row)) for row in _A])
_B_VECTOR = np.array(_B)


def runge_kutta_step(system: Any, x: np.ndarray, phi: np.ndarray | None,
                     h: float) -> tuple[np.ndarray, np.ndarray | None]:
    """One step of length ``h`` of the state and (if given) of Φ, by Butcher's sixth-order method.

    The variational equation :math:`\\dot\\Phi = A(x)\\Phi` is integrated by the same stages,
    so Φ is the exact derivative of the step with respect to its initial state.

    Parameters
    ----------
    system : walker
        Has ``vector_field(x)`` and ``vector_field_and_jacobian(x)``.
    x : ndarray, shape (n,)
        The state at the step's start [rad, rad/s].
    phi : ndarray, shape (n, n) or None
        Φ at the step's start [-], or None (state only).
    h : float
        The step [s].

    Returns
    -------
    x_next : ndarray, shape (n,)
        The state after the step [rad, rad/s].
    phi_next : ndarray, shape (n, n) or None
        Φ after the step [-] (None if ``phi`` is None).
    """
    n = x.size
    ks = np.empty((len(_B), n))
    if phi is None:
        for i in range(len(_B)):
            ks[i] = system.vector_field(x + h * (_A_MATRIX[i, :i] @ ks[:i]) if i else x)
        return x + h * (_B_VECTOR @ ks), None
    ps = np.empty((len(_B), n, n))
    for i in range(len(_B)):
        if i:
            weights = _A_MATRIX[i, :i]
            f, jac = system.vector_field_and_jacobian(x + h * (weights @ ks[:i]))
            ps[i] = jac @ (phi + h * (weights @ ps[:i].reshape(i, n * n)).reshape(n, n))
        else:
            f, jac = system.vector_field_and_jacobian(x)
            ps[i] = jac @ phi
        ks[i] = f
    return x + h * (_B_VECTOR @ ks), phi + h * (_B_VECTOR @ ps.reshape(len(_B), n * n)).reshape(n, n)


def _locate_event(system: Any, x: np.ndarray, h: float, g_start: float, g_end: float) -> float:
    """The partial step τ in (0, h] whose Runge–Kutta step ends on the guard (safeguarded Newton)."""
    low, high = 0.0, h
    tau = h * g_start / (g_start - g_end)
    for _ in range(50):
        y, _ = runge_kutta_step(system, x, None, tau)
        value = float(system.guard(y))
        if abs(value) <= 1e-14:
            break
        if value > 0.0:
            low = tau
        else:
            high = tau
        slope = float(system.guard_gradient(y) @ system.vector_field(y))
        candidate = tau - value / slope if slope != 0.0 else 0.5 * (low + high)
        tau = candidate if low < candidate < high else 0.5 * (low + high)
        if high - low <= 1e-15 * h:
            break
    return tau


def integrate_step(system: Any, initial_state, *, step_size: float, max_duration: float = 5.0,
                   variational: bool = False) -> HybridStep:
    """Integrate one swing phase from ``initial_state`` to the heel strike and apply the impact.

    Parameters
    ----------
    system : walker
        Has ``vector_field(x)``, ``vector_field_and_jacobian(x)``, ``guard(x)``,
        ``guard_gradient(x)``, ``guard_armed(x)``, ``fall_reason(x)`` and ``impact(x)``
        (e.g. :class:`~compliantctl.walking.compass_gait.CompassGait`).
    initial_state : array_like, shape (n,)
        x₀ [rad, rad/s], just after an impact.
    step_size : float
        Fixed Runge–Kutta step [s]; the last step is shortened to end on the guard.
    max_duration : float, optional
        Give up (a fall: no heel strike) after this time [s].
    variational : bool, optional
        Integrate Φ and return the transition matrix and the Poincaré Jacobian.

    Returns
    -------
    HybridStep
        The step; ``impacted`` is False with a ``reason`` if the walker fell.
    """
    x = np.array(initial_state, dtype=float)
    n = x.size
    phi = np.eye(n) if variational else None
    t = 0.0
    times, states = [0.0], [x.copy()]
    transitions = [np.eye(n)] if variational else []

    def ended(reason: str) -> HybridStep:
        return HybridStep(readonly(np.array(initial_state, dtype=float)), False, reason, t, readonly(x), readonly(x),
                          readonly(np.array(times)), readonly(np.array(states)))

    g_now = float(system.guard(x))
    while t < max_duration:
        x_next, phi_next = runge_kutta_step(system, x, phi, step_size)
        if not np.all(np.isfinite(x_next)):
            return ended(f"the integration diverged at t = {t:.3f} s")
        g_next = float(system.guard(x_next))
        if g_now > 0.0 >= g_next and system.guard_armed(x_next):
            tau = _locate_event(system, x, step_size, g_now, g_next)
            x, phi = runge_kutta_step(system, x, phi, tau)
            t += tau
            times.append(t)
            states.append(x.copy())
            if variational:
                transitions.append(phi.copy())
            break
        fall = system.fall_reason(x_next)
        x, phi, g_now, t = x_next, phi_next, g_next, t + step_size
        times.append(t)
        states.append(x.copy())
        if variational:
            transitions.append(phi.copy())
        if fall:
            return ended(f"{fall} at t = {t:.3f} s")
    else:
        return ended(f"no heel strike within {max_duration:g} s")
    pre = x
    if variational:
        post, d_impact = impact_jacobian(system, pre)
        f = system.vector_field(pre)
        grad = system.guard_gradient(pre)
        saltation = np.eye(n) - np.outer(f, grad) / float(grad @ f)
        jacobian = d_impact @ saltation @ phi
    else:
        post, jacobian = system.impact(pre), None
    return HybridStep(readonly(np.array(initial_state, dtype=float)), True, "", t, readonly(pre),
                      readonly(np.asarray(post, dtype=float)), readonly(np.array(times)), readonly(np.array(states)),
                      None if phi is None else readonly(phi), None if jacobian is None else readonly(jacobian),
                      readonly(np.array(transitions)) if variational else None)


@dataclass(frozen=True)
class GaitFixedPoint:
    """A period-one gait (a fixed point of the Poincaré map) or why none was found.

    Attributes
    ----------
    converged : bool
        True if Newton reached ``residual`` below the tolerance.
    reason : str
        "" when converged; otherwise what went wrong (the walker fell, Newton stalled...).
    state : ndarray, shape (n,)
        x* just after impact [rad, rad/s] (the last iterate if not converged), in the order of
        ``state_names``.
    period : float
        The step period t* [s] (nan if the last step fell).
    step_length : float
        Distance between the feet at heel strike [m] (nan if the last step fell).
    jacobian : ndarray, shape (n, n)
        ∂P/∂x at ``state`` (variational equations and saltation); nan if the last step fell.
    eigenvalues : ndarray, shape (n,)
        Its eigenvalues, by decreasing modulus (nan if the last step fell).
    residual : float
        ‖P(x) − x‖∞ at ``state`` [rad, rad/s] (inf if the last step fell).
    iterations : int
        Newton iterations done.
    state_names : tuple of str
        Names of the state entries.
    pre_impact_state : ndarray, shape (n,)
        The state at the heel strike ending the step from ``state``.
    """

    converged: bool
    reason: str
    state: np.ndarray
    period: float
    step_length: float
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    residual: float
    iterations: int
    state_names: tuple[str, ...]
    pre_impact_state: np.ndarray = field(default_factory=lambda: readonly(np.zeros(0)))

    @property
    def spectral_radius(self) -> float:
        """max |eigenvalue| [-]: the gait is locally stable when < 1."""
        return float(np.max(np.abs(self.eigenvalues))) if self.eigenvalues.size else float("nan")

    @property
    def stable(self) -> bool:
        """True if converged and every eigenvalue lies inside the unit circle."""
        return bool(self.converged and self.spectral_radius < 1.0)

    def __getitem__(self, name: str) -> float:
        """The fixed-point state entry ``name`` (e.g. ``"theta_stance"``) [rad or rad/s].

        Parameters
        ----------
        name : str
            One of ``state_names``.

        Returns
        -------
        float
            The entry [rad or rad/s].

        Raises
        ------
        SignalNameError
            If ``name`` is not a state (the message lists them).
        """
        if name not in self.state_names:
            raise SignalNameError(f"unknown state {name!r}; states: {list(self.state_names)}")
        return float(self.state[self.state_names.index(name)])


def _ordered(values: np.ndarray) -> np.ndarray:
    return values[np.argsort(-np.abs(values), kind="stable")]


def find_fixed_point(system: Any, guess, *, step_size: float, tolerance: float = 1e-10,
                     max_iterations: int = 25) -> GaitFixedPoint:
    """Newton on P(x) − x from ``guess``, with the variational Jacobian and backtracking.

    Parameters
    ----------
    system : walker
        Has ``step(x, step_size=..., variational=True)`` returning a :class:`HybridStep` (e.g.
        :func:`integrate_step` on itself), ``state_names`` and ``step_length(x)``.
    guess : array_like, shape (n,)
        A post-impact state near the gait [rad, rad/s].
    step_size : float
        Runge–Kutta step [s].
    tolerance : float, optional
        Converged when ‖P(x) − x‖∞ < ``tolerance`` [rad, rad/s].
    max_iterations : int, optional
        Newton iterations before giving up.

    Returns
    -------
    GaitFixedPoint
        ``converged`` False with the reason and the last residual if Newton fails or the
        walker falls from every iterate; never raises for a slope without a gait.
    """
    names = tuple(system.state_names)
    x = np.array(guess, dtype=float)
    n = x.size
    nan_matrix = readonly(np.full((n, n), np.nan))

    def result(converged: bool, reason: str, step: HybridStep, residual: float, iterations: int) -> GaitFixedPoint:
        if step.impacted:
            eig = readonly(_ordered(np.linalg.eigvals(step.jacobian)).astype(complex), dtype=None)
            return GaitFixedPoint(converged, reason, readonly(step.initial_state), float(step.duration),
                                  float(system.step_length(step.pre_impact_state)), step.jacobian, eig, residual,
                                  iterations, names, step.pre_impact_state)
        return GaitFixedPoint(False, reason, readonly(step.initial_state), float("nan"), float("nan"), nan_matrix,
                              readonly(np.full(n, np.nan, dtype=complex), dtype=None), float("inf"), iterations, names, step.pre_impact_state)

    step = system.step(x, step_size=step_size, variational=True)
    if not step.impacted:
        return result(False, f"no gait from the initial guess: {step.reason}", step, float("inf"), 0)
    for iteration in range(1, max_iterations + 1):
        residual_vector = step.final_state - step.initial_state
        residual = float(np.max(np.abs(residual_vector)))
        if residual < tolerance:
            return result(True, "", step, residual, iteration - 1)
        try:
            delta = np.linalg.solve(step.jacobian - np.eye(n), -residual_vector)
        except np.linalg.LinAlgError:
            return result(False, f"Newton stalled: ∂P/∂x − I is singular at iteration {iteration}", step,
                          residual, iteration)
        scale, trial = 1.0, None
        for _ in range(8):  # backtrack while the walker falls or the residual grows a lot
            candidate = system.step(step.initial_state + scale * delta, step_size=step_size, variational=True)
            if candidate.impacted:
                trial = candidate
                if float(np.max(np.abs(candidate.final_state - candidate.initial_state))) < 2.0 * residual:
                    break
            scale *= 0.5
        if trial is None:
            return result(False, f"Newton failed: every trial step of iteration {iteration} falls "
                                 f"(last residual {residual:.3g})", step, residual, iteration)
        step = trial
    residual = float(np.max(np.abs(step.final_state - step.initial_state)))
    if residual < tolerance:
        return result(True, "", step, residual, max_iterations)
    return result(False, f"Newton did not converge in {max_iterations} iterations (residual {residual:.3g})",
                  step, residual, max_iterations)
