"""Operating-point files: a legs' static equilibrium (:class:`~compliantctl.legs.operating_point.OperatingPoint`) as TOML.

Written by ``compliantctl legs PLANT --save-operating-point OP.toml``, read back strictly by
plant files with ``operating_point = "OP.toml"``, through tables bound to the schema
(:mod:`compliantctl.io.operating_point_schema`, ``docs/reference/operating-point-files.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import tomli_w

from ..errors import PlantFileError
from ..legs.operating_point import OperatingPoint
from ..legs.support import SUPPORT_MODES
from .atomic import write_bytes_atomic
from .operating_point_schema import OPERATING_POINT_FILE, OPERATING_POINT_SCHEMA
from .tables import Table, read_toml

__all__ = ["save_operating_point", "load_operating_point", "OPERATING_POINT_SCHEMA"]


def save_operating_point(op: OperatingPoint, path: str | Path) -> Path:
    """Write ``op`` as TOML, atomically (:func:`compliantctl.io.atomic.write_bytes_atomic`).

    Parameters
    ----------
    op : OperatingPoint
        The static equilibrium (angles [rad], torques [N m], forces [N], COM [m]).
    path : str or Path
        Target file; an existing file keeps its mode, a link is written through.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    doc = {
        "schema": OPERATING_POINT_SCHEMA,
        "support": op.support,
        "residual": float(op.residual),
        "units": {"angles": "rad", "torques": "N*m", "forces": "N", "com": "m"},
        "joint_angles": {j: float(v) for j, v in zip(op.joint_names, op.joint_angles)},
        "motor_angles": {j: float(v) for j, v in zip(op.joint_names, op.motor_angles)},
        "joint_torques": {j: float(v) for j, v in zip(op.joint_names, op.joint_torques)},
        "motor_torques": {j: float(v) for j, v in zip(op.joint_names, op.motor_torques)},
        "closing_wrench": [float(v) for v in op.closing_wrench],
        "com": [float(v) for v in op.com],
    }
    write_bytes_atomic(path, tomli_w.dumps(doc).encode("utf-8"))
    return path


def load_operating_point(path: str | Path) -> OperatingPoint:
    """Read an operating-point TOML file (strict: unknown keys are errors).

    The file is what :func:`save_operating_point` writes: ``schema`` (required), ``support``,
    ``residual`` [N m], the tables ``joint_angles`` and ``motor_angles`` [rad], ``joint_torques``
    and ``motor_torques`` [N m] by joint (the same joints in the same order),
    ``closing_wrench`` (6 values [N, N m]) and ``com`` (3 values [m]).

    Parameters
    ----------
    path : str or Path
        The operating-point file.

    Returns
    -------
    OperatingPoint
        The legs' operating point, SI.

    Raises
    ------
    PlantFileError
        Naming the file, the key, the value and what was expected.
    """
    path = Path(path)
    top = Table(read_toml(path, PlantFileError, "operating-point file"), str(path), "", PlantFileError,
                schema=OPERATING_POINT_FILE)
    top.schema(OPERATING_POINT_SCHEMA, required=True)
    support = top.string("support", choices=SUPPORT_MODES)
    residual = top.quantity("residual", "N*m", nonnegative=True)
    top.raw("units", None)
    tables = {}
    for key in ("joint_angles", "motor_angles", "joint_torques", "motor_torques"):
        t = top.table(key)
        unit = "rad" if key.endswith("angles") else "N*m"
        tables[key] = {k: t.quantity(k, unit) for k in list(t.keys())}
        t.finish()
    names = tuple(tables["joint_angles"])
    for key, values in tables.items():
        if tuple(values) != names:
            raise top.fail(key, f"joints {list(values)} differ from [joint_angles] {list(names)}")
    wrench = top.quantities("closing_wrench", "1")
    com = top.quantities("com", "m")
    if len(wrench) != 6 or len(com) != 3:
        raise top.fail("closing_wrench" if len(wrench) != 6 else "com", "expected 6 (wrench) and 3 (com) values")
    top.finish()
    return OperatingPoint(support=support, joint_names=names,
                          **{k: np.array(list(v.values())) for k, v in tables.items()},
                          closing_wrench=np.array(wrench), com=np.array(com), residual=residual)
