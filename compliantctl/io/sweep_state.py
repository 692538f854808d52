"""The partial state of a resumable sweep: its finished batches, kept beside the report directory.

``compliantctl verify GAINS --sweep N --report DIR`` stores every finished batch of runs in
``.DIR.sweep-partial/`` (a sibling of ``DIR``: the report directory itself is only ever
replaced whole, at the end). ``--resume`` reads them back and runs only the missing indices;
the report is then the one an uninterrupted sweep writes. Once the report is written the
partial state is removed.

Layout: ``manifest.json`` holds the sweep's identity (a digest of the gain, scenario and plant
files, the sweep table and the run count, :func:`compliantctl.verifier.sweep_identity`), and one
``batch-<first index>.json`` per finished batch holds its runs
(:meth:`~compliantctl.verify.sweep.SweepRun.to_record`). Every file is written atomically, so an
interrupted sweep leaves whole batches only. Nothing in these files runs as code: they are
JSON, and each run read back is checked to be the planned run of its index
(:func:`~compliantctl.verify.sweep.run_sweep`).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Iterable

from ..errors import ScenarioError
from ..verify.sweep import SweepRun
from .atomic import write_bytes_atomic

__all__ = ["SweepState", "partial_directory"]

_MANIFEST = "manifest.json"
_FORMAT = "compliantctl-sweep-partial/1"


def partial_directory(report_directory: str | Path) -> Path:
    """Where the partial state of the sweep reported in ``report_directory`` lives.

    Parameters
    ----------
    report_directory : str or Path
        The sweep's report directory (``--report DIR``).

    Returns
    -------
    Path
        ``.DIR.sweep-partial`` beside it.
    """
    report = Path(report_directory).absolute()
    return report.parent / f".{report.name}.sweep-partial"


class SweepState:
    """The finished batches of one sweep, on disk.

    Parameters
    ----------
    report_directory : str or Path
        The sweep's report directory; the state lives beside it (:func:`partial_directory`).
    identity : str
        What the runs belong to (:func:`compliantctl.verifier.sweep_identity`): runs stored
        under another identity are never resumed.
    """

    def __init__(self, report_directory: str | Path, identity: str):
        self.directory = partial_directory(report_directory)
        self.identity = str(identity)

    def start(self) -> None:
        """Begin a fresh sweep: forget any stored runs and record this sweep's identity."""
        self.remove()
        self.directory.mkdir(parents=True)
        write_bytes_atomic(self.directory / _MANIFEST, json.dumps(
            {"format": _FORMAT, "identity": self.identity}, sort_keys=True).encode("utf-8"))

    def load(self) -> tuple[SweepRun, ...]:
        """The runs stored for this sweep, by index (none when there is no partial state).

        Returns
        -------
        tuple of SweepRun
            The finished runs of earlier attempts, in index order.

        Raises
        ------
        ScenarioError
            When the partial state belongs to another sweep (other files, table or run count),
            or a stored file is not what this module writes.
        """
        manifest = self.directory / _MANIFEST
        if not manifest.is_file():
            return ()
        doc = self._read(manifest)
        if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
            raise ScenarioError(f"{manifest}: not a compliantctl sweep state (expected format {_FORMAT!r}); "
                                f"remove {self.directory} or run without --resume")
        if doc.get("identity") != self.identity:
            raise ScenarioError(f"{self.directory}: the interrupted sweep stored there was run with other gain, "
                                "scenario or plant files, another [verify.sweep] table or another run count; "
                                "run the same command again, or without --resume to start over")
        runs: dict[int, SweepRun] = {}
        for path in sorted(self.directory.glob("batch-*.json")):
            records = self._read(path)
            if not isinstance(records, list):
                raise ScenarioError(f"{path}: expected a list of sweep runs; remove {self.directory} or run without "
                                    "--resume")
            for record in records:
                if not isinstance(record, dict):
                    raise ScenarioError(f"{path}: expected sweep run records (tables), got {str(record)[:80]!r}")
                run = SweepRun.from_record(record)
                runs[run.index] = run
        return tuple(runs[i] for i in sorted(runs))

    def save(self, runs: Iterable[SweepRun]) -> None:
        """Store one finished batch (atomically: a batch is stored whole or not at all).

        Parameters
        ----------
        runs : iterable of SweepRun
            The batch's finished runs (nothing is written for none).
        """
        runs = sorted(runs, key=lambda r: r.index)
        if not runs:
            return
        # keys in their order (the parameters and metrics keep the file's order); NaN, Infinity kept
        data = json.dumps([r.to_record() for r in runs]).encode("utf-8")
        write_bytes_atomic(self.directory / f"batch-{runs[0].index:09d}.json", data)

    def remove(self) -> None:
        """Delete the partial state (after the report is written, or to start over)."""
        shutil.rmtree(self.directory, ignore_errors=True)

    def _read(self, path: Path):
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ScenarioError(f"{path}: cannot read the stored sweep runs ({exc}); remove {self.directory} or "
                                "run without --resume") from None
