"""The four encodings of a gain document: JSON, npz, MAT and ROS 2 YAML (bytes <-> nested dict).

The document is the nested dict of :func:`compliantctl.io.gain_file.gain_document` (matrix
``data`` as 2-D float arrays); :mod:`compliantctl.io.gain_file` validates what the decoders
return. Every encoder is deterministic (sorted keys, exact floats, no timestamps) and no
decoder executes anything (``json``, ``yaml.safe_load``, ``np.load(allow_pickle=False)``,
``scipy.io.loadmat``). The layouts are documented in ``docs/gain-file-schema.md``.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import GainFileError

__all__ = ["ENCODERS", "DECODERS"]

#: Tables whose keys are dotted names (nested on the dots in a MAT file).
_DOTTED = ("parameters", "labels", "operating_point", "units")
#: Fixed text in place of the MAT-file header's creation date (determinism).
_MAT_HEADER = b"MATLAB 5.0 MAT-file, written by compliantctl (compliantctl-gains/1)"
#: Fixed date of the npz zip entries (the zip epoch), for byte-identical files.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _name_list(value: Any, path: Path, key: str) -> list[str]:
    if isinstance(value, str):
        return [value]  # a one-element cell array, squeezed by loadmat
    if isinstance(value, np.ndarray):
        value = value.ravel().tolist()
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [str(v) for v in value]
    raise GainFileError(f"{path}: {key}: expected a list of names, got {value!r}")


# ---------------------------------------------------------------------------- encoders
def _plain(obj: Any, *, matrix_rows: bool, inf_as_null: bool) -> Any:
    """Python builtins only (json/yaml): numpy → float/list; matrices as rows or flat lists."""
    if isinstance(obj, dict):
        return {str(k): _plain(v, matrix_rows=matrix_rows, inf_as_null=inf_as_null) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        if obj.ndim == 2:
            return [[float(v) for v in row] for row in obj] if matrix_rows else [float(v) for v in obj.ravel()]
        return [_plain(v, matrix_rows=matrix_rows, inf_as_null=inf_as_null) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [_plain(v, matrix_rows=matrix_rows, inf_as_null=inf_as_null) for v in obj]
    if isinstance(obj, (bool, str, int)) and not isinstance(obj, np.integer):
        return obj
    if isinstance(obj, (float, np.floating, np.integer)):
        x = float(obj)
        if not math.isfinite(x) and inf_as_null:
            return None
        return x
    raise GainFileError(f"cannot encode {obj!r} ({type(obj).__name__}) in a gain file")


def _encode_json(doc: dict[str, Any]) -> bytes:
    text = json.dumps(_plain(doc, matrix_rows=True, inf_as_null=True), sort_keys=True, indent=1,
                      allow_nan=False, ensure_ascii=True)
    return (text + "\n").encode("ascii")


def _node_name(doc: dict[str, Any]) -> str:
    name = "".join(ch if ch.isalnum() else "_" for ch in doc.get("name", "") or "controller")
    return name if name[:1].isalpha() else f"c_{name}"


def _encode_yaml(doc: dict[str, Any]) -> bytes:
    import yaml
    body = {_node_name(doc): {"ros__parameters": _plain(doc, matrix_rows=False, inf_as_null=False)}}
    text = yaml.safe_dump(body, sort_keys=True, default_flow_style=None, width=100, allow_unicode=False)
    return ("# compliantctl gain file (schema compliantctl-gains/1), ROS 2 parameter layout\n" + text).encode("ascii")


#: npz entry standing for an empty table (a zip of leaves has no other way to keep one).
_EMPTY_TABLE = "__empty_table__"


def _leaves(doc: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(doc, dict):
        if not doc:
            return [(f"{prefix}{_EMPTY_TABLE}", np.zeros(0))]
        out: list[tuple[str, Any]] = []
        for k in sorted(doc):
            out += _leaves(doc[k], f"{prefix}{k}/")
        return out
    return [(prefix.rstrip("/"), doc)]


def _np_leaf(value: Any) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return np.asarray(value, dtype=float)
    if isinstance(value, str):
        return np.array(value)
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, str) for v in value):
            return np.array(value)
        if not value:
            return np.array([], dtype="<U1")
        return np.array(value, dtype=float)
    if isinstance(value, bool):
        return np.array(value)
    return np.array(float(value))


def _encode_npz(doc: dict[str, Any]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for key, value in _leaves(doc):
            npy = io.BytesIO()
            np.lib.format.write_array(npy, _np_leaf(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
            info.external_attr = 0o644 << 16
            zf.writestr(info, npy.getvalue())
    return buf.getvalue()


def _mat_tree(doc: Any) -> Any:
    if isinstance(doc, dict):
        out: dict[str, Any] = {}
        for k in sorted(doc):
            v = doc[k]
            if k in _DOTTED:
                out[k] = _mat_tree(_nest_dotted(v))
            else:
                out[k] = _mat_tree(v)
        return out
    if isinstance(doc, (list, tuple)):
        if doc and all(isinstance(v, str) for v in doc):
            return np.array(list(doc), dtype=object)
        return np.array(doc, dtype=float) if doc else np.zeros((1, 0))
    if isinstance(doc, np.ndarray):
        return np.asarray(doc, dtype=float)
    return doc


def _mat_key(key: str) -> str:
    """A MATLAB-safe field name (letters, digits, underscores; starts with a letter)."""
    safe = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in key)
    return safe if safe[:1].isalpha() else f"x_{safe}"


def _nest_dotted(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{"a.b": 1} → {"a": {"b": 1}} with MATLAB-safe keys (the original names kept in ``names__``)."""
    out: dict[str, Any] = {}
    for key in sorted(flat):
        node = out
        parts = [_mat_key(p) for p in key.split(".")]
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise GainFileError(f"cannot write {key!r} to a MAT file: {p!r} is both a value and a group")
        node[parts[-1]] = flat[key]
    return out


def _encode_mat(doc: dict[str, Any]) -> bytes:
    from scipy.io import savemat
    tree = _mat_tree(doc)
    # the dotted names are lost in MATLAB field nesting: keep them, in order, beside
    for group in ("parameters", "labels", "operating_point"):
        names = sorted(doc["plant"].get(group, {}))
        tree["plant"][f"{group}_names"] = np.array(names, dtype=object) if names else np.zeros((1, 0))
    names = sorted(doc["signals"].get("units", {}))
    tree["signals"]["unit_names"] = np.array(names, dtype=object) if names else np.zeros((1, 0))
    buf = io.BytesIO()
    savemat(buf, tree, format="5", oned_as="row", do_compression=False, long_field_names=True)
    data = bytearray(buf.getvalue())
    data[:116] = _MAT_HEADER.ljust(116, b" ")  # the header holds time.asctime(): not reproducible
    return bytes(data)


#: Format name -> encoder (nested document -> bytes).
ENCODERS = {"json": _encode_json, "yaml": _encode_yaml, "npz": _encode_npz, "mat": _encode_mat}


# ---------------------------------------------------------------------------- decoders
def _decode_json(raw: bytes, path: Path) -> dict[str, Any]:
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GainFileError(f"{path}: not a valid JSON gain file (corrupted or truncated?): {exc}") from None


def _decode_yaml(raw: bytes, path: Path) -> dict[str, Any]:
    import yaml
    try:
        # libyaml's safe loader when present (same result; 40-state legs design: the whole
        # load_gains takes 177 ms, the pure-Python parse alone 374 ms); the dumper stays the
        # pure-Python one so that the bytes written do not depend on the installation
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load(raw.decode("utf-8"), Loader=loader)
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise GainFileError(f"{path}: not a valid YAML gain file (corrupted or truncated?): {exc}") from None
    if not isinstance(data, dict) or len(data) != 1:
        raise GainFileError(f"{path}: expected one node '<name>: {{ros__parameters: ...}}', got {type(data).__name__}")
    (node,) = data.values()
    if not isinstance(node, dict) or "ros__parameters" not in node:
        raise GainFileError(f"{path}: missing key 'ros__parameters' under the node name")
    return node["ros__parameters"]


def _decode_npz(raw: bytes, path: Path) -> dict[str, Any]:
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:  # np.load reads lazily and may skip the CRC check
            bad = zf.testzip()
        if bad is not None:
            raise GainFileError(f"{path}: npz entry {bad!r} fails its CRC check (corrupted)")
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            flat = {k: z[k] for k in z.files}
    except GainFileError:
        raise
    except Exception as exc:  # zipfile/numpy raise many types on damaged archives
        raise GainFileError(f"{path}: not a valid npz gain file (corrupted or truncated?): {exc}") from None
    doc: dict[str, Any] = {}
    for key, arr in flat.items():
        parts = key.split("/")
        node = doc
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        if parts[-1] != _EMPTY_TABLE:
            node[parts[-1]] = arr.item() if arr.ndim == 0 else arr
    return doc


def _from_mat(obj: Any) -> Any:
    if hasattr(obj, "_fieldnames"):
        return {f: _from_mat(getattr(obj, f)) for f in obj._fieldnames}
    if isinstance(obj, np.ndarray) and obj.dtype == object:
        return [_from_mat(v) for v in obj.ravel()]
    return obj


def _flatten_mat(tree: Any, names: Any, path: Path, group: str) -> dict[str, Any]:
    names = _name_list(names, path, group + "_names")
    out = {}
    for name in names:
        node = tree
        for p in name.split("."):
            if not isinstance(node, dict) or _mat_key(p) not in node:
                raise GainFileError(f"{path}: {group} {name!r} listed but missing")
            node = node[_mat_key(p)]
        out[name] = node
    return out


def _decode_mat(raw: bytes, path: Path) -> dict[str, Any]:
    from scipy.io import loadmat
    try:
        m = loadmat(io.BytesIO(raw), squeeze_me=True, struct_as_record=False, chars_as_strings=True)
    except Exception as exc:  # scipy raises many types on damaged files
        raise GainFileError(f"{path}: not a valid MAT gain file (corrupted or truncated?): {exc}") from None
    doc = {k: _from_mat(v) for k, v in m.items() if not k.startswith("__")}
    try:
        for group in ("parameters", "labels", "operating_point"):
            doc["plant"][group] = _flatten_mat(doc["plant"].get(group, {}), doc["plant"].pop(f"{group}_names", []),
                                               path, f"plant.{group}")
        doc["signals"]["units"] = _flatten_mat(doc["signals"].get("units", {}),
                                               doc["signals"].pop("unit_names", []), path, "signals.units")
    except (KeyError, TypeError, AttributeError):
        pass  # reported as missing keys by the validation below
    return doc


#: Format name -> decoder (bytes, path for messages -> nested document).
DECODERS = {"json": _decode_json, "yaml": _decode_yaml, "npz": _decode_npz, "mat": _decode_mat}
