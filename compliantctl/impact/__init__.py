"""Impact safety and joint-stiffness sizing of a compliant arm or leg (seed section 8, chapter 4).

=====================  =========================================================
module                 role
=====================  =========================================================
``chain``              fixed-base serial chain (URDF, Pinocchio) with a drive per joint
``hertz``              the Hertz contact: force law and the peak force of a mass
``worst``              the worst impact configuration of a joint (4.1), multi-start SLSQP
``search_terms``       (4.1)'s terms with exact gradients, compiled (adam + CasADi + C)
``simulate``           the impact: arm, springs, motors, held motion torques, Hertz wall (RK4)
``compiled``           the impact's RK4 loop compiled (adam + CasADi + a C driver)
``tuning``             the stiffest joint springs keeping every peak torque under the limit
``study``              a study: every case's search, tuning and impact; the safe set
=====================  =========================================================

The names below are loaded from their module on first use (PEP 562), so that importing one
module of the room (a plant file reads ``impact.chain``) does not load the search, the tuning
and the compiled impact (SciPy's optimisers, CasADi).
"""

from __future__ import annotations

import importlib
from typing import Any

#: Each public name of the room -> the module of the room that defines it.
_EXPORTS = {
    "ArmParams": "chain", "SerialArm": "chain", "serial_arm": "chain",
    "HertzContact": "hertz",
    "WorstConfiguration": "worst", "worst_configuration": "worst",
    "ImpactResponse": "simulate", "ImpactStart": "simulate", "simulate_impact": "simulate",
    "StiffnessTuning": "tuning", "peak_torque_curve": "tuning", "safe_set": "tuning",
    "tune_joint_stiffnesses": "tuning", "tune_stiffnesses": "tuning",
    "ImpactCase": "study", "ImpactStudy": "study", "StudyResult": "study", "run_study": "study",
}

__all__ = ["ArmParams", "SerialArm", "serial_arm", "HertzContact", "WorstConfiguration", "worst_configuration",
           "ImpactStart", "ImpactResponse", "simulate_impact", "StiffnessTuning", "tune_stiffnesses",
           "tune_joint_stiffnesses", "peak_torque_curve", "safe_set", "ImpactStudy", "ImpactCase", "StudyResult",
           "run_study"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
