"""Read a pattern trajectory file (``.npz`` of :mod:`compliantctl.io.pattern_output`).

:func:`read_joint_trajectory` reads what a verification plays (``schema``, ``joint_names``,
``time``, ``joint_angles``, ``joint_velocities``); :func:`read_trajectory_configurations` the
free-flyer configurations of the legs (``configurations``, ``configuration_names``, ``time``),
for kinematics or a viewer. The file is opened with ``numpy.load(allow_pickle=False)``: nothing
in it runs as code.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._readonly import freeze_arrays
from ..errors import ScenarioError
from ..verify.scenarios.joint_trajectory import JointTrajectory
from .pattern_output import TRAJECTORY_SCHEMA

__all__ = ["read_joint_trajectory", "read_trajectory_configurations", "TrajectoryConfigurations"]

_NEEDED = ("schema", "joint_names", "time", "joint_angles", "joint_velocities")
_CONFIGURATIONS = ("schema", "time", "configurations", "configuration_names")


@dataclass(frozen=True, kw_only=True)
class TrajectoryConfigurations:
    """The legs' configurations along a pattern, as its trajectory file holds them.

    Attributes
    ----------
    names : tuple of str
        What each column holds (Q names): ``base_x|y|z`` [m], ``base_qx|qy|qz|qw`` (the base
        quaternion, Pinocchio's order), then the joints in the model's coordinate order [rad].
    time : ndarray, shape (n,)
        [s].
    configurations : ndarray, shape (n, Q)
        Pinocchio configurations q, base placed in the world.
    source : str
        The file read.
    """

    names: tuple[str, ...]
    time: np.ndarray
    configurations: np.ndarray
    source: str

    def __post_init__(self) -> None:
        freeze_arrays(self)


def _load(path: Path, needed: tuple[str, ...], said: str) -> dict[str, np.ndarray]:
    """The arrays ``needed`` of a trajectory ``.npz`` (schema checked), or a ScenarioError naming the file."""
    if path.suffix.lower() != ".npz":
        raise ScenarioError(f"{said}trajectory file {path}: expected a .npz written by compliantctl pattern")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in needed if k not in data.files]
            if missing:
                raise ScenarioError(f"{said}trajectory file {path}: no array(s) {missing}; expected a "
                                    f"{TRAJECTORY_SCHEMA} file (compliantctl pattern -o file.npz)")
            arrays = {k: data[k] for k in needed}
    except ScenarioError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ScenarioError(f"{said}trajectory file {path}: cannot be read as .npz ({exc})") from None
    schema = str(arrays.pop("schema"))
    if schema != TRAJECTORY_SCHEMA:
        raise ScenarioError(f"{said}trajectory file {path}: schema {schema!r}; expected {TRAJECTORY_SCHEMA!r}")
    return arrays


def _names(arrays: dict[str, np.ndarray], key: str, path: Path, said: str) -> tuple[str, ...]:
    names = arrays[key]
    if names.dtype.kind != "U" or names.ndim != 1:
        raise ScenarioError(f"{said}trajectory file {path}: {key} must be a 1-D array of text, got "
                            f"{names.dtype} of shape {names.shape}")
    return tuple(str(n) for n in names)


def read_joint_trajectory(path: str | Path, where: str = "") -> JointTrajectory:
    """The joint angles [rad] and velocities [rad/s] of a pattern trajectory file, with their times [s].

    Parameters
    ----------
    path : str or Path
        A ``.npz`` written by ``compliantctl pattern`` (schema
        ``compliantctl-pattern-trajectory/1``).
    where : str
        The file and key that named it (for messages).

    Returns
    -------
    JointTrajectory
        Joint names, sample times [s], angles [rad] and velocities [rad/s]; ``source`` is the path.

    Raises
    ------
    ScenarioError
        When the file is missing or not a trajectory ``.npz``, lacks an array, has another
        schema, or its arrays have inconsistent shapes (the message names the file).
    """
    path = Path(path)
    said = f"{where}: " if where else ""
    arrays = _load(path, _NEEDED, said)
    names = _names(arrays, "joint_names", path, said)
    try:
        return JointTrajectory(joint_names=names, time=arrays["time"],
                               angles=arrays["joint_angles"], velocities=arrays["joint_velocities"],
                               source=str(path))
    except ScenarioError:
        raise
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{said}trajectory file {path}: {exc}") from None


def read_trajectory_configurations(path: str | Path, where: str = "") -> TrajectoryConfigurations:
    """The legs' free-flyer configurations of a pattern trajectory file, with their names and times.

    Parameters
    ----------
    path : str or Path
        A ``.npz`` written by ``compliantctl pattern`` (schema ``compliantctl-pattern-trajectory/1``).
    where : str
        The file and key that named it (for messages).

    Returns
    -------
    TrajectoryConfigurations
        Column names, sample times [s] and configurations q (base position [m], quaternion,
        joint angles [rad]).

    Raises
    ------
    ScenarioError
        When the file is missing or not a trajectory ``.npz``, lacks an array (a file written
        before configurations were stored), has another schema, or its shapes disagree (the
        message names the file and the array).
    """
    path = Path(path)
    said = f"{where}: " if where else ""
    arrays = _load(path, _CONFIGURATIONS, said)
    names = _names(arrays, "configuration_names", path, said)
    time, configs = arrays["time"], arrays["configurations"]
    if time.dtype.kind != "f" or time.ndim != 1 or configs.dtype.kind != "f" or \
            configs.shape != (time.size, len(names)):
        raise ScenarioError(f"{said}trajectory file {path}: configurations must be float of shape "
                            f"(time samples, configuration names) = ({time.size}, {len(names)}), got "
                            f"{configs.dtype} of shape {configs.shape} (time {time.dtype} of shape {time.shape})")
    return TrajectoryConfigurations(names=names, time=time, configurations=configs, source=str(path))
