"""Contact that can be lost: soles, the admissibility of a contact wrench, contact laws, transitions.

A sole holds only while its contact wrench is admissible (normal force ≥ 0, centre of pressure
inside the sole, tangential force inside the friction cone, yaw moment within what friction over
the sole holds); otherwise the foot lifts, rotates about an edge, slides or spins. This room holds
the sole geometry (:class:`SolePolygon`), the test of a wrench (:func:`admissibility`, with the
sole's contact wrench cone :func:`contact_wrench_cone`), a rigid body on flat ground stepped by a contact law — rigid
with complementarity by time stepping (:class:`RigidContact`, the toolbox's choice) or
compliant (:class:`CompliantContact`, measured against it) — and the reports of its transitions
and falls (:class:`ContactEvent`, :class:`FallReport`), also for a welded run's contact wrench
(:func:`welded_contact_events`), and how far a welded sole's spins would turn it
(:func:`yaw_slip`, the play operator through the chain's twist stiffness). See docs/contact.md.
"""

from .body import BodyState, Push, RigidBody, rotation_about, tilt_angle
from .compliant import CompliantContact
from .events import ContactEvent, FallCriterion, FallReport, SupportMode, support_mode
from .rigid_stepping import RigidContact, StepResult
from .simulate import ContactRun, holding_wrench, simulate_contact
from .sole import SolePolygon, check_friction_coefficient
from .welded import welded_contact_events
from .wrench import Admissibility, ContactWrench, Violation, admissibility
from .wrench_cone import ContactWrenchCone, contact_wrench_cone
from .spin_slip import YawSlip, spin_slip_of_wrenches, yaw_slip
from .slide_tilt import EdgeTilt, SoleSlide, edge_tilt, slide_of_wrenches, sole_levers, sole_slide, tilt_of_wrenches

__all__ = ["SolePolygon", "check_friction_coefficient", "ContactWrench", "Violation", "Admissibility", "admissibility",
           "ContactWrenchCone", "contact_wrench_cone", "YawSlip", "yaw_slip", "spin_slip_of_wrenches",
           "SoleSlide", "sole_slide", "slide_of_wrenches", "EdgeTilt", "edge_tilt", "tilt_of_wrenches", "sole_levers",
           "RigidBody", "BodyState", "Push", "rotation_about", "tilt_angle", "RigidContact", "CompliantContact",
           "StepResult", "ContactRun", "simulate_contact", "holding_wrench", "ContactEvent", "FallCriterion",
           "FallReport", "SupportMode", "support_mode", "welded_contact_events"]
