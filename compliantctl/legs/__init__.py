"""Multibody legs of a compliant humanoid with compliant actuators (seed section 6).

A URDF (rigid bodies) plus one drive per joint (stiff harmonic-drive joint or series-elastic
cable drive) becomes a named linear :class:`~compliantctl.legs.model.LegsModel` (a
:class:`~compliantctl.plants.model.CompliantModel` with the operating point, independent joints
and holding commands as typed fields) about an explicit operating point, in single support
(stance foot welded to the ground) or double support (closed chain through the second foot).

=====================  =========================================================
module                 role
=====================  =========================================================
``engine``             the one interface over the rigid-body library (Pinocchio)
``fast_dynamics``      the same dynamics as CasADi expressions (adam), compiled to C;
                       ``legs_step_function`` falls back to Pinocchio
``link_masses``        the URDF links' masses as parameters; the URDF with changed masses
``actuators``          joint drives: transmission (ratio or R_waist row), stiffness, damping
``support``            support modes, welded base, independent coordinates
``operating_point``    static equilibrium under gravity
``closure_stiffness``  the closed chain's compliance and twist stiffness at the closing sole
``ik``                 damped least-squares inverse kinematics (COM, swing foot)
``model``              ``LegsModel``: the legs' model type (what verify dispatches on)
``linearize``          the named linear model (J, B, K incl. gravity, G, sensors)
``nonlinear``          the nonlinear joint + motor dynamics (reference, simulators)
``signs``              model-to-robot sign conventions (W map, polarities)
``impact_map``         touchdown impact map (2.48): constrained momentum, flat/point/edge soles
``support_exchange``   exchange of support (2.49) with the encoder signs kept (2.50–2.51)
``hybrid_events``      touchdown guard, located inside a step on the step's interpolant
``touchdown_load``     gearbox (spring) torques of every drive through a touchdown
``__main__``           ``python -m compliantctl.legs PLANT``: the ``compliantctl legs`` command
=====================  =========================================================

Files are read and written at the edge: ``builder = "legs"`` plant files by
:mod:`compliantctl.io.legs_plant_file`, operating points by
:mod:`compliantctl.io.operating_point_file`; the unstable modes are
:mod:`compliantctl.analysis.legs_modes`; ``compliantctl legs PLANT`` is :mod:`compliantctl.cli.legs_cmd`.

Pinocchio (PyPI ``pin``) is an optional dependency (``pip install compliantctl[legs]``);
it is imported only when a legs model is built.
"""

__all__: list[str] = []
