"""Discrete controller synthesis: sampling, LQR, servo, observers, assembly and checks.

Modules: :mod:`.discretize` (ZOH/Tustin, computation delay), :mod:`.weights` (Q, R, N by
name, Bryson), :mod:`.riccati` (checked DARE with PBH diagnosis), :mod:`.riccati_refine` and :mod:`.stein`
(its Newton refinement and forward error estimate), :mod:`.lqr` (``dlqr``),
:mod:`.lqrd` (continuous cost), :mod:`.servo` (integral action, N_x/N_u feedforward),
:mod:`.kalman` and :mod:`.placement` (observers), :mod:`.controller` and :mod:`.assemble`
(the :class:`DiscreteController`), :mod:`.checks` (:class:`ClosedLoopChecks`),
:mod:`.loop_analysis` (:class:`LoopAnalysis`: loops at each input, S and T, disk margins over
frequency, Nichols data, closed-loop responses), :mod:`.pole_summary` (the poles in a few lines),
:mod:`.time_varying_lqr` and :mod:`.periodic_lqr` (LQR along a model sequence: finite horizon,
periodic with Floquet multipliers).

Typical flow::

    plant = discretize(model, Ts, delay_steps=1)          # named discrete model
    servo = servo_lqr(plant, Q, R, inputs=["V_m"], references=["theta_L"], integral={"theta_L": wi})
    kf = kalman(plant, sensors=["theta_m"], process_noise={...}, measurement_noise={...})
    ctrl = assemble_controller(plant, servo, kf)            # DiscreteController
    report = check_design(model, ctrl)                      # poles, margins, PBH, bandwidth
"""

from __future__ import annotations

from .assemble import FORMS, assemble_controller
from .checks import ClosedLoopChecks, LoopMargins, WeakestMode, check_design, closed_loop, loop_broken_response
from .controller import DiscreteController
from .discretize import DELAY_STATE_PREFIX, discretize
from .kalman import KalmanDesign, kalman
from .lqr import LQRDesign, dlqr
from .loop_analysis import BrokenLoop, ClosedLoopResponse, LoopAnalysis, analyze_loop
from .lqrd import SampledCost, lqrd, sample_cost
from .placement import ObserverDesign, faster_poles, place_observer
from .periodic_lqr import LiftedPeriodicSystem, PeriodicLQR, lift_periodic, periodic_lqr
from .pole_summary import PoleSummary, summarize_poles
from .riccati import ModeDefect, RiccatiSolution, solve_dare, uncontrollable_modes
from .servo import Feedforward, ServoDesign, reference_feedforward, servo_lqr
from .time_varying_lqr import TimeVaryingLQR, finite_horizon_lqr
from .trajectory_feedforward import derivative_filter, inverse_series, with_derivative_feedforward
from .friction_compensation import (FRICTION_REFERENCE_PREFIX, FRICTION_VELOCITY_SCALE, coulomb_friction_feedforward,
                                    with_friction_feedforward)
from .weights import CostWeights, build_weights, bryson, default_limits

__all__ = ["discretize", "DELAY_STATE_PREFIX", "dlqr", "LQRDesign", "lqrd", "sample_cost",
           "SampledCost", "solve_dare", "RiccatiSolution", "uncontrollable_modes", "ModeDefect", "servo_lqr",
           "ServoDesign", "Feedforward", "reference_feedforward", "inverse_series", "derivative_filter",
           "with_derivative_feedforward", "coulomb_friction_feedforward", "with_friction_feedforward", "FRICTION_REFERENCE_PREFIX", "FRICTION_VELOCITY_SCALE", "kalman", "KalmanDesign", "place_observer", "ObserverDesign",
           "faster_poles", "assemble_controller", "FORMS", "DiscreteController", "build_weights", "CostWeights",
           "bryson", "default_limits", "check_design", "closed_loop", "loop_broken_response", "ClosedLoopChecks",
           "LoopMargins", "WeakestMode", "analyze_loop", "LoopAnalysis", "BrokenLoop", "ClosedLoopResponse",
           "summarize_poles", "PoleSummary", "periodic_lqr", "PeriodicLQR", "lift_periodic", "LiftedPeriodicSystem",
           "finite_horizon_lqr", "TimeVaryingLQR"]
