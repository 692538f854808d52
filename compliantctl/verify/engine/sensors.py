"""Sampled measurements: encoder quantisation and seeded noise.

A measurement is a plant output sampled at the controller's instants. Angles read by an
encoder are quantised to whole counts by rounding (the operating point sits in the middle
of a count, so the error is zero-mean, within ±q/2); Gaussian noise is added before the
quantisation. A motor-shaft encoder of c counts per revolution measures a motor coordinate
(reflected to the joint through N) with the quantum q = 2π/(c·|N|).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...plants.model import CompliantModel
from ..scenarios.scenario import SensorOptions

__all__ = ["SensorModel", "sensor_model", "draw_noise", "quantize"]

_NOISE_FIELD = {"rad": "angle_noise_std", "rad/s": "velocity_noise_std", "N*m": "torque_noise_std",
                "N": "torque_noise_std", "A": "current_noise_std"}


@dataclass(frozen=True)
class SensorModel:
    """Per measurement: quantum [unit] (0 = none) and noise standard deviation [unit]."""

    names: tuple[str, ...]
    quanta: np.ndarray
    noise_std: np.ndarray


def sensor_model(model: CompliantModel, names: tuple[str, ...], options: SensorOptions) -> SensorModel:
    """The quantum and noise of each measured output ``names`` of ``model``.

    Parameters
    ----------
    model : CompliantModel
        Gives units, drive coordinates and ratios.
    names : tuple of str
        Measured output names (the controller's measurement inputs).
    options : SensorOptions
        Encoder counts and noise levels; with ``quantization`` off no output is quantised.

    Returns
    -------
    SensorModel
        Per name: the quantum (angles [rad] only: 2π/(c·|N|) for a motor coordinate read by
        the motor encoder, 2π/c otherwise; 0 = none) and the noise standard deviation of its
        unit (angle [rad], velocity [rad/s], torque [N m] or force [N], current [A]; 0 for
        other units).
    """
    units = model.signal_units()
    motor_coords = {model.coordinates[c]: model.drives[j] for j, c in enumerate(model.drive_coordinates)}
    quanta, noise = [], []
    for name in names:
        unit = units.get(name, "")
        motor_ratio = motor_coords[name].ratio if name in motor_coords else None
        quanta.append(options.encoder_quantum(name, motor_ratio=motor_ratio) if unit == "rad" else 0.0)
        noise.append(float(getattr(options, _NOISE_FIELD[unit])) if unit in _NOISE_FIELD else 0.0)
    return SensorModel(tuple(names), np.array(quanta), np.array(noise))


def draw_noise(sensors: SensorModel, n_samples: int, seed: int) -> np.ndarray:
    """Noise of every measurement at every sample, shape (n_samples, n_measurements).

    Parameters
    ----------
    sensors : SensorModel
        Noise standard deviation of each measurement.
    n_samples : int
        Number of samples.
    seed : int
        Seed of ``numpy.random.default_rng``: the same seed gives the same noise.

    Returns
    -------
    ndarray, shape (n_samples, len(sensors.names))
        Zero-mean Gaussian noise, each column in its measurement's unit; read-only (the
        draws of the last few (seed, size, levels) are kept: every run of a sweep's scenario
        has the same seed and levels, so the same noise).
    """
    key = (int(seed), int(n_samples), len(sensors.names), np.asarray(sensors.noise_std, dtype=float).tobytes())
    known = _NOISE.get(key)
    if known is None:
        rng = np.random.default_rng(seed)
        known = rng.standard_normal((n_samples, len(sensors.names))) * sensors.noise_std
        known.setflags(write=False)
        if len(_NOISE) >= 8:
            _NOISE.pop(next(iter(_NOISE)))
        _NOISE[key] = known
    return known


#: Noise draws by (seed, samples, measurements, levels), oldest first; bounded.
_NOISE: dict[tuple, np.ndarray] = {}


def quantize(y, quantum, floor=np.floor):
    """Round ``y`` to whole multiples of ``quantum`` (``quantum`` 0: unchanged).

    Parameters
    ----------
    y : float, ndarray or casadi expression
        Value to quantise (any unit).
    quantum : float, ndarray or casadi expression
        Quantum q (unit of ``y``); a Python number 0 returns ``y`` unchanged, an array must
        have no zeros.
    floor : callable
        Floor function for the type of ``y`` (``numpy.floor`` or ``casadi.floor``).

    Returns
    -------
    float, ndarray or casadi expression
        q·⌊y/q + ½⌋: the nearest multiple of q (halves round up), error within ±q/2.
    """
    if isinstance(quantum, (int, float)) and quantum == 0:
        return y
    return floor(y / quantum + 0.5) * quantum
