"""Read-only arrays for the frozen result objects of the synthesis (models are immutable)."""

from __future__ import annotations

from .._readonly import freeze_arrays

__all__ = ["freeze_arrays"]
