"""What a sweep's report plots show, as data: every swept parameter by pass/fail, every check's spread.

:func:`parameter_scatter` gives the runs' parameter values as the sweep file wrote them (factors
of the nominal value, or the file's unit) with each run's pass/fail, for a scatter matrix over
every swept parameter; :func:`check_spreads` gives, per check, the value / threshold of every
run (the threshold is 1), for the distributions against their thresholds. The plotting room
draws them (:func:`compliantctl.plotting.verify_plots.plot_sweep_matrix`,
:func:`~compliantctl.plotting.verify_plots.plot_sweep_checks`); the tests read these objects.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._readonly import readonly

__all__ = ["ParameterScatter", "CheckSpread", "parameter_scatter", "check_spreads"]


@dataclass(frozen=True)
class ParameterScatter:
    """The finished runs of a sweep over its swept parameters.

    Attributes
    ----------
    parameters : tuple of str
        Swept parameter paths, in the sweep table's order.
    labels : tuple of str
        Axis label of each: ``"<path> [x nominal]"``, ``"<path> [<unit>]"`` or ``"<path> [SI]"``.
    values : ndarray, shape (runs, parameters)
        Each run's values as written (SI value / :meth:`SweepResult.as_written` scale).
    passed : ndarray of bool, shape (runs,)
        The run passed every check.
    indices : ndarray of int, shape (runs,)
        Run indices.
    """

    parameters: tuple[str, ...]
    labels: tuple[str, ...]
    values: np.ndarray
    passed: np.ndarray
    indices: np.ndarray


@dataclass(frozen=True)
class CheckSpread:
    """One check over the finished runs of a sweep that have it.

    Attributes
    ----------
    check : str
        Check name (``"torque[series1]"``).
    ratios : ndarray, shape (runs,)
        Value / threshold per run [-]: above 1 fails; inf where a figure was not reached.
    passed : ndarray of bool, shape (runs,)
        The check passed in that run.
    indices : ndarray of int, shape (runs,)
        Run indices.
    """

    check: str
    ratios: np.ndarray
    passed: np.ndarray
    indices: np.ndarray

    @property
    def failed_runs(self) -> int:
        """Runs in which this check failed."""
        return int(np.count_nonzero(~self.passed))


def parameter_scatter(sweep: Any) -> ParameterScatter:
    """The finished runs of ``sweep`` over every swept parameter, as the file wrote them.

    Parameters
    ----------
    sweep : SweepResult
        A sweep's result.

    Returns
    -------
    ParameterScatter
        Values as written (see :meth:`~compliantctl.verify.sweep.SweepResult.as_written`),
        pass/fail and index of every finished run, in index order.
    """
    params = tuple(sweep.parameters)
    scales = [sweep.as_written(p) for p in params]
    runs = [r for r in sweep.runs if all(p in r.values for p in params)]
    values = np.array([[r.values[p] / scale for p, (scale, _) in zip(params, scales)] for r in runs],
                      dtype=float).reshape(len(runs), len(params))
    return ParameterScatter(parameters=params, labels=tuple(f"{p} [{unit}]" for p, (_, unit) in zip(params, scales)),
                            values=readonly(values),
                            passed=readonly(np.array([r.passed for r in runs], dtype=bool), None),
                            indices=readonly(np.array([r.index for r in runs], dtype=int), None))


def check_spreads(sweep: Any) -> tuple[CheckSpread, ...]:
    """Every check's value / threshold over the finished runs of ``sweep`` that have it.

    Parameters
    ----------
    sweep : SweepResult
        A sweep's result (its runs carry their ``ratios`` and ``checks``).

    Returns
    -------
    tuple of CheckSpread
        One per check, in the order the checks first appear in the runs.
    """
    names: dict[str, None] = {}
    for r in sweep.runs:
        names.update(dict.fromkeys(r.ratios))
    out = []
    for name in names:
        runs = [r for r in sweep.runs if name in r.ratios]
        out.append(CheckSpread(check=name, ratios=readonly(np.array([r.ratios[name] for r in runs], dtype=float)),
                               passed=readonly(np.array([r.checks.get(name, True) for r in runs], dtype=bool), None),
                               indices=readonly(np.array([r.index for r in runs], dtype=int), None)))
    return tuple(out)
