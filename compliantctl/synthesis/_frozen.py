"""Read-only arrays for the frozen result objects of the synthesis (models are immutable)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

__all__ = ["freeze_arrays"]


def freeze_arrays(obj) -> None:
    """Replace every ndarray field of the dataclass ``obj`` by a read-only copy."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            arr = np.array(value)
            arr.setflags(write=False)
            object.__setattr__(obj, f.name, arr)
