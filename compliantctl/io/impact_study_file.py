"""Impact study files (``schema = "compliantctl-impact/1"``): the deliverable's chapter-4 study.

Layout (see ``designs/arm4-impact.toml``)::

    schema = "compliantctl-impact/1"
    name = "arm4-impact"
    plant = "../plants/arm4.toml"            # a serial_arm plant file, relative to this file
    joints = [1, 2, 3, 4]                    # the cases: worst configuration of each joint
    end_effector_speed = "1.5 m/s"
    joint_speed_limit = "10 rad/s"
    joint_accelerations = ["1 rad/s^2", ...] # one per joint
    force = "3000 N"                         # optional: constant impact force of the search

    [search]      starts = 64, seed = 0
    [contact]     stiffness = 1e6 (N/m^exponent, a number), damping = "250 N*s/m",
                  exponent = 1.5, penetration_depth = "0.1 mm"
    [simulation]  duration = "0.3 s"
    [tuning]      limit = "55 N*m" (default: the gearboxes' catalog peak torque), margin = 0.01,
                  k_min = "10 N*m/rad"

Every key is checked (unknown keys are errors, values dimension-checked); nothing is executed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CompliantCtlError, ParameterError, StudyError
from ..impact.chain import SerialArm
from ..impact.hertz import HertzContact
from ..impact.study import ImpactStudy
from .plant_file import read_plant
from .impact_schema import IMPACT_FILE, IMPACT_SCHEMA
from .tables import Table, read_toml

__all__ = ["IMPACT_SCHEMA", "read_impact_study"]


def read_impact_study(path: str | Path) -> ImpactStudy:
    """Read and validate an impact study file (the arm is built: Pinocchio is imported).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ImpactStudy

    Raises
    ------
    StudyError
        Naming the file, the key, the value and what was expected (a bad plant file keeps its
        own :class:`~compliantctl.errors.PlantFileError`).
    """

    path = Path(path)
    top = Table(read_toml(path, StudyError, "impact study file"), str(path), "", StudyError, schema=IMPACT_FILE)
    top.schema(IMPACT_SCHEMA)
    name = top.string("name", path.stem)
    top.raw("notes", None)
    plant_path = (path.parent / top.string("plant")).resolve()
    if not plant_path.is_file():
        raise top.fail("plant", f"{plant_path} is not a file (the path is relative to the study file)")
    arm = read_plant(plant_path).build()
    if not isinstance(arm, SerialArm):
        raise top.fail("plant", f"{plant_path} is not a serial arm; expected a plant file with builder = \"serial_arm\"")
    n = arm.n_joints
    joints = top.raw("joints", list(range(1, n + 1)))
    if (not isinstance(joints, list) or not joints
            or any(isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= n for j in joints)
            or len(set(joints)) != len(joints)):
        raise top.fail("joints", f"{joints!r}: expected distinct joint numbers in 1..{n}")
    speed = top.quantity("end_effector_speed", "m/s", positive=True)
    limit = top.quantity("joint_speed_limit", "rad/s", positive=True)
    acc = top.quantities("joint_accelerations", "rad/s^2", [0.0] * n)
    if len(acc) != n:
        raise top.fail("joint_accelerations", f"expected {n} values (one per joint) in rad/s^2, got {len(acc)}")
    force = top.quantity("force", "N", None, nonnegative=True) if "force" in top else None

    search = top.table("search", {})
    starts = search.integer("starts", 64, low=1, high=10_000)
    seed = search.integer("seed", 0, low=0)
    search.finish()
    ct = top.table("contact", {})
    try:
        contact = HertzContact(stiffness=ct.quantity("stiffness", "1", 1e6, positive=True),
                               damping=ct.quantity("damping", "N*s/m", 250.0, nonnegative=True),
                               exponent=ct.quantity("exponent", "1", 1.5, positive=True, high=3.0),
                               penetration_depth=ct.quantity("penetration_depth", "m", 1e-4, positive=True))
    except ParameterError as exc:
        raise StudyError(f"{path}: [contact] {exc}") from None
    ct.finish()
    sim = top.table("simulation", {})
    duration = sim.quantity("duration", "s", 0.3, positive=True, high=10.0)
    sim.finish()
    tune = top.table("tuning", {})
    limits = (np.full(n, tune.quantity("limit", "N*m", positive=True)) if "limit" in tune else arm.peak_torques())
    if not np.all(np.isfinite(limits)):
        raise tune.fail("limit", "the arm's drives have no catalog gearbox (no peak torque): give limit = \"55 N*m\"")
    margin = tune.quantity("margin", "1", 0.01, positive=True, high=0.4)
    k_min = tune.quantity("k_min", "N*m/rad", 10.0, positive=True)
    tune.finish()
    top.finish()
    try:
        return ImpactStudy(name=name, arm=arm, joints=tuple(joints), end_effector_speed=speed,
                           joint_speed_limit=limit, joint_accelerations=np.array(acc), force=force, contact=contact,
                           starts=starts, seed=seed, duration=duration, limits=limits, margin=margin, k_min=k_min,
                           source=str(path))
    except CompliantCtlError as exc:
        raise StudyError(f"{path}: {exc}") from None
