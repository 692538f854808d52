"""The controller runtime: physical measurements and references in, commands to send out.

A gain file's :class:`~compliantctl.synthesis.controller.DiscreteController` works in
deviations from the trim (x₀, u₀, y₀) and assumes every command it computes is applied. The
runtime wraps it for a robot or a simulator:

- **Physical values.** ``step`` takes the measurements y and the references r in SI (the
  gain file's ``signals.units``), feeds the controller ``v = [y − y₀; r − y₀]`` and returns
  ``u = u₀ + Δu``, the absolute commands in the plant's own sign convention; their polarity
  (``+V_m moves theta_L negative`` for the knee) is :attr:`Runtime.polarity`, as recorded.
- **Saturation.** The commands are clipped to the drives' limits
  (:class:`~compliantctl.runtime.limits.CommandLimits`: the supply voltage, through the
  command map), and what ``step`` returns is what the drives apply.
- **Anti-windup.** The estimator is fed the applied command, not the computed one (its delay
  states ``u_prev_<command>`` hold the clipped command, so the estimate follows the plant that
  got it), and the integrators are back-calculated (Åström & Hägglund's tracking
  anti-windup, *Advanced PID Control*, 2006, §3.5) with tracking time ``T_t``::

      x_i[k+1] = x_i[k] + T_s (y − r) − (T_s / T_t) K_i⁺ (u_applied − u_computed)

  Back-calculation rather than conditioning: conditioning (Hanus; ``T_t = T_s`` here) resets
  the integrators each sample to the value that would have produced the applied command, and
  with the servo's large proportional gain that value is far off: on the knee's 0.3 rad step
  (−676 V asked for, 24 V available) the command left the limit after one sample and the
  joint crept in, 2 % band reached after 0.46 s. Default ``T_t = T_i``, the integral time of
  the equivalent PI (‖K_i⁺ F‖₂ with F = K N_x + N_u the proportional gain on the reference;
  0.128 s for the knee), Åström & Hägglund's rule for PI: the same step overshoots 7.4 % and
  settles in 0.27 s, against 39.8 % and 0.49 s with the command merely clipped (the windup of
  a plain ``DiscreteController``). Both corrections vanish when nothing clips: the runtime
  then computes the gain file's controller, sample for sample.
- **Bumpless start.** ``start(y, r)`` initialises the estimate from the first measurement: the
  rest state that best explains y (least squares over the coordinates through the sensors'
  output map ``C``, ``x̂ = C⁺ (y − y₀)``; velocities and deviation currents 0), the delay
  states at the command being applied (default u₀, the holding command), the integrators at 0.
  The estimator's innovation at the first sample is then 0 (``C x̂ = y`` when the sensors fix
  the coordinates); the first command is the state feedback of the tracking error
  ``−K (x̂ − N_x r) + N_u r``, bounded by the limits. Start with ``r = y`` for no transient.

The equations of one sample (ξ the controller state, v = [y − y₀; r − y₀])::

    u_c = u₀ + C ξ + D v;   u_a = sat(u_c);   ξ⁺ = A ξ + B v + W (u_a − u_c)

with W the anti-windup matrix: the identity on the ``xhat_u_prev_*`` rows, ``−(T_s/T_t) K_i⁺``
on the ``xi_*`` rows, 0 elsewhere. The runtime needs the one-sample delay states
(``delay_steps = 1``, every shipped design) to feed the estimator; a ``delay_steps = 0``
design, whose estimator takes u through the plant's B, is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import DesignError
from .._readonly import readonly
from ..plants.statespace import as_statespace
from ..synthesis.controller import ESTIMATE_PREFIX, INTEGRAL_PREFIX
from ..synthesis.discretize import DELAY_STATE_PREFIX
from ..synthesis.friction_compensation import FRICTION_REFERENCE_PREFIX
from .limits import CommandLimits, command_limits

__all__ = ["Runtime", "RuntimeState", "integral_time"]


def integral_time(gains: Any) -> float:
    """T_i = ‖K_i⁺ F‖₂ [s], F = K N_x + N_u: the integral time of the servo's equivalent PI.

    The proportional gain on the reference over the integral gain (for a PI ``k_p (1 + 1/(T_i s))``
    exactly ``k_p / k_i``); the sample time when the design has no integral action.

    Parameters
    ----------
    gains : compliantctl.io.gain_file.GainSet
        A gain set (or any object with ``K``, ``Ki``, ``Nx``, ``Nu`` and ``controller.Ts``):
        the state feedback K, the integral gain K_i, the reference feedforward N_x, N_u.

    Returns
    -------
    float
        T_i [s]; the sample time ``controller.Ts`` [s] when K_i is empty, or when T_i is not a
        finite positive time (no feedforward, a zero gain).
    """
    ki = np.asarray(gains.Ki, dtype=float)
    if ki.size == 0:
        return float(gains.controller.Ts)
    feedforward = np.asarray(gains.K, dtype=float) @ np.asarray(gains.Nx, dtype=float) + np.asarray(gains.Nu)
    ti = float(np.linalg.norm(np.linalg.pinv(ki) @ feedforward, 2)) if feedforward.size else 0.0
    return ti if math.isfinite(ti) and ti > 0 else float(gains.controller.Ts)


@dataclass(eq=False)
class RuntimeState:
    """The mutable workspace of one running controller (what :meth:`Runtime.step` updates).

    Attributes
    ----------
    vector : ndarray, shape (nc + ny + nr,)
        ``[ξ; y − y₀; r − y₀]``: the controller state, then the last deviations fed to it.
    applied : ndarray, shape (nu,)
        The last commands returned (absolute, after saturation) [V or N m].
    computed : ndarray, shape (nu,)
        The last commands the controller computed before saturation (absolute).
    saturated : bool
        True when the last step clipped a command.
    samples : int
        Steps taken since :meth:`Runtime.start`.
    """

    vector: np.ndarray
    applied: np.ndarray
    computed: np.ndarray
    saturated: bool = False
    samples: int = 0


@dataclass(frozen=True, kw_only=True, eq=False)
class Runtime:
    """A deployed controller: trims, limits, anti-windup and bumpless start around the gains.

    Build it with :meth:`from_gains`. The object is constant; each running instance keeps
    its :class:`RuntimeState` (``state = runtime.start(y, r)``, then
    ``u = runtime.step(state, y, r)`` each sample).

    Attributes
    ----------
    name : str
        Design name.
    Ts : float
        Sample time [s].
    delay_steps : int
        1: the command returned at sample k is applied from k+1.
    measurements, references, commands, states : tuple of str
        Sensor names (y, in order), tracked outputs (r), command names (u), controller states.
    A, B, C, D : ndarray
        The gain file's controller (deviations): ``ξ⁺ = A ξ + B v``, ``Δu = C ξ + D v``.
    y0, r0, u0 : ndarray
        Trim of the sensors, of the tracked outputs [SI] and the holding commands [V or N m].
    limits : CommandLimits
        Drive limits and the command map.
    windup : ndarray, shape (nc, nu)
        W of ``ξ⁺ = A ξ + B v + W (u_applied − u_computed)``.
    start_map : ndarray, shape (nc, ny)
        ``ξ₀ = start_map (y − y₀) + start_command (u_applied − u₀)``: the least-squares rest
        state's coordinates.
    start_command : ndarray, shape (nc, nu)
        The delay states' share of ξ₀.
    tracking_time : float
        T_t of the integrators' back-calculation [s] (default :func:`integral_time`).
    polarity : tuple
        :class:`~compliantctl.plants.trim.CommandPolarity` per command, as recorded.
    """

    name: str
    Ts: float
    delay_steps: int
    measurements: tuple[str, ...]
    references: tuple[str, ...]
    commands: tuple[str, ...]
    states: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    y0: np.ndarray
    r0: np.ndarray
    u0: np.ndarray
    limits: CommandLimits
    windup: np.ndarray
    start_map: np.ndarray
    start_command: np.ndarray
    tracking_time: float
    polarity: tuple[Any, ...] = ()
    stacked: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        nc, nu = len(self.states), len(self.commands)
        nv = len(self.measurements) + len(self.references)
        for attr, shape in (("A", (nc, nc)), ("B", (nc, nv)), ("C", (nu, nc)), ("D", (nu, nv)),
                            ("y0", (len(self.measurements),)), ("r0", (len(self.references),)), ("u0", (nu,)),
                            ("windup", (nc, nu)), ("start_map", (nc, len(self.measurements))),
                            ("start_command", (nc, nu))):
            arr = np.array(getattr(self, attr), dtype=float)
            if arr.size != math.prod(shape) or not np.all(np.isfinite(arr)):
                raise DesignError(f"runtime {self.name!r}: {attr} must be finite with shape {shape}, got {arr.shape}")
            object.__setattr__(self, attr, readonly(arr, shape=shape))
        if tuple(self.limits.commands) != tuple(self.commands):
            raise DesignError(f"runtime {self.name!r}: the limits are for commands {list(self.limits.commands)}, the "
                              f"controller's are {list(self.commands)}")
        # one product per sample: [ξ⁺; Δu] = [[A, B], [C, D]] [ξ; v]
        object.__setattr__(self, "stacked", readonly(np.block([[self.A, self.B], [self.C, self.D]])))

    # ------------------------------------------------------------------ building
    @classmethod
    def from_gains(cls, gains: Any, model: Any, *, tracking_time: float | None = None,
                   limits: CommandLimits | None = None) -> "Runtime":
        """The runtime of a gain set on the plant it was designed for.

        Parameters
        ----------
        gains : compliantctl.io.gain_file.GainSet
            From :func:`compliantctl.load_gains`; must record a trim (files written since
            trims were recorded) and ``delay_steps = 1``.
        model : compliantctl.plants.model.CompliantModel
            The plant at the design's operating point (plant file + the recorded changes,
            what :func:`compliantctl.load_runtime` rebuilds): its drives give the limits, its
            sensors' output map the bumpless start.
        tracking_time : float, optional
            T_t of the integrators' back-calculation [s], > 0; default the integral time
            ``T_i = ‖K_i⁺ (K N_x + N_u)‖₂`` (``Ts`` without integral action); ``Ts`` is
            conditioning.
        limits : CommandLimits, optional
            Instead of the model's drive limits (e.g. a lower supply on a test bench).

        Returns
        -------
        Runtime

        Raises
        ------
        DesignError
            A friction feedforward (``[regulator] friction_feedforward``: not implemented here), no trim
            recorded, ``delay_steps = 0``, a Tustin design (its states are not the
            plant's), or design states the model does not have.
        """
        ctrl = gains.controller
        name = str(gains.metadata.get("name", "") or ctrl.name)
        friction = [r for r in ctrl.references if r.startswith(FRICTION_REFERENCE_PREFIX)]
        if friction:
            raise DesignError(f"gain set {name!r} was designed with [regulator] friction_feedforward (its controller "
                              f"takes the reference velocities' smooth signs {friction}); the runtime and its C/ROS "
                              "export do not implement the friction feedforward yet: design without that key")
        if gains.trim is None:
            raise DesignError(f"gain set {name!r} records no trim (written before trims were recorded): the runtime "
                              "needs the holding commands; regenerate the file with `compliantctl design`")
        if ctrl.delay_steps != 1:
            raise DesignError(f"gain set {name!r}: delay_steps = {ctrl.delay_steps}; the runtime feeds the estimator "
                              "the applied command through its u_prev states, which need delay_steps = 1")
        discretization = dict(gains.metadata.get("design", {})).get("discretization", "zoh")
        if discretization != "zoh":
            raise DesignError(f"gain set {name!r}: discretization {discretization!r}; the bumpless start puts the "
                              "measured plant state in the estimate, which needs a zoh design (a Tustin model's "
                              "states are not the plant's)")
        tt = float(integral_time(gains) if tracking_time is None else tracking_time)
        if not (math.isfinite(tt) and tt > 0):
            raise DesignError(f"runtime {name!r}: tracking_time = {tracking_time!r} s; expected a finite time > 0 s")
        trim = gains.trim
        sensors, refs, cmds = tuple(gains.sensors), tuple(gains.references), tuple(ctrl.outputs)
        states = tuple(ctrl.states)
        nc, nu = len(states), len(cmds)

        windup = np.zeros((nc, nu))
        start_command = np.zeros((nc, nu))
        for j, c in enumerate(cmds):
            i = states.index(ESTIMATE_PREFIX + DELAY_STATE_PREFIX + c)
            windup[i, j] = start_command[i, j] = 1.0
        integrators = [i for i, s in enumerate(states) if s.startswith(INTEGRAL_PREFIX)]
        if integrators:
            windup[integrators] = -(ctrl.Ts / tt) * np.linalg.pinv(np.asarray(gains.Ki, dtype=float))

        plant_states = [s[len(ESTIMATE_PREFIX):] for s in states if s.startswith(ESTIMATE_PREFIX)
                        and not s[len(ESTIMATE_PREFIX):].startswith(DELAY_STATE_PREFIX)]
        ss = as_statespace(model, outputs=list(sensors))
        model_states = list(ss.state_labels)
        if sorted(plant_states) != sorted(model_states):
            raise DesignError(f"runtime {name!r}: the design's plant states {plant_states} are not the model's "
                              f"{model_states}; pass the plant the gains were designed for")
        coords = [s for s in model.coordinates if s in model_states]
        c_pos = np.asarray(ss.C, dtype=float)[:, [model_states.index(s) for s in coords]]
        start_map = np.zeros((nc, len(sensors)))
        start_map[[states.index(ESTIMATE_PREFIX + s) for s in coords]] = np.linalg.pinv(c_pos)

        def trimmed(table: Any, names: Sequence[str], what: str) -> np.ndarray:
            missing = [n for n in names if n not in table]
            if missing:
                raise DesignError(f"gain set {name!r}: trim.{what} has no value for {missing}")
            return np.array([table[n] for n in names], dtype=float)

        return cls(name=name, Ts=ctrl.Ts, delay_steps=ctrl.delay_steps, measurements=sensors, references=refs,
                   commands=cmds, states=states, A=ctrl.A, B=ctrl.B, C=ctrl.C, D=ctrl.D,
                   y0=trimmed(trim.outputs, sensors, "outputs"), r0=trimmed(trim.outputs, refs, "outputs"),
                   u0=trimmed(trim.commands, cmds, "commands"),
                   limits=limits if limits is not None else command_limits(model),
                   windup=windup, start_map=start_map, start_command=start_command, tracking_time=tt,
                   polarity=tuple(trim.polarity))

    # ------------------------------------------------------------------ running
    def start(self, measurements: Sequence[float], references: Sequence[float] | None = None, *,
              applied: Sequence[float] | None = None) -> RuntimeState:
        """A new running state, initialised from the first measurement (bumpless start).

        Parameters
        ----------
        measurements : sequence of float, shape (ny,)
            y at the first sample, in :attr:`measurements` order [SI].
        references : sequence of float, shape (nr,), optional
            The reference the controller will be given first [SI]; it does not enter the
            initial state (only the first :meth:`step` sees it). Default: none needed.
        applied : sequence of float, shape (nu,), optional
            The command the drives apply now [V or N m]; default u₀ (the holding command).

        Returns
        -------
        RuntimeState
            ``ξ₀ = start_map (y − y₀) + start_command (applied − u₀)``.
        """
        nc, ny, nr = len(self.states), len(self.measurements), len(self.references)
        y = self._vector(measurements, ny, "measurements")
        if references is not None:
            self._vector(references, nr, "references")
        u = self.u0.copy() if applied is None else self._vector(applied, len(self.commands), "applied")
        vector = np.zeros(nc + ny + nr)
        vector[:nc] = self.start_map @ (y - self.y0) + self.start_command @ (u - self.u0)
        return RuntimeState(vector=vector, applied=u.copy(), computed=u.copy())

    def state_from(self, controller_state: Sequence[float]) -> RuntimeState:
        """A running state at a given controller state ξ (deviations), applying u₀.

        Parameters
        ----------
        controller_state : sequence of float, shape (nc,)
            ξ in :attr:`states` order, as deviations from the trim (SI: the estimated plant
            state, the delay states' commands, the integrators).

        Returns
        -------
        RuntimeState
            With ``applied = computed = u₀`` and no deviations fed yet.

        Raises
        ------
        DesignError
            ``controller_state`` is not nc finite numbers.
        """
        nc = len(self.states)
        vector = np.zeros(nc + len(self.measurements) + len(self.references))
        vector[:nc] = self._vector(controller_state, nc, "controller_state")
        return RuntimeState(vector=vector, applied=self.u0.copy(), computed=self.u0.copy())

    def step(self, state: RuntimeState, measurements: Sequence[float],
             references: Sequence[float] | None = None) -> np.ndarray:
        """One sample: the commands to send, after saturation (absolute, SI).

        Parameters
        ----------
        state : RuntimeState
            Updated in place (controller state, last commands, saturation flag).
        measurements : sequence of float, shape (ny,)
            y at sample k [SI], in :attr:`measurements` order.
        references : sequence of float, shape (nr,), optional
            r at sample k [SI], absolute targets of the tracked outputs (omit when nr = 0).

        Returns
        -------
        ndarray, shape (nu,)
            ``sat(u₀ + Δu)`` [V or N m], applied from sample k + :attr:`delay_steps`.
        """
        z = state.vector
        nc, ny = self.A.shape[0], self.y0.shape[0]
        np.subtract(measurements, self.y0, out=z[nc:nc + ny])
        if ny < z.shape[0] - nc:
            if references is None:
                raise DesignError(f"runtime {self.name!r}: step needs the references {list(self.references)}")
            np.subtract(references, self.r0, out=z[nc + ny:])
        out = self.stacked @ z
        computed = out[nc:]
        computed += self.u0
        applied = self.limits.saturate(computed)
        clipped = bool((applied != computed).any())
        if clipped:
            out[:nc] += self.windup @ (applied - computed)
        z[:nc] = out[:nc]
        state.applied, state.computed, state.saturated = applied, computed, clipped
        state.samples += 1
        return applied

    def controller_state(self, state: RuntimeState) -> np.ndarray:
        """ξ of a running state (deviations, :attr:`states` order), a copy.

        Parameters
        ----------
        state : RuntimeState
            A state from :meth:`start` or :meth:`state_from` (not changed).

        Returns
        -------
        ndarray, shape (nc,)
            The controller state ξ (SI deviations from the trim), a copy.
        """
        return state.vector[:len(self.states)].copy()

    def _vector(self, values: Any, n: int, what: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float).reshape(-1)
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            names = {"measurements": self.measurements, "references": self.references}.get(what, ())
            raise DesignError(f"runtime {self.name!r}: {what} must be {n} finite numbers"
                              + (f" ({list(names)})" if names else "") + f", got {arr.tolist()}")
        return arr
