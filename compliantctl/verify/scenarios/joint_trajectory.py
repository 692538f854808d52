"""A pattern trajectory's joint angles and velocities as the reference of joint-tracking controllers.

The trajectory file (:mod:`compliantctl.io.pattern_output`, ``.npz``) is parsed at the edge
(:func:`compliantctl.io.scenario_file.read_joint_trajectory`); here its samples become the
reference signals of the outputs ``theta_<joint>`` (angles, AMARSi D2.2 §3.2.2) and
``theta_<joint>_dot`` (velocities, a feedforward for a servo that tracks them).

The controller's references are deviations from the plant's operating point, and the pattern
starts standing in its own posture: the reference is the pattern's motion from its first
sample, r(t) = θ(t) − θ(t_0) (velocities as they are: the operating point is at rest), played around the plant's operating point. Between samples it
is interpolated linearly (exact at the sample instants), before t_0 and after the last sample
it holds the end value.

A trajectory may also carry the closing sole's planned ground wrench in double support
(``wrench_outputs``, e.g. ``l_sole_fx`` … ``l_sole_mz`` [N, N m]: the lever split of the planned
motion's ground wrench, :mod:`compliantctl.verify.wrench_reference`), as deviations from the
operating point's closing wrench: the reference of a servo that regulates the soles' internal
wrench. Those columns are references as they are (no origin is subtracted).

A controller with a Coulomb-friction feedforward (``[regulator] friction_feedforward``) takes
``friction_<joint>`` = tanh(v(t)/v_s), the smooth sign of the drive's reference motor velocity
(the trajectory's motor velocities in joint space where it has them, else the joint's velocity;
v_s :data:`~compliantctl.synthesis.friction_compensation.FRICTION_VELOCITY_SCALE`), the velocity
interpolated linearly between samples before the tanh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._readonly import readonly
from ...errors import ScenarioError
from ...synthesis.friction_compensation import FRICTION_REFERENCE_PREFIX, FRICTION_VELOCITY_SCALE

__all__ = ["JointTrajectory", "TrajectorySignal"]


@dataclass(frozen=True, kw_only=True)
class TrajectorySignal:
    """One output's reference from sampled values: r(t) = v(t) − origin, linear between samples.

    Parameters
    ----------
    output : str
        The tracked output (``theta_<joint>`` [rad] or ``theta_<joint>_dot`` [rad/s]).
    time : ndarray, shape (n,)
        Sample instants [s], increasing.
    values : ndarray, shape (n,)
        The samples (SI unit of ``output``).
    origin : float
        Subtracted from every value: the first angle (the reference is the motion from the
        pattern's start), 0 for a velocity (the operating point is at rest).
    velocity_scale : float
        v_s [rad/s] > 0: the signal is tanh((v(t) − origin)/v_s) [-] (a friction feedforward's
        smooth sign of a reference velocity); 0: the value itself.
    """

    output: str
    time: np.ndarray
    values: np.ndarray
    origin: float = 0.0

    velocity_scale: float = 0.0

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        value = np.interp(t, self.time, self.values) - self.origin
        return np.tanh(value / self.velocity_scale) if self.velocity_scale > 0 else value


@dataclass(frozen=True, kw_only=True)
class JointTrajectory:
    """The joints' angles and velocities of a pattern trajectory (SI), the reference of a scenario.

    Parameters
    ----------
    joint_names : tuple of str
        Joint order of the columns.
    time : ndarray, shape (n,)
        Sample instants [s], strictly increasing.
    angles : ndarray, shape (n, J)
        Joint angles θ [rad].
    velocities : ndarray, shape (n, J)
        Joint velocities θ' [rad/s].
    source : str
        The file it was read from (for messages).
    wrench_outputs : tuple of str
        Names of the planned closing-sole wrench columns (``<sole>_fx`` … ``<sole>_mz``), or none.
    wrenches : ndarray, shape (n, len(wrench_outputs))
        The planned closing-sole wrench minus the operating point's [N, N m].
    motor_velocities : ndarray, shape (n, J), optional
        The drives' motor velocities referred to the joints [rad/s] (the pattern's motor angles,
        differentiated), for the friction feedforward's sign; None: the joint velocities.
    """

    joint_names: tuple[str, ...]
    time: np.ndarray
    angles: np.ndarray
    velocities: np.ndarray
    source: str = ""
    wrench_outputs: tuple[str, ...] = ()
    wrenches: np.ndarray | None = None
    motor_velocities: np.ndarray | None = None

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=float)
        n, j = time.size, len(self.joint_names)
        angles = np.asarray(self.angles, dtype=float)
        velocities = np.asarray(self.velocities, dtype=float)
        for name, arr in (("joint_angles", angles), ("joint_velocities", velocities)):
            if arr.shape != (n, j):
                raise ScenarioError(f"{self.source}: {name} has shape {arr.shape}; expected ({n}, {j}) "
                                    "(samples by joints)")
            if not np.all(np.isfinite(arr)):
                raise ScenarioError(f"{self.source}: {name} holds a value that is not finite")
        wrenches = np.zeros((n, 0)) if self.wrenches is None else np.asarray(self.wrenches, dtype=float)
        if wrenches.shape != (n, len(self.wrench_outputs)) or not np.all(np.isfinite(wrenches)):
            raise ScenarioError(f"{self.source}: the planned wrenches have shape {wrenches.shape}; expected "
                                f"({n}, {len(self.wrench_outputs)}) finite values (samples by {list(self.wrench_outputs)})")
        if n < 2 or not np.all(np.diff(time) > 0) or not np.all(np.isfinite(time)):
            raise ScenarioError(f"{self.source}: time must hold at least 2 finite, strictly increasing "
                                f"instants [s], got {n} samples")
        object.__setattr__(self, "joint_names", tuple(str(s) for s in self.joint_names))
        object.__setattr__(self, "time", readonly(time))
        object.__setattr__(self, "angles", readonly(angles))
        object.__setattr__(self, "velocities", readonly(velocities))
        object.__setattr__(self, "wrench_outputs", tuple(str(s) for s in self.wrench_outputs))
        object.__setattr__(self, "wrenches", readonly(wrenches))
        if self.motor_velocities is not None:
            motor = np.asarray(self.motor_velocities, dtype=float)
            if motor.shape != (n, j) or not np.all(np.isfinite(motor)):
                raise ScenarioError(f"{self.source}: motor_velocities has shape {motor.shape}; expected ({n}, {j}) "
                                    "finite values (samples by joints)")
            object.__setattr__(self, "motor_velocities", readonly(motor))

    def outputs(self) -> tuple[str, ...]:
        """The outputs this trajectory gives a reference for: ``theta_<joint>`` then ``theta_<joint>_dot``.

        Returns
        -------
        tuple of str
            Angle outputs [rad] in the file's joint order, then the velocity outputs [rad/s], then
            the planned wrench outputs [N, N m] (if any), then the smooth signs of the velocities
            ``friction_<joint>`` [-] (a friction feedforward's references).
        """
        return (tuple(f"theta_{j}" for j in self.joint_names)
                + tuple(f"theta_{j}_dot" for j in self.joint_names) + self.wrench_outputs
                + tuple(FRICTION_REFERENCE_PREFIX + j for j in self.joint_names))

    def signal(self, output: str) -> TrajectorySignal:
        """The reference signal of ``output`` (see the module: the motion from the first sample).

        Parameters
        ----------
        output : str
            ``theta_<joint>`` (angle [rad]), ``theta_<joint>_dot`` (velocity [rad/s]) or a planned
            wrench output (:attr:`wrench_outputs`, [N] or [N m]).

        Returns
        -------
        TrajectorySignal
            r(t) = θ(t) − θ(t_0) [rad], or θ'(t) [rad/s] for a velocity, or the planned wrench's
            deviation [N, N m], linear between the samples.

        Raises
        ------
        ScenarioError
            For an output that is not one of :meth:`outputs`.
        """
        names = self.outputs()
        if output not in names:
            raise ScenarioError(f"{self.source}: the trajectory gives no reference for {output!r}; it has {list(names)}")
        k = names.index(output)
        j = len(self.joint_names)
        if k < j:
            column = self.angles[:, k]
            return TrajectorySignal(output=output, time=self.time, values=column, origin=float(column[0]))
        if k < 2 * j:
            return TrajectorySignal(output=output, time=self.time, values=self.velocities[:, k - j])
        if k < 2 * j + len(self.wrench_outputs):
            return TrajectorySignal(output=output, time=self.time, values=self.wrenches[:, k - 2 * j])
        velocities = self.velocities if self.motor_velocities is None else self.motor_velocities
        return TrajectorySignal(output=output, time=self.time, values=velocities[:, k - 2 * j - len(self.wrench_outputs)],
                                velocity_scale=FRICTION_VELOCITY_SCALE)

    @property
    def end_time(self) -> float:
        """The last sample instant [s]."""
        return float(self.time[-1])
