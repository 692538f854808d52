"""The four encodings of a gain document: JSON, npz, MAT and ROS 2 YAML (bytes <-> nested dict).

The document is the nested dict of :func:`compliantctl.io.gain_file.gain_document` (matrix
``data`` as 2-D float arrays); :mod:`compliantctl.io.gain_file` validates what the decoders
return. Every encoder is deterministic (sorted keys, exact floats, no timestamps) and no
decoder executes anything (``json``, ``yaml.safe_load``, ``np.load(allow_pickle=False)``,
``scipy.io.loadmat``). The layouts are documented in ``docs/gain-file-schema.md``.

The decoders read untrusted files, so sizes are checked before anything is allocated: the
file itself (:data:`MAX_GAIN_FILE_BYTES`, checked by the loader), what it expands to
(:data:`MAX_DECODED_BYTES`: npz members and the ``.npy`` shapes they declare, MAT compressed
elements and the arrays they declare), the compression ratio of npz members
(:data:`MAX_COMPRESSION_RATIO`), the MAT-5 layout of every MAT array (scipy's reader trusts it)
and the nesting of tables and lists (:data:`MAX_NESTING`; YAML aliases are refused). The 40-state
legs gain file is 0.10-0.15 MB in each encoding (npz: 228 members), far below each limit.
"""

from __future__ import annotations

import io
import json
import math
import struct
import zipfile
import zlib
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import GainFileError
from ..runtime.middleware import ros2_node_name  # the one node-name rule (export --format ros2 too)

__all__ = ["ENCODERS", "DECODERS", "MAX_GAIN_FILE_BYTES", "MAX_DECODED_BYTES", "MAX_COMPRESSION_RATIO",
           "MAX_NESTING"]

#: Largest gain file read [bytes] (64 MiB).
MAX_GAIN_FILE_BYTES = 64 * 2**20
#: Largest total a gain file may expand to when decoded [bytes] (64 MiB).
MAX_DECODED_BYTES = 64 * 2**20
#: Largest ratio of declared to stored size of an npz member above 1 MiB (a zip bomb's is ~1000).
MAX_COMPRESSION_RATIO = 100
#: Deepest nesting of tables and lists in a gain document (the schema needs 4).
MAX_NESTING = 32

#: Tables whose keys are dotted names (nested on the dots in a MAT file).
_DOTTED = ("parameters", "labels", "operating_point", "units")
#: Fixed text in place of the MAT-file header's creation date (determinism).
_MAT_HEADER = b"MATLAB 5.0 MAT-file, written by compliantctl (compliantctl-gains/2)"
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
    return ros2_node_name(doc.get("name", ""))


def _encode_yaml(doc: dict[str, Any]) -> bytes:
    import yaml  # PyYAML (~90 ms to import): only the .yaml encoding needs it (start-up time)
    body = {_node_name(doc): {"ros__parameters": _plain(doc, matrix_rows=False, inf_as_null=False)}}
    text = yaml.safe_dump(body, sort_keys=True, default_flow_style=None, width=100, allow_unicode=False)
    return ("# compliantctl gain file (schema compliantctl-gains/2), ROS 2 parameter layout\n" + text).encode("ascii")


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
    from scipy.io import savemat  # scipy.io (~60 ms to import): only the .mat encoding needs it (start-up time)
    tree = _mat_tree(doc)
    # the dotted names are lost in MATLAB field nesting: keep them, in order, beside
    for group in ("parameters", "labels", "operating_point"):
        if group not in doc["plant"]:
            continue  # plant.operating_point: version 1 only
        names = sorted(doc["plant"][group])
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
def _too_deep(path: Path, what: str) -> GainFileError:
    return GainFileError(f"{path}: {what} nests tables or lists more than {MAX_NESTING} levels deep; "
                         "a gain document needs 4 (see docs/gain-file-schema.md)")


def _check_nesting(doc: Any, path: Path, what: str) -> None:
    """Iterative depth check (a tree: the decoders never share nodes)."""
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        for child in children:
            if isinstance(child, (dict, list)):
                if depth >= MAX_NESTING:
                    raise _too_deep(path, what)
                stack.append((child, depth + 1))


def _decode_json(raw: bytes, path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(raw.decode("utf-8"))
    except ValueError as exc:  # bad UTF-8, bad JSON, or an integer of more than 4300 digits
        raise GainFileError(f"{path}: not a valid JSON gain file (corrupted or truncated?): {exc}") from None
    except RecursionError:
        raise _too_deep(path, "the JSON file") from None
    _check_nesting(doc, path, "the JSON file")
    return doc


def _check_yaml_events(text: str, loader: Any, path: Path) -> None:
    """Nesting depth and aliases from the parser's events, before any node is composed."""
    import yaml  # PyYAML (~90 ms to import): only the .yaml encoding needs it (start-up time)
    depth = 0
    for event in yaml.parse(text, Loader=loader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_NESTING + 2:  # the node name and ros__parameters wrap the document
                raise _too_deep(path, "the YAML file")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(event, yaml.AliasEvent):
            raise GainFileError(f"{path}: YAML alias *{event.anchor} refused (a gain file writes every value out)")


def _decode_yaml(raw: bytes, path: Path) -> dict[str, Any]:
    import yaml  # PyYAML (~90 ms to import): only the .yaml encoding needs it (start-up time)
    try:
        # libyaml's safe loader when present (same result; 40-state legs design: the whole
        # load_gains takes 177 ms, the pure-Python parse alone 374 ms); the dumper stays the
        # pure-Python one so that the bytes written do not depend on the installation
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        text = raw.decode("utf-8")
        _check_yaml_events(text, loader, path)
        data = yaml.load(text, Loader=loader)
    except (ValueError, yaml.YAMLError) as exc:  # ValueError: bad UTF-8, an integer of more than 4300 digits
        raise GainFileError(f"{path}: not a valid YAML gain file (corrupted or truncated?): {exc}") from None
    except RecursionError:  # pragma: no cover - the event check bounds the depth first
        raise _too_deep(path, "the YAML file") from None
    if not isinstance(data, dict) or len(data) != 1:
        raise GainFileError(f"{path}: expected one node '<name>: {{ros__parameters: ...}}', got {type(data).__name__}")
    (node,) = data.values()
    if not isinstance(node, dict) or "ros__parameters" not in node:
        raise GainFileError(f"{path}: missing key 'ros__parameters' under the node name")
    return node["ros__parameters"]


def _npz_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> np.ndarray:
    """One ``.npy`` member, its header's shape x itemsize checked against the declared size first."""
    with zf.open(info) as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            raise GainFileError(f"{path}: npz entry {info.filename!r}: unsupported .npy version {version}")
        if dtype.hasobject:
            raise GainFileError(f"{path}: npz entry {info.filename!r} holds Python objects (refused: nothing from "
                                "a file runs as code)")
        needed = math.prod(shape) * dtype.itemsize
        stored = info.file_size - fp.tell()
        if needed != stored:
            raise GainFileError(f"{path}: npz entry {info.filename!r} declares shape {shape} of {dtype} "
                                f"({needed} bytes) but holds {stored} bytes (corrupted or forged)")
        data = fp.read(needed)
    if len(data) != needed:  # pragma: no cover - zipfile checks the size and the CRC
        raise GainFileError(f"{path}: npz entry {info.filename!r} is truncated")
    arr = np.frombuffer(data, dtype=dtype)
    return arr.reshape(shape[::-1]).transpose() if fortran else arr.reshape(shape)


def _decode_npz(raw: bytes, path: Path) -> dict[str, Any]:
    flat: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            infos = zf.infolist()
            total = sum(i.file_size for i in infos)
            if total > MAX_DECODED_BYTES:
                raise GainFileError(f"{path}: npz entries declare {total} bytes uncompressed; a gain file may "
                                    f"expand to at most {MAX_DECODED_BYTES} bytes (64 MiB)")
            for info in infos:
                ratio = info.file_size / max(info.compress_size, 1)
                if info.file_size > 2**20 and ratio > MAX_COMPRESSION_RATIO:
                    raise GainFileError(f"{path}: npz entry {info.filename!r} expands {ratio:.0f} times "
                                        f"(at most {MAX_COMPRESSION_RATIO} accepted above 1 MiB): a zip bomb?")
                if not info.filename.endswith(".npy"):
                    raise GainFileError(f"{path}: npz entry {info.filename!r} is not a .npy array")
                key = info.filename[:-4]
                if key.count("/") >= MAX_NESTING:
                    raise _too_deep(path, f"npz entry {info.filename[:80]!r}...")
                flat[key] = _npz_member(zf, info, path)  # zipfile checks each member's CRC at its end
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
            if not isinstance(node, dict):
                raise GainFileError(f"{path}: npz entry {key!r}: {p!r} is both an array and a group")
        if parts[-1] != _EMPTY_TABLE:
            if isinstance(node.get(parts[-1]), dict):
                raise GainFileError(f"{path}: npz entry {key!r} is both an array and a group")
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


#: MAT-5 data types and array classes the check needs (MATLAB "MAT-File Format", 2019).
_MI_INT8, _MI_INT32, _MI_UINT32, _MI_MATRIX, _MI_COMPRESSED, _MI_UTF8 = 1, 5, 6, 14, 15, 16
#: Bytes per element of the numeric and character data types (8, 10 and 11 are reserved).
_MI_SIZES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 16: 1, 17: 2, 18: 4}
_MI_NUMERIC = {1, 2, 3, 4, 5, 6, 7, 9, 12, 13}
_MI_CHARACTERS = {2, 4, 16, 17, 18}
_MX_CELL, _MX_STRUCT, _MX_CHAR = 1, 2, 4
_MX_NUMERIC = set(range(6, 16))  # double, single, int8 .. uint64
_MX_COMPLEX = 0x0800


def _mat_elements(buf: bytes, start: int, end: int, order: str, path: Path):
    """(type, data start, data end) of the data elements of ``buf[start:end]``."""
    pos = start
    while pos + 8 <= end:
        word, second = struct.unpack_from(order + "II", buf, pos)
        if word >> 16:  # small data element: type and size in one word, data in the next 4 bytes
            kind, nbytes, data, pos = word & 0xFFFF, word >> 16, pos + 4, pos + 8
            if nbytes > 4:
                raise GainFileError(f"{path}: MAT element of {nbytes} bytes in a 4-byte slot (corrupted)")
        else:
            kind, nbytes, data = word, second, pos + 8
            pos = data + (nbytes if kind == _MI_COMPRESSED else -(-nbytes // 8) * 8)
        if data + nbytes > end:
            raise GainFileError(f"{path}: MAT element declares {nbytes} bytes past the end (corrupted or truncated)")
        yield kind, data, data + nbytes


def _inflated_size(compressed: bytes, budget: int, path: Path) -> int:
    """Size of ``compressed`` once inflated [bytes], counted 1 MiB at a time up to ``budget``."""
    inflater, size, tail = zlib.decompressobj(), 0, compressed
    try:
        while tail and not inflater.eof:
            size += len(inflater.decompress(tail, 2**20))
            tail = inflater.unconsumed_tail
            if size > budget:
                raise GainFileError(f"{path}: MAT compressed elements expand beyond {MAX_DECODED_BYTES} bytes "
                                    "(64 MiB), the limit of a gain file: a zip bomb?")
    except zlib.error as exc:
        raise GainFileError(f"{path}: MAT compressed element is damaged: {exc}") from None
    return size


def _check_mat_sizes(raw: bytes, path: Path) -> None:
    """Bound what ``loadmat`` will allocate: decompressed bytes and every array's declared size."""
    if len(raw) < 128 or raw[126:128] not in (b"IM", b"MI"):
        raise GainFileError(f"{path}: not a MAT 5 gain file (no MAT-5 header; corrupted or truncated?)")
    order = "<" if raw[126:128] == b"IM" else ">"
    budget = MAX_DECODED_BYTES
    matrices: list[tuple[bytes, int, int, int]] = []
    for kind, start, end in _mat_elements(raw, 128, len(raw), order, path):
        if kind not in (_MI_MATRIX, _MI_COMPRESSED):
            raise GainFileError(f"{path}: MAT top-level element of data type {kind}; expected arrays (corrupted)")
        if kind == _MI_COMPRESSED:
            budget -= _inflated_size(raw[start:end], budget, path)
            data = zlib.decompress(raw[start:end])
            inner = list(_mat_elements(data, 0, len(data), order, path))
            if [k for k, _, _ in inner] != [_MI_MATRIX]:
                raise GainFileError(f"{path}: MAT compressed element does not hold one array (corrupted)")
            matrices += [(data, s, e, 1) for k, s, e in inner]
        elif kind == _MI_MATRIX:
            matrices.append((raw, start, end, 1))
    declared = 0
    while matrices:
        buf, start, end, depth = matrices.pop()
        if depth > MAX_NESTING:
            raise _too_deep(path, "the MAT file")
        if start == end:
            continue  # an empty array written as a bare tag
        children, size = _check_mat_array(list(_mat_elements(buf, start, end, order, path)), buf, order, path)
        declared += size
        if declared > MAX_DECODED_BYTES:
            raise GainFileError(f"{path}: MAT arrays declare more than {MAX_DECODED_BYTES} bytes (64 MiB), the "
                                "limit of a gain file")
        matrices += [(buf, s, e, depth + 1) for s, e in children]


def _check_mat_array(subs: list[tuple[int, int, int]], buf: bytes, order: str,
                     path: Path) -> tuple[list[tuple[int, int]], int]:
    """One miMATRIX element laid out as the format says (scipy's reader trusts the layout and can
    crash the process on a forged one); returns its child arrays and its declared size [bytes]."""
    def corrupted(what: str) -> GainFileError:
        return GainFileError(f"{path}: MAT array {what} (corrupted or forged)")

    kinds = [k for k, _, _ in subs]
    lengths = [e - s for _, s, e in subs]
    if len(subs) < 3 or kinds[:3] != [_MI_UINT32, _MI_INT32, _MI_INT8] or lengths[0] != 8 \
            or lengths[1] < 8 or lengths[1] % 4:
        raise corrupted("without flags, dimensions and name")
    flags = struct.unpack_from(order + "I", buf, subs[0][1])[0]
    mx_class = flags & 0xFF
    dims = struct.unpack_from(f"{order}{lengths[1] // 4}i", buf, subs[1][1])
    if any(d < 0 for d in dims):
        raise corrupted(f"with negative dimensions {dims}")
    count = math.prod(dims)
    if mx_class in _MX_NUMERIC:
        parts = 2 if flags & _MX_COMPLEX else 1
        if len(subs) != 3 + parts or any(k not in _MI_NUMERIC or n != count * _MI_SIZES[k]
                                         for k, n in zip(kinds[3:], lengths[3:])):
            raise corrupted(f"of class {mx_class}: its data does not hold {count} numbers")
        return [], count * 8 * parts
    if mx_class == _MX_CHAR:
        if len(subs) != 4 or kinds[3] not in _MI_CHARACTERS or not (
                count <= lengths[3] <= 4 * count if kinds[3] == _MI_UTF8 else lengths[3] == count * _MI_SIZES[kinds[3]]):
            raise corrupted(f"of characters: its data does not hold {count} characters")
        return [], count * 4
    if mx_class == _MX_CELL:
        if len(subs) != 3 + count or any(k != _MI_MATRIX for k in kinds[3:]):
            raise corrupted(f"of cells: expected {count} arrays")
        return [(s, e) for _, s, e in subs[3:]], count * 8
    if mx_class == _MX_STRUCT:
        if len(subs) < 5 or kinds[3:5] != [_MI_INT32, _MI_INT8] or lengths[3] != 4:
            raise corrupted("of a struct without field names")
        name_length = struct.unpack_from(order + "i", buf, subs[3][1])[0]
        if name_length <= 0 or lengths[4] % name_length:
            raise corrupted(f"of a struct with field names of length {name_length}")
        n_fields = lengths[4] // name_length
        if len(subs) != 5 + count * n_fields or any(k != _MI_MATRIX for k in kinds[5:]):
            raise corrupted(f"of a struct: expected {count * n_fields} field arrays")
        return [(s, e) for _, s, e in subs[5:]], count * 8 * max(n_fields, 1)
    raise GainFileError(f"{path}: MAT arrays of class {mx_class} have no place in a gain file (only numbers, "
                        "characters, cells and structs)")


def _decode_mat(raw: bytes, path: Path) -> dict[str, Any]:
    from scipy.io import loadmat  # scipy.io (~60 ms to import): only the .mat encoding needs it (start-up time)
    _check_mat_sizes(raw, path)
    try:
        m = loadmat(io.BytesIO(raw), squeeze_me=True, struct_as_record=False, chars_as_strings=True)
    except Exception as exc:  # scipy raises many types on damaged files
        raise GainFileError(f"{path}: not a valid MAT gain file (corrupted or truncated?): {exc}") from None
    doc = {k: _from_mat(v) for k, v in m.items() if not k.startswith("__")}
    try:
        for group in ("parameters", "labels", "operating_point"):
            if group not in doc["plant"] and f"{group}_names" not in doc["plant"]:
                continue  # plant.operating_point: version 1 only
            doc["plant"][group] = _flatten_mat(doc["plant"].get(group, {}), doc["plant"].pop(f"{group}_names", []),
                                               path, f"plant.{group}")
        doc["signals"]["units"] = _flatten_mat(doc["signals"].get("units", {}),
                                               doc["signals"].pop("unit_names", []), path, "signals.units")
    except (KeyError, TypeError, AttributeError):
        pass  # reported as missing keys by the validation below
    return doc


#: Format name -> decoder (bytes, path for messages -> nested document).
DECODERS = {"json": _decode_json, "yaml": _decode_yaml, "npz": _decode_npz, "mat": _decode_mat}
