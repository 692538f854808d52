"""Multibody legs of a compliant humanoid with compliant actuators (seed section 6).

A URDF (rigid bodies) plus one drive per joint (stiff harmonic-drive joint or series-elastic
cable drive) becomes a named linear :class:`~compliantctl.plants.model.CompliantModel` about an
explicit operating point, in single support (stance foot welded to the ground) or double
support (closed chain through the second foot).

=====================  =========================================================
module                 role
=====================  =========================================================
``engine``             the one interface over the rigid-body library (Pinocchio;
                       adam/CasADi for compiled forward dynamics)
``actuators``          joint drives: transmission ratio, stiffness, damping
``support``            support modes, welded base, independent coordinates
``operating_point``    static equilibrium under gravity, saved as TOML
``ik``                 damped least-squares inverse kinematics (COM, swing foot)
``linearize``          the named linear model (J, B, K incl. gravity, G, sensors)
``signs``              model-to-robot sign conventions (W map, polarities)
``modes``              modal analysis, unstable modes with their shapes
``plant_file``         ``builder = "legs"`` plant files
=====================  =========================================================

Pinocchio (PyPI ``pin``) is an optional dependency (``pip install compliantctl[legs]``);
it is imported only when a legs model is built.
"""

__all__: list[str] = []
