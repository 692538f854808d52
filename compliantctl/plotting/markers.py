"""Resonance and anti-resonance markers: what a Bode plot needs from the analysis results."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

__all__ = ["Marker", "channel_markers"]

_KINDS = {"resonance": "resonance", "peak": "resonance", "anti-resonance": "anti-resonance",
          "antiresonance": "anti-resonance", "anti_resonance": "anti-resonance", "notch": "anti-resonance"}


@dataclass(frozen=True)
class Marker:
    """A peak or notch of one channel.

    Attributes
    ----------
    output, input : str
        The channel.
    frequency_hz : float
        Where it is [Hz].
    magnitude : float
        |G| there (absolute, SI).
    kind : {"resonance", "anti-resonance"}
    """

    output: str
    input: str
    frequency_hz: float
    magnitude: float
    kind: str


def _as_marker(item: Any) -> Marker:
    if isinstance(item, Marker):
        return item
    kind = _KINDS.get(str(getattr(item, "kind", "")).lower())
    if kind is None:
        raise TypeError(f"marker: {item!r} has no kind 'resonance' or 'anti-resonance'")
    freq = getattr(item, "frequency_hz", None)
    if freq is None:
        freq = getattr(item, "frequency")
    mag = getattr(item, "magnitude", None)
    if mag is None:
        mag = 10.0 ** (float(getattr(item, "height_db")) / 20.0)
    return Marker(output=item.output, input=item.input, frequency_hz=float(freq), magnitude=float(mag), kind=kind)


def _flatten(items: Iterable[Any]) -> Iterable[Any]:
    for item in items:
        inner = getattr(item, "features", None)
        if inner is None and not hasattr(item, "kind"):
            inner = [*getattr(item, "resonances", ()), *getattr(item, "anti_resonances", ())]
        if inner is not None and not isinstance(item, Marker):
            yield from _flatten(inner)
        else:
            yield item


def channel_markers(items: Iterable[Any], output: str, input_: str) -> list[Marker]:
    """The markers of channel (output, input) among ``items``.

    ``items`` holds :class:`Marker` objects or the analysis' resonance results (anything with
    ``output``, ``input``, ``kind``, a frequency in Hz and a magnitude, or a collection of
    them).
    """
    return [m for m in map(_as_marker, _flatten(items)) if m.output == output and m.input == input_]
