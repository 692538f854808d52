"""Analysis of compliant-drive models: frequency response, resonances, modes, coupling.

Computation only: every function returns a frozen result object; plotting is in
:mod:`compliantctl.plotting`.
"""

from .frequency_response import FrequencyResponse, frequency_response

__all__ = [
    "FrequencyResponse",
    "frequency_response",
]
