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
"""

from .chain import ArmParams, SerialArm, serial_arm
from .hertz import HertzContact
from .worst import WorstConfiguration, worst_configuration
from .simulate import ImpactResponse, ImpactStart, simulate_impact
from .tuning import StiffnessTuning, peak_torque_curve, safe_set, tune_joint_stiffnesses, tune_stiffnesses
from .study import ImpactCase, ImpactStudy, StudyResult, run_study

__all__ = ["ArmParams", "SerialArm", "serial_arm", "HertzContact", "WorstConfiguration", "worst_configuration",
           "ImpactStart", "ImpactResponse", "simulate_impact", "StiffnessTuning", "tune_stiffnesses",
           "tune_joint_stiffnesses", "peak_torque_curve", "safe_set", "ImpactStudy", "ImpactCase", "StudyResult",
           "run_study"]
