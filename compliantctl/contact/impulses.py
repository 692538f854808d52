r"""The contact impulses of one time step: complementarity and Coulomb friction at point contacts.

Given the Delassus matrix W = J M⁻¹ Jᵀ of m contact points (3 rows each: two tangential, then
the normal, in contact axes), their velocities u₀ = J ν_free without contact impulses and the
gap terms b = g/h, find the impulses λ (m, 3) with u = u₀ + W λ such that, at every point,

.. math::

    0 \le \lambda_n \perp u_n + b \ge 0, \qquad \|\lambda_t\| \le \mu \lambda_n, \qquad
    u_t \ne 0 \Rightarrow \lambda_t = -\mu \lambda_n u_t / \|u_t\| .

Nothing here knows the bodies: the same solve serves a single rigid foot
(:class:`~compliantctl.contact.rigid_stepping.RigidContact`) and, with the multibody's J and M,
a whole robot. The method (see :mod:`compliantctl.contact.rigid_stepping`): projected
Gauss–Seidel over the points, warm-started; then the active set it found solved exactly and
kept only if it satisfies the whole law; else more sweeps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ContactImpulses", "solve_contact_impulses"]


@dataclass(frozen=True, eq=False)  # arrays inside: compare by identity, not elementwise
class ContactImpulses:
    """The solved impulses of one step.

    Attributes
    ----------
    impulses : ndarray, shape (m, 3)
        (λ_t1, λ_t2, λ_n) per point [N s].
    sweeps : int
        Gauss–Seidel sweeps used.
    exact : bool
        True when the law holds to the tolerance (a sweep changed nothing, or the active-set
        solve passed its check); False when the sweep limit was reached first.
    """

    impulses: np.ndarray
    sweeps: int
    exact: bool


#: Gauss–Seidel sweeps before the active-set solve is tried.
_SWEEPS_BEFORE_POLISH = 8
#: Most updates of the sliding directions in the active-set solve.
_DIRECTION_UPDATES = 12


def _gauss_seidel(delassus: np.ndarray, u0: np.ndarray, impulse: np.ndarray, bias: np.ndarray, mu: float,
                  sweeps: int, limit: float) -> tuple[np.ndarray, int, bool]:
    """Projected Gauss–Seidel sweeps over the contact points: (impulses, sweeps used, converged).

    The sweeps run on Python floats: for a dozen unknowns numpy's per-call cost dominates.
    """
    m = bias.size
    u = (u0 + delassus @ impulse).tolist()
    lam = impulse.tolist()
    columns = delassus.T.tolist()
    bias = bias.tolist()
    diag_n = delassus.diagonal()[2::3].tolist()
    step_t = []
    for i in range(m):  # 1 / the largest eigenvalue of the tangential 2 x 2 block
        a, b, c = columns[3 * i][3 * i], columns[3 * i + 1][3 * i], columns[3 * i + 1][3 * i + 1]
        step_t.append(1.0 / (0.5 * (a + c) + ((0.5 * (a - c)) ** 2 + b * b) ** 0.5))
    rows = range(3 * m)
    used = 0
    largest = np.inf
    for used in range(1, sweeps + 1):
        largest = 0.0
        for i in range(m):
            k = 3 * i
            lx, ly, lz = lam[k], lam[k + 1], lam[k + 2]
            ln = lz - (u[k + 2] + bias[i]) / diag_n[i]
            if ln < 0.0:
                ln = 0.0
            dn = ln - lz
            if dn:
                col = columns[k + 2]
                for r in rows:
                    u[r] += col[r] * dn
                lam[k + 2] = ln
            tx = lx - u[k] * step_t[i]
            ty = ly - u[k + 1] * step_t[i]
            norm = (tx * tx + ty * ty) ** 0.5
            cap = mu * ln
            if norm > cap:
                shrink = cap / norm
                tx, ty = tx * shrink, ty * shrink
            dx, dy = tx - lx, ty - ly
            if dx or dy:
                cx, cy = columns[k], columns[k + 1]
                for r in rows:
                    u[r] += cx[r] * dx + cy[r] * dy
                lam[k], lam[k + 1] = tx, ty
            largest = max(largest, abs(dn), abs(dx), abs(dy))
        if largest <= limit:
            break
    return np.array(lam), used, largest <= limit


def _polish(delassus: np.ndarray, u0: np.ndarray, impulse: np.ndarray, bias: np.ndarray, mu: float,
            limit: float) -> np.ndarray | None:
    """The exact impulses of the active set of ``impulse``, or of the same loaded points all sticking, or None."""
    polished = _solve_active_set(delassus, u0, impulse, bias, mu, limit, stick_all=False)
    if polished is None:
        polished = _solve_active_set(delassus, u0, impulse, bias, mu, limit, stick_all=True)
    return polished


def _solve_active_set(delassus: np.ndarray, u0: np.ndarray, impulse: np.ndarray, bias: np.ndarray, mu: float,
                      limit: float, *, stick_all: bool) -> np.ndarray | None:
    """The exact impulses for the active set the sweeps found, or None if that set is not the solution's.

    Loaded points that stick get u = (0, 0, −g/h), loaded points that slide u_n = −g/h with
    λ_t = −μ λ_n û_t (the sliding direction û_t refined until it settles), the others λ = 0; the
    (possibly rank-deficient: four points of one rigid sole) linear system is solved in the
    least-squares, minimum-norm sense, and the result is accepted only if it satisfies the
    whole law: λ_n ≥ 0, |λ_t| ≤ μ λ_n, free points not below the ground, sliding opposite to
    the friction. ``stick_all``: every loaded point sticks (the sweeps' boundary cases).
    """
    m = bias.size
    lam = impulse.reshape(m, 3)
    loaded = lam[:, 2] > limit
    if not np.any(loaded):
        return None
    tangential = np.hypot(lam[:, 0], lam[:, 1])
    sliding = loaded & (tangential >= mu * lam[:, 2] * (1.0 - 1e-6)) & (mu > 0) & (not stick_all)
    direction = np.zeros((m, 2))
    direction[sliding] = lam[sliding, :2] / np.maximum(tangential[sliding], 1e-300)[:, None]
    target = np.zeros(3 * m)
    target[2::3] = -bias
    u_tol = 1e-9 + limit * float(np.max(np.abs(np.diagonal(delassus))))
    refresh = True
    for _ in range(_DIRECTION_UPDATES):
        rows = []
        for i in np.flatnonzero(loaded):  # one unknown (λ_n, λ_t = −μ λ_n û; zero without friction) or three
            rows.extend([3 * i + 2] if sliding[i] or mu == 0 else [3 * i, 3 * i + 1, 3 * i + 2])
        basis = np.zeros((3 * m, len(rows)))
        basis[rows, np.arange(len(rows))] = 1.0
        for j, r in enumerate(rows):
            i = r // 3
            if r % 3 == 2 and (sliding[i] or mu == 0):
                basis[r - 2:r, j] = mu * direction[i]
        x = np.linalg.lstsq(delassus[rows] @ basis, target[rows] - u0[rows], rcond=1e-12)[0]
        new = basis @ x
        u = (u0 + delassus @ new).reshape(m, 3)
        lam = new.reshape(m, 3)
        refresh = False
        for i in np.flatnonzero(sliding):
            ut = u[i, :2]
            speed = float(np.hypot(*ut))
            if speed > u_tol:
                d = -ut / speed
                if np.max(np.abs(d - direction[i])) > 1e-12:
                    direction[i] = d
                    refresh = True
        if not refresh:
            break
    if refresh:  # the sliding directions did not settle
        return None
    if np.any(lam[:, 2] < -limit):
        return None
    if np.any(np.hypot(lam[:, 0], lam[:, 1]) > mu * lam[:, 2] + limit):
        return None
    if np.any(u[:, 2] + bias < -u_tol):  # no point ends below the ground
        return None
    for i in np.flatnonzero(sliding):  # sliding against the friction (or stopped)
        along = float(u[i, :2] @ direction[i])
        across = float(u[i, 0] * direction[i, 1] - u[i, 1] * direction[i, 0])
        if along > u_tol or abs(across) > u_tol:
            return None
    for i in np.flatnonzero(loaded & ~sliding):
        if mu == 0:
            if abs(float(u[i, 2] + bias[i])) > u_tol:
                return None
            continue
        if abs(float(u[i, 2] + bias[i])) > u_tol or float(np.hypot(u[i, 0], u[i, 1])) > u_tol:
            return None
    return new


def solve_contact_impulses(delassus, free_velocity, bias, mu: float, *, limit: float, iterations: int = 200,
                           warm_start=None) -> ContactImpulses:
    """Solve one step's contact problem (the law in the module's docstring).

    Parameters
    ----------
    delassus : ndarray, shape (3m, 3m)
        W = J M⁻¹ Jᵀ [1/kg], symmetric positive semi-definite, rows per point (t1, t2, n).
    free_velocity : ndarray, shape (3m,)
        u₀: the points' velocities after the step without contact impulses [m/s].
    bias : ndarray, shape (m,)
        g/h: each point's gap over the step [m/s] (the normal velocity may not be below −b).
    mu : float
        Friction coefficient [-] (≥ 0), the same at every point.
    limit : float
        Impulse tolerance [N s]: a sweep changing no impulse by more ends the solve, and the
        active-set check allows this much.
    iterations : int, optional
        Most Gauss–Seidel sweeps.
    warm_start : ndarray, shape (3m,), optional
        A first guess of the impulses [N s] (the previous step's).

    Returns
    -------
    ContactImpulses
        The impulses, the sweeps used and whether the law holds to the tolerance.
    """
    delassus = np.asarray(delassus, dtype=float)
    u0 = np.asarray(free_velocity, dtype=float).reshape(-1)
    bias = np.asarray(bias, dtype=float).reshape(-1)
    m = bias.size
    impulse = np.zeros(3 * m) if warm_start is None else np.asarray(warm_start, dtype=float).reshape(-1)

    def done(lam: np.ndarray, sweeps: int, exact: bool) -> ContactImpulses:
        return ContactImpulses(impulses=lam.reshape(m, 3), sweeps=sweeps, exact=exact)

    impulse, sweeps, converged = _gauss_seidel(delassus, u0, impulse, bias, mu, 1, limit)
    if converged:  # a first sweep that changes nothing: the (warm) start was the solution
        return done(impulse, sweeps, True)
    if warm_start is not None:  # in steady contact the previous step's active set still holds: solve it exactly
        polished = _polish(delassus, u0, impulse, bias, mu, limit)
        if polished is not None:
            return done(polished, sweeps, True)
    first = min(iterations, _SWEEPS_BEFORE_POLISH)
    impulse, more, converged = _gauss_seidel(delassus, u0, impulse, bias, mu, first - 1, limit)
    sweeps += more
    # small changes of the sweeps do not prove convergence (Gauss–Seidel creeps on redundant
    # contacts); the active-set solve does
    polished = _polish(delassus, u0, impulse, bias, mu, limit)
    if polished is not None:
        return done(polished, sweeps, True)
    if iterations > first:
        impulse, more, converged = _gauss_seidel(delassus, u0, impulse, bias, mu, iterations - first, limit)
        sweeps += more
        polished = _polish(delassus, u0, impulse, bias, mu, limit)
        if polished is not None:
            return done(polished, sweeps, True)
    return done(impulse, sweeps, bool(converged))


