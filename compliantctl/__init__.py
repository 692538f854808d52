"""compliantctl: design and verify controllers of robots with compliant joints.

Plant files → validated parameters → builders → immutable models (second-order form and
named ``control.StateSpace``) → analysis / synthesis → gain files → verification.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import (CatalogError, CompliantCtlError, DesignError, GainFileError, ParameterError, PlantFileError,
                     ScenarioError, SignalNameError)


def __getattr__(name: str):
    # load_plant and read_plant come from io.plant_file, which imports numpy, the units and the
    # builders: imported on first use, so `import compliantctl` (and the command's start, whose
    # Ctrl-C the CLI answers with exit 130 and one line) stays light
    if name in ("load_plant", "read_plant"):
        from .io import plant_file  # on first use: start-up time (see above)
        return getattr(plant_file, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def load_gains(path):
    """Load and validate a gain file; returns the controller and its metadata.

    Implemented in :mod:`compliantctl.io.gain_file` (:func:`compliantctl.io.gain_file.load_gains`),
    imported on first call.

    Parameters
    ----------
    path : str or Path
        A gain file: ``.json``, ``.npz``, ``.mat`` or ``.yaml``/``.yml`` (the suffix tells
        the encoding).

    Returns
    -------
    compliantctl.io.gain_file.GainSet
        The controller, the gains, the provenance and the metadata.

    Raises
    ------
    GainFileError
        Missing, unreadable, corrupted or truncated file; wrong schema version; missing keys;
        matrix shapes that do not match their names; non-finite gains.
    """
    # io.gain_file imports numpy, the units and the builders: on first use, so `import compliantctl` stays light
    from .io.gain_file import load_gains as _load_gains
    return _load_gains(path)


def load_runtime(path, *, plant_file=None, tracking_time=None):
    """Load a gain file and its plant; returns the controller runtime (trims, limits, anti-windup).

    Implemented in :mod:`compliantctl.io.runtime_file`
    (:func:`compliantctl.io.runtime_file.load_runtime`), imported on first call.

    Parameters
    ----------
    path : str or Path
        A gain file (any encoding) recording a trim, ``delay_steps = 1``.
    plant_file : str or Path, optional
        A plant file to use instead of the recorded one (no digest check).
    tracking_time : float, optional
        T_t of the integrators' back-calculation [s]; default the integral time
        (:func:`compliantctl.runtime.integral_time`).

    Returns
    -------
    compliantctl.runtime.Runtime
        The deployed controller: ``state = rt.start(y)``, then ``u = rt.step(state, y, r)``.

    Raises
    ------
    GainFileError
        The gain file does not load, its plant file is missing or changed since the design,
        or the recorded changes do not apply to it.
    DesignError
        The gain set cannot be deployed (no trim, ``delay_steps = 0``, a Tustin design).
    """
    from .io.runtime_file import load_runtime as _load_runtime  # on first use: start-up time (as load_gains)
    return _load_runtime(path, plant_file=plant_file, tracking_time=tracking_time)


__all__ = ["__version__", "load_plant", "read_plant", "load_gains", "load_runtime", "CompliantCtlError", "ParameterError",
           "CatalogError", "PlantFileError", "DesignError", "GainFileError", "ScenarioError", "SignalNameError"]
