"""The same scene for MuJoCo: a rigid body with point contacts at its sole's vertices, on a plane.

Used to validate the contact laws against an independent engine (tests/test_contact_mujoco.py)
and as the baseline of benchmarks/bench_contact.py. The body is a free joint with the body's
mass and inertia at its centre of mass; each sole vertex carries a small sphere whose lowest
point is the vertex (plane–sphere contacts, one per vertex, as the contact laws' points). The
MJCF is text; MuJoCo (the optional ``mujoco`` extra) is imported only to run it.

MuJoCo's contacts are soft (Todorov 2014): a constraint's impedance ``solimp`` and reference
dynamics ``solref`` = (time constant, damping ratio) let it penetrate and, for friction, creep;
``noslip_iterations`` adds a post-solve that removes the tangential creep. See docs/contact.md
for the settings the validation uses and why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..validation import check_scalar
from .body import BodyState, Push, RigidBody, cross_rows, tilt_angle
from .sole import check_friction_coefficient

__all__ = ["MujocoSettings", "MujocoRun", "contact_scene_mjcf", "run_mujoco_scene", "SPHERE_RADIUS"]

#: Radius of the spheres at the sole's vertices [m]: small against the sole, so the pivot moves
#: by at most this when the body tilts.
SPHERE_RADIUS = 1e-4


@dataclass(frozen=True, kw_only=True)
class MujocoSettings:
    """MuJoCo options of the contact scene.

    Parameters
    ----------
    timestep : float
        [s].
    solref : tuple of float
        (time constant [s], damping ratio [-]) of the contact constraints (MuJoCo requires the
        time constant ≥ 2 timesteps to stay stable).
    solimp : tuple of float
        (d0, d_width, width [m], midpoint, power) impedance.
    noslip_iterations : int
        Iterations of the no-slip post-solve (0: off).
    impratio : float
        Frictional-to-normal impedance ratio (> 1 makes friction harder).
    cone : {"elliptic", "pyramidal"}
        Friction cone.
    integrator : str
        ``"Euler"`` (semi-implicit), ``"implicitfast"``, ``"RK4"``.
    """

    timestep: float = 1e-3
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.0001, 0.5, 2.0)
    noslip_iterations: int = 20
    impratio: float = 1.0
    cone: str = "elliptic"
    integrator: str = "Euler"

    def __post_init__(self) -> None:
        check_scalar("mujoco timestep", self.timestep, unit="s", positive=True)
        check_scalar("mujoco noslip_iterations", self.noslip_iterations, nonnegative=True)
        check_scalar("mujoco impratio", self.impratio, positive=True)
        if self.cone not in ("elliptic", "pyramidal"):
            raise ParameterError(f"mujoco cone: expected 'elliptic' or 'pyramidal', got {self.cone!r}")


def contact_scene_mjcf(body: RigidBody, mu: float, settings: MujocoSettings = MujocoSettings(), *,
                       gravity: float = 9.81) -> str:
    """MJCF of ``body`` (free, its COM at the origin of its frame) above a ground plane.

    Parameters
    ----------
    body : RigidBody
        The body: mass [kg], inertia [kg m^2], contact points [m].
    mu : float
        Sliding friction coefficient [-] (torsional and rolling friction off).
    settings : MujocoSettings, optional
        Step, soft-contact parameters and solver options.
    gravity : float, optional
        g [m/s^2].

    Returns
    -------
    str
        The MJCF document; the body is named ``body.name`` and its free joint ``"free"``.
    """
    mu = check_friction_coefficient(mu)
    i = [[float(x) for x in row] for row in body.inertia]
    spheres = "\n".join(
        f'      <geom type="sphere" size="{SPHERE_RADIUS!r}" pos="{float(p[0])!r} {float(p[1])!r} {float(p[2]) + SPHERE_RADIUS!r}" '
        f'mass="0" friction="{mu!r} 0 0" condim="3" solref="{float(settings.solref[0])!r} {float(settings.solref[1])!r}" '
        f'solimp="{" ".join(repr(float(x)) for x in settings.solimp)}"/>'
        for p in body.contact_points)
    return f"""<mujoco model="contact-{body.name}">
  <option timestep="{float(settings.timestep)!r}" gravity="0 0 {-float(gravity)!r}" integrator="{settings.integrator}"
          cone="{settings.cone}" solver="Newton" iterations="200" tolerance="1e-12"
          noslip_iterations="{int(settings.noslip_iterations)}" noslip_tolerance="1e-12"
          impratio="{float(settings.impratio)!r}"/>
  <worldbody>
    <geom name="ground" type="plane" size="10 10 0.1" friction="{mu!r} 0 0" condim="3"
          solref="{float(settings.solref[0])!r} {float(settings.solref[1])!r}"
          solimp="{" ".join(repr(float(x)) for x in settings.solimp)}"/>
    <body name="{body.name}" pos="0 0 0">
      <freejoint name="free"/>
      <inertial pos="0 0 0" mass="{float(body.mass)!r}"
                fullinertia="{i[0][0]!r} {i[1][1]!r} {i[2][2]!r} {i[0][1]!r} {i[0][2]!r} {i[1][2]!r}"/>
{spheres}
    </body>
  </worldbody>
</mujoco>
"""


@dataclass(frozen=True, eq=False)  # arrays inside: compare by identity, not elementwise
class MujocoRun:
    """A MuJoCo run of the contact scene (N + 1 samples, world axes).

    Attributes
    ----------
    time : ndarray, shape (N + 1,)
        [s].
    position : ndarray, shape (N + 1, 3)
        Centre of mass [m].
    rotation : ndarray, shape (N + 1, 3, 3)
        Body-to-world rotation [-].
    velocity, angular_velocity : ndarray, shape (N + 1, 3)
        [m/s], [rad/s] (MuJoCo's free joint keeps ω in body axes; rotated here).
    normal_force : ndarray, shape (N + 1,)
        Sum of the contacts' normal forces [N] (row 0: zero).
    """

    time: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    normal_force: np.ndarray

    @property
    def tilt(self) -> np.ndarray:
        """Angle of the body's z axis from the vertical [rad]."""
        return tilt_angle(self.rotation)


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix (Shepperd's method, the largest pivot)."""
    r = rotation
    t = np.trace(r)
    candidates = [t, r[0, 0], r[1, 1], r[2, 2]]
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def run_mujoco_scene(body: RigidBody, mu: float, initial: BodyState, *, duration: float,
                     settings: MujocoSettings = MujocoSettings(), pushes: tuple[Push, ...] = (),
                     gravity: float = 9.81) -> MujocoRun:
    """Run the scene of :func:`contact_scene_mjcf` in MuJoCo (needs the ``mujoco`` extra).

    Parameters
    ----------
    body : RigidBody
        The body.
    mu : float
        Friction coefficient [-].
    initial : BodyState
        The state at t = 0 (world axes).
    duration : float
        Simulated time [s]; round(duration / timestep) steps of ``mj_step``.
    settings : MujocoSettings, optional
        The scene's options.
    pushes : tuple of Push, optional
        External forces, applied through ``xfrc_applied`` (force at the centre of mass and the
        torque of its offset), sampled at the start of each step as the contact laws do.
    gravity : float, optional
        g [m/s^2].

    Returns
    -------
    MujocoRun
        The trajectory.
    """
    import mujoco  # the optional mujoco extra, only for the validation and the benchmark

    model = mujoco.MjModel.from_xml_string(contact_scene_mjcf(body, mu, settings, gravity=gravity))
    data = mujoco.MjData(model)
    rot0 = np.asarray(initial.rotation)
    data.qpos[:] = np.concatenate([initial.position, _quaternion(rot0)])
    data.qvel[:] = np.concatenate([initial.velocity, rot0.T @ np.asarray(initial.angular_velocity)])
    mujoco.mj_forward(model, data)
    n = max(1, int(round(duration / settings.timestep)))
    bid = model.body(body.name).id
    out = {k: np.empty((n + 1, 3)) for k in ("position", "velocity", "angular_velocity")}
    rotation = np.empty((n + 1, 3, 3))
    normal = np.zeros(n + 1)
    force6 = np.zeros(6)

    def record(k: int) -> None:
        rot = data.xmat[bid].reshape(3, 3)
        out["position"][k] = data.qpos[:3]
        rotation[k] = rot
        out["velocity"][k] = data.qvel[:3]
        out["angular_velocity"][k] = rot @ data.qvel[3:6]

    record(0)
    for k in range(n):
        t = k * settings.timestep
        applied = np.zeros(6)
        for p in pushes:
            f = p.at(t)
            if f is not None:
                applied[:3] += f
                applied[3:] += cross_rows(data.xmat[bid].reshape(3, 3) @ p.point, f)
        data.xfrc_applied[bid] = applied
        mujoco.mj_step(model, data)
        record(k + 1)
        for c in range(data.ncon):
            mujoco.mj_contactForce(model, data, c, force6)
            normal[k + 1] += force6[0]
    return MujocoRun(time=model.opt.timestep * np.arange(n + 1), position=out["position"], rotation=rotation,
                     velocity=out["velocity"], angular_velocity=out["angular_velocity"], normal_force=normal)
