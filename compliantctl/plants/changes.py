"""One vocabulary for changing a plant: typed changes, one path walker, one ``apply_changes``.

Every place that changes a plant's parameters speaks it: the design file's
``[operating_point]``, a scenario's ``parameters``, a sweep's draws, and the gain file, which
records the resolved changes so that ``compliantctl verify`` rebuilds the plant the design
used from the plant file alone (:func:`compliantctl.io.gain_file.load_gains`).

A change names a parameter by its path in the builder's frozen parameter object (a tuple of
field names, or a dotted string ``"actuator1.gear_stiffness"``; ``__`` is read as a dot) and
carries one SI number:

============================  =====================================================================
change                        effect on the parameters
============================  =====================================================================
:class:`SetValue`             the number at ``path`` becomes ``value`` (SI)
:class:`ScaleValue`           the number at ``path`` is multiplied by ``value``
:class:`StiffnessSegment`     ``path`` is a ``gear_stiffness`` beside a ``gear_curve``: the stiffness
                              becomes segment ``value`` (1-based) of the curve, and the gearbox's
                              ``gear_operating_torque`` is kept if it lies in that segment, else
                              cleared (the verification then linearises in the segment's middle)
:class:`OperatingTorque`      ``path`` is a ``gear_stiffness`` beside a ``gear_curve``: the gearbox
                              transmits ``value`` [N m] at the operating point, so the stiffness
                              becomes the curve's tangent there **and** ``gear_operating_torque``
                              becomes ``value`` (the springs' operating torque), together
============================  =====================================================================

A legs plant's URDF bodies are parameters too: ``"links[pelvis].mass"`` (the parameter object
scales the link's inertia with its mass and names the changed URDF,
:mod:`compliantctl.legs.link_masses`), so ``set``/``scale`` and a sweep's draws change a body's
mass like any other number.

``set``/``scale`` of a ``gear_stiffness`` leave its operating torque alone (a sweep varies the
stiffness, not the posture). Changes apply in order, each to the result of the previous one;
:func:`apply_changes` is pure (a new model, the old one untouched).

Examples
--------
>>> from compliantctl.plants.changes import OperatingTorque, SetValue, apply_changes
>>> import compliantctl
>>> knee = compliantctl.load_plant("plants/ccub-knee.toml")              # doctest: +SKIP
>>> at25 = apply_changes(knee, [OperatingTorque("gear_stiffness", 25.0)])  # doctest: +SKIP
>>> at25.springs[0].stiffness, at25.springs[0].operating_torque           # doctest: +SKIP
(13000.0, 25.0)
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from dataclasses import dataclass, fields, is_dataclass, replace
from typing import Any, ClassVar, Iterable, Mapping, Sequence

from .._readonly import field_names
from ..errors import ParameterError

__all__ = ["PlantChange", "SetValue", "ScaleValue", "StiffnessSegment", "OperatingTorque", "CHANGE_KINDS",
           "parameter_path", "dotted_path", "walk", "unread_reason", "replaced", "apply_changes", "applied_parameters",
           "gear_stiffness_paths",
           "change_from_record", "changes_to_table", "changes_from_table"]


def parameter_path(path: str | Sequence[str]) -> tuple[str, ...]:
    """A parameter path as a tuple of parts: field names and item keys.

    A part is a field name (a Python identifier) or an item of a tuple field in brackets: by
    position, ``[3]``, or by the item's ``joint`` (or ``name``) field, ``[r_knee]`` — so the
    legs' actuators are reached as ``"actuators[3].stiffness"`` or
    ``"actuators[r_knee].stiffness"``.

    Parameters
    ----------
    path : str or sequence of str
        ``"load.inertia"``, ``"load__inertia"``, ``("load", "inertia")``,
        ``"actuators[r_knee].drive.inertia"`` or ``("actuators", "[r_knee]", "drive", "inertia")``.

    Returns
    -------
    tuple of str
        Field names, and item keys as ``"[key]"``.

    Raises
    ------
    ParameterError
        For an empty path or a part that is neither a field name nor an item key.
    """
    if isinstance(path, str):
        return _parsed_path(path)  # a sweep asks for the same few paths at every run: parsed once
    return _checked_parts(path, tuple(path))


@functools.lru_cache(maxsize=1024)
def _parsed_path(path: str) -> tuple[str, ...]:
    """:func:`parameter_path` of a string (cached: a valid path's parts; a bad one raises each time)."""
    parts: list[str] = []
    for piece in path.replace("__", ".").split("."):
        match = _PART.fullmatch(piece)
        if match is None:
            parts.append(piece)  # refused below, with the whole path
            continue
        parts.append(match.group(1))
        parts += [f"[{k}]" for k in _KEY.findall(match.group(2))]
    return _checked_parts(path, tuple(parts))


def _checked_parts(path: str | Sequence[str], parts_t: tuple[str, ...]) -> tuple[str, ...]:
    """``parts_t``, or the :class:`ParameterError` naming ``path`` when a part is not a field name or an item key."""
    if not parts_t or not all(isinstance(p, str) and (p.isidentifier() or _is_key(p)) for p in parts_t) \
            or _is_key(parts_t[0]):
        raise ParameterError(f"parameter path {path!r}: expected field names joined by dots, e.g. 'load.inertia' "
                             "or 'actuator1.gear_stiffness', and items of a tuple field in brackets, by position or "
                             "joint name: 'actuators[3].stiffness', 'actuators[r_knee].stiffness'")
    return parts_t


_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[A-Za-z0-9_]+\])*)")
_KEY = re.compile(r"\[([A-Za-z0-9_]+)\]")


def _is_key(part: str) -> bool:
    return len(part) > 2 and part[0] == "[" and part[-1] == "]" and (part[1:-1].isdigit() or part[1:-1].isidentifier())


def dotted_path(path: str | Sequence[str]) -> str:
    """A parameter path written as files write it: ``"actuators[r_knee].stiffness"``.

    Parameters
    ----------
    path : str or sequence of str
        See :func:`parameter_path` (``__`` and dots alike).

    Returns
    -------
    str
        Field names joined by dots, item keys attached in brackets.

    Raises
    ------
    ParameterError
        For a path :func:`parameter_path` refuses.
    """
    return _dotted(parameter_path(path))


def _dotted(path: Sequence[str]) -> str:
    out = ""
    for part in path:
        out += part if (_is_key(part) or not out) else "." + part
    return out


def _item_label(item: Any) -> str | None:
    """The name an item of a tuple field is reached by: its ``joint`` (or ``name``) field."""
    for key in ("joint", "name"):
        value = getattr(item, key, None)
        if isinstance(value, str):
            return value
    return None


def _item(obj: Any, part: str, parts: Sequence[str]) -> int:
    """Position in the tuple ``obj`` of the item key ``part`` (``[3]`` or ``[r_knee]``)."""
    if not isinstance(obj, tuple):
        raise ParameterError(f"parameter path {_dotted(parts)!r}: {part} picks an item of a tuple, but the value "
                             f"there is a {type(obj).__name__}")
    key = part[1:-1]
    if key.isdigit():
        if int(key) >= len(obj):
            raise ParameterError(f"parameter path {_dotted(parts)!r}: item {part} does not exist; the tuple has "
                                 f"{len(obj)} items, [0] to [{len(obj) - 1}]")
        return int(key)
    labels = [_item_label(it) for it in obj]
    if key not in labels:
        named = [lb for lb in labels if lb is not None]
        raise ParameterError(f"parameter path {_dotted(parts)!r}: no item named {key!r}; "
                             f"valid: {named or '(the items have no joint or name)'} or a position [0] to "
                             f"[{len(obj) - 1}]")
    return labels.index(key)


def walk(params: Any, path: str | Sequence[str]) -> Any:
    """The value at ``path`` of a (nested) frozen parameter object.

    Parameters
    ----------
    params : dataclass instance
        A builder's parameter object (``model.params``).
    path : str or sequence of str
        See :func:`parameter_path`.

    Returns
    -------
    Any
        The field's value (SI for numbers).

    Raises
    ------
    ParameterError
        Naming the path, the part that is not a field (with the valid fields there), or the
        item key that does not exist (with the valid ones).
    """
    parts = parameter_path(path)
    obj = params
    for part in parts:
        if _is_key(part):
            obj = obj[_item(obj, part, parts)]
            continue
        if not is_dataclass(obj) or isinstance(obj, type) or part not in field_names(type(obj)):
            valid = [f.name for f in fields(obj)] if is_dataclass(obj) else []
            if isinstance(obj, tuple):
                raise ParameterError(f"parameter path {_dotted(parts)!r}: {part!r} follows a tuple; pick an item "
                                     f"first, e.g. {part!r} of item [0]: '...[0].{part}'")
            raise ParameterError(f"parameter path {_dotted(parts)!r}: {part!r} is not a parameter of "
                                 f"{type(obj).__name__}; valid: {valid}")
        obj = getattr(obj, part)
    return obj


def unread_reason(params: Any, path: str | Sequence[str]) -> str | None:
    """Why the parameter at ``path`` changes no plant, or None when the builder reads it.

    The object holding the field says which of its fields its model ignores (an
    ``unread_parameters()`` method, e.g.
    :meth:`~compliantctl.legs.actuators.JointActuator.unread_parameters`: the ``stiffness`` of a
    legs harmonic drive that takes its curve's tangent).

    Parameters
    ----------
    params : dataclass instance
        A builder's parameter object (``model.params``).
    path : str or sequence of str
        See :func:`parameter_path`.

    Returns
    -------
    str or None
        The reason, one sentence; None when the field is read.

    Raises
    ------
    ParameterError
        For a path that is not a field (see :func:`walk`).
    """
    parts = parameter_path(path)
    walk(params, parts)
    owner = walk(params, parts[:-1]) if len(parts) > 1 else params
    unread = getattr(owner, "unread_parameters", None)
    return unread().get(parts[-1]) if callable(unread) else None


def replaced(params: Any, path: str | Sequence[str], value: Any) -> Any:
    """A copy of the frozen parameter object with the field at ``path`` set to ``value``.

    The parameter objects check their ranges again (``__post_init__``), so an implausible
    value raises :class:`~compliantctl.errors.ParameterError` naming the quantity.

    Parameters
    ----------
    params : dataclass instance
        A builder's frozen parameter object (``model.params``).
    path : str or sequence of str
        See :func:`parameter_path`.
    value : Any
        The new value of the field (SI for numbers); any type the field accepts.

    Returns
    -------
    dataclass instance
        A new parameter object (every level on the path copied with
        :func:`dataclasses.replace`); ``params`` is unchanged.

    Raises
    ------
    ParameterError
        For a path that is not a field (see :func:`walk`) or a value out of its range.
    """
    parts = parameter_path(path)
    walk(params, parts)  # a bad path is named in full before anything is built
    return _replaced_parts(params, parts, value)


def _replaced_parts(obj: Any, parts: tuple[str, ...], value: Any) -> Any:
    head, rest = parts[0], parts[1:]
    if _is_key(head):  # an item of a tuple field: a new tuple with that item replaced
        k = _item(obj, head, parts)
        return obj[:k] + ((_replaced_parts(obj[k], rest, value) if rest else value),) + obj[k + 1:]
    return _copied(obj, head, _replaced_parts(getattr(obj, head), rest, value) if rest else value)


def _copied(obj: Any, name: str, value: Any) -> Any:
    """``dataclasses.replace(obj, **{name: value})``, the other init fields read by cached names.

    The class is called as ``replace`` calls it (every init field passed, ``__post_init__``
    run): only the lookup of the fields is saved (a sweep run copies a dozen parameter objects).
    """
    names = _init_field_names(type(obj))
    if names is None or name not in names:  # InitVars, a non-init field: replace says what is wrong
        return replace(obj, **{name: value})
    return type(obj)(**{n: value if n == name else getattr(obj, n) for n in names})


@functools.cache
def _init_field_names(cls: type) -> tuple[str, ...] | None:
    """The init fields ``replace`` passes for dataclass type ``cls``, None when it has InitVars (left to ``replace``)."""
    initvar = getattr(dataclasses, "_FIELD_INITVAR", None)
    if initvar is None or any(getattr(f, "_field_type", None) is initvar for f in cls.__dataclass_fields__.values()):
        return None
    return tuple(f.name for f in fields(cls) if f.init)


def _number(params: Any, path: tuple[str, ...]) -> float:
    current = walk(params, path)
    if isinstance(current, bool) or not isinstance(current, (int, float)):
        raise ParameterError(f"parameter {_dotted(path)!r} is a {type(current).__name__}, not a number; only "
                             "numeric parameters can be set or scaled")
    return float(current)


def _gear_parent(params: Any, path: tuple[str, ...], what: str) -> tuple[Any, Any]:
    """(parent parameter object, its gear curve) for a ``...gear_stiffness`` path."""
    walk(params, path)
    parent = walk(params, path[:-1]) if len(path) > 1 else params
    curve = getattr(parent, "gear_curve", None)
    if path[-1] != "gear_stiffness" or curve is None:
        raise ParameterError(f"parameter {_dotted(path)!r}: {what} needs a gear_stiffness with a gear_curve beside it "
                             "(a catalog gearbox); use a value or a scale instead")
    return parent, curve


@dataclass(frozen=True)
class PlantChange:
    """One change of a plant's parameters (base class; use a subclass).

    Parameters
    ----------
    path : tuple of str (or a dotted str)
        Where in the builder's parameter object.
    value : float
        SI number whose meaning the subclass states.
    """

    path: tuple[str, ...]
    value: float

    #: The name of this kind of change in files and gain-file records.
    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", parameter_path(self.path))
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ParameterError(f"parameter {self.dotted!r}: {self.kind} needs a finite number, got {v!r}")
        object.__setattr__(self, "value", float(v))

    @property
    def dotted(self) -> str:
        """The path as ``"a.b"``."""
        return _dotted(self.path)

    def applied(self, params: Any) -> Any:
        """The parameter object with this change (pure).

        Parameters
        ----------
        params : dataclass instance
            A builder's frozen parameter object (``model.params``).

        Returns
        -------
        dataclass instance
            A new parameter object; ``params`` is unchanged.
        """
        raise NotImplementedError

    def describe(self) -> str:
        """One line for reports.

        Returns
        -------
        str
            The path, the kind of change and its value, e.g. ``"load.inertia x 1.2"``.
        """
        raise NotImplementedError

    def to_record(self) -> dict[str, Any]:
        """``{"path": str, "kind": str, "value": float}`` (what the gain file stores).

        Returns
        -------
        dict
            ``path`` dotted, ``kind`` one of :data:`CHANGE_KINDS`, ``value`` the SI number;
            :func:`change_from_record` reads it back.
        """
        return {"path": self.dotted, "kind": self.kind, "value": float(self.value)}


@dataclass(frozen=True)
class SetValue(PlantChange):
    """The number at ``path`` becomes ``value`` (SI unit of the parameter)."""

    kind: ClassVar[str] = "set"

    def applied(self, params: Any) -> Any:
        """The parameter object with the number at ``path`` set to ``value`` (pure).

        Parameters
        ----------
        params : dataclass instance
            A builder's frozen parameter object (``model.params``).

        Returns
        -------
        dataclass instance
            A new parameter object; ``params`` is unchanged.

        Raises
        ------
        ParameterError
            If ``path`` is not a numeric parameter, or ``value`` is out of its range.
        """
        _number(params, self.path)  # walks the path: a bad one is named in full before anything is built
        return _replaced_parts(params, self.path, self.value)

    def describe(self) -> str:
        """One line for reports.

        Returns
        -------
        str
            ``"<path> = <value>"``.
        """
        return f"{self.dotted} = {self.value:g}"


@dataclass(frozen=True)
class ScaleValue(PlantChange):
    """The number at ``path`` is multiplied by ``value`` (> 0)."""

    kind: ClassVar[str] = "scale"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.value > 0:
            raise ParameterError(f"parameter {self.dotted!r}: scale factor must be > 0, got {self.value!r}")

    def applied(self, params: Any) -> Any:
        """The parameter object with the number at ``path`` multiplied by ``value`` (pure).

        Parameters
        ----------
        params : dataclass instance
            A builder's frozen parameter object (``model.params``).

        Returns
        -------
        dataclass instance
            A new parameter object; ``params`` is unchanged.

        Raises
        ------
        ParameterError
            If ``path`` is not a numeric parameter, or the scaled value is out of its range.
        """
        # (_number walks the path: a bad one is named in full before anything is built)
        return _replaced_parts(params, self.path, _number(params, self.path) * self.value)

    def describe(self) -> str:
        """One line for reports.

        Returns
        -------
        str
            ``"<path> x <factor>"``.
        """
        return f"{self.dotted} x {self.value:g}"


@dataclass(frozen=True)
class StiffnessSegment(PlantChange):
    """``gear_stiffness`` at ``path`` becomes segment ``value`` (1-based) of the gear curve beside it."""

    kind: ClassVar[str] = "stiffness_segment"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.value != int(self.value) or self.value < 1:
            raise ParameterError(f"parameter {self.dotted!r}: stiffness segment must be an integer >= 1, "
                                 f"got {self.value!r}")

    @property
    def segment(self) -> int:
        """The segment, 1-based."""
        return int(self.value)

    def applied(self, params: Any) -> Any:
        """The parameter object with ``gear_stiffness`` on segment ``value`` of its curve (pure).

        The ``gear_operating_torque`` beside it is kept if it lies on that segment, else set
        to None.

        Parameters
        ----------
        params : dataclass instance
            A builder's frozen parameter object (``model.params``).

        Returns
        -------
        dataclass instance
            A new parameter object; ``params`` is unchanged.

        Raises
        ------
        ParameterError
            If ``path`` is not a ``gear_stiffness`` with a ``gear_curve`` beside it, or the
            curve has no segment ``value``.
        """
        parent, curve = _gear_parent(params, self.path, "a stiffness segment")
        if self.segment > len(curve.stiffnesses):
            raise ParameterError(f"parameter {self.dotted!r}: segment {self.segment} does not exist; the gear curve "
                                 f"has segments 1..{len(curve.stiffnesses)} {curve.stiffnesses} N*m/rad")
        torque = getattr(parent, "gear_operating_torque", None)
        if torque is not None and curve.segment(torque) != self.segment - 1:
            torque = None  # the stated torque lies on another segment: the posture is no longer known
        fields_ = {"gear_stiffness": float(curve.stiffnesses[self.segment - 1])}
        if hasattr(parent, "gear_operating_torque"):
            fields_["gear_operating_torque"] = torque
        new_parent = replace(parent, **fields_)
        return replaced(params, self.path[:-1], new_parent) if len(self.path) > 1 else new_parent

    def describe(self) -> str:
        """One line for reports.

        Returns
        -------
        str
            ``"<path> = stiffness segment <n>"``.
        """
        return f"{self.dotted} = stiffness segment {self.segment}"


@dataclass(frozen=True)
class OperatingTorque(PlantChange):
    """The gearbox of ``gear_stiffness`` at ``path`` transmits ``value`` [N m] at the operating point.

    Sets the tangent stiffness of the gear curve at that torque and the gearbox's
    ``gear_operating_torque`` (the springs' operating torque the nonlinear verification
    linearises at) together.
    """

    kind: ClassVar[str] = "operating_torque"

    def applied(self, params: Any) -> Any:
        """The parameter object with the gear's tangent stiffness and operating torque at ``value`` (pure).

        ``gear_stiffness`` becomes the curve's tangent stiffness at ``value`` [N m] and
        ``gear_operating_torque`` (where the parameter object has one) becomes ``value``.

        Parameters
        ----------
        params : dataclass instance
            A builder's frozen parameter object (``model.params``).

        Returns
        -------
        dataclass instance
            A new parameter object; ``params`` is unchanged.

        Raises
        ------
        ParameterError
            If ``path`` is not a ``gear_stiffness`` with a ``gear_curve`` beside it.
        """
        parent, curve = _gear_parent(params, self.path, "an operating torque")
        fields_ = {"gear_stiffness": float(curve.tangent_stiffness(self.value))}
        if hasattr(parent, "gear_operating_torque"):
            fields_["gear_operating_torque"] = self.value
        new_parent = replace(parent, **fields_)
        return replaced(params, self.path[:-1], new_parent) if len(self.path) > 1 else new_parent

    def describe(self) -> str:
        """One line for reports.

        Returns
        -------
        str
            ``"<path> at operating torque <T> N*m"``.
        """
        return f"{self.dotted} at operating torque {self.value:g} N*m"


#: Change classes by their record ``kind``.
CHANGE_KINDS: Mapping[str, type[PlantChange]] = {c.kind: c for c in (SetValue, ScaleValue, StiffnessSegment,
                                                                    OperatingTorque)}


def applied_parameters(params: Any, changes: Iterable[PlantChange]) -> Any:
    """The parameter object with every change applied in order (pure).

    Parameters
    ----------
    params : dataclass instance
        A builder's frozen parameter object (``model.params``).
    changes : iterable of PlantChange
        Applied in order, each to the result of the previous one.

    Returns
    -------
    dataclass instance
        A new parameter object (``params`` itself without changes).

    Raises
    ------
    ParameterError
        If an item is not a :class:`PlantChange`, or a change cannot apply (see its ``applied``).
    """
    for change in changes:
        if not isinstance(change, PlantChange):
            raise ParameterError(f"expected a PlantChange, got {change!r}")
        params = change.applied(params)
    return params


def apply_changes(model: Any, changes: Iterable[PlantChange]) -> Any:
    """The model for ``model``'s plant with ``changes`` applied (the same model without any).

    Parameters
    ----------
    model : CompliantModel
        A model made by a builder (``model.params`` and ``model.builder`` set).
    changes : iterable of PlantChange
        Applied in order.

    Returns
    -------
    CompliantModel
        A new model; ``model`` is not touched.

    Raises
    ------
    ParameterError
        A bad path, a non-numeric parameter, a segment or operating torque without a gear
        curve, or a value out of its physical range.
    """
    changes = tuple(changes)
    if not changes:
        return model
    if model.builder is None or model.params is None:
        raise ParameterError(f"model {model.name!r} was not made by a builder; its parameters cannot change")
    return model.builder(applied_parameters(model.params, changes))


def gear_stiffness_paths(params: Any, prefix: tuple[str, ...] = ()) -> tuple[tuple[str, ...], ...]:
    """Paths of every ``gear_stiffness`` that has a ``gear_curve`` beside it (catalog gearboxes).

    Parameters
    ----------
    params : dataclass instance
        A builder's frozen parameter object (``model.params``); anything else has no paths.
    prefix : tuple of str, optional
        Prepended to every path found (the recursion's position).

    Returns
    -------
    tuple of tuple of str
        The paths, depth first in field order (``()`` when there is none).
    """
    found: list[tuple[str, ...]] = []
    if not is_dataclass(params) or isinstance(params, type):
        return ()
    names = {f.name for f in fields(params)}
    if {"gear_curve", "gear_stiffness"} <= names and params.gear_curve is not None:
        found.append(prefix + ("gear_stiffness",))
    for f in fields(params):
        v = getattr(params, f.name)
        if f.name != "gear_curve" and is_dataclass(v) and not isinstance(v, type):
            found += gear_stiffness_paths(v, prefix + (f.name,))
    return tuple(found)


def change_from_record(record: Mapping[str, Any]) -> PlantChange:
    """The change a gain-file record ``{"path", "kind", "value"}`` describes.

    Parameters
    ----------
    record : Mapping
        ``path`` (dotted str), ``kind`` (a key of :data:`CHANGE_KINDS`) and ``value`` (SI number),
        as :meth:`PlantChange.to_record` writes it.

    Returns
    -------
    PlantChange
        The change of that kind.

    Raises
    ------
    ParameterError
        For an unknown kind, a bad path or a value that is not a finite number.
    """
    kind = record.get("kind")
    if kind not in CHANGE_KINDS:
        raise ParameterError(f"plant change {dict(record)!r}: kind {kind!r} unknown; expected one of "
                             f"{list(CHANGE_KINDS)}")
    return CHANGE_KINDS[kind](record.get("path", ""), record.get("value"))


def changes_to_table(changes: Iterable[PlantChange]) -> dict[str, list[Any]]:
    """Changes as three parallel lists ``{"path": [...], "kind": [...], "value": [...]}``.

    Columns rather than a list of tables: every gain-file encoding (npz, MAT, ROS 2 YAML)
    holds lists of names and of numbers, not lists of tables.

    Parameters
    ----------
    changes : iterable of PlantChange
        The changes, in the order they apply.

    Returns
    -------
    dict of str to list
        ``path`` (dotted str), ``kind`` (str) and ``value`` (SI float), one entry per change.
    """
    records = [c.to_record() for c in changes]
    return {"path": [r["path"] for r in records], "kind": [r["kind"] for r in records],
            "value": [r["value"] for r in records]}


def changes_from_table(table: Mapping[str, Sequence[Any]]) -> tuple[PlantChange, ...]:
    """The inverse of :func:`changes_to_table` (columns of equal length).

    Parameters
    ----------
    table : Mapping of str to sequence
        ``path``, ``kind`` and ``value`` columns (a missing one is empty).

    Returns
    -------
    tuple of PlantChange
        The changes, in the columns' order.

    Raises
    ------
    ParameterError
        If the columns differ in length or a row is not a valid change (see :func:`change_from_record`).
    """
    paths, kinds, values = (list(table.get(k, [])) for k in ("path", "kind", "value"))
    if not len(paths) == len(kinds) == len(values):
        raise ParameterError(f"plant changes: path, kind and value lists differ in length "
                             f"({len(paths)}, {len(kinds)}, {len(values)})")
    return tuple(change_from_record({"path": p, "kind": k, "value": v}) for p, k, v in zip(paths, kinds, values))
