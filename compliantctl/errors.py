"""Exceptions of compliantctl.

Every exception derives from a builtin (mostly :class:`ValueError`) so that callers who do
not know the toolbox can still catch it, and every message says what to change.
"""

from __future__ import annotations

__all__ = [
    "CompliantCtlError",
    "ParameterError",
    "CatalogError",
    "PlantFileError",
    "DesignError",
    "GainFileError",
    "ScenarioError",
    "PatternError",
    "StudyError",
    "SignalNameError",
    "CompileCacheError",
    "CompileError",
    "WalkerParameterError",
    "ContactError",
    "SolePolygonError",
    "FrictionCoefficientError",
]


class CompliantCtlError(Exception):
    """Base class of every error raised by compliantctl on purpose."""


class ParameterError(CompliantCtlError, ValueError):
    """A physical parameter is out of range, non-finite or of the wrong shape."""


class CatalogError(CompliantCtlError, ValueError):
    """A component catalog is malformed, a part is unknown or two parts share a name."""


class PlantFileError(CompliantCtlError, ValueError):
    """A plant file is missing, unreadable or holds a bad key or value."""


class DesignError(CompliantCtlError, ValueError):
    """A controller design is ill-posed (bad design file, uncontrollable or undetectable plant)."""


class GainFileError(CompliantCtlError, ValueError):
    """A gain file is missing, corrupted, truncated or of an unsupported schema version."""


class ScenarioError(CompliantCtlError, ValueError):
    """A verification scenario is malformed."""


class PatternError(CompliantCtlError, ValueError):
    """A walking or dancing pattern is ill-posed (bad pattern file, unreachable step, limits exceeded)."""
class StudyError(CompliantCtlError, ValueError):
    """An impact study file is malformed."""


class CompileCacheError(CompliantCtlError, OSError):
    """The compile cache directory cannot be created or is not private (another owner, writable by others)."""


class CompileError(CompliantCtlError, RuntimeError):
    """Generated C could not be compiled or loaded (no compiler, compiler error or timeout)."""


class SignalNameError(CompliantCtlError, KeyError):
    """A signal (state, input or output) name is not one of the model's.

    The message lists the valid names.
    """

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0]) if self.args else ""


class WalkerParameterError(ParameterError):
    """A walker model (the compass gait, its series-elastic hip) has a non-physical parameter.

    The message names the parameter, its value and the expected range.
    """


class ContactError(CompliantCtlError, ValueError):
    """Contact parameters are not physical (a sole, a friction coefficient, a contact law's settings)."""


class SolePolygonError(ContactError):
    """A sole polygon is not convex, has zero area, repeats a vertex or has fewer than three vertices."""


class FrictionCoefficientError(ContactError):
    """A friction coefficient μ is negative or not a finite number."""
