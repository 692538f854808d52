"""A sweep's table as files: Parquet (pyarrow, the ``tables`` extra) and CSV.

:meth:`compliantctl.verify.sweep.SweepResult.table` gives the columns (one row per run: its
index, the drawn parameter values in SI and as the sweep file wrote them, every metric,
pass/fail per check); this module encodes them. CSV needs nothing beyond Python; Parquet needs
``pyarrow`` (``pip install "compliantctl[tables]"``), and without it only the CSV is written
and the caller is told so. Read them back with ``pandas.read_parquet`` / ``pandas.read_csv``.

The encodings are bytes: the report writer puts them into the report directory it replaces
as a whole (:func:`compliantctl.io.atomic.replaced_directory`), so a table is never seen half
written.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Mapping, Sequence

__all__ = ["PARQUET_NAME", "CSV_NAME", "table_csv", "table_parquet", "sweep_table_files"]

PARQUET_NAME = "sweep.parquet"
CSV_NAME = "sweep.csv"


def _cell(value: Any) -> str:
    """A CSV cell: empty for None, a float by its shortest round-trip form (nan, inf as such)."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def table_csv(columns: Mapping[str, Sequence[Any]]) -> bytes:
    """The columns as CSV (UTF-8, a header row, ``\\n`` line ends).

    Parameters
    ----------
    columns : mapping of str to sequence
        Column name → values, all of one length (None: an empty cell).

    Returns
    -------
    bytes
        The file's content; floats written with ``repr`` read back to the same bits.
    """
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    names = list(columns)
    writer.writerow(names)
    n = len(next(iter(columns.values()))) if columns else 0
    for i in range(n):
        writer.writerow([_cell(columns[name][i]) for name in names])
    return out.getvalue().encode("utf-8")


def table_parquet(columns: Mapping[str, Sequence[Any]]) -> bytes | None:
    """The columns as a Parquet file, or None without pyarrow.

    Parameters
    ----------
    columns : mapping of str to sequence
        Column name → values, all of one length (None: a null).

    Returns
    -------
    bytes or None
        The file's content; None when ``pyarrow`` is not installed.
    """
    try:
        # pyarrow (the tables extra, optional): only when a sweep table is written
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table({name: list(values) for name, values in columns.items()}), sink)
    return sink.getvalue().to_pybytes()


def sweep_table_files(columns: Mapping[str, Sequence[Any]]) -> tuple[dict[str, bytes], str]:
    """The files of a sweep's table by name, and a note when the Parquet file could not be made.

    Parameters
    ----------
    columns : mapping of str to sequence
        :meth:`~compliantctl.verify.sweep.SweepResult.table`.

    Returns
    -------
    files : dict of str to bytes
        ``sweep.csv`` and, with pyarrow, ``sweep.parquet``.
    note : str
        ``""``, or why there is no Parquet file and how to get one.
    """
    files = {CSV_NAME: table_csv(columns)}
    parquet = table_parquet(columns)
    if parquet is None:
        return files, (f"pyarrow is not installed: the sweep table was written as {CSV_NAME} only; "
                       f"pip install \"compliantctl[tables]\" for {PARQUET_NAME}")
    files[PARQUET_NAME] = parquet
    return files, ""
