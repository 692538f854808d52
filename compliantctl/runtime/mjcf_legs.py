"""MuJoCo (MJCF) model of the legs in single support: the URDF's bodies on the welded stance foot.

The toolbox's single-support model welds the stance sole to the ground (its frame is the
world frame; :mod:`compliantctl.legs.support`). The MJCF does the same exactly, with no
constraint: the kinematic tree is re-rooted at the stance foot, which becomes a body fixed in
the world, and every other body hangs from it. A URDF joint between parent P and child C
whose path to the stance foot runs through C is written reversed: its hinge sits in P's body
with the axis negated, so that ``qpos`` is still the URDF joint angle. Every body is placed
as Pinocchio places it at the operating point (:func:`~compliantctl.legs.support.welded_configuration`),
each hinge's ``ref`` is the operating point's joint angle (``qpos`` = the absolute joint
angle [rad]), its ``range`` the URDF limits.

- Bodies: each Pinocchio joint's body (URDF links merged across fixed joints) with its mass,
  centre of mass and inertia about it (``fullinertia``, body axes); a massless link between
  crossed axes carries 10⁻¹² kg and 10⁻¹² kg m² (MuJoCo needs mass on a moving body: a
  10⁻¹⁰ relative change).
- Rotors: each drive's motor a hinge on its own body in the world (``<joint>_rotor``), its
  reflected inertia J_m as ``armature``, ``ref`` the operating point's motor angle, as the
  toolbox's model (block-diagonal inertia: the rotor's spin only).
- Compliance: each drive's spring a fixed tendon over its joint and rotor with the tangent
  stiffness and damping at the operating point, its ``springlength`` set so the tendon holds
  the operating torque at the operating point.
- Damping: the joint bearings as hinge ``damping``, the motors' viscous friction and a voltage
  drive's back-EMF as rotor ``damping``; optionally each drive's Coulomb friction (motor
  static friction and gearbox starting torque, :func:`~compliantctl.verify.engine.nonlinear_plant.friction_torque`)
  as the rotor's ``frictionloss`` (``friction=True``: no longer the linear model).
- Actuators: one motor per command on a tendon with G's column (N K_t / R_m per volt, sign =
  the recorded polarity), ``ctrl`` the **absolute** command (u₀ + Δu; u₀ holds the posture
  against gravity, which is on).
- Contact: a box under each sole (the pattern files' sole, :class:`~compliantctl.walking.patterns.FootGeometry`)
  and a ground plane at the stance sole; no other geom collides. The swing sole starts above
  the ground; the stance foot is fixed, so its sole geom never makes a contact.

Double support (a closed chain) is refused: MuJoCo would close it with a soft equality
constraint, not the toolbox's exact closure. The timestep is chosen as for the single drives
(:func:`~compliantctl.runtime.mjcf.choose_timestep`).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..legs.model import LegsModel
from ..legs.support import stance_basis, welded_configuration
from ..verify.engine.nonlinear_plant import friction_torque
from ..walking.patterns import FootGeometry
from .mjcf import BODY_INERTIA, MjcfModel, choose_timestep, fixed_tendons, mjcf_number, spring_sum

__all__ = ["legs_mujoco_model", "ROTOR_SUFFIX"]

#: MuJoCo joint of a drive's rotor: ``<joint><ROTOR_SUFFIX>``.
ROTOR_SUFFIX = "_rotor"

_n = mjcf_number


def _vec(values) -> str:
    return " ".join(_n(v) for v in np.asarray(values, dtype=float).ravel())


def _frame(rotation: np.ndarray, position: np.ndarray) -> str:
    """``pos`` and ``xyaxes`` attributes of a body placed at (R, p) in its parent's frame."""
    return f'pos="{_vec(position)}" xyaxes="{_vec(rotation[:, 0])} {_vec(rotation[:, 1])}"'


def _checked_split(model: LegsModel, label: str):
    """J's joint-block remainder (armature), the grounded damping, the spring forces' check."""
    so = model.second_order()
    j, b, k = (np.asarray(getattr(so, a), dtype=float) for a in ("J", "B", "K"))
    n = j.shape[0]
    nj = len(model.joint_coordinates)
    scale_b = max(1.0, float(np.max(np.abs(b))))
    grounded = b - spring_sum(model.springs, n, "damping")
    if np.max(np.abs(grounded - np.diag(np.diag(grounded)))) > 1e-12 * scale_b or np.any(np.diag(grounded) < -1e-12):
        raise ParameterError(f"MuJoCo export of {label!r}: the damping is not grounded dampers plus the springs' own; "
                             "MuJoCo's joint and tendon damping cannot express it")
    rest = k - spring_sum(model.springs, n, "stiffness")
    scale_k = max(1.0, float(np.max(np.abs(k))))
    if np.max(np.abs(rest[nj:, :]), initial=0.0) > 1e-9 * scale_k or np.max(np.abs(rest[:, nj:]), initial=0.0) > 1e-9 * scale_k:
        raise ParameterError(f"MuJoCo export of {label!r}: stiffness on the motor coordinates beyond the springs' "
                             "(a coupling fixed tendons cannot express)")
    if np.max(np.abs(j[:nj, nj:]), initial=0.0) > 0 or np.max(np.abs(j[nj:, nj:] - np.diag(np.diag(j[nj:, nj:])))) > 0:
        raise ParameterError(f"MuJoCo export of {label!r}: the rotors' inertia is coupled to the links' or to each "
                             "other; each rotor is its own joint in MuJoCo")
    return j, grounded


def legs_mujoco_model(model: LegsModel, *, timestep: float = 1e-3, bound: float = 1e-3, name: str | None = None,
                      friction: bool = False, foot: FootGeometry | None = None) -> MjcfModel:
    """The MJCF model of the single-support legs (see the module).

    Parameters
    ----------
    model : LegsModel
        Single support (``single_right`` or ``single_left``), electrical ``voltage`` or
        ``torque``, at its operating point.
    timestep : float, optional
        Largest step wanted [s]; halved until stable with the stiffest mode's frequency error
        under ``bound`` (:func:`~compliantctl.runtime.mjcf.choose_timestep`).
    bound : float, optional
        Bound on that relative frequency error [-] (default 10⁻³).
    name : str, optional
        Model name (default the plant's).
    friction : bool, optional
        Write each drive's joint-side Coulomb friction [N m] as its rotor's ``frictionloss``
        (default False: the linear model the controller was designed on).
    foot : FootGeometry, optional
        The sole boxes' length, width and centre offset [m] (default ``FootGeometry()``:
        0.14 m × 0.07 m, centre 0.02 m ahead of the sole frame).

    Returns
    -------
    MjcfModel
        ``joints`` the MuJoCo joint of each model coordinate (URDF joint names, then
        ``<joint>_rotor``), ``coordinates`` the model's, ``reference_positions`` the operating
        point's ``qpos``, ``absolute_commands`` True.

    Raises
    ------
    ParameterError
        Double support, winding inductance, a model MuJoCo cannot express (damping or stiffness
        not of the drives' form), or no timestep meeting ``bound``.
    """
    label = name or model.name
    if not isinstance(model, LegsModel):
        raise ParameterError(f"MuJoCo export of {label!r}: not a legs model; use compliantctl.runtime.mjcf.mujoco_model")
    if model.support.mode not in ("single_right", "single_left") or model.dependent_joints:
        raise ParameterError(f"MuJoCo export of {label!r}: support {model.support.mode!r}; only single support is "
                             "exported (the stance foot fixed in the world, exactly as the toolbox welds it). A closed "
                             "chain through the second foot would be a soft equality constraint in MuJoCo, not the "
                             "toolbox's closure: export a single-support plant")
    if model.electrical not in ("voltage", "torque"):
        raise ParameterError(f"MuJoCo export of {label!r}: electrical model {model.electrical!r} has winding currents "
                             "as states, which MuJoCo cannot hold; use electrical = \"voltage\" or \"torque\"")
    foot = foot or FootGeometry()
    j, grounded = _checked_split(model, label)
    h, err, stiffest = choose_timestep(model, timestep, bound, label=label)

    engine = model.params.engine()
    pin = engine.pin
    pm = engine.model
    op = model.operating_point
    joints = tuple(model.independent_joints)
    theta0 = np.asarray(op.joint_angles, dtype=float)
    q = welded_configuration(engine, theta0, model.stance_frame)
    data = pm.createData()
    pin.forwardKinematics(pm, data, q)
    pin.updateFramePlacements(pm, data)
    pin.computeJointJacobians(pm, data, q)
    placement = [(np.array(data.oMi[i].rotation), np.array(data.oMi[i].translation)) for i in range(pm.njoints)]

    # the links' inertia the toolbox has beyond the URDF bodies' (e.g. a cable drive's pulley on the joint)
    n1 = stance_basis(engine, q, model.stance_frame)
    m1 = n1.T @ engine.mass_matrix(q) @ n1
    order = [list(engine.joint_names).index(jn) for jn in joints]
    nj = len(joints)
    extra = j[:nj, :nj] - m1[np.ix_(order, order)]
    if np.max(np.abs(extra - np.diag(np.diag(extra)))) > 1e-9 * float(np.max(np.abs(m1))) \
            or np.any(np.diag(extra) < -1e-9 * float(np.max(np.abs(m1)))):
        raise ParameterError(f"MuJoCo export of {label!r}: the model's link inertia is not the URDF bodies' plus a "
                             f"joint armature (largest off-diagonal difference {np.max(np.abs(extra)):.3g} kg m²)")
    armature = {jn: max(float(extra[i, i]), 0.0) for i, jn in enumerate(joints)}

    # the tree re-rooted at the stance foot's body
    stance = pm.frames[engine.frame_id(model.stance_frame)].parentJoint
    neighbours: dict[int, list[tuple[int, int, float]]] = {i: [] for i in range(pm.njoints)}
    for i in range(2, pm.njoints):  # 0 the universe, 1 the free flyer (the pelvis' body)
        parent = pm.parents[i]
        neighbours[parent].append((i, i, 1.0))   # child body i across joint i, forward
        neighbours[i].append((parent, i, -1.0))  # parent body across joint i, reversed
    lower = dict(zip(engine.joint_names, engine.lower_limits))
    upper = dict(zip(engine.joint_names, engine.upper_limits))
    angle0 = dict(zip(engine.joint_names, theta0[[list(op.joint_names).index(n) for n in engine.joint_names]]))
    soles = {model.support.right_sole, model.support.left_sole}
    sole_bodies = {pm.frames[engine.frame_id(s)].parentJoint: s for s in soles}

    link = {}
    for f in pm.frames:  # each body's first link (the child link of its joint; fixed links merged into it)
        if f.type == pin.FrameType.BODY and f.parentJoint not in link:
            link[f.parentJoint] = f.name

    def inertial(i: int) -> str:
        inertia = pm.inertias[i]
        if inertia.mass <= 0:
            return f'<inertial pos="0 0 0" mass="{BODY_INERTIA:g}" diaginertia="{BODY_INERTIA:g} {BODY_INERTIA:g} {BODY_INERTIA:g}"/>'
        c = np.asarray(inertia.inertia)
        return (f'<inertial pos="{_vec(inertia.lever)}" mass="{_n(inertia.mass)}" '
                f'fullinertia="{_vec([c[0, 0], c[1, 1], c[2, 2], c[0, 1], c[0, 2], c[1, 2]])}"/>')

    def sole_geom(i: int, indent: str) -> list[str]:
        if i not in sole_bodies:
            return []
        fid = engine.frame_id(sole_bodies[i])
        local = pm.frames[fid].placement  # the sole in its body's frame
        centre = np.asarray(local.translation) + np.asarray(local.rotation) @ np.array([foot.center_offset, 0, 0])
        size = f"{_n(foot.length / 2)} {_n(foot.width / 2)} 0.005"
        centre = centre + np.asarray(local.rotation) @ np.array([0, 0, 0.005])  # the box's underside on the sole
        return [f'{indent}<geom name="{sole_bodies[i]}" type="box" size="{size}" {_frame(np.asarray(local.rotation), centre)} '
                'contype="1" conaffinity="1" group="1"/>']

    def body(i: int, via: int, sign: float, parent_body: int, depth: int) -> list[str]:
        rot_p, pos_p = placement[parent_body]
        rot, pos = placement[i]
        ind = "  " * depth
        jname = pm.names[via]
        anchor = placement[via][1]
        axis_world = sign * np.asarray(data.J[3:, pm.joints[via].idx_v])
        lines = [f'{ind}<body name="{link[i]}" {_frame(rot_p.T @ rot, rot_p.T @ (pos - pos_p))}>',
                 f"{ind}  {inertial(i)}",
                 f'{ind}  <joint name="{jname}" type="hinge" pos="{_vec(rot.T @ (anchor - pos))}" '
                 f'axis="{_vec(rot.T @ axis_world)}" ref="{_n(angle0[jname])}" limited="true" '
                 f'range="{_n(lower[jname])} {_n(upper[jname])}" armature="{_n(armature.get(jname, 0.0))}" '
                 f'damping="{_n(grounded[joints.index(jname), joints.index(jname)])}"/>']
        lines += sole_geom(i, ind + "  ")
        for nxt, joint, s in neighbours[i]:
            if joint != via and nxt != 0:
                lines += body(nxt, joint, s, i, depth + 1)
        return lines + [f"{ind}</body>"]

    rot_s, pos_s = placement[stance]
    world = ['    <geom name="ground" type="plane" size="0 0 1" pos="0 0 0" contype="1" conaffinity="1"/>',
             f'    <body name="{link[stance]}" {_frame(rot_s, pos_s)}>',
             f"      {inertial(stance)}"]
    world += sole_geom(stance, "      ")
    for nxt, joint, s in neighbours[stance]:
        if nxt != 0:
            world += body(nxt, joint, s, stance, 3)
    world.append("    </body>")

    coords = tuple(model.coordinates)
    drives = list(model.drives)
    motor_joints = [f"{jn}{ROTOR_SUFFIX}" for jn in joints]
    motor0 = np.asarray(op.motor_angles, dtype=float)[[list(op.joint_names).index(n) for n in joints]]
    for m, jn in enumerate(joints):
        ci = nj + m
        fc = friction_torque(drives[m]) if friction else 0.0
        world += [f'    <body name="{jn}{ROTOR_SUFFIX}">',
                  f'      <inertial pos="0 0 0" mass="{BODY_INERTIA:g}" diaginertia="{BODY_INERTIA:g} {BODY_INERTIA:g} {BODY_INERTIA:g}"/>',
                  f'      <joint name="{motor_joints[m]}" type="hinge" axis="0 0 1" ref="{_n(motor0[m])}" '
                  f'armature="{_n(j[ci, ci])}" damping="{_n(max(grounded[ci, ci], 0.0))}" frictionloss="{_n(fc)}"/>',
                  "    </body>"]
    mj_joints = tuple(joints) + tuple(motor_joints)
    qpos0 = np.concatenate([theta0[[list(op.joint_names).index(n) for n in joints]], motor0])

    # rest lengths: the tendons hold the operating torques the holding commands balance on the rotors
    g = np.asarray(model.second_order().G, dtype=float)
    commands = tuple(model.command_names)
    u0 = np.array([model.operating_commands[c] for c in commands])
    cm = np.array([s.coefficients for s in model.springs], dtype=float).T  # (n, n_springs)
    force, *_ = np.linalg.lstsq(cm[nj:], -(g @ u0)[nj:], rcond=None)  # Σ c_s f_s + G u0 = 0 on the rotors
    if np.max(np.abs(cm[nj:] @ force + (g @ u0)[nj:])) > 1e-9 * max(1.0, float(np.max(np.abs(g @ u0)))):
        raise ParameterError(f"MuJoCo export of {label!r}: the springs cannot hold the holding commands on the rotors")
    lengths = [float(c @ qpos0) + f / s.stiffness for c, f, s in zip(cm.T, force, model.springs)]

    lines = [f'<mujoco model="{label}">',
             f"  <!-- compliantctl MuJoCo export of legs plant {label!r} ({model.electrical} drives), single support:",
             f"       the stance foot ({model.stance_frame}) fixed in the world, the URDF's bodies hanging from it, each",
             "       rotor its own joint, each drive's compliance a fixed tendon at its tangent stiffness and damping;",
             "       gravity on, ctrl = the absolute commands (the holding commands hold the posture)."
             + (" Coulomb friction as the rotors' frictionloss." if friction else " No friction (the linear model)."),
             f"       implicitfast at {h:g} s: the stiffest mode ({stiffest:.6g} rad/s) oscillates {err:.2e}",
             f"       relative off its frequency (bound {bound:g}; stiffness is integrated explicitly). -->",
             '  <compiler angle="radian" inertiafromgeom="false"/>',
             f'  <option timestep="{_n(h)}" integrator="implicitfast" gravity="0 0 {_n(-float(np.linalg.norm(pm.gravity.linear)))}"/>',
             "  <worldbody>"] + world + ["  </worldbody>"]
    lines += fixed_tendons(model.springs, mj_joints, g, commands, springlengths=lengths)
    lines += ["  <actuator>"] + [f'    <motor name="{c}" tendon="drive_{c}" gear="1"/>' for c in commands]
    lines += ["  </actuator>", "</mujoco>", ""]
    return MjcfModel(xml="\n".join(lines), timestep=h, integrator="implicitfast", frequency_error=err,
                     stiffest_frequency=stiffest, joints=mj_joints, tendons=tuple(s.name for s in model.springs),
                     actuators=commands, coordinates=coords, reference_positions=tuple(map(float, qpos0)),
                     absolute_commands=True, command_trim=tuple(map(float, u0)))
