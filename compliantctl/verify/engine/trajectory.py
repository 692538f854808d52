"""The result of a closed-loop run: named, sampled signals and events."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

from ..._summary import compact_repr
from ..._readonly import readonly
from ...errors import SignalNameError

__all__ = ["Trajectory", "Event", "COMPUTED_SUFFIX", "MEASURED_PREFIX"]

#: Suffix of the command the controller computed at a sample (before delay and saturation).
COMPUTED_SUFFIX = "_computed"
#: Prefix of a measurement as the controller received it (sampled, quantised, noisy).
MEASURED_PREFIX = "meas_"


@dataclass(frozen=True)
class Event:
    """Something that happened during the run.

    Attributes
    ----------
    time : float
        When [s].
    kind : str
        ``"voltage_saturation"``, ``"current_limit"`` (start of an interval; ``duration``
        says how long), ``"step_check"`` (the integration step failed a check), ...
    signal : str
        The drive, command or signal concerned.
    duration : float
        Length of the interval [s] (0 for an instant).
    detail : str
        Human-readable text.
    """

    time: float
    kind: str
    signal: str = ""
    duration: float = 0.0
    detail: str = ""


@dataclass(frozen=True, kw_only=True)
class Trajectory:
    """Sampled closed-loop signals at the controller's instants t_k = k T_s.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample instants [s].
    state_names : tuple of str
        Plant states (those of the nonlinear plant: the model's, plus winding currents the
        inductance option adds).
    states : ndarray, shape (N, nx)
        Plant state at t_k (deviation from the operating point, SI).
    input_names : tuple of str
        The model's commands then its disturbances.
    inputs : ndarray, shape (N, nu)
        Commands in effect over [t_k, t_k+1) after the controller delay (before the
        actuator's saturation) and the load torques at t_k.
    output_names : tuple of str
        Every other signal: the model's outputs (``tau_gear``, ``i_m``, ``theta_L_ddot``...,
        evaluated on the nonlinear plant), ``tau_<spring>_total`` (with the operating torque),
        ``V_motor_<drive>`` (terminal voltage after saturation), ``i_<drive>_total`` and
        ``V_motor_<drive>_total`` (with the holding current and voltage), ``tau_motor_``,
        ``tau_friction_``, ``tau_cogging_<drive>``, ``sat_voltage_``/``sat_current_<drive>``
        (1 while clipping), ``meas_<y>`` (what the controller measured), ``ref_<y>`` and
        ``<command>_computed`` (the controller's output at t_k).
    outputs : ndarray, shape (N, ny)
    events : tuple of Event
    sample_time, step : float
        Controller T_s and integration step h [s].
    plant_name : str
    operating_torques : mapping
        Spring → operating torque [N m] of the nonlinear springs.
    info : mapping
        Run facts (substeps, backend, wall time, friction velocities...).

    Examples
    --------
    ``tr["theta_L"]`` is the load angle over time; ``tr.applied("V_m")`` the applied command.
    """

    time: np.ndarray
    state_names: tuple[str, ...]
    states: np.ndarray
    input_names: tuple[str, ...]
    inputs: np.ndarray
    output_names: tuple[str, ...]
    outputs: np.ndarray
    events: tuple[Event, ...] = ()
    sample_time: float = 0.0
    step: float = 0.0
    plant_name: str = ""
    command_names: tuple[str, ...] = ()
    operating_torques: Mapping[str, float] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        return compact_repr(self, f"Trajectory: {len(self.time)} samples over {float(self.time[-1] - self.time[0]) if len(self.time) else 0.0:g} s")

    def __post_init__(self) -> None:
        n = np.asarray(self.time).size
        object.__setattr__(self, "time", readonly(self.time, shape=(n,)))
        for names, arr in (("state_names", "states"), ("input_names", "inputs"), ("output_names", "outputs")):
            object.__setattr__(self, names, tuple(getattr(self, names)))
            value = getattr(self, arr)
            # another trajectory's frozen arrays are shared, not copied (a legs run re-wraps its result)
            frozen = isinstance(value, np.ndarray) and value.dtype == float and not value.flags.writeable \
                and (value.base is None or (isinstance(value.base, np.ndarray) and not value.base.flags.writeable))
            object.__setattr__(self, arr, readonly(value, shape=(n, len(getattr(self, names))), copy=not frozen))
        object.__setattr__(self, "operating_torques", MappingProxyType(dict(self.operating_torques)))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))
        object.__setattr__(self, "_index", {
            **{s: ("outputs", i) for i, s in enumerate(self.output_names)},
            **{s: ("inputs", i) for i, s in enumerate(self.input_names)},
            **{s: ("states", i) for i, s in enumerate(self.state_names)},
        })

    @property
    def names(self) -> tuple[str, ...]:
        """Every signal name ``tr[name]`` accepts."""
        return self.state_names + self.input_names + self.output_names

    def __contains__(self, name: object) -> bool:
        return name in self._index  # type: ignore[attr-defined]

    def __getitem__(self, name: str) -> np.ndarray:
        """The signal ``name`` over time, shape (N,) (read-only)."""
        try:
            where, i = self._index[name]  # type: ignore[attr-defined]
        except KeyError:
            raise SignalNameError(f"trajectory of {self.plant_name!r}: no signal {name!r}; "
                                  f"signals: {list(self.names)}") from None
        return getattr(self, where)[:, i]

    def signal_rows(self, names: Sequence[str]) -> np.ndarray:
        """The signals ``names`` as the rows of one new array (a metric reduces them together).

        Parameters
        ----------
        names : sequence of str
            Signal names (as for ``trajectory[name]``), in the order of the rows.

        Returns
        -------
        ndarray, shape (len(names), N)
            Row k is ``trajectory[names[k]]`` (SI unit of that signal), copied; C-contiguous,
            so each row reduces as a 1-D array does.

        Raises
        ------
        SignalNameError
            For a name the trajectory does not have.
        """
        where = [self._index.get(name) for name in names]  # type: ignore[attr-defined]
        if None in where:
            self[names[where.index(None)]]  # raises the error naming the signal
        blocks = {b for b, _ in where}
        if len(blocks) == 1:  # (the usual case) one gather of the block's columns
            return np.ascontiguousarray(getattr(self, blocks.pop()).T[[i for _, i in where]])
        rows = np.empty((len(names), len(self.time)))
        for k, (block, i) in enumerate(where):
            rows[k] = getattr(self, block)[:, i]
        return rows

    def commanded(self, command: str) -> np.ndarray:
        """What the controller computed at t_k for ``command`` (before delay and saturation).

        Parameters
        ----------
        command : str
            A command name of the plant.

        Returns
        -------
        ndarray, shape (N,)
            The signal ``command + COMPUTED_SUFFIX`` (unit of the command: V, A or N m).
        """
        return self[command + COMPUTED_SUFFIX]

    def applied(self, command: str) -> np.ndarray:
        """The command in effect over [t_k, t_k+1) (after the delay, before saturation).

        Parameters
        ----------
        command : str
            A command name of the plant.

        Returns
        -------
        ndarray, shape (N,)
            The signal ``command`` (unit of the command: V, A or N m).
        """
        return self[command]

    def final(self, name: str) -> float:
        """Last value of a signal.

        Parameters
        ----------
        name : str
            Signal name (as for ``trajectory[name]``).

        Returns
        -------
        float
            Its value at the last sample (SI unit of the signal).
        """
        return float(self[name][-1])
