"""The schema of operating-point files (``compliantctl-operating-point/1``), as data.

:func:`compliantctl.io.operating_point_file.load_operating_point` reads through tables bound to
these sections (:mod:`compliantctl.io.schema`); ``docs/reference/operating-point-files.md`` is
generated from them.
"""

from __future__ import annotations

from ..legs.support import SUPPORT_MODES
from .schema import REQUIRED, Key, Section

__all__ = ["OPERATING_POINT_SCHEMA", "OPERATING_POINT_FILE"]

OPERATING_POINT_SCHEMA = "compliantctl-operating-point/1"


def _by_joint(name: str, unit: str, what: str) -> Key:
    joints = Section(name=f"[{name}]", doc=f"{what}, one key per joint (the joints of the plant, in its order).",
                     open_key=Key(name="<joint>", value="quantity", unit=unit, doc="This joint's value."))
    return Key(name=name, value="table", section=joints, doc=joints.doc)


#: The top level of an operating-point file.
OPERATING_POINT_FILE = Section(
    name="top level",
    doc="A legs' static equilibrium, written by `compliantctl legs PLANT --save-operating-point OP.toml` and read "
        "back by a legs plant file's `operating_point = \"OP.toml\"`. The four tables by joint list the same joints "
        "in the same order.",
    keys=(
        Key(name="schema", value="string", default=REQUIRED, doc="The format and its version (required)."),
        Key(name="support", value="string", choices=SUPPORT_MODES, doc="The support the equilibrium holds in."),
        Key(name="residual", value="quantity", unit="N*m", constraint=">= 0",
            doc="The equilibrium's residual torque (how far from static it is)."),
        Key(name="units", value="any", default=None, default_doc="none", value_doc="table of strings",
            doc="The units of the numbers, for a human reader (the file is SI; the reader ignores this table)."),
        _by_joint("joint_angles", "rad", "The joint angles θ"),
        _by_joint("motor_angles", "rad", "The motor angles θm, reflected to the gearbox output"),
        _by_joint("joint_torques", "N*m", "The torques τ transmitted to the joints"),
        _by_joint("motor_torques", "N*m", "The torques T_m = τ_s holding the motors (gearbox output side)"),
        Key(name="closing_wrench", value="quantities", unit="1", constraint="6 values",
            doc="λ_2, the closing foot's ground wrench in its own axes, [N, N, N, N*m, N*m, N*m] as numbers "
                "(zeros in single support)."),
        Key(name="com", value="quantities", unit="m", constraint="3 values",
            doc="The centre of mass in the stance-sole frame (x, y, z)."),
    ))
