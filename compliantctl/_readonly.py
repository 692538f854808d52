"""Read-only arrays: the one helper behind every immutable model and result object."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

__all__ = ["readonly", "freeze_arrays"]


def readonly(a: Any, dtype: Any = float, shape: tuple[int, ...] | None = None, *, copy: bool = True) -> np.ndarray:
    """A read-only copy of ``a`` as an array of ``dtype`` (None keeps it), reshaped to ``shape``.

    ``copy=False`` freezes a freshly computed array in place (no copy of a large result).
    """
    arr = np.array(a, dtype=dtype) if copy else np.asarray(a, dtype=dtype)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


def freeze_arrays(obj: Any) -> None:
    """Replace every ndarray field of the dataclass ``obj`` by a read-only copy (in ``__post_init__``)."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            object.__setattr__(obj, f.name, readonly(value, dtype=None))
