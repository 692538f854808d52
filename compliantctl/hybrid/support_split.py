"""An admissible double-support torque split for a pattern's references: each sole's wrench inside its sole.

In double support the closed chain is statically indeterminate: six of the joint torques' degrees
of freedom only squeeze the ground between the feet, and the same motion has a family of
joint torques τ and sole wrenches λ_r, λ_l,

.. math::

    J_{r,b}^T \\lambda_r + J_{l,b}^T \\lambda_l = \\mathrm{RNEA}_b, \\qquad
    \\tau = \\mathrm{RNEA}_j - J_{r,j}^T \\lambda_r - J_{l,j}^T \\lambda_l

(the floating-base equations with the right sole welded, b the base rows, j the joint rows),
parametrised by the left sole's wrench λ_l. The walking pattern takes the least-‖τ‖ member
(:func:`compliantctl.walking.whole_body.drive_loads`), which ignores the soles: on the cCub walk
it puts the unloading sole's centre of pressure up to 16 mm beyond its toe and leaves it 50 N at
its lift-off (so the drives' torques jump there). A joint servo that delivers those torques makes
the real feet do the same. :func:`admissible_split` chooses instead, per double-support sample,
the least-‖τ‖ member whose sole wrenches are admissible with a margin:

- the normal force shared by the pattern's ZMP reference: the left sole carries the fraction
  α = clip((p − c_r)·(c_l − c_r) / ‖c_l − c_r‖², 0, 1) of the total (c the sole centres), which
  goes to 0 at the left sole's lift-off and starts at 0 at its touchdown (the pattern moves its
  ZMP from one sole centre to the other), so the torques are continuous across the phases;
- each centre of pressure ``margin`` inside its sole's rectangle, the tangential force inside a
  friction pyramid of ``mu`` / √2 (inside the cone), the yaw moment within μ (W/2) f_z.

It is a quadratic programme in the six components of λ_l (SLSQP). Single-support samples keep the
pattern's torques (unique there). The motor angles follow as θm = R θ + δ(R⁻ᵀ τ) (each drive's
static deflection, :meth:`~compliantctl.legs.actuators.JointActuator.deflection_at`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from .._readonly import freeze_arrays
from ..errors import ParameterError
from ..legs.actuators import transmission_matrix
from ..legs.support import welded_configuration
from .pattern_drive import sample_index
from .wrenches import full_acceleration

__all__ = ["admissible_split", "split_share", "split_with_sole_plan", "SolePlan"]


def split_share(pattern, foot) -> np.ndarray:
    """α (N,): the left sole's share of the normal force the pattern's ZMP reference implies (module docstring).

    Parameters
    ----------
    pattern : PatternTrajectory
        Its ``zmp_reference``, ``right_foot`` and ``left_foot`` (world) [m].
    foot : FootGeometry
        The soles' rectangle (its ``center_offset`` ahead of the sole frame) [m].

    Returns
    -------
    ndarray, shape (N,)
        α in [0, 1] [-].
    """
    offset = np.array([foot.center_offset, 0.0])
    c_r = np.asarray(pattern.right_foot)[:, :2] + offset
    c_l = np.asarray(pattern.left_foot)[:, :2] + offset
    d = c_l - c_r
    alpha = np.einsum("ij,ij->i", np.asarray(pattern.zmp_reference) - c_r, d) / np.einsum("ij,ij->i", d, d)
    return np.clip(alpha, 0.0, 1.0)


def _constraint_rows(foot, mu: float, margin: float) -> np.ndarray:
    """A w ≥ 0 for an admissible wrench w = [f; m] in the sole's axes (module docstring)."""
    x_lo, x_hi = foot.center_offset - foot.length / 2 + margin, foot.center_offset + foot.length / 2 - margin
    y_hi = foot.width / 2 - margin
    mp = mu / np.sqrt(2.0)
    rows = [
        [0, 0, -x_lo, 0, -1, 0],      # cop_x = −m_y/f_z ≥ x_lo
        [0, 0, x_hi, 0, 1, 0],        # cop_x ≤ x_hi
        [0, 0, y_hi, 1, 0, 0],        # cop_y = m_x/f_z ≥ −y_hi
        [0, 0, y_hi, -1, 0, 0],       # cop_y ≤ y_hi
        [-1, 0, mp, 0, 0, 0], [1, 0, mp, 0, 0, 0], [0, -1, mp, 0, 0, 0], [0, 1, mp, 0, 0, 0],
        [0, 0, mu * foot.width / 2, 0, 0, -1], [0, 0, mu * foot.width / 2, 0, 0, 1],
    ]
    return np.array(rows, dtype=float)


@dataclass(frozen=True, eq=False)
class SolePlan:
    """The left sole's planned ground wrench along a pattern and the joint torques that trade it.

    The reference of a double-support wrench loop (:class:`compliantctl.verify.walking_run.JointServo`):
    with the right sole welded, the family of joint torques of the planned motion is
    τ = T λ_l + t₀ (module docstring), so adding T Δ to the torques moves the left sole's wrench
    by Δ and leaves the motion alone.

    Attributes
    ----------
    time : ndarray, shape (N,)
        The pattern's sample times [s].
    left_wrench : ndarray, shape (N, 6)
        λ_l: the ground's force [N] and moment [N m] on the left sole, in its axes about its
        origin — the split's in double support, zero while the left foot swings, the whole
        ground wrench while the right foot swings.
    torque_map : ndarray, shape (N, n, 6)
        T [N m per N, N m per N m] at each sample, the plant's joint order.
    normal_forces : ndarray, shape (N, 2)
        The planned normal forces on the right and the left sole [N].
    right_wrench : ndarray, shape (N, 6)
        λ_r, the right sole's (its axes, about its origin) [N; N m].
    sole_offset : ndarray, shape (N, 3)
        The planned right sole's position minus the left's, world [m].
    """

    time: np.ndarray
    left_wrench: np.ndarray
    torque_map: np.ndarray
    normal_forces: np.ndarray
    right_wrench: np.ndarray
    sole_offset: np.ndarray

    def __post_init__(self) -> None:
        freeze_arrays(self)

    def at(self, time) -> tuple[np.ndarray, ...]:
        """λ_l, T, the normal forces, λ_r and the soles' offset at ``time``, linear between the samples.

        Parameters
        ----------
        time : float
            Pattern time [s] (clipped to the pattern).

        Returns
        -------
        left_wrench : ndarray, shape (6,)
            [N; N m].
        torque_map : ndarray, shape (n, 6)
            [N m per N, N m per N m].
        normal_forces : ndarray, shape (2,)
            Right, left [N].
        right_wrench : ndarray, shape (6,)
            [N; N m].
        sole_offset : ndarray, shape (3,)
            [m].
        """
        i, w = sample_index(self, time)
        return tuple((1 - w) * a[i] + w * a[i + 1] for a in (self.left_wrench, self.torque_map, self.normal_forces,
                                                              self.right_wrench, self.sole_offset))


def admissible_split(pattern, params, foot, *, mu: float, margin: float = 0.01):
    """The pattern with its double-support torques and motor angles re-split admissibly (module docstring).

    Parameters
    ----------
    pattern : PatternTrajectory
        A walking pattern of ``params``' legs (its joints in ``params``' order or any).
    params : compliantctl.legs.linearize.LegsParams
        The legs (their soles ``support.right_sole`` / ``left_sole``, drives).
    foot : FootGeometry
        The soles [m].
    mu : float
        Friction coefficient [-].
    margin : float, optional
        How far inside its sole each centre of pressure must stay [m] (default 1 cm).

    Returns
    -------
    PatternTrajectory
        The same motion with ``joint_torques`` and ``motor_angles`` replaced at the
        double-support samples [N m, rad].

    Raises
    ------
    ParameterError
        A sample where no admissible split exists (the ZMP reference too near an edge for the
        margin), naming its time.
    """
    return split_with_sole_plan(pattern, params, foot, mu=mu, margin=margin)[0]


def split_with_sole_plan(pattern, params, foot, *, mu: float, margin: float = 0.01, admissible: bool = True):
    """The pattern's double-support split and the left sole's planned wrench (:class:`SolePlan`).

    Parameters
    ----------
    pattern : PatternTrajectory
        A walking pattern of ``params``' legs (its joints in ``params``' order).
    params : compliantctl.legs.linearize.LegsParams
        The legs (their soles ``support.right_sole`` / ``left_sole``, drives).
    foot : FootGeometry
        The soles [m].
    mu : float
        Friction coefficient [-].
    margin : float, optional
        How far inside its sole each centre of pressure must stay [m] (default 1 cm).
    admissible : bool, optional
        Re-split admissibly (default; as :func:`admissible_split`) or keep the pattern's own
        torques (its least-‖τ‖ split: λ_l is then the member of the family they are).

    Returns
    -------
    pattern : PatternTrajectory
        The pattern with the split's torques and motor angles [N m, rad] (the same object when
        ``admissible`` is False).
    plan : SolePlan
        λ_l and T at every sample.

    Raises
    ------
    ParameterError
        As :func:`admissible_split`.
    """
    names = tuple(params.joint_names)
    if tuple(pattern.joint_names) != names:
        raise ParameterError(f"admissible split: the pattern's joints {list(pattern.joint_names)} are not the plant's "
                             f"{list(names)} in order")
    eng = params.engine()
    right, left = params.support.right_sole, params.support.left_sole
    t = np.asarray(pattern.time, dtype=float)
    theta = np.asarray(pattern.joint_angles)
    theta_dot = np.asarray(pattern.joint_velocities)
    theta_ddot = np.gradient(theta_dot, t, axis=0)
    alpha = split_share(pattern, foot)
    rows = _constraint_rows(foot, mu, margin)
    torques = np.array(pattern.joint_torques, dtype=float)
    idx = eng.idx_v
    phase = np.asarray(pattern.phase).astype(str)
    left_wrench = np.zeros((len(t), 6))
    torque_map = np.zeros((len(t), len(names), 6))
    right_normal = {}
    for k in range(len(t)):
        q = welded_configuration(eng, theta[k], right)
        v, a = full_acceleration(eng, q, theta_dot[k], theta_ddot[k], right)
        rnea = eng.rnea(q, v, a)
        jr, jl = eng.frame_jacobian(q, right), eng.frame_jacobian(q, left)
        # λ_r = P λ_l + p0 from the base rows; τ = T λ_l + t0 from the joint rows
        jrb_t = jr[:, :6].T
        p_mat = -np.linalg.solve(jrb_t, jl[:, :6].T)
        p0 = np.linalg.solve(jrb_t, rnea[:6])
        t_mat = -(jr[:, idx].T @ p_mat + jl[:, idx].T)
        t0 = rnea[idx] - jr[:, idx].T @ p0
        torque_map[k] = t_mat
        right_normal[k] = (p_mat, p0)   # λ_r, affine in λ_l
        if phase[k] != "double" or not admissible:
            if phase[k] == "single_left":        # the right foot swings: the left sole carries it all
                left_wrench[k] = np.linalg.solve(p_mat, -p0)
            elif phase[k] == "double":           # the pattern's own member of the family
                left_wrench[k] = np.linalg.lstsq(t_mat, torques[k] - t0, rcond=None)[0]
            continue
        # the normal forces' sum is fixed by the motion (f_z total = f_zr + f_zl, both linear in λ_l)
        total = p_mat[2] + np.eye(6)[2], p0[2]
        share = (np.eye(6)[2] - alpha[k] * total[0], alpha[k] * total[1])   # f_zl − α (f_zr + f_zl) = 0
        cons = [{"type": "eq", "fun": lambda x, s=share: s[0] @ x - s[1], "jac": lambda x, s=share: s[0]},
                {"type": "ineq", "fun": lambda x: rows @ x, "jac": lambda x: rows},
                {"type": "ineq", "fun": lambda x, P=p_mat, c=p0: rows @ (P @ x + c), "jac": lambda x, P=p_mat: rows @ P}]
        h, g = t_mat.T @ t_mat, t_mat.T @ t0
        x0 = np.zeros(6)
        x0[2] = alpha[k] * total[1] / max(1.0 - alpha[k] * total[0][2], 1e-9)
        res = minimize(lambda x: 0.5 * x @ h @ x + g @ x, x0, jac=lambda x: h @ x + g, constraints=cons,
                       method="SLSQP", options={"maxiter": 200, "ftol": 1e-12})
        lam = res.x
        slack = min(np.min(rows @ lam), np.min(rows @ (p_mat @ lam + p0)))
        if not res.success or slack < -1e-6 * max(1.0, abs(total[1])) or abs(share[0] @ lam - share[1]) > 1e-6 * abs(total[1]):
            raise ParameterError(f"admissible split: no split at t = {t[k]:.4f} s keeps both soles' wrenches "
                                 f"{margin * 1e3:g} mm inside their soles with mu {mu:g} ({res.message}; worst "
                                 f"constraint {slack:.3g})")
        torques[k] = t_mat @ lam + t0
        left_wrench[k] = lam
    right_wrench = np.array([right_normal[k][0] @ left_wrench[k] + right_normal[k][1] for k in range(len(t))])
    normals = np.column_stack([right_wrench[:, 2], left_wrench[:, 2]])
    plan = SolePlan(time=t, left_wrench=left_wrench, torque_map=torque_map, normal_forces=normals,
                    right_wrench=right_wrench,
                    sole_offset=np.asarray(pattern.right_foot, float) - np.asarray(pattern.left_foot, float))
    if not admissible:
        return pattern, plan
    r = transmission_matrix(params.actuators, names)
    spring = np.linalg.solve(r.T, torques.T).T
    deflections = np.column_stack([act.deflection_at(spring[:, j]) for j, act in enumerate(params.actuators)])
    return replace(pattern, joint_torques=torques, motor_angles=theta @ r.T + deflections), plan
