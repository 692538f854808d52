"""Writing a tuned decoupling gain λ back into a plant or design file (the one line it sits on).

The tuning itself is :func:`compliantctl.analysis.decoupling.tune_decoupling`; this module only
edits text and writes it.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from ..errors import PlantFileError
from ..validation import check_scalar
from .atomic import write_bytes_atomic

__all__ = ["write_decoupling_gain"]

_GAIN_LINE = re.compile(r"^(?P<head>[ \t]*decoupling_gain[ \t]*=[ \t]*)(?P<value>\"[^\"\n]*\"|'[^'\n]*'|[^\s#]+)"
                        r"(?P<tail>[ \t]*(#[^\n]*)?\r?)$", re.MULTILINE)
_TABLE_HEADER = re.compile(r"^[ \t]*\[", re.MULTILINE)


def _format_gain(gain: float) -> str:
    text = repr(float(f"{gain:.12g}"))
    return text if any(c in text for c in ".eEn") else text + ".0"


def _find_gain(data: dict, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    found = []
    for key, value in data.items():
        if key == "decoupling_gain":
            found.append(path + (key,))
        elif isinstance(value, dict):
            found += _find_gain(value, path + (key,))
    return found


def _strip_gain(data: dict) -> dict:
    return {k: (_strip_gain(v) if isinstance(v, dict) else v) for k, v in data.items() if k != "decoupling_gain"}


def write_decoupling_gain(path: str | Path, decoupling_gain: float) -> Path:
    """Write λ into the ``decoupling_gain = ...`` line of a plant or design file, atomically.

    Only the value on that line changes (its indentation and trailing comment are kept, every
    other byte of the file stays as it was). A plant file without the key gets
    ``decoupling_gain = λ`` before its first table. The new text is parsed again and checked
    (same keys and values elsewhere, the new λ in place) before it replaces the file
    (:func:`compliantctl.io.atomic.write_bytes_atomic`: mode kept, a link written through).

    Parameters
    ----------
    path : str or Path
        The TOML file (a waist plant file, or a design file holding ``decoupling_gain``).
    decoupling_gain : float
        λ [-].

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    PlantFileError
        If the file is missing or not TOML, holds the key more than once, or has no
        ``decoupling_gain`` and is not a waist plant file.
    """
    path = Path(path)
    gain = check_scalar("decoupling gain lambda", decoupling_gain, error=PlantFileError)
    try:
        text = path.read_bytes().decode("utf-8")  # bytes: keep the file's own line endings
        before = tomllib.loads(text)
    except FileNotFoundError:
        raise PlantFileError(f"{path}: file not found; cannot write decoupling_gain") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise PlantFileError(f"{path}: cannot read as TOML ({exc}); decoupling_gain not written") from None
    value = _format_gain(gain)
    matches = list(_GAIN_LINE.finditer(text))
    if len(matches) > 1:
        lines = [text.count("\n", 0, m.start()) + 1 for m in matches]
        raise PlantFileError(f"{path}: decoupling_gain appears on lines {lines}; expected exactly one")
    if matches:
        m = matches[0]
        new_text = text[:m.start("value")] + value + text[m.end("value"):]
    else:
        if before.get("builder") != "waist_drive" or _find_gain(before):
            raise PlantFileError(f"{path}: no 'decoupling_gain = ...' line to edit; add 'decoupling_gain = 0.0' "
                                 "where the file defines the waist plant (plant files: top level; design files: "
                                 "under [operating_point])")
        header = _TABLE_HEADER.search(text)
        at = header.start() if header else len(text)
        prefix = text[:at] if (at == 0 or text[:at].endswith("\n")) else text[:at] + "\n"
        new_text = prefix + f"decoupling_gain = {value}\n" + text[at:]
    after = tomllib.loads(new_text)
    where = _find_gain(after)
    if len(where) != 1 or _strip_gain(after) != _strip_gain(before):
        raise PlantFileError(f"{path}: editing the decoupling_gain line would change other keys; edit it by hand")
    node = after
    for key in where[0]:
        node = node[key]
    if not (isinstance(node, (int, float)) and math.isclose(float(node), gain, rel_tol=1e-11, abs_tol=1e-300)):
        raise PlantFileError(f"{path}: decoupling_gain reads back as {node!r} after editing, expected {gain!r}")
    write_bytes_atomic(path, new_text.encode("utf-8"))
    return path
