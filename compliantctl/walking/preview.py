"""ZMP preview control of the cart-table model (Kajita et al., ICRA 2003; Katayama et al. 1985).

One horizontal axis of the cart-table model: the centre of mass c at constant height z_c,
driven by its jerk u held over each sample (exact zero-order hold of the triple integrator),
and the zero-moment point of the cart as output:

.. math::

    x_{k+1} = \\begin{bmatrix} 1 & T & T^2/2 \\\\ 0 & 1 & T \\\\ 0 & 0 & 1 \\end{bmatrix} x_k
    + \\begin{bmatrix} T^3/6 \\\\ T^2/2 \\\\ T \\end{bmatrix} u_k, \\qquad
    p_k = \\begin{bmatrix} 1 & 0 & -z_c/g \\end{bmatrix} x_k, \\qquad x = [c, \\dot c, \\ddot c].

The preview servo is Katayama's: with e(k) = p(k) − p_ref(k), Δx(k) = x(k) − x(k−1) and
Δu(k) = u(k) − u(k−1), the error system

.. math::

    \\begin{bmatrix} e \\\\ \\Delta x \\end{bmatrix}_{k+1} =
    \\begin{bmatrix} 1 & C A \\\\ 0 & A \\end{bmatrix}
    \\begin{bmatrix} e \\\\ \\Delta x \\end{bmatrix}_k +
    \\begin{bmatrix} C B \\\\ B \\end{bmatrix} \\Delta u_k -
    \\begin{bmatrix} 1 \\\\ 0 \\end{bmatrix} \\Delta p_{ref}(k+1)

minimises Σ Q_e e² + Δxᵀ Q_x Δx + R Δu² with N samples of the reference known ahead. The
stabilising Riccati solution P (the synthesis room's checked solver) gives the feedback
[G_i, G_x] and the preview gains by Katayama's recursion

.. math::

    G_p(1) = -G_i, \\quad X_1 = -A_c^\\top P I_1, \\quad G_p(j) = (R + \\tilde B^\\top P \\tilde B)^{-1}
    \\tilde B^\\top X_{j-1}, \\quad X_j = A_c^\\top X_{j-1},

with A_c the closed loop of the error system and I_1 = [1, 0, 0, 0]ᵀ. Summed over time this is
Kajita's control law (the convention of :class:`PreviewController`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._readonly import freeze_arrays
from ..errors import ParameterError
from ..synthesis.riccati import RiccatiSolution, solve_dare
from ..validation import check_scalar

__all__ = ["PreviewController", "preview_control", "cart_table_matrices", "CartTableMotion", "track_zmp"]

#: Number of preview samples above which the preview horizon is refused as a unit slip.
MAX_PREVIEW_SAMPLES = 100_000


def cart_table_matrices(com_height: float, sample_time: float, gravity: float = 9.81
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold model (A, B, C) of one axis of the cart-table model.

    Parameters
    ----------
    com_height : float
        Height z_c of the centre of mass above the ground [m].
    sample_time : float
        T [s]; the jerk is held constant over each sample.
    gravity : float
        g [m/s^2].

    Returns
    -------
    A : ndarray, shape (3, 3)
    B : ndarray, shape (3,)
        Response of [c, c', c''] to a unit jerk held for one sample [m, m/s, m/s^2 per m/s^3].
    C : ndarray, shape (3,)
        ZMP output row [1, 0, −z_c/g].
    """
    t = sample_time
    a = np.array([[1.0, t, t * t / 2], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    b = np.array([t ** 3 / 6, t * t / 2, t])
    c = np.array([1.0, 0.0, -com_height / gravity])
    return a, b, c


@dataclass(frozen=True, kw_only=True)
class PreviewController:
    """Gains of the ZMP preview servo for one horizontal axis.

    Convention (Kajita et al. 2003, eq. 12): with e(i) = p(i) − p_ref(i),

    .. math::

        u(k) = -G_i \\sum_{i=0}^{k} e(i) - G_x x(k) - \\sum_{j=1}^{N} G_p[j-1]\\, p_{ref}(k+j),

    u the COM jerk [m/s^3], x = [c, c', c''] [m, m/s, m/s^2]. ``Gp[0] = -Gi``. In increments
    this is Katayama's optimal law Δu(k) = −G_i e(k) − G_x Δx(k) − Σ_j G_p[j−1] Δp_ref(k+j);
    the two agree up to a constant input fixed by the initial state (see :func:`track_zmp`).

    Attributes
    ----------
    Gi : float
        Integral gain on the summed ZMP error Σ e [m] [(m/s^3)/m, i.e. 1/s^3].
    Gx : ndarray, shape (3,)
        State gain [(m/s^3)/m, (m/s^3)/(m/s), (m/s^3)/(m/s^2)].
    Gp : ndarray, shape (N,)
        Preview gains on p_ref(k+1) … p_ref(k+N) [(m/s^3)/m].
    poles : ndarray, shape (4,)
        Closed-loop poles of the error system (complex, inside the unit circle).
    A, B, C : ndarray
        The cart-table model (:func:`cart_table_matrices`).
    riccati : RiccatiSolution
        The checked Riccati solution of the error system (``riccati.S`` is P).
    com_height, sample_time, preview_time, gravity : float
        [m, s, s, m/s^2]; ``preview_time`` is N T.
    error_weight, state_weight, input_weight : float
        Q_e [1/m^2], Q_x (times the identity, on Δx), R [1/(m/s^3)^2].
    """

    Gi: float
    Gx: np.ndarray
    Gp: np.ndarray
    poles: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    riccati: RiccatiSolution
    com_height: float
    sample_time: float
    preview_time: float
    gravity: float
    error_weight: float
    state_weight: float
    input_weight: float

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def preview_samples(self) -> int:
        """N, the number of future reference samples the law uses."""
        return int(self.Gp.size)


def preview_control(com_height: float, sample_time: float, *, preview_time: float = 1.6, error_weight: float = 1.0,
                    state_weight: float = 0.0, input_weight: float = 1e-6, gravity: float = 9.81) -> PreviewController:
    """Preview-control gains of the cart-table model for one horizontal axis.

    Parameters
    ----------
    com_height : float
        z_c, height of the centre of mass [m].
    sample_time : float
        T [s].
    preview_time : float
        Preview horizon [s]; N = round(preview_time / T) samples (at least 1).
    error_weight : float
        Q_e on the ZMP error [1/m^2] (> 0).
    state_weight : float
        Q_x on the state increments, times the identity (>= 0).
    input_weight : float
        R on the jerk increment [1/(m/s^3)^2] (> 0).
    gravity : float
        g [m/s^2].

    Returns
    -------
    PreviewController
        With the sign convention stated there (``Gp[0] == -Gi``).

    Raises
    ------
    ParameterError
        For a non-positive height, sample time, preview time or weight.
    DesignError
        If the Riccati equation of the error system cannot be solved accurately.

    Examples
    --------
    >>> ctrl = preview_control(0.814, 0.005)        # Kajita et al. 2003: z_c = 0.814 m, T = 5 ms
    >>> ctrl.Gp.shape, bool(abs(ctrl.Gp[0] + ctrl.Gi) < 1e-9 * ctrl.Gi)
    ((320,), True)
    """
    zc = check_scalar("preview control: COM height z_c", com_height, unit="m", positive=True)
    ts = check_scalar("preview control: sample time", sample_time, unit="s", positive=True)
    tp = check_scalar("preview control: preview time", preview_time, unit="s", positive=True)
    qe = check_scalar("preview control: error weight Q_e", error_weight, unit="1/m^2", positive=True)
    qx = check_scalar("preview control: state weight Q_x", state_weight, nonnegative=True)
    r = check_scalar("preview control: input weight R", input_weight, positive=True)
    g = check_scalar("preview control: gravity", gravity, unit="m/s^2", positive=True)
    n_preview = max(1, int(round(tp / ts)))
    if n_preview > MAX_PREVIEW_SAMPLES:
        raise ParameterError(f"preview control: preview time {tp:g} s at sample time {ts:g} s is {n_preview} samples "
                             f"(more than {MAX_PREVIEW_SAMPLES}); check the units")
    a, b, c = cart_table_matrices(zc, ts, g)
    a_aug = np.zeros((4, 4))
    a_aug[0, 0] = 1.0
    a_aug[0, 1:] = c @ a
    a_aug[1:, 1:] = a
    b_aug = np.concatenate([[c @ b], b])[:, None]
    q_aug = np.diag([qe, qx, qx, qx])
    sol = solve_dare(a_aug, b_aug, q_aug, np.array([[r]]), state_names=["e", "dc", "dc_dot", "dc_ddot"],
                     input_names=["d_jerk"], Ts=ts)
    p = sol.S
    k = sol.K[0]
    a_closed = a_aug - b_aug @ sol.K
    gram = float(r + b_aug[:, 0] @ p @ b_aug[:, 0])
    gp = np.empty(n_preview)
    gp[0] = -k[0]
    x_j = -a_closed.T @ p[:, 0]
    for j in range(1, n_preview):
        gp[j] = float(b_aug[:, 0] @ x_j) / gram
        x_j = a_closed.T @ x_j
    return PreviewController(Gi=float(k[0]), Gx=np.array(k[1:]), Gp=gp, poles=np.linalg.eigvals(a_closed), A=a, B=b,
                             C=c, riccati=sol, com_height=zc, sample_time=ts, preview_time=n_preview * ts, gravity=g,
                             error_weight=qe, state_weight=qx, input_weight=r)


@dataclass(frozen=True, kw_only=True)
class CartTableMotion:
    """The cart's motion under the preview law along one axis.

    Attributes
    ----------
    position, velocity, acceleration : ndarray, shape (n,)
        c, c', c'' at the samples [m, m/s, m/s^2].
    jerk : ndarray, shape (n,)
        u(k), held over sample k [m/s^3].
    zmp : ndarray, shape (n,)
        The cart's ZMP p = c − (z_c/g) c'' [m].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    zmp: np.ndarray

    def __post_init__(self) -> None:
        freeze_arrays(self)


def track_zmp(controller: PreviewController, zmp_reference: np.ndarray) -> CartTableMotion:
    """The cart-table motion whose ZMP follows ``zmp_reference`` under the preview law.

    The cart starts at rest above the first reference sample (c = p_ref(0), c' = c'' = 0,
    u(−1) = 0) and the reference is held at its last value beyond its end. The law is applied
    in increments (Katayama), Δu(k) = −G_i e(k) − G_x Δx(k) − Σ_j G_p[j−1] Δp_ref(k+j) with
    p_ref(k) = p_ref(0) for k < 0; summed, it is :class:`PreviewController`'s law plus the
    constant input that keeps the cart at rest while the reference stands still.

    Parameters
    ----------
    controller : PreviewController
    zmp_reference : array, shape (n,)
        p_ref at the samples k = 0 … n−1 [m].

    Returns
    -------
    CartTableMotion
    """
    ref = np.asarray(zmp_reference, dtype=float)
    if ref.ndim != 1 or ref.size == 0 or not np.all(np.isfinite(ref)):
        raise ParameterError(f"track_zmp: the ZMP reference must be a non-empty finite 1-D array, got shape {ref.shape}")
    n, n_prev = ref.size, controller.preview_samples
    padded = np.concatenate([ref[:1], ref, np.full(n_prev, ref[-1])])  # padded[k + 1] = p_ref(k)
    d_ref = np.diff(padded)  # d_ref[k] = p_ref(k) − p_ref(k−1), k = 0 … n + N − 1
    a, b, c = controller.A, controller.B, controller.C
    gi, gx, gp = controller.Gi, controller.Gx, controller.Gp
    states = np.empty((n, 3))
    jerk = np.empty(n)
    # the preview term Σ_j Gp[j-1] Δp_ref(k+j) for every k at once
    preview_term = np.correlate(d_ref[1:], gp, mode="valid")[:n].tolist()
    # the recursion on Python floats (a 3-state loop: numpy's per-call cost would dominate)
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = np.asarray(a, dtype=float).tolist()
    b0, b1, b2 = np.asarray(b, dtype=float).tolist()
    c0, c1, c2 = np.asarray(c, dtype=float).tolist()
    g0, g1, g2 = np.asarray(gx, dtype=float).tolist()
    gi = float(gi)
    r = ref.tolist()
    x0, x1, x2 = r[0], 0.0, 0.0
    p0, p1, p2 = x0, x1, x2
    u = 0.0
    rows = []
    for k in range(n):
        rows.append((x0, x1, x2))
        e = c0 * x0 + c1 * x1 + c2 * x2 - r[k]
        u += -gi * e - (g0 * (x0 - p0) + g1 * (x1 - p1) + g2 * (x2 - p2)) - preview_term[k]
        jerk[k] = u
        p0, p1, p2 = x0, x1, x2
        x0, x1, x2 = (a00 * x0 + a01 * x1 + a02 * x2 + b0 * u, a10 * x0 + a11 * x1 + a12 * x2 + b1 * u,
                      a20 * x0 + a21 * x1 + a22 * x2 + b2 * u)
    states[:] = rows
    zmp = states @ c
    return CartTableMotion(position=states[:, 0], velocity=states[:, 1], acceleration=states[:, 2], jerk=jerk,
                           zmp=zmp)
