"""One recorded quantity of a hybrid run, sample by sample or a compiled chunk's block at a time.

The simulator records ~18,000 samples of 13 quantities on the 4-step walk, most of them in
blocks of a compiled chunk's steps. Kept as a list of per-sample rows, each block was split into
rows and the rows stacked again at the end (0.04-0.05 s of the walk's 0.7 s, docs/hybrid.md,
"Speed"); here a block stays one array and the run's array is one concatenation.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RecordedRows"]


class RecordedRows:
    """A growing column of samples: single rows (:meth:`append`) and blocks (:meth:`extend`).

    The last sample can be read and replaced (``rows[-1]``, ``rows[-1] = value``); :meth:`array`
    returns all of them stacked, in order. Rows are kept as given (not copied).
    """

    def __init__(self) -> None:
        self._blocks: list = []  # arrays of shape (k, ...) and lists of single rows
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def append(self, row) -> None:
        """Record one sample.

        Parameters
        ----------
        row : scalar, str or ndarray
            The sample (any unit: the quantity's).
        """
        if not self._blocks or not isinstance(self._blocks[-1], list):
            self._blocks.append([])
        self._blocks[-1].append(row)
        self._size += 1

    def extend(self, block) -> None:
        """Record a block of samples, first axis the samples.

        Parameters
        ----------
        block : ndarray or iterable
            Shape (k, ...) (an iterable of rows is turned into one array).
        """
        if not isinstance(block, np.ndarray):
            block = np.asarray(list(block))
        if len(block):
            self._blocks.append(block)
            self._size += len(block)

    def _last(self):
        if not self._size:
            raise IndexError("no sample recorded yet")
        return self._blocks[-1]

    def __getitem__(self, index: int):
        if index != -1:
            raise IndexError(f"only the last sample (-1) can be read while recording, got {index}")
        return self._last()[-1]

    def __setitem__(self, index: int, value) -> None:
        if index != -1:
            raise IndexError(f"only the last sample (-1) can be replaced while recording, got {index}")
        last = self._last()
        if isinstance(last, list):
            last[-1] = value
        else:
            self._blocks[-1] = last[:-1]
            self._blocks.append([value])

    def array(self) -> np.ndarray:
        """All samples stacked (the first axis the samples, in the order recorded).

        Returns
        -------
        ndarray
            Shape (len(self), ...).
        """
        parts = [np.asarray(b) for b in self._blocks if len(b)]
        if not parts:
            return np.array([])
        return np.concatenate(parts) if len(parts) > 1 else np.array(parts[0])
