"""Helper of tests/test_sweep_cluster.py (not a test module): a target whose first sweep run kills its worker.

Dask workers load a sweep's target with the target's ``reload``; this one wraps
:func:`compliantctl.verifier.load_target` so that the first run on any worker (marked by
creating ``crash-marker`` beside the gain file, atomically: exactly one run dies) ends the
worker process with ``os._exit`` — as a segfault or the out-of-memory killer would — in the
middle of the sweep. Every later run works normally.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from compliantctl.verifier import load_target
from compliantctl.verify.scenarios.definition import VerifyTable

MARKER = "crash-marker"


@dataclass(frozen=True)
class CrashOnceTable(VerifyTable):
    """A verify table whose first ``scenario()`` lookup in a sweep run kills the process."""

    marker: str = ""

    def scenario(self, name):
        try:
            fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return super().scenario(name)
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os._exit(1)  # the worker dies with its batch unfinished


def crashing_reload(gain_file, scenario_file=None, *, plant_file=None):
    """:func:`load_target` with the crash-once table (the target's ``reload`` on the workers)."""
    target = load_target(gain_file, scenario_file, plant_file=plant_file)
    fields = {f: getattr(target.verify, f) for f in target.verify.__dataclass_fields__}
    table = CrashOnceTable(**fields, marker=str(Path(gain_file).with_name(MARKER)))
    return replace(target, verify=table, reload=crashing_reload)
