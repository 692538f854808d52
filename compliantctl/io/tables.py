"""Typed, strict reading of TOML tables (plant, design and scenario files).

A :class:`Table` hands out values by key, converting units and checking ranges, and remembers
which keys were read: :meth:`Table.finish` makes every key that nobody asked for an error
(a typo must never be silently ignored). Messages name the file, the key path, the value and
what was expected.

Files are UTF-8; a leading byte-order mark (``EF BB BF``, written by some Windows editors) is
dropped. A "did you mean" hint names the closest known key when it is close enough
(:data:`HINT_CUTOFF`), and a required key that is missing while a close misspelling of it
is present is reported as that unknown key first (docs/input-files.md).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any, Callable, Iterable

from .units import to_si

__all__ = ["Table", "read_toml", "MISSING", "HINT_CUTOFF", "closest_key"]

#: Similarity (difflib ratio) a known key needs to be offered as "did you mean": 0.8 takes a
#: dropped, doubled or swapped letter ('inertai', 'gear_stifness') and leaves out keys that
#: only share a suffix ('cable_stiffness' for 'gear_stiffness' scores 0.76).
HINT_CUTOFF = 0.8


def closest_key(word: str, candidates: Iterable[str]) -> str | None:
    """The candidate most like ``word`` (difflib ratio >= :data:`HINT_CUTOFF`), else None."""
    close = difflib.get_close_matches(word, sorted(set(candidates)), n=1, cutoff=HINT_CUTOFF)
    return close[0] if close else None


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()


def read_toml(path: str | Path, error: Callable[[str], Exception], what: str = "file") -> dict[str, Any]:
    """Parse a TOML file (never executes anything); errors become ``error`` with the path."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a leading UTF-8 byte-order mark is dropped
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: {what} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                    "save it as UTF-8") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc})") from None
    try:
        return tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer of more than 4300 digits
        raise error(f"{path}: not valid TOML ({exc})") from None
    except (RecursionError, MemoryError):  # tomllib recurses once per level of [ and {
        raise error(f"{path}: not valid TOML (arrays or inline tables nested too deep)") from None


class Table:
    """A TOML table read key by key.

    Parameters
    ----------
    data : dict
        The parsed table.
    source : str
        File name for messages.
    path : str
        Key path of this table (``""`` for the top level, ``"drive"``, ``"actuator1.cable"``).
    error : callable
        Exception class raised on bad input.
    """

    def __init__(self, data: Any, source: str, path: str, error: Callable[[str], Exception]):
        if not isinstance(data, dict):
            raise error(f"{source}: [{path}] expected a table, got {data!r}")
        self.data, self.source, self.path, self.error = data, source, path, error
        self._used: set[str] = set()
        self._known: set[str] = set()  # keys the reader asked about (for hints), read or not

    # ------------------------------------------------------------------ helpers
    def where(self, key: str) -> str:
        """``file: [table] key`` for messages."""
        return f"{self.source}: [{self.path}] {key}" if self.path else f"{self.source}: {key}"

    def fail(self, key: str, message: str) -> Exception:
        """An error about ``key`` (raise it)."""
        return self.error(f"{self.where(key)}: {message}")

    def __contains__(self, key: str) -> bool:
        self._known.add(key)
        return key in self.data

    def keys(self) -> Iterable[str]:
        return self.data.keys()

    def _get(self, key: str, default: Any) -> Any:
        self._used.add(key)
        if key in self.data:
            return self.data[key]
        if default is MISSING:
            raise self.missing((key,))
        return default

    def missing(self, keys: tuple[str, ...], explanation: str = "") -> Exception:
        """The error for a required key ``keys[0]`` (or one of ``keys``) that is absent (raise it).

        A key present in the file that nobody has read and that is close to one of ``keys``
        is most likely its misspelling: it is reported first, as unknown, with the hint.
        """
        self._known.update(keys)
        read = self._used | self._known
        typos = [(k, close) for k in map(str, self.data) if k not in read and (close := closest_key(k, keys))]
        wanted = repr(keys[0]) if len(keys) == 1 else "(one of " + ", ".join(map(repr, keys)) + ")"
        why = f": {explanation}" if explanation else ""
        if not typos:
            return self.error(f"{self.where(keys[0])}: missing required key"
                              f"{'' if len(keys) == 1 else ' ' + wanted}{why}")
        where = f"[{self.path}]" if self.path else "top level"
        unknown = "; ".join(f"unknown key {k!r} = {self.data[k]!r} (did you mean {close!r}?)" for k, close in typos)
        return self.error(f"{self.source}: {where}: {unknown}; missing required key {wanted}{why}")

    # ------------------------------------------------------------------ typed getters
    def quantity(self, key: str, unit: str, default: Any = MISSING, *, positive: bool = False,
                 nonnegative: bool = False, nonzero: bool = False, low: float | None = None,
                 high: float | None = None) -> float:
        """A number (SI) or quantity string converted to ``unit``, range-checked."""
        raw = self._get(key, default)
        if raw is default and key not in self.data:
            return default
        value = to_si(raw, unit, self.where(key), self.error)
        shown = f"{raw!r}" + ("" if isinstance(raw, str) or unit == "1" else f" {unit}")
        if not math.isfinite(value):
            raise self.fail(key, f"{shown} is not finite; expected a finite value in {unit}")
        if positive and not value > 0:
            raise self.fail(key, f"{shown} is not physical; expected a value > 0 {unit}")
        if nonnegative and value < 0:
            raise self.fail(key, f"{shown} is not physical; expected a value >= 0 {unit}")
        if nonzero and value == 0:
            raise self.fail(key, f"{shown}: expected a non-zero value")
        if low is not None and value < low:
            raise self.fail(key, f"{shown}: expected a value >= {low} {unit}")
        if high is not None and value > high:
            raise self.fail(key, f"{shown}: expected a value <= {high} {unit}")
        return value

    def quantities(self, key: str, unit: str, default: Any = MISSING) -> list[float]:
        """A list of numbers/quantity strings converted to ``unit``."""
        raw = self._get(key, default)
        if raw is default and key not in self.data:
            return default
        if not isinstance(raw, list):
            raise self.fail(key, f"expected a list of values in {unit}, got {raw!r}")
        return [to_si(v, unit, f"{self.where(key)}[{i}]", self.error) for i, v in enumerate(raw)]

    def string(self, key: str, default: Any = MISSING, *, choices: Iterable[str] | None = None) -> str:
        """A string, optionally one of ``choices``."""
        raw = self._get(key, default)
        if raw is default and key not in self.data:
            return default
        if not isinstance(raw, str):
            raise self.fail(key, f"expected a string, got {raw!r}")
        if choices is not None and raw not in (choices := tuple(choices)):
            raise self.fail(key, f"{raw!r} is not one of {list(choices)}")
        return raw

    def strings(self, key: str, default: Any = MISSING) -> list[str]:
        """A list of strings."""
        raw = self._get(key, default)
        if raw is default and key not in self.data:
            return default
        if not isinstance(raw, list) or not all(isinstance(s, str) for s in raw):
            raise self.fail(key, f"expected a list of strings, got {raw!r}")
        return list(raw)

    def integer(self, key: str, default: Any = MISSING, *, low: int | None = None, high: int | None = None) -> int:
        """An integer within [low, high]."""
        raw = self._get(key, default)
        if raw is default and key not in self.data:
            return default
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise self.fail(key, f"expected an integer, got {raw!r}")
        if (low is not None and raw < low) or (high is not None and raw > high):
            raise self.fail(key, f"{raw!r} is out of range; expected an integer in [{low}, {high}]")
        return raw

    def boolean(self, key: str, default: Any = MISSING) -> bool:
        """A boolean."""
        raw = self._get(key, default)
        if raw is default and key not in self.data:
            return default
        if not isinstance(raw, bool):
            raise self.fail(key, f"expected true or false, got {raw!r}")
        return raw

    def schema(self, expected: str, *, required: bool = False) -> str:
        """Check the file's ``schema`` key against ``expected`` (absent means ``expected``
        unless ``required``); an unsupported version names both."""
        found = self.string("schema", MISSING if required else expected)
        if found != expected:
            raise self.fail("schema", f"{found!r} is not supported; expected {expected!r}")
        return found

    def raw(self, key: str, default: Any = MISSING) -> Any:
        """The value as parsed (caller checks it)."""
        return self._get(key, default)

    def table(self, key: str, default: Any = MISSING) -> "Table":
        """A sub-table as a :class:`Table` (``default`` may be ``{}``)."""
        raw = self._get(key, default)
        if not isinstance(raw, dict):
            raise self.fail(key, f"expected a table [{self.key_path(key)}], got {raw!r}")
        return Table(raw, self.source, self.key_path(key), self.error)

    def key_path(self, key: str) -> str:
        """The dotted path of ``key`` in the file (``actuator.gear`` for ``gear`` in ``[actuator]``)."""
        return f"{self.path}.{key}" if self.path else key

    def finish(self) -> None:
        """Raise on keys that were never read (unknown keys are errors, not ignored)."""
        unknown = sorted(set(map(str, self.data)) - self._used)
        if unknown:
            where = f"[{self.path}]" if self.path else "top level"
            known = sorted((self._used | self._known) - set(unknown))
            hints = {k: f", did you mean {close!r}?" if (close := closest_key(k, known)) else "" for k in unknown}
            given = ", ".join(f"{k} = {self.data[k]!r}{hints[k]}" for k in unknown)
            raise self.error(f"{self.source}: {where}: unknown key(s) {unknown} ({given}); known keys here: {known}")
