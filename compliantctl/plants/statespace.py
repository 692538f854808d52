"""The one conversion of whatever system a caller hands in to a named ``control.StateSpace``.

Analysis and synthesis both accept a :class:`~compliantctl.plants.CompliantModel` or any
python-control system wherever a model is expected; :func:`as_statespace` is where that
promise is kept, with one behaviour for both rooms.
"""

from __future__ import annotations

from typing import Any, Sequence

from ..errors import ParameterError, SignalNameError

__all__ = ["as_statespace"]


def as_statespace(system: Any, *, outputs: Sequence[str] | str | None = None) -> control.StateSpace:
    """A named ``control.StateSpace`` of ``system``, with the outputs asked for.

    Parameters
    ----------
    system : CompliantModel, control.StateSpace or control.TransferFunction
        A model is converted with ``system.ss(outputs)``; a transfer function is realised
        with ``control.ss`` (its signal names are kept); a state space is used as it is.
        Continuous or discrete (``dt`` is kept).
    outputs : str or sequence of str, optional
        Names of the outputs to keep, in that order. Default: every output the system
        offers — for a model all of ``model.output_names`` (states, accelerations, spring
        deflections and torques, currents), so that sensors and tracked outputs can later be
        chosen by name; for a python-control system all of its outputs.

    Returns
    -------
    control.StateSpace
        Same states, inputs, ``dt`` and name as ``system``; the selected outputs.

    Raises
    ------
    SignalNameError
        An output name is not one of the system's (the message lists the valid ones).
    ParameterError
        ``system`` is neither a compliantctl model nor a python-control system.
    """
    import control  # python-control on first use: importing the plants room (reading plant files) stays light
    if isinstance(outputs, str):
        outputs = [outputs]
    if hasattr(system, "ss") and hasattr(system, "output_names"):
        return system.ss(list(outputs) if outputs is not None else list(system.output_names))
    if isinstance(system, control.TransferFunction):
        system = control.ss(system)
    if not isinstance(system, control.StateSpace):
        raise ParameterError(f"system: expected a compliantctl model or a control.StateSpace, "
                             f"got {type(system).__name__}")
    if outputs is None:
        return system
    labels = list(system.output_labels)
    unknown = [o for o in outputs if o not in labels]
    if unknown:
        raise SignalNameError(f"system {system.name!r}: unknown output(s) {unknown}; valid outputs: {labels}")
    rows = [labels.index(o) for o in outputs]
    return control.ss(system.A, system.B, system.C[rows], system.D[rows], dt=system.dt,
                      states=list(system.state_labels), inputs=list(system.input_labels),
                      outputs=list(outputs), name=system.name)
