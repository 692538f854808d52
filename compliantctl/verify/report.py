"""The verification report directory: ``metrics.json``, PNG plots, ``summary.md`` and ``summary.html``.

Layout of ``DIR``::

    metrics.json                 every metric, check and verdict (schema compliantctl-verify-report/1)
    summary.md, summary.html     one table per scenario: check, value, limit, pass/fail
    <scenario>-tracking.png      references vs responses (and the linear prediction)
    <scenario>-torques.png       transmitted gearbox torques vs the catalog limits
    <scenario>-currents.png      winding currents vs the motors' peak currents
    <scenario>-commands.png      control effort: computed commands, terminal voltages, supply
    sweep.png                    (with a sweep) worst check ratio vs the first swept parameter
    <scenario>-run<i>-*.png      (with a sweep) the worst run, replayed in full

The directory is replaced as a whole (:func:`compliantctl.io.atomic.replaced_directory`): the
report is written into a sibling ``.DIR.tmp-<pid>-XXXX`` and swapped in for ``DIR`` when
complete, so an interrupted or killed run leaves the previous report whole, and a finished run
leaves no stale plot of an earlier one. The JSON is deterministic for a given run (sorted keys;
no wall times), so two runs can be diffed.
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from ..errors import ScenarioError
from ..io.atomic import replaced_directory
from .metrics import to_jsonable

__all__ = ["REPORT_SCHEMA", "write_report", "report_document", "overall_verdict", "PLOTS"]

REPORT_SCHEMA = "compliantctl-verify-report/1"

#: Plot file suffix → plotting function name in :mod:`compliantctl.plotting.verify_plots`.
PLOTS = {"tracking": "plot_tracking", "torques": "plot_torques", "currents": "plot_currents",
         "commands": "plot_commands"}


def _write(path: Path, write: Callable[[Any], None], mode: str = "w") -> None:
    """One file of the (temporary) report directory, flushed to disk before the swap."""
    with open(path, mode, **({"encoding": "utf-8"} if "b" not in mode else {})) as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())


def _events(trajectory: Any, limit: int = 50) -> list[dict[str, Any]]:
    return [{"time": e.time, "kind": e.kind, "signal": e.signal, "duration": e.duration, "detail": e.detail}
            for e in tuple(getattr(trajectory, "events", ()))[:limit]]


def _run_document(run: Any) -> dict[str, Any]:
    d = run.definition
    return {
        "name": d.name, "description": d.description, "duration": d.duration, "seed": d.seed,
        "passed": run.passed,
        "parameter_changes": [c.describe() for c in d.parameter_changes],
        "nonlinear": dict(d.nonlinear), "sensors": dict(d.sensors),
        "spec": to_jsonable(d.spec),
        "metrics": to_jsonable(run.metrics),
        "checks": to_jsonable(run.verdict.checks),
        "events": _events(run.trajectory),
        "integration": {"sample_time": run.trajectory.sample_time, "step": run.trajectory.step},
    }


def overall_verdict(result: Any, sweep: Any = None) -> str:
    """The verdict of a verification and its optional sweep.

    Parameters
    ----------
    result : VerificationResult
    sweep : SweepResult, optional

    Returns
    -------
    str
        ``"FAIL"`` when a scenario fails or the sweep fails whatever its lost runs would
        give, ``"INCONCLUSIVE"`` when sweep runs were lost and the finished ones do not
        decide, else ``"PASS"``.
    """
    if not result.passed or (sweep is not None and sweep.verdict == "fail"):
        return "FAIL"
    if sweep is not None and sweep.verdict == "inconclusive":
        return "INCONCLUSIVE"
    return "PASS"


def report_document(result: Any, sweep: Any = None, worst: Any = None) -> dict[str, Any]:
    """The ``metrics.json`` document of a :class:`~compliantctl.verify.runner.VerificationResult`.

    ``worst`` is the replayed worst sweep run (a ScenarioRun), reported under ``sweep.worst_run``.
    """
    target = result.target
    scenarios = [_run_document(run) for run in result.runs]
    doc: dict[str, Any] = {
        "schema": REPORT_SCHEMA, "toolbox_version": __version__,
        "gain_file": str(target.gain_file) if target.gain_file else None,
        "plant": target.model.name, "plant_file": str(target.plant_file) if target.plant_file else None,
        "scenarios_from": target.scenario_origin, "notes": list(target.notes),
        "passed": result.passed and (sweep is None or sweep.passed),
        "verdict": overall_verdict(result, sweep).lower(),
        "scenarios": scenarios,
    }
    if sweep is not None:
        doc["sweep"] = sweep.to_document()
        if worst is not None:
            doc["sweep"]["worst_run"] = _run_document(worst)
    return to_jsonable(doc)


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _rows(run: Any) -> list[tuple[str, str, str, str, str]]:
    return [(c.name, _fmt(c.value), _fmt(c.threshold), "pass" if c.passed else "FAIL", c.reason)
            for c in run.verdict.checks]


def _markdown(result: Any, sweep: Any, plots: dict[str, list[str]], worst: Any = None) -> str:
    verdict = overall_verdict(result, sweep)
    lines = [f"# Verification of {result.target.gain_file or result.target.model.name}: {verdict}", "",
             f"Plant `{result.target.model.name}`; scenarios from {result.target.scenario_origin}.", ""]
    lines += [f"- note: {n}" for n in result.target.notes]
    for run in result.runs:
        lines += _markdown_run(run, plots, "##")
    if sweep is not None:
        lines += ["", "## Sweep", "", "```", sweep.summary_text(), "```"]
        if plots.get("sweep"):
            lines += ["", "![sweep](sweep.png)"]
        if worst is not None:
            lines += _markdown_run(worst, plots, "### Worst run replayed:")
    return "\n".join(lines) + "\n"


def _markdown_run(run: Any, plots: dict[str, list[str]], heading: str) -> list[str]:
    name = run.definition.name
    desc = f" — {run.definition.description}" if run.definition.description else ""
    lines = ["", f"{heading} {name}: {'pass' if run.passed else 'FAIL'}{desc}", ""]
    if run.definition.parameter_changes:
        lines += ["Parameter changes: " + ", ".join(c.describe() for c in run.definition.parameter_changes), ""]
    lines += ["| check | value | limit | result | reason |", "|---|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in _rows(run)]
    if plots.get(name):
        lines.append("")
        lines += [f"![{p}]({p})" for p in plots[name]]
    return lines


def _html_run(run: Any, plots: dict[str, list[str]], tag: str, prefix: str) -> list[str]:
    e = html.escape
    name = run.definition.name
    word = "pass" if run.passed else "FAIL"
    parts = [f"<{tag}>{e(prefix + name)}: <span class='{word}'>{word}</span></{tag}><p>{e(run.definition.description)}</p>",
             "<table><tr><th>check</th><th>value</th><th>limit</th><th>result</th><th>reason</th></tr>"]
    parts += [f"<tr><td>{e(a)}</td><td>{e(b)}</td><td>{e(c)}</td><td class='{e(d)}'>{e(d)}</td><td>{e(r)}</td></tr>"
              for a, b, c, d, r in _rows(run)]
    parts.append("</table>")
    parts += [f"<img src='{e(p)}' alt='{e(p)}'>" for p in plots.get(name, [])]
    return parts


def _html(result: Any, sweep: Any, plots: dict[str, list[str]], worst: Any = None) -> str:
    verdict = overall_verdict(result, sweep)
    e = html.escape
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>compliantctl verify</title>",
             "<style>body{font-family:sans-serif;max-width:60em;margin:auto}td,th{border:1px solid #ccc;"
             "padding:2px 6px}table{border-collapse:collapse}.FAIL{color:#b00;font-weight:bold}"
             ".pass{color:#070}img{max-width:100%}</style></head><body>",
             f"<h1>Verification of {e(str(result.target.gain_file or result.target.model.name))}: "
             f"<span class='{'pass' if verdict == 'PASS' else 'FAIL'}'>{verdict}</span></h1>",
             f"<p>Plant <code>{e(result.target.model.name)}</code>; scenarios from {e(result.target.scenario_origin)}.</p>"]
    parts += [f"<p>note: {e(n)}</p>" for n in result.target.notes]
    for run in result.runs:
        parts += _html_run(run, plots, "h2", "")
    if sweep is not None:
        parts.append(f"<h2>Sweep</h2><pre>{e(sweep.summary_text())}</pre>")
        if plots.get("sweep"):
            parts.append("<img src='sweep.png' alt='sweep'>")
        if worst is not None:
            parts += _html_run(worst, plots, "h3", "Worst run replayed: ")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_report(result: Any, directory: str | Path, *, sweep: Any = None, worst: Any = None,
                 plots: bool = True) -> Path:
    """Write the report of ``result`` (and of an optional sweep) into ``directory``.

    Parameters
    ----------
    result : VerificationResult
    directory : path
        Created if missing; an earlier report there is replaced as a whole once the new one
        is complete (nothing else should live in it: it is replaced, not merged).
    sweep : SweepResult, optional
    worst : ScenarioRun, optional
        The worst sweep run replayed in full (:func:`compliantctl.verify.sweep.replay`): its
        checks and plots join the sweep section.
    plots : bool
        Draw the PNG plots (matplotlib, Agg backend).

    Returns
    -------
    Path
        The directory.
    """
    directory = Path(directory)
    _check_replaceable(directory)
    try:
        with replaced_directory(directory) as building:
            _write_files(building, result, sweep, worst, plots)
    except OSError as exc:
        raise ScenarioError(f"report directory {directory}: cannot write it ({exc.strerror or exc}); any "
                            "previous report there is unchanged") from None
    return directory


def _is_report_file(name: str) -> bool:
    return (name in ("metrics.json", "summary.md", "summary.html") or name.endswith(".png")
            or (name.startswith(".") and name.endswith(".tmp")))


def _check_replaceable(directory: Path) -> None:
    """Refuse to replace a directory that holds anything but an earlier report (``--report ~``)."""
    if not directory.is_dir():
        if directory.exists():
            raise ScenarioError(f"report directory {directory}: exists and is not a directory; give a directory path")
        return
    names = [p.name for p in directory.iterdir()]
    if not names or all(_is_report_file(n) for n in names):
        return
    try:
        schema = json.loads((directory / "metrics.json").read_text(encoding="utf-8")).get("schema", "")
    except (OSError, ValueError, AttributeError):
        schema = ""
    if str(schema).startswith(REPORT_SCHEMA.split("/")[0] + "/"):
        return
    other = sorted(n for n in names if not _is_report_file(n))[:3]
    raise ScenarioError(f"report directory {directory}: holds files that are not a compliantctl report "
                        f"({', '.join(other)}...); the report replaces the whole directory, so give a new or "
                        "an earlier report's directory")


def _write_files(directory: Path, result: Any, sweep: Any, worst: Any, plots: bool) -> None:
    drawn: dict[str, list[str]] = {}
    if plots:
        import matplotlib
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        from ..plotting import verify_plots
        for run in tuple(result.runs) + ((worst,) if worst is not None else ()):
            names = []
            for suffix, fn_name in PLOTS.items():
                fig = getattr(verify_plots, fn_name)(run)
                fname = f"{run.definition.name}-{suffix}.png"
                _write(directory / fname, lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=110), "wb")
                plt.close(fig)
                names.append(fname)
            drawn[run.definition.name] = names
        if sweep is not None and sweep.parameters:
            fig = verify_plots.plot_sweep(sweep)
            _write(directory / "sweep.png", lambda fh: fig.savefig(fh, format="png", dpi=110), "wb")
            plt.close(fig)
            drawn["sweep"] = ["sweep.png"]
    doc = report_document(result, sweep, worst)
    _write(directory / "metrics.json", lambda fh: fh.write(json.dumps(doc, indent=2, sort_keys=True) + "\n"))
    _write(directory / "summary.md", lambda fh: fh.write(_markdown(result, sweep, drawn, worst)))
    _write(directory / "summary.html", lambda fh: fh.write(_html(result, sweep, drawn, worst)))
