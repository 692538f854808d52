"""Walking and quasi-dancing patterns by ZMP preview control (chapter 3 of the deliverable).

=====================  =========================================================
module                 role
=====================  =========================================================
``preview``            cart-table model, Katayama/Kajita preview gains, the cart's motion
``patterns``           what a pattern is made of (walking, dancing, feet, preview settings)
``reference``          ZMP references, footsteps, swing-foot paths, support polygons
``stage1``             the COM plan of the cart-table model (both axes)
``multibody``          the multibody ZMP of a motion (total ground wrench by RNEA)
``whole_body``         inverse kinematics along a plan, the drives' loads and motor angles
``compiled_ik``        the inverse kinematics' iteration compiled to C (adam, CasADi)
``two_stage``          the deliverable's two-stage generator, :class:`PatternTrajectory`
=====================  =========================================================

Pattern files are read by :func:`compliantctl.io.pattern_file.read_pattern`; trajectories are
written by :func:`compliantctl.io.pattern_output.write_trajectory`; ``compliantctl pattern``
runs the whole chain. Stage 2 needs Pinocchio (the legs extra).
"""

from __future__ import annotations

from .patterns import DancingSpec, FootGeometry, PatternSpec, PreviewSpec, WalkingSpec
from .preview import CartTableMotion, PreviewController, cart_table_matrices, preview_control, track_zmp
from .reference import Footstep, ZMPReference, zmp_reference
from .stage1 import CartTablePlan, plan_com

__all__ = ["preview_control", "PreviewController", "cart_table_matrices", "track_zmp", "CartTableMotion",
           "PatternSpec", "WalkingSpec", "DancingSpec", "FootGeometry", "PreviewSpec", "zmp_reference",
           "ZMPReference", "Footstep", "plan_com", "CartTablePlan"]
