"""Analysis of compliant-drive models: frequency response, resonances, modes, coupling.

Computation only: every function returns a frozen result object; plotting is in
:mod:`compliantctl.plotting`.
"""

from .frequency_response import FrequencyResponse, frequency_response
from .modes import (BandwidthGuide, ChannelZeros, DampedMode, ModalAnalysis, NaturalMode, achievable_bandwidth,
                    channel_zeros, damped_modes, modal_analysis, natural_modes)
from .resonances import Resonance, ResonanceTable, default_frequency_grid, resonances
from .coupling import coupling_ratios, relative_gain_array, singular_values, waist_pairing
from .decoupling import decoupling_condition, tune_decoupling
from .describing_function import (FrictionLimitCycle, dead_zone_describing_function, dither_removing_relay_cycle,
                                  friction_limit_cycle, relay_describing_function, relay_dither_describing_function)
from .friction_loop import FrictionLoopTest, RelayCrossing, friction_loop_test, pair_directions

__all__ = [
    "FrequencyResponse",
    "frequency_response",
    "Resonance",
    "ResonanceTable",
    "resonances",
    "default_frequency_grid",
    "NaturalMode",
    "DampedMode",
    "ChannelZeros",
    "BandwidthGuide",
    "ModalAnalysis",
    "natural_modes",
    "damped_modes",
    "channel_zeros",
    "achievable_bandwidth",
    "modal_analysis",
    "coupling_ratios",
    "relative_gain_array",
    "singular_values",
    "waist_pairing",
    "decoupling_condition",
    "tune_decoupling",
    "relay_describing_function",
    "dead_zone_describing_function",
    "FrictionLimitCycle",
    "friction_limit_cycle",
    "relay_dither_describing_function",
    "dither_removing_relay_cycle",
    "RelayCrossing",
    "FrictionLoopTest",
    "friction_loop_test",
    "pair_directions",
]
