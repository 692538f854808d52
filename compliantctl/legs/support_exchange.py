"""Exchange of support in the welded-stance formulation (seed 2.49–2.51).

The legs' equations weld the stance sole to the ground; when the swing foot has landed (after
the touchdown impact, :mod:`compliantctl.legs.impact_map`) and takes over, the roles swap. With
the plant's joints ordered stance leg first (``[stance (5); swing (5)]``, the order of W in
2.51) the exchange moves the blocks of every part of the state (2.49):

.. math::

    \\begin{bmatrix} \\theta^a_{stance} \\\\ \\theta^a_{swing} \\end{bmatrix}
    = \\begin{bmatrix} \\theta^b_{swing} \\\\ \\theta^b_{stance} \\end{bmatrix},

and the same for θ', θm and θm' (a superscript b before, a after). Here that is the permutation
P, θ^a = P θ^b, that lists the joints of the new support stance leg first: the joint in slot i
after is the mirror (``r_`` ↔ ``l_``) of the joint in slot i before. The joint angles themselves
keep their values by joint: the rigid bodies are Pinocchio's tree from the pelvis, so a joint's
angle (right-hand rule about its URDF axis) does not depend on which foot is welded — unlike a
model rooted at the stance foot, which is why the deliverable's Robotran model needs the swap.

World frame: each support's model puts its stance sole at the origin with world axes
(:func:`~compliantctl.legs.support.welded_configuration`). After the exchange the world is the
new stance sole where it landed: ``world_from_new`` is its placement in the old world, so a body
at ``X_new`` is at ``world_from_new · X_new`` in the old one. The welded model takes the stance
sole as level: ``tilt`` is how far the landed sole's normal is from the vertical (0 for a sole
landing flat on level ground); gravity in the new model is off by that angle.

Signs (2.50)–(2.51): the robot's encoders belong to physical joints and do not change at an
exchange, so the result carries the sign convention by joint (``signs``: every joint keeps its
w_j and its motor polarity p_j). :attr:`LegsParams.signs` of the new support applies 2.51 afresh
(the *new* swing leg reversed), which flips the robot sign of every leg joint; the carried
convention is the one that keeps the robot's encoder signs across the exchange.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError
from .impact_map import ImpactResult, SoleContact, touchdown_state
from .signs import SignConvention
from .support import Support, stance_basis, welded_configuration

__all__ = ["SupportExchange", "mirrored_joint", "exchange_permutation", "exchange_support", "touchdown_and_exchange"]

_MIRROR_SUPPORT = {"single_right": "single_left", "single_left": "single_right"}


def mirrored_joint(name: str) -> str:
    """The joint's mirror on the other leg (``r_`` ↔ ``l_``); other joints are their own.

    Parameters
    ----------
    name : str
        A joint name.

    Returns
    -------
    str
        ``l_knee`` for ``r_knee`` and the reverse; a joint without either prefix (a waist
        joint) unchanged.
    """
    if name.startswith("r_"):
        return "l_" + name[2:]
    if name.startswith("l_"):
        return "r_" + name[2:]
    return name


def exchange_permutation(joint_names: tuple[str, ...]) -> tuple[tuple[str, ...], np.ndarray]:
    """The joint order after an exchange and P (n × n) with θ^a = P θ^b (2.49).

    Parameters
    ----------
    joint_names : tuple of str
        The joints before, stance leg first.

    Returns
    -------
    names_after : tuple of str
        Slot i holds the mirror of ``joint_names[i]`` (the new stance leg first).
    permutation : ndarray, shape (n, n)
        P [-]: one 1 per row, P[i, j] = 1 where ``joint_names[j] == names_after[i]``.

    Raises
    ------
    ParameterError
        A joint's mirror is not among the joints (the legs are not left–right paired).
    """
    names = tuple(joint_names)
    after = tuple(mirrored_joint(j) for j in names)
    missing = [j for j in after if j not in names]
    if missing:
        raise ParameterError(f"exchange of support: joint(s) {missing} (the mirrors of the plant's joints) are not "
                             f"among the joints {list(names)}; the legs must be r_/l_ pairs")
    perm = np.zeros((len(names), len(names)))
    perm[np.arange(len(names)), [names.index(j) for j in after]] = 1.0
    return after, perm


@dataclass(frozen=True, kw_only=True)
class SupportExchange:
    """The legs after an exchange of support.

    Attributes
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The plant in the new support (the landed sole welded), joints stance leg first; its
        actuators follow their joints; no saved operating point.
    state : ndarray, shape (4n,)
        x^a = [θ, θm, θ', θm'] in the new joint order [rad, rad/s] (2.49).
    permutation : ndarray, shape (n, n)
        P: θ^a = P θ^b (each of the four parts of the state).
    world_from_new : tuple of (ndarray, ndarray)
        (R (3, 3), p (3,) [m]): the new stance sole (the new model's world) in the old world.
    tilt : float
        Angle between the new stance sole's normal and the vertical [rad].
    new_stance_speed : float
        Largest speed of the new stance sole before the exchange [m/s or rad/s] (checked small).
    signs : SignConvention
        The robot's encoder signs carried by joint (see the module docstring), in the new order.
    """

    params: object
    state: np.ndarray
    permutation: np.ndarray
    world_from_new: tuple[np.ndarray, np.ndarray]
    tilt: float
    new_stance_speed: float
    signs: SignConvention

    def to_old_world(self, rotation: np.ndarray, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A placement in the new model's world expressed in the old one.

        Parameters
        ----------
        rotation : ndarray, shape (3, 3)
            Orientation in the new world [-].
        position : ndarray, shape (3,)
            Position in the new world [m].

        Returns
        -------
        tuple of (ndarray, ndarray)
            (R_w R, R_w p + p_w) with (R_w, p_w) = :attr:`world_from_new`.
        """
        rw, pw = self.world_from_new
        return rw @ rotation, rw @ position + pw


def exchange_support(params, state: np.ndarray, *, speed_tol: float = 1e-8,
                     floating_velocity: np.ndarray | None = None) -> SupportExchange:
    """Swap stance and swing legs of a single-support plant at a state (seed 2.49).

    The new stance sole (the old swing sole) must be at rest — apply the touchdown impact
    first (:func:`~compliantctl.legs.impact_map.touchdown_state`, or
    :func:`touchdown_and_exchange` for both).

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The plant in ``single_right`` or ``single_left``, joints stance leg first.
    state : ndarray, shape (4n,)
        x^b = [θ, θm, θ', θm'] [rad, rad/s] in the plant's joint order.
    speed_tol : float, optional
        Largest speed of the new stance sole accepted, relative to max(1, max |θ'|) [-].
    floating_velocity : ndarray, shape (nv,), optional
        The floating-base velocity v [m/s, rad/s] the joint rates belong to, when the old stance
        sole did not hold through the impact (``ImpactResult.velocity_after`` of a touchdown
        with ``stance_holds=False``: the old welded formulation cannot represent it); its joint
        rates must be the state's. Default: v = N₁ θ' of the old welded formulation.

    Returns
    -------
    SupportExchange

    Raises
    ------
    ParameterError
        The plant is in double support, the state has the wrong size, the joints are not
        r_/l_ pairs, or the new stance sole moves (the impact was not applied).
    """
    sup = params.support
    if sup.mode not in _MIRROR_SUPPORT:
        raise ParameterError(f"exchange of support: the plant {params.name!r} is in {sup.mode!r}; expected single "
                             "support (single_right or single_left)")
    n = len(params.joint_names)
    x = np.asarray(state, dtype=float)
    if x.shape != (4 * n,):
        raise ParameterError(f"exchange of support: expected the state [theta, theta_m, theta_dot, theta_m_dot] of "
                             f"shape ({4 * n},), got shape {x.shape}")
    eng = params.engine()
    q = welded_configuration(eng, x[:n], sup.stance_frame)
    if floating_velocity is None:
        v = stance_basis(eng, q, sup.stance_frame) @ x[2 * n:3 * n]
    else:
        v = np.asarray(floating_velocity, dtype=float)
        if v.shape != (eng.nv,) or not np.allclose(v[eng.idx_v], x[2 * n:3 * n], rtol=0, atol=1e-12):
            raise ParameterError(f"exchange of support: floating_velocity must have shape ({eng.nv},) and the "
                                 "state's joint rates (ImpactResult.velocity_after of the same touchdown)")
    twist = eng.frame_jacobian(q, sup.swing_frame) @ v
    speed = float(np.abs(twist).max())
    if speed > speed_tol * max(1.0, float(np.abs(x[2 * n:3 * n]).max())):
        raise ParameterError(f"exchange of support: the new stance sole {sup.swing_frame!r} moves (twist up to "
                             f"{speed:.3g} m/s or rad/s); apply the touchdown impact first "
                             "(impact_map.touchdown_state)")
    names_after, perm = exchange_permutation(tuple(params.joint_names))
    by_name = {a.joint: a for a in params.actuators}
    new_support = Support(mode=_MIRROR_SUPPORT[sup.mode], right_sole=sup.right_sole, left_sole=sup.left_sole)
    new_params = replace(params, joint_names=names_after, actuators=tuple(by_name[j] for j in names_after),
                         support=new_support, independent=None, saved_operating_point=None)
    rot, pos = eng.frame_placement(q, sup.swing_frame)
    old_signs = params.signs
    signs = SignConvention(joint_names=names_after, joint_signs=tuple(perm @ np.array(old_signs.joint_signs)),
                           motor_polarities=tuple(perm @ np.array(old_signs.motor_polarities)))
    big = np.kron(np.eye(4), perm)
    return SupportExchange(params=new_params, state=big @ x, permutation=perm, world_from_new=(rot, pos),
                           tilt=float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0))), new_stance_speed=speed,
                           signs=signs)


def touchdown_and_exchange(params, state: np.ndarray, *, landing: SoleContact | None = None,
                           stance_holds: bool = True) -> tuple[SupportExchange, ImpactResult]:
    """The touchdown impact, then the exchange of support: the landed foot becomes the stance.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The plant in single support, joints stance leg first.
    state : ndarray, shape (4n,)
        x⁻ = [θ, θm, θ', θm'] just before the touchdown [rad, rad/s].
    landing : SoleContact, optional
        The landing contact (default the swing sole flat).
    stance_holds : bool, optional
        Keep the old stance sole on the ground through the impact (default) or release it
        (:func:`~compliantctl.legs.impact_map.touchdown`).

    Returns
    -------
    exchange : SupportExchange
        The plant and the state after both (motor states kept through compliant drives).
    impact : ImpactResult
        The impact.
    """
    after, impact = touchdown_state(params, state, landing=landing, stance_holds=stance_holds)
    return exchange_support(params, after, floating_velocity=impact.velocity_after), impact
