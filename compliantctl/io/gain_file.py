"""Gain files: the designed controller, its gains and where they came from (``compliantctl-gains/2``).

One document, four encodings (the schema is in ``docs/gain-file-schema.md``):

- ``.json`` (canonical): sorted keys, floats written with ``repr`` (shortest round-trip; the
  numbers themselves are canonical, :mod:`compliantctl.io.gain_numbers`),
  matrices as lists of rows; infinite margins as ``null``.
- ``.npz`` (numpy): one array per leaf under ``/``-joined key paths (``gains/K/data``),
  strings as unicode arrays, readable with ``np.load(allow_pickle=False)``.
- ``.mat`` (MATLAB, ``scipy.io.savemat``): the nested document as structs, names as cell
  arrays; plant parameter names are nested on their dots.
- ``.yaml`` (ROS 2 parameter file): ``<node>: {ros__parameters: {...}}`` with matrices as
  flat row-major ``data`` lists beside their ``rows``/``columns`` names.

The encodings are in :mod:`compliantctl.io.gain_encodings`. Writing is deterministic (no
timestamps: the MAT header's creation date is replaced by a fixed text, the npz zip entries
carry a fixed date) and atomic (:func:`compliantctl.io.atomic.write_bytes_atomic`): the bytes
go to a temporary file beside the target, are flushed to disk, then ``os.replace`` puts them
in place, so an interrupted or failed run leaves a previous gain file intact; an existing
file keeps its permission bits and a symbolic link is written through (the link stays).
Loading never executes code; it validates the schema version, the keys, the shapes against
the names, finiteness and the ``gains_sha256`` digest, which covers every field of the
document but itself.

The file is the whole record of the plant the controller was designed for: the plant file,
its SHA-256, and the resolved changes the design made to it (``plant.changes``, in the
vocabulary of :mod:`compliantctl.plants.changes`), so ``compliantctl verify`` rebuilds that
plant without the design file. Version 1 files still load: their ``plant.operating_point``
(dotted path → SI value) is read as ``set`` changes.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from .._summary import compact_repr
from .._readonly import readonly
from ..errors import GainFileError, ParameterError
from ..plants.changes import PlantChange, SetValue, changes_from_table, changes_to_table
from ..plants.trim import CommandPolarity, Trim
from ..synthesis.controller import DiscreteController
from ..synthesis.friction_compensation import FRICTION_REFERENCE_PREFIX
from .atomic import write_bytes_atomic
from .gain_encodings import DECODERS, ENCODERS, MAX_GAIN_FILE_BYTES
from .gain_numbers import (MARGIN_DIGITS, canonical_controller, canonical_feedforward, canonical_float,
                           canonical_matrix, canonical_poles, canonical_table, canonical_tree)

__all__ = ["GAIN_SCHEMA", "READABLE_SCHEMAS", "GAIN_FORMATS", "GainSet", "write_gains", "load_gains", "gain_document",
           "trim_document", "encode_gains", "format_from_path", "MATRIX_NAMES", "CONTROLLER_MATRICES"]

GAIN_SCHEMA = "compliantctl-gains/2"
#: Schema versions :func:`load_gains` reads (version 1: plant changes as ``plant.operating_point``).
READABLE_SCHEMAS = ("compliantctl-gains/1", GAIN_SCHEMA)
GAIN_FORMATS = ("json", "npz", "mat", "yaml")
_SUFFIXES = {".json": "json", ".npz": "npz", ".mat": "mat", ".yaml": "yaml", ".yml": "yaml"}
#: Gain matrices of the document, in ``gains/``.
MATRIX_NAMES = ("K", "Ki", "L", "Nx", "Nu")
#: Controller matrices, in ``controller/``.
CONTROLLER_MATRICES = ("Ad", "Bd", "Cd", "Dd")


@dataclass(frozen=True, kw_only=True, eq=False)  # arrays inside: identity, not ambiguous ==
class GainSet:
    """A designed discrete controller with its gains and provenance (what a gain file holds).

    Parameters
    ----------
    controller : DiscreteController
        The complete controller: measurements ``sensors`` then references ``ref_<output>``
        in, commands out (:class:`compliantctl.synthesis.controller.DiscreteController`).
    plant_file : Path
        The plant file the design used (resolved against the gain file's folder on load).
    plant_sha256 : str
        SHA-256 of the plant file's bytes at design time.
    design_file : Path or None
        The design file (resolved against the gain file's folder on load).
    design_sha256 : str
        SHA-256 of the design file's bytes ("" without a design file).
    sensors : tuple of str
        Measured outputs (the controller's first inputs), model output names.
    references : tuple of str
        Tracked outputs (controller inputs ``ref_<name>``).
    K : ndarray, shape (n_commands, n_states)
        Regulator gain on the estimated design states, ``u = -K x̂ - Ki x_i + ...``.
    Ki : ndarray, shape (n_commands, n_integrators)
        Gain on the integrator states (empty without integral action).
    L : ndarray, shape (n_states, n_sensors)
        Observer gain (the ``observer_form`` in ``metadata`` says filter or predictor).
    Nx, Nu : ndarray, shapes (n_states, n_references), (n_commands, n_references)
        Reference feedforward: steady state ``x = Nx r``, ``u = Nu r``.
    closed_loop_poles : ndarray of complex
        z-plane poles of plant (with its delay) and controller in closed loop.
    margins : mapping of str to mapping
        Per command: ``gain_margin`` [abs], ``phase_margin`` [rad], their frequencies
        [rad/s] and ``disk_margin`` [abs] of the loop broken there; ``inf`` when the loop
        never crosses.
    labels : mapping of str to (tuple, tuple)
        Row and column names of each matrix of :data:`MATRIX_NAMES` and
        :data:`CONTROLLER_MATRICES`.
    trim : compliantctl.plants.trim.Trim or None
        The static equilibrium the gains' deviations are measured from (x₀, u₀, y₀ of the
        sensors and references, holding currents, spring torques and deflections, posture)
        and each command's polarity; deploy ``u = u₀ + Δu`` with ``Δu`` from ``y − y₀``.
        None for a file written before trims were recorded.
    metadata : mapping
        Everything else the file holds: ``schema``, ``toolbox_version``, ``name``,
        ``plant`` (name, builder, electrical, SI ``parameters``, ``labels``),
        ``design`` (methods), ``units`` (signal name → SI unit).
    plant_changes : tuple of PlantChange
        The resolved changes the design made to the plant file's parameters, in order
        (:mod:`compliantctl.plants.changes`): ``plant file + plant_changes`` is the plant the
        controller was designed for. Their values are canonical numbers, as every number here.

    Notes
    -----
    Every number is held as a gain file writes it, canonical and the same on every machine
    (:mod:`compliantctl.io.gain_numbers`): rounded to 12 significant digits, structural zeros
    cleaned, pole clusters merged; the controller is rebuilt with its canonical matrices.
    """

    controller: Any
    plant_file: Path
    plant_sha256: str
    design_file: Path | None
    design_sha256: str
    sensors: tuple[str, ...]
    references: tuple[str, ...]
    K: np.ndarray
    Ki: np.ndarray
    L: np.ndarray
    Nx: np.ndarray
    Nu: np.ndarray
    closed_loop_poles: np.ndarray
    margins: Mapping[str, Mapping[str, float]]
    labels: Mapping[str, tuple[tuple[str, ...], tuple[str, ...]]]
    metadata: Mapping[str, Any] = field(default_factory=dict)
    plant_changes: tuple[Any, ...] = ()
    trim: Any = None

    def __repr__(self) -> str:
        return compact_repr(self, f"GainSet {self.metadata.get('name', '')!r}: Ts = {self.sample_time:g} s, {len(self.sensors)} sensors, {len(self.references)} references, {len(self.closed_loop_poles)} closed-loop poles")

    def __post_init__(self) -> None:
        changes = tuple(self.plant_changes)
        bad = [c for c in changes if not isinstance(c, PlantChange)]
        if bad:
            raise GainFileError(f"gain set: plant_changes must be PlantChange objects, got {bad!r}")
        object.__setattr__(self, "plant_changes", tuple(type(c)(c.path, canonical_float(c.value)) for c in changes))
        # the numbers a gain file can hold, the same on every machine (io/gain_numbers.py)
        canonical = {name: canonical_matrix(getattr(self, name)) for name in ("K", "Ki", "L")}
        canonical["Nx"], canonical["Nu"] = canonical_feedforward(self.Nx, self.Nu)
        for name in MATRIX_NAMES:
            object.__setattr__(self, name, readonly(canonical[name]))
        object.__setattr__(self, "controller", canonical_controller(self.controller))
        object.__setattr__(self, "closed_loop_poles", readonly(canonical_poles(self.closed_loop_poles), complex))
        object.__setattr__(self, "margins", MappingProxyType({k: MappingProxyType(canonical_tree(dict(v), MARGIN_DIGITS))
                                                              for k, v in self.margins.items()}))
        object.__setattr__(self, "labels", MappingProxyType({k: (tuple(r), tuple(c))
                                                             for k, (r, c) in self.labels.items()}))
        object.__setattr__(self, "metadata", MappingProxyType(canonical_tree(dict(self.metadata))))
        if self.trim is not None:  # the trim's numbers as the file holds them, too
            object.__setattr__(self, "trim", replace(self.trim, **{t: canonical_table(getattr(self.trim, t))
                                                                   for t in TRIM_TABLES}))

    @property
    def sample_time(self) -> float:
        """Ts [s]."""
        return float(self.controller.Ts)

    @property
    def delay_steps(self) -> int:
        """0, or 1 (the command computed at k is applied from k+1)."""
        return int(self.controller.delay_steps)

    @property
    def spectral_radius(self) -> float:
        """max |z| of the closed-loop z-plane poles [-] (< 1 for a stable loop; 0 without poles)."""
        return float(np.max(np.abs(self.closed_loop_poles))) if self.closed_loop_poles.size else 0.0


# ---------------------------------------------------------------------------- document
def _rel(target: Path | None, folder: Path) -> str:
    if target is None:
        return ""
    return Path(os.path.relpath(Path(target).resolve(), folder.resolve())).as_posix()


def _matrix(values: np.ndarray, rows: tuple[str, ...], columns: tuple[str, ...]) -> dict[str, Any]:
    arr = np.asarray(values, dtype=float).reshape(len(rows), len(columns))
    return {"rows": list(rows), "columns": list(columns), "data": arr}


def gain_document(gains: GainSet, gain_path: str | Path) -> dict[str, Any]:
    """The nested document of ``gains`` as written to ``gain_path`` (paths made relative to it).

    Parameters
    ----------
    gains : GainSet
        The design to write.
    gain_path : str or Path
        Where the gain file goes: the plant and design file paths are written relative to its
        folder.

    Returns
    -------
    dict
        The document of ``docs/gain-file-schema.md`` (schema :data:`GAIN_SCHEMA`), its
        ``gains_sha256`` included. Matrix ``data`` are float arrays here; each encoder writes
        them its own way.
    """
    folder = Path(gain_path).parent
    c = gains.controller
    md = dict(gains.metadata)
    poles = np.asarray(gains.closed_loop_poles, dtype=complex)
    order = np.lexsort((poles.imag, poles.real)) if poles.size else np.array([], dtype=int)
    poles = poles[order]
    doc: dict[str, Any] = {
        "schema": GAIN_SCHEMA,
        "toolbox_version": str(md.get("toolbox_version", "")),
        "name": str(md.get("name", "")),
        "plant": {**{k: v for k, v in dict(md.get("plant", {})).items() if k != "operating_point"},
                  "file": _rel(gains.plant_file, folder), "sha256": gains.plant_sha256,
                  "changes": changes_to_table(gains.plant_changes)},
        "design": {**dict(md.get("design", {})), "file": _rel(gains.design_file, folder),
                   "sha256": gains.design_sha256},
        "sample_time": float(c.Ts),
        "delay_steps": int(c.delay_steps),
        "signals": {"sensors": list(gains.sensors), "references": list(gains.references),
                    "units": dict(md.get("units", {}))},
        "gains": {name: _matrix(getattr(gains, name), *gains.labels[name]) for name in MATRIX_NAMES},
        "controller": {
            "states": list(c.states), "inputs": list(c.inputs), "outputs": list(c.outputs),
            "Ad": _matrix(c.A, tuple(c.states), tuple(c.states)),
            "Bd": _matrix(c.B, tuple(c.states), tuple(c.inputs)),
            "Cd": _matrix(c.C, tuple(c.outputs), tuple(c.states)),
            "Dd": _matrix(c.D, tuple(c.outputs), tuple(c.inputs)),
        },
        "closed_loop_poles": {"real": [float(p.real) for p in poles], "imag": [float(p.imag) for p in poles]},
        "margins": {k: {m: float(v) for m, v in sorted(d.items())} for k, d in sorted(gains.margins.items())},
    }
    if gains.trim is not None:
        doc.update(trim_document(gains.trim))
    doc["gains_sha256"] = _document_digest(doc)
    return doc


#: The tables of the ``trim`` section (``trim.<table>``: name → SI value).
TRIM_TABLES = ("states", "commands", "currents", "motor_torques", "spring_torques", "spring_deflections",
               "load_torques", "outputs", "posture")


def trim_document(trim: Any) -> dict[str, Any]:
    """The ``trim`` and ``polarity`` sections of a gain document (see docs/gain-file-schema.md).

    Parameters
    ----------
    trim : compliantctl.plants.trim.Trim
        SI values by name.

    Returns
    -------
    dict
        ``{"trim": {table: {name: float}}, "polarity": {command: {"joint": str, "sign": ±1.0}}}``.
    """
    section: dict[str, Any] = {t: {k: float(v) for k, v in sorted(getattr(trim, t).items())} for t in TRIM_TABLES}
    polarity = {p.command: {"joint": p.joint, "sign": float(p.sign)} for p in trim.polarity}
    return {"trim": section, "polarity": polarity}


#: The key of the digest, the one field the digest does not cover.
DIGEST_KEY = "gains_sha256"


def _first_scalar(value: Any) -> Any:
    while isinstance(value, (list, tuple)) and value:
        value = value[0]
    return value


def _leaf_bytes(value: Any, key: str) -> bytes:
    """One leaf in the form the four encodings agree on (see :func:`_document_digest`)."""
    if value is None:  # JSON's infinite margin or undefined frequency, read as load_gains reads it
        value = math.nan if key.endswith("frequency") else math.inf
    if isinstance(value, str):
        value = [value] if value else []
    if isinstance(value, np.ndarray) and value.dtype.kind not in "fiub":
        value = value.ravel().tolist()
    if isinstance(value, (list, tuple)):
        first = _first_scalar(value)
        if isinstance(first, str):
            flat: list[Any] = []
            stack = [value]
            while stack:
                v = stack.pop()
                if isinstance(v, (list, tuple)):
                    stack.extend(reversed(v))
                else:
                    flat.append(v)
            if not all(isinstance(v, str) for v in flat):
                raise GainFileError(f"gain document key {key!r}: mixed strings and other values: {value!r}")
            flat = [v for v in flat if v] if len(flat) == 1 else flat
            if not flat:
                return b"L0"
            return b"S%d:" % len(flat) + "\x1e".join(flat).encode("utf-8")
    try:
        arr = np.asarray(value, dtype="<f8").ravel()
    except (TypeError, ValueError):
        raise GainFileError(f"gain document key {key!r}: cannot digest a {type(value).__name__} ({value!r})") from None
    if arr.size == 0:
        return b"L0"
    arr = np.where(np.isnan(arr), np.nan, arr)  # one NaN: its sign and payload do not survive every encoding
    return b"F%d:" % arr.size + arr.astype("<f8").tobytes()


def _feed(h: Any, value: Any, key: str) -> None:
    if isinstance(value, Mapping):
        if not value:
            h.update(b"L0")  # an empty table, as MAT and npz may give it back
            return
        h.update(b"{")
        for k in sorted(value, key=str):
            h.update(str(k).encode("utf-8") + b"\x1f")
            _feed(h, value[k], str(k))
            h.update(b"\x1d")
        h.update(b"}")
        return
    h.update(_leaf_bytes(value, key))


def _document_digest(doc: Mapping[str, Any]) -> str:
    """SHA-256 over every field of the gain document but ``gains_sha256`` itself.

    The fields are hashed in a form the four encodings of one document share: tables by
    sorted key; every numeric leaf (number, list, matrix of any shape: a MAT reader's
    squeezed one-element list, a ROS flat matrix and a JSON list of rows agree, the shape
    being covered by the row and column names) as its IEEE float64 little-endian bytes with
    one NaN; ``None`` (JSON's infinite margin or undefined frequency) as ``inf``, or ``nan``
    for a ``*_frequency``; string leaves as their UTF-8 text; an empty string, list or table
    as empty. Stored as ``gains_sha256``: a flipped digit that still parses, and a
    hand-edited value anywhere (a gain, a closed-loop pole, a margin, a provenance hash), is
    caught on load and the file refused rather than silently trusted.
    """
    h = hashlib.sha256(b"compliantctl-gains/1 document\n")
    _feed(h, {k: v for k, v in doc.items() if k != DIGEST_KEY}, "")
    return h.hexdigest()


def _numeric_digest(doc: Mapping[str, Any]) -> str:
    """The digest of files written before the document digest: Ts, delay and matrices only.

    Kept to recognise such files on load and say why they are refused (their poles, margins
    and provenance are not covered).
    """
    h = hashlib.sha256()
    h.update(f"{float(doc['sample_time'])!r}|{int(doc['delay_steps'])}|".encode())
    for group, names in (("gains", MATRIX_NAMES), ("controller", CONTROLLER_MATRICES)):
        for name in names:
            m = doc[group][name]
            h.update(f"{group}.{name}|{chr(31).join(m['rows'])}|{chr(31).join(m['columns'])}|".encode())
            h.update(np.ascontiguousarray(m["data"], dtype="<f8").tobytes())
    return h.hexdigest()


def format_from_path(path: str | Path, default: str = "json") -> str:
    """Gain-file format implied by the file suffix (``default`` when it implies none).

    Parameters
    ----------
    path : str or Path
        A gain file name; its suffix (any case) is looked up: ``.json``, ``.npz``, ``.mat``,
        ``.yaml``/``.yml``.
    default : str
        Returned for any other suffix ("" lets the caller tell that case apart).

    Returns
    -------
    str
        One of :data:`GAIN_FORMATS`, or ``default``.
    """
    return _SUFFIXES.get(Path(path).suffix.lower(), default)


def encode_gains(gains: GainSet, path: str | Path, fmt: str | None = None) -> bytes:
    """The bytes of the gain file ``path`` in format ``fmt`` (default: from the suffix).

    Parameters
    ----------
    gains : GainSet
        The design to encode.
    path : str or Path
        The gain file they are for: its suffix tells the encoding, its folder the relative
        paths of the plant and design files (:func:`gain_document`).
    fmt : {"json", "npz", "mat", "yaml"}, optional
        Encoding; must agree with the suffix (default: the suffix's).

    Returns
    -------
    bytes
        The file's content, deterministic (no timestamps).

    Raises
    ------
    GainFileError
        Unknown suffix or format, or a format the suffix contradicts.
    """
    implied = _SUFFIXES.get(Path(path).suffix.lower())
    if implied is None:
        # load_gains tells the encoding by the suffix: a file it cannot tell is not written
        raise GainFileError(f"gain file {path}: unknown suffix {Path(path).suffix!r}; expected one of "
                            f"{sorted(_SUFFIXES)}")
    fmt = fmt or implied
    if fmt not in ENCODERS:
        raise GainFileError(f"gain file format {fmt!r} unknown; expected one of {list(GAIN_FORMATS)}")
    if fmt != implied:
        raise GainFileError(f"gain file {path}: the suffix {Path(path).suffix!r} means {implied}, but the format "
                            f"is {fmt}; name the file .{fmt} or choose format {implied}")
    return ENCODERS[fmt](gain_document(gains, path))


def write_gains(gains: GainSet, path: str | Path, fmt: str | None = None) -> Path:
    """Write a gain file atomically; returns its path.

    Parameters
    ----------
    gains : GainSet
        The design to write.
    path : str or Path
        Target file; its folder is created if needed. An existing file keeps its
        permission bits (a new one gets ``0o666 & ~umask``); a symbolic link is written
        through (the file it points to is replaced atomically, the link stays).
    fmt : {"json", "npz", "mat", "yaml"}, optional
        Encoding; default and must agree with the suffix (``.json``, ``.npz``, ``.mat``,
        ``.yaml``/``.yml``), which is how :func:`load_gains` tells it.

    Returns
    -------
    Path
        ``path``, as a :class:`~pathlib.Path`.

    Raises
    ------
    GainFileError
        Unknown suffix or format, or a format the suffix contradicts; OSError from the file
        system is not wrapped.
    """
    path = Path(path)
    data = encode_gains(gains, path, fmt)  # everything that can fail before the file is touched
    write_bytes_atomic(path, data)
    return path


# ---------------------------------------------------------------------------- validation
def _get(doc: Any, key: str, path: Path) -> Any:
    node = doc
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise GainFileError(f"{path}: missing required key {key!r} (schema {GAIN_SCHEMA}; "
                                "see docs/gain-file-schema.md)")
        node = node[part]
    return node


def _names(value: Any, path: Path, key: str) -> list[str]:
    if isinstance(value, str):
        return [value]  # a one-element list, squeezed by a MAT reader
    if isinstance(value, np.ndarray):
        value = value.ravel().tolist()
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [str(v) for v in value]
    if isinstance(value, dict) and not value:
        return []
    raise GainFileError(f"{path}: {key}: expected a list of names, got {value!r}")


def _float(value: Any, path: Path, key: str, *, finite: bool = True, allow_null: bool = False) -> float:
    if value is None and allow_null:
        return math.inf
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise GainFileError(f"{path}: {key}: expected a number, got {value!r}")
    x = float(value)
    if finite and not math.isfinite(x):
        raise GainFileError(f"{path}: {key}: expected a finite number, got {x!r}")
    return x


def _string(value: Any, path: Path, key: str) -> str:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, np.ndarray) and value.size == 0:
        return ""
    if not isinstance(value, str):
        raise GainFileError(f"{path}: {key}: expected a string, got {value!r}")
    return value


def _matrix_from(doc: Any, key: str, path: Path, rows: list[str] | None = None,
                 columns: list[str] | None = None) -> tuple[np.ndarray, tuple[str, ...], tuple[str, ...]]:
    node = _get(doc, key, path)
    r = _names(_get(node, "rows", path), path, f"{key}.rows") if isinstance(node, dict) else None
    c = _names(_get(node, "columns", path), path, f"{key}.columns") if isinstance(node, dict) else None
    if r is None or c is None:
        raise GainFileError(f"{path}: {key}: expected a matrix {{rows, columns, data}}, got {node!r}")
    if rows is not None and r != rows:
        raise GainFileError(f"{path}: {key}.rows {r} do not match the expected names {rows}")
    if columns is not None and c != columns:
        raise GainFileError(f"{path}: {key}.columns {c} do not match the expected names {columns}")
    data = _get(node, "data", path)
    try:
        if np.iscomplexobj(data):
            raise TypeError("complex")
        arr = np.array(data, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise GainFileError(f"{path}: {key}.data: expected real numbers, got {data!r}") from None
    if arr.size != len(r) * len(c):
        raise GainFileError(f"{path}: {key}.data has {arr.size} entries, but its {len(r)} row and {len(c)} column "
                            f"names need {len(r) * len(c)} (shape ({len(r)}, {len(c)}))")
    if arr.ndim == 2 and arr.shape != (len(r), len(c)) and arr.size:
        raise GainFileError(f"{path}: {key}.data has shape {arr.shape}, expected ({len(r)}, {len(c)})")
    arr = arr.reshape(len(r), len(c))
    if not np.all(np.isfinite(arr)):
        raise GainFileError(f"{path}: {key}.data holds non-finite entries")
    return arr, tuple(r), tuple(c)


def _float_array(value: Any, path: Path, key: str) -> np.ndarray:
    """``value`` as a flat float array (a list of numbers, or an array of a binary format)."""
    try:
        if np.iscomplexobj(value):
            raise TypeError("complex")
        return np.ravel(np.array(value, dtype=float))
    except (TypeError, ValueError, OverflowError):
        raise GainFileError(f"{path}: {key}: expected a list of real numbers, got {value!r}") from None


def _float_map(value: Any, path: Path, key: str, *, finite: bool = True) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise GainFileError(f"{path}: {key}: expected a table, got {value!r}")
    out: dict[str, Any] = {}
    for k in sorted(value):
        v = value[k]
        if isinstance(v, (list, np.ndarray)) and not isinstance(v, str):
            out[k] = [_float(x, path, f"{key}.{k}", finite=finite) for x in _float_array(v, path, f"{key}.{k}")]
        else:
            out[k] = _float(v, path, f"{key}.{k}", finite=finite, allow_null=not finite)
    return out


def _margins(value: Any, path: Path, key: str) -> dict[str, float]:
    """One command's margins; JSON ``null`` is an infinite margin or an undefined (NaN) frequency."""
    if not isinstance(value, dict):
        raise GainFileError(f"{path}: {key}: expected a table, got {value!r}")
    out = {}
    for k in sorted(value):
        v = value[k]
        if v is None:
            out[k] = math.nan if k.endswith("frequency") else math.inf
        else:
            out[k] = _float(v, path, f"{key}.{k}", finite=False)
    return out


def _string_map(value: Any, path: Path, key: str) -> dict[str, str]:
    if not isinstance(value, dict):
        raise GainFileError(f"{path}: {key}: expected a table, got {value!r}")
    return {k: _string(v, path, f"{key}.{k}") for k, v in sorted(value.items())}


def _table_or_empty(value: Any) -> Any:
    """A table as read back: MAT and npz may give an empty table as an empty array or list."""
    if isinstance(value, (np.ndarray, list, tuple)) and len(value) == 0:
        return {}
    return value


def _trim_from(doc: Mapping[str, Any], path: Path, commands: list[str]) -> Any:
    """The :class:`~compliantctl.plants.trim.Trim` of the ``trim`` and ``polarity`` sections (None without)."""
    if "trim" not in doc and "polarity" not in doc:
        return None
    if "trim" not in doc or "polarity" not in doc:
        missing = "trim" if "trim" not in doc else "polarity"
        raise GainFileError(f"{path}: the file has a {'polarity' if missing == 'trim' else 'trim'} section but no "
                            f"{missing!r} section; both are written together (docs/gain-file-schema.md)")
    section = _table_or_empty(doc["trim"])
    if not isinstance(section, dict):
        raise GainFileError(f"{path}: trim: expected a table, got {section!r}")
    unknown = sorted(set(section) - set(TRIM_TABLES))
    if unknown:
        raise GainFileError(f"{path}: trim: unknown table(s) {unknown}; expected {list(TRIM_TABLES)}")
    tables = {t: _float_map(_table_or_empty(section.get(t, {})), path, f"trim.{t}") for t in TRIM_TABLES}
    missing = [c for c in commands if c not in tables["commands"]]
    if missing:
        raise GainFileError(f"{path}: trim.commands has no holding command for {missing}; the controller's "
                            f"commands are {commands}")
    raw = _table_or_empty(doc["polarity"])
    if not isinstance(raw, dict) or sorted(raw) != sorted(commands):
        raise GainFileError(f"{path}: polarity: expected one entry per command {commands}, got "
                            f"{sorted(raw) if isinstance(raw, dict) else raw!r}")
    polarity = []
    for command in commands:
        entry = raw[command]
        if not isinstance(entry, dict):
            raise GainFileError(f"{path}: polarity.{command}: expected a table {{joint, sign}}, got {entry!r}")
        sign = _float(_get(entry, "sign", path), path, f"polarity.{command}.sign")
        if sign not in (1.0, -1.0):
            raise GainFileError(f"{path}: polarity.{command}.sign = {sign!r}; expected +1 or -1")
        polarity.append(CommandPolarity(command=command, joint=_string(_get(entry, "joint", path), path,
                                                                       f"polarity.{command}.joint"), sign=int(sign)))
    return Trim(**tables, polarity=tuple(polarity))


def _check_digest(doc: Mapping[str, Any], path: Path, numeric: Mapping[str, Any]) -> None:
    """Refuse a file whose ``gains_sha256`` is not the digest of its document.

    ``numeric`` holds the validated Ts, delay and matrices, to recognise a file written with
    the earlier, matrices-only digest and say so.
    """
    stored = _string(_get(doc, DIGEST_KEY, path), path, DIGEST_KEY)
    if _document_digest(doc) == stored:
        return
    if _numeric_digest(numeric) == stored:
        raise GainFileError(f"{path}: gains_sha256 follows the earlier rule (Ts, delay and matrices only), so the "
                            "file's closed-loop poles, margins and provenance cannot be checked; regenerate it with "
                            "`compliantctl design` (this compliantctl's digest covers every field)")
    raise GainFileError(f"{path}: gains_sha256 does not match the file's content (every field but gains_sha256): "
                        "the file is corrupted or was edited by hand; regenerate it with `compliantctl design`")


def _plant_changes(plant: Any, path: Path, schema: str) -> tuple[Any, ...]:
    """The recorded plant changes: ``plant.changes`` (version 2), ``plant.operating_point`` as sets (1)."""
    if schema == "compliantctl-gains/1":
        op = _float_map(_get(plant, "operating_point", path), path, "plant.operating_point")
        try:
            return tuple(SetValue(k, float(v)) for k, v in op.items())
        except ParameterError as exc:
            raise GainFileError(f"{path}: plant.operating_point: {exc}") from None
    table = _get(plant, "changes", path)
    if not isinstance(table, dict):
        raise GainFileError(f"{path}: plant.changes: expected a table {{path, kind, value}}, got {table!r}")
    columns = {"path": _names(_get(table, "path", path), path, "plant.changes.path"),
               "kind": _names(_get(table, "kind", path), path, "plant.changes.kind"),
               "value": [_float(v, path, "plant.changes.value")
                         for v in np.ravel(np.array(_get(table, "value", path), dtype=object))]}
    try:
        return changes_from_table(columns)
    except ParameterError as exc:
        raise GainFileError(f"{path}: plant.changes: {exc}") from None


def _read_schema(doc: Any, path: Path) -> str:
    """``schema``: one of :data:`READABLE_SCHEMAS` (the document a table)."""
    if not isinstance(doc, dict):
        raise GainFileError(f"{path}: expected a gain document (a table), got {type(doc).__name__}")
    schema = _string(_get(doc, "schema", path), path, "schema")
    if schema not in READABLE_SCHEMAS:
        raise GainFileError(f"{path}: schema {schema!r} is not supported; this compliantctl reads "
                            f"{' and '.join(repr(v) for v in READABLE_SCHEMAS)} (re-run `compliantctl design` to "
                            "regenerate the file)")
    return schema


def _read_timing(doc: Mapping[str, Any], path: Path) -> tuple[float, int]:
    """``sample_time`` [s] (> 0) and ``delay_steps`` (0 or 1)."""
    ts = _float(_get(doc, "sample_time", path), path, "sample_time")
    if not ts > 0:
        raise GainFileError(f"{path}: sample_time = {ts!r} s; expected > 0 s")
    delay = _float(_get(doc, "delay_steps", path), path, "delay_steps")
    if delay not in (0.0, 1.0):
        raise GainFileError(f"{path}: delay_steps = {delay!r}; expected 0 or 1")
    return ts, int(delay)


def _read_signals(doc: Mapping[str, Any], path: Path) -> tuple[list[str], list[str], dict[str, str]]:
    """``signals``: the sensors, the references and the units by signal name."""
    sensors = _names(_get(doc, "signals.sensors", path), path, "signals.sensors")
    references = _names(_get(doc, "signals.references", path), path, "signals.references")
    units = _get(doc, "signals.units", path)
    if not isinstance(units, dict):
        raise GainFileError(f"{path}: signals.units: expected a table, got {units!r}")
    return sensors, references, _string_map(units, path, "signals.units")


@dataclass(frozen=True)
class _ControllerSection:
    """The ``controller`` section as read: its signal names and its matrices ``Ad`` ... ``Dd``."""

    states: list[str]
    inputs: list[str]
    outputs: list[str]
    matrices: dict[str, np.ndarray]  # by CONTROLLER_MATRICES name

    @property
    def labels(self) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
        """Row and column names of each matrix."""
        s, i, o = tuple(self.states), tuple(self.inputs), tuple(self.outputs)
        return {"Ad": (s, s), "Bd": (s, i), "Cd": (o, s), "Dd": (o, i)}


def _read_controller(doc: Mapping[str, Any], path: Path, sensors: list[str],
                     references: list[str]) -> _ControllerSection:
    """``controller``: states, inputs (the sensors then ``ref_<reference>``), outputs, and matrices."""
    states = _names(_get(doc, "controller.states", path), path, "controller.states")
    inputs = _names(_get(doc, "controller.inputs", path), path, "controller.inputs")
    outputs = _names(_get(doc, "controller.outputs", path), path, "controller.outputs")
    expected_inputs = sensors + [f"ref_{r}" for r in references]
    # a friction feedforward's smooth signs (``[regulator] friction_feedforward``) follow the references
    friction = inputs[len(expected_inputs):]
    if inputs[:len(expected_inputs)] != expected_inputs \
            or not all(f.startswith(f"ref_{FRICTION_REFERENCE_PREFIX}") for f in friction):
        raise GainFileError(f"{path}: controller.inputs {inputs} should be the sensors then ref_<reference> "
                            f"(then any ref_{FRICTION_REFERENCE_PREFIX}<joint>): {expected_inputs}")
    shapes = {"Ad": (states, states), "Bd": (states, inputs), "Cd": (outputs, states), "Dd": (outputs, inputs)}
    matrices = {name: _matrix_from(doc, f"controller.{name}", path, *shapes[name])[0] for name in CONTROLLER_MATRICES}
    return _ControllerSection(states=states, inputs=inputs, outputs=outputs, matrices=matrices)


def _read_gains(doc: Mapping[str, Any], path: Path) -> tuple[dict[str, np.ndarray],
                                                             dict[str, tuple[tuple[str, ...], tuple[str, ...]]]]:
    """``gains``: each matrix of :data:`MATRIX_NAMES` and its row and column names."""
    matrices: dict[str, np.ndarray] = {}
    labels: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    for name in MATRIX_NAMES:
        arr, r, c = _matrix_from(doc, f"gains.{name}", path)
        matrices[name], labels[name] = arr, (r, c)
    return matrices, labels


def _check_gain_labels(labels: Mapping[str, tuple[tuple[str, ...], tuple[str, ...]]], path: Path,
                       controller: _ControllerSection, sensors: list[str], references: list[str]) -> None:
    """The gains' row and column names agree with ``K``'s, the sensors, references and controller outputs."""
    k_rows, k_cols = labels["K"]
    checks = {"Ki": (k_rows, None), "L": (k_cols, tuple(sensors)), "Nx": (k_cols, tuple(references)),
              "Nu": (k_rows, tuple(references))}
    for name, (rows, cols) in checks.items():
        r, c = labels[name]
        if r != rows or (cols is not None and c != cols):
            raise GainFileError(f"{path}: gains.{name} is labelled rows {list(r)} x columns {list(c)}; expected rows "
                                f"{list(rows)}" + (f" x columns {list(cols)}" if cols is not None else ""))
    if list(k_rows) != controller.outputs:
        raise GainFileError(f"{path}: gains.K rows {list(k_rows)} are not the controller outputs "
                            f"{controller.outputs}")


def _read_closed_loop_poles(doc: Mapping[str, Any], path: Path) -> np.ndarray:
    """``closed_loop_poles``: its ``real`` and ``imag`` lists, finite and of equal length, as complex z."""
    poles_re = _float_array(_get(doc, "closed_loop_poles.real", path), path, "closed_loop_poles.real")
    poles_im = _float_array(_get(doc, "closed_loop_poles.imag", path), path, "closed_loop_poles.imag")
    if poles_re.shape != poles_im.shape or not np.all(np.isfinite(poles_re)) or not np.all(np.isfinite(poles_im)):
        raise GainFileError(f"{path}: closed_loop_poles: real and imag must be finite lists of equal length")
    return poles_re + 1j * poles_im


def _read_margins(doc: Mapping[str, Any], path: Path) -> dict[str, dict[str, float]]:
    """``margins``: each command's margins (:func:`_margins`)."""
    margins = _get(doc, "margins", path)
    if not isinstance(margins, dict):
        raise GainFileError(f"{path}: margins: expected a table, got {margins!r}")
    return {k: _margins(v, path, f"margins.{k}") for k, v in sorted(margins.items())}


def _read_metadata(doc: Mapping[str, Any], plant: Any, design: Any, path: Path, schema: str,
                   units: dict[str, str]) -> dict[str, Any]:
    """:attr:`GainSet.metadata`: the toolbox version, the name, the ``plant`` and ``design`` descriptions."""
    return {
        "schema": schema,
        "toolbox_version": _string(_get(doc, "toolbox_version", path), path, "toolbox_version"),
        "name": _string(_get(doc, "name", path), path, "name"),
        "plant": {
            "name": _string(_get(plant, "name", path), path, "plant.name"),
            "builder": _string(_get(plant, "builder", path), path, "plant.builder"),
            "electrical": _string(_get(plant, "electrical", path), path, "plant.electrical"),
            "parameters": _float_map(_get(plant, "parameters", path), path, "plant.parameters"),
            "labels": _string_map(_get(plant, "labels", path), path, "plant.labels"),
        },
        "design": {k: _string(v, path, f"design.{k}") for k, v in sorted(design.items())
                   if k not in ("file", "sha256")},
        "units": units,
    }


def _digested_numbers(ts: float, delay: int, matrices: Mapping[str, np.ndarray],
                      labels: Mapping[str, tuple[tuple[str, ...], tuple[str, ...]]]) -> dict[str, Any]:
    """The validated Ts, delay and matrices in the layout :func:`_numeric_digest` reads."""
    def table(names: tuple[str, ...]) -> dict[str, Any]:
        return {n: {"rows": list(labels[n][0]), "columns": list(labels[n][1]), "data": matrices[n]} for n in names}
    return {"sample_time": ts, "delay_steps": delay, "gains": table(MATRIX_NAMES),
            "controller": table(CONTROLLER_MATRICES)}


def _build_controller(section: _ControllerSection, path: Path, ts: float, delay: int,
                      metadata: Mapping[str, Any]) -> DiscreteController:
    """The :class:`DiscreteController` of the ``controller`` section (its observer form from ``design``)."""
    m = section.matrices
    try:
        return DiscreteController(Ts=ts, A=m["Ad"], B=m["Bd"], C=m["Cd"], D=m["Dd"], states=tuple(section.states),
                                  inputs=tuple(section.inputs), outputs=tuple(section.outputs), delay_steps=delay,
                                  form=metadata["design"].get("observer_form", "predictor"),
                                  name=metadata["name"] or "controller")
    except (ValueError, TypeError) as exc:
        raise GainFileError(f"{path}: the controller matrices do not form a valid controller: {exc}") from None


def _gainset(doc: Any, path: Path) -> GainSet:
    """The :class:`GainSet` of a decoded gain document, section by section, the digest checked last."""
    schema = _read_schema(doc, path)
    ts, delay = _read_timing(doc, path)
    sensors, references, units = _read_signals(doc, path)
    section = _read_controller(doc, path, sensors, references)
    matrices, labels = _read_gains(doc, path)
    labels.update(section.labels)
    _check_gain_labels(labels, path, section, sensors, references)
    poles = _read_closed_loop_poles(doc, path)
    margins = _read_margins(doc, path)
    plant, design = _get(doc, "plant", path), _get(doc, "design", path)
    plant_file = _string(_get(plant, "file", path), path, "plant.file")
    design_file = _string(_get(design, "file", path), path, "design.file")
    metadata = _read_metadata(doc, plant, design, path, schema, units)
    changes = _plant_changes(plant, path, schema)
    trim = _trim_from(doc, path, section.outputs)
    # last: a file with a bad key or shape is told so; a well-formed one whose content changed is refused here
    _check_digest(doc, path, _digested_numbers(ts, delay, {**matrices, **section.matrices}, labels))
    controller = _build_controller(section, path, ts, delay, metadata)
    return GainSet(
        controller=controller,
        plant_file=Path(os.path.normpath(path.parent / plant_file)),
        plant_sha256=_string(_get(plant, "sha256", path), path, "plant.sha256"),
        design_file=Path(os.path.normpath(path.parent / design_file)) if design_file else None,
        design_sha256=_string(_get(design, "sha256", path), path, "design.sha256"),
        sensors=tuple(sensors), references=tuple(references), **matrices, closed_loop_poles=poles, margins=margins,
        labels=labels, metadata=metadata, plant_changes=changes, trim=trim,
    )


def _read_bounded(path: Path) -> bytes | None:
    """The file's bytes, or None past :data:`MAX_GAIN_FILE_BYTES` (a FIFO or ``/dev/zero`` ends too)."""
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size > MAX_GAIN_FILE_BYTES:
            return None
        chunks, total = [], 0
        while chunk := fh.read(2**20):
            total += len(chunk)
            if total > MAX_GAIN_FILE_BYTES:
                return None
            chunks.append(chunk)
    return b"".join(chunks)


def load_gains(path: str | Path) -> GainSet:
    """Load and validate a gain file (any of the four encodings, told by the suffix).

    Parameters
    ----------
    path : str or Path
        ``.json``, ``.npz``, ``.mat`` or ``.yaml``/``.yml``.

    Returns
    -------
    GainSet
        With the controller, the gains, the provenance and the metadata.

    Raises
    ------
    GainFileError
        Missing, unreadable, corrupted or truncated file; wrong schema version; missing
        keys; matrix shapes that do not match their names; non-finite gains.

    Examples
    --------
    >>> import compliantctl
    >>> gains = compliantctl.load_gains("out/ccub-knee-gains.json")     # doctest: +SKIP
    >>> gains.controller.inputs                                          # doctest: +SKIP
    ('theta_m', 'theta_L', 'ref_theta_L')
    """
    path = Path(path)
    fmt = _SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise GainFileError(f"{path}: unknown gain file suffix {path.suffix!r}; expected one of {sorted(_SUFFIXES)}")
    try:
        raw = _read_bounded(path)
    except FileNotFoundError:
        raise GainFileError(f"{path}: gain file not found") from None
    except OSError as exc:
        raise GainFileError(f"{path}: cannot read gain file ({exc})") from None
    if raw is None:
        raise GainFileError(f"{path}: gain file is larger than {MAX_GAIN_FILE_BYTES} bytes (64 MiB), the limit "
                            "(see docs/gain-file-schema.md)")
    if not raw:
        raise GainFileError(f"{path}: gain file is empty (an interrupted write?)")
    return _gainset(DECODERS[fmt](raw, path), path)
