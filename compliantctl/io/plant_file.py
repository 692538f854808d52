"""Plant files: TOML descriptions of a concrete plant, turned into a model.

Layout (see ``plants/*.toml`` for complete, commented examples)::

    schema = "compliantctl-plant/1"
    name = "ccub-knee"
    builder = "single_drive"         # a key of compliantctl.plants.BUILDERS
    electrical = "voltage"           # torque | voltage | voltage_inductance
    catalog = "my-parts.toml"        # optional user catalog, merged with the shipped one

    [drive]                          # [actuator], [actuator1..3] for cable-based builders
    motor = "RBE-01211"              # catalog part, or explicit joint-side values
    winding = "B"
    gearbox = "CSD-17-100-2A-GR"
    mounting = "circular_spline_fixed"
    operating_torque = "8 N*m"       # or stiffness_segment = 2, or gear_stiffness = "..."

    [load]
    inertia = "0.05 kg*m^2"

Values are SI numbers or strings with units (parsed by pint), dimension-checked here and
converted once; nothing in a plant file is executed.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import CatalogError, ParameterError, PlantFileError
from ..parts.catalog import Catalog, default_catalog, load_catalog
from ..parts.drive import Drive, reflect
from ..parts.gearbox import MOUNTINGS
from ..parts.stiffness import StiffnessCurve
from ..plants import BUILDERS, COUPLINGS, ELECTRICAL_MODELS
from ..plants.model import CompliantModel
from ..plants.params import CableActuator, Load
from ..validation import PHYSICAL_RANGES, check_scalar
from .tables import MISSING, Table, read_toml

__all__ = ["load_plant", "read_plant", "PlantSpec", "PLANT_SCHEMA", "file_sha256", "read_drive", "read_cable_actuator",
           "read_operating_torque", "physical_quantity"]

PLANT_SCHEMA = "compliantctl-plant/1"


@dataclass(frozen=True)
class PlantSpec:
    """What a plant file says: the builder, its parameters and where they came from."""

    path: Path
    builder: str
    params: Any
    description: str
    sha256: str
    build_fn: Callable[[Any], CompliantModel] | None = None

    def build(self) -> CompliantModel:
        """The model (the builder applied to the parameters)."""
        fn = self.build_fn or BUILDERS[self.builder][0]
        return fn(self.params)


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def physical_quantity(t: Table, key: str, kind: str, default: Any = MISSING, *, positive: bool = False,
                      nonnegative: bool = False, nonzero: bool = False) -> float:
    """``t[key]`` in the SI unit of ``kind``, checked against that kind's plausible range.

    Parameters
    ----------
    t : Table
        The table holding the key.
    key : str
        The key.
    kind : str
        A key of :data:`compliantctl.validation.PHYSICAL_RANGES` (``"inertia"`` [kg m^2],
        ``"rotational stiffness"`` [N m/rad] ...); it sets the unit and the range.
    default : float, optional
        Returned (unchecked) when the key is absent; without it the key is required.
    positive, nonnegative, nonzero : bool, optional
        Sign constraints (zero is allowed by the range only when these allow it).

    Returns
    -------
    float
        The value in the kind's SI unit.

    Raises
    ------
    PlantFileError
        (``t.error``) naming the file, the key, the value as written, the range and the unit.
    """
    value = t.quantity(key, PHYSICAL_RANGES[kind].unit or "1", default, positive=positive, nonnegative=nonnegative,
                       nonzero=nonzero)
    if key in t:
        raw = t.data[key]
        check_scalar(t.where(key) + (f" = {raw!r}" if isinstance(raw, str) else ""), value, kind=kind, error=t.error)
    return value


def _check_against_peak(t: Table, gearbox: Any) -> None:
    """An ``operating_torque`` beyond the gearbox's catalog ``peak_torque`` is an error."""
    raw = t.data.get("operating_torque")
    if raw is None or raw == "equilibrium":
        return
    torque = t.quantity("operating_torque", "N*m")
    if abs(torque) > gearbox.peak_torque:
        raise t.fail("operating_torque", f"{raw!r} exceeds the peak torque of gearbox {gearbox.name} "
                     f"(catalog peak_torque = {gearbox.peak_torque:g} N*m, the limit for repeated peak torque); "
                     f"expected |operating_torque| <= {gearbox.peak_torque:g} N*m")


def read_drive(t: Table, name: str, catalog: Catalog, *, equilibrium_torque: bool = False
               ) -> tuple[Drive, StiffnessCurve | None, float]:
    """A reflected drive from a [drive]-like table; also the gearbox curve and tangent stiffness.

    With ``equilibrium_torque=True``, ``operating_torque = "equilibrium"`` is accepted: the
    caller (the legs builder) takes the tangent at the static equilibrium torque, and the
    first segment's stiffness is returned as the nominal value.
    """
    supply = physical_quantity(t, "supply_voltage", "voltage", float("inf"), positive=True)
    if "motor" in t:
        try:
            motor = catalog.motor(t.string("motor"))
        except CatalogError as exc:
            raise t.fail("motor", str(exc)) from None
        winding = t.string("winding", "B")
        if winding not in motor.windings:
            raise t.fail("winding", f"{winding!r} is not a winding of {motor.name}; available: {sorted(motor.windings)}")
        gearbox = None
        if "gearbox" in t:
            try:
                gearbox = catalog.gearbox(t.string("gearbox"))
            except CatalogError as exc:
                raise t.fail("gearbox", str(exc)) from None
            _check_against_peak(t, gearbox)
        if "ratio" in t:
            ratio = physical_quantity(t, "ratio", "gear ratio", nonzero=True)
            t.string("mounting", "")  # documented alongside, if given
        elif gearbox is not None:
            ratio = gearbox.ratio(t.string("mounting", choices=MOUNTINGS))
        else:
            raise t.missing(("gearbox", "ratio"), "give a gearbox (with mounting) or a ratio")
        drive = reflect(name, motor, winding, gearbox, ratio, supply_voltage=supply)
        curve = gearbox.stiffness_curve if gearbox else None
    else:
        try:
            drive = Drive(
                name=name,
                rotor_inertia=physical_quantity(t, "rotor_inertia", "inertia", positive=True),
                viscous_damping=physical_quantity(t, "viscous_damping", "rotational damping", 0.0, nonnegative=True),
                torque_constant=physical_quantity(t, "torque_constant", "torque constant", 1.0, nonzero=True),
                back_emf_constant=physical_quantity(t, "back_emf_constant", "back-EMF constant", 1.0, nonzero=True),
                resistance=physical_quantity(t, "resistance", "resistance", 1.0, positive=True),
                inductance=physical_quantity(t, "inductance", "inductance", 0.0, nonnegative=True),
                ratio=physical_quantity(t, "ratio", "gear ratio", 1.0, nonzero=True),
                supply_voltage=supply,
            )
        except ParameterError as exc:
            raise PlantFileError(f"{t.source}: [{t.path}] {exc}") from None
        curve = None
    if equilibrium_torque and curve is not None and t.data.get("operating_torque") == "equilibrium":
        t.raw("operating_torque")
        return drive, curve, curve.stiffnesses[0]
    return drive, curve, _gear_stiffness(t, curve)


def read_operating_torque(t: Table) -> float | None:
    """The ``operating_torque`` a drive table states [N m], or None (after :func:`read_drive`)."""
    raw = t.data.get("operating_torque")
    if raw is None or raw == "equilibrium":
        return None
    return t.quantity("operating_torque", "N*m")


def _gear_stiffness(t: Table, curve: StiffnessCurve | None) -> float:
    given = [k for k in ("gear_stiffness", "operating_torque", "stiffness_segment") if k in t]
    if len(given) > 1:
        raise t.fail(given[1], f"give only one of gear_stiffness, operating_torque, stiffness_segment (got {given})")
    if "gear_stiffness" in t:
        return physical_quantity(t, "gear_stiffness", "rotational stiffness", positive=True)
    if curve is None:
        if given:
            raise t.fail(given[0], "needs a catalog gearbox (its stiffness curve); give gear_stiffness instead")
        raise t.missing(("gear_stiffness",), "no catalog gearbox to take it from")
    if "stiffness_segment" in t:
        seg = t.integer("stiffness_segment", low=1, high=len(curve.stiffnesses))
        return curve.stiffnesses[seg - 1]
    if "operating_torque" in t:
        return curve.tangent_stiffness(t.quantity("operating_torque", "N*m"))
    raise t.missing(("operating_torque", "stiffness_segment", "gear_stiffness"),
                    "the operating torque (or a segment) selects the tangent stiffness of the gearbox curve")


def _load(t: Table) -> Load:
    return Load(inertia=physical_quantity(t, "inertia", "inertia", positive=True),
                damping=physical_quantity(t, "damping", "rotational damping", 0.0, nonnegative=True))


def _cable_stiffness(t: Table) -> float:
    if "cable_stiffness" in t and "cable" in t:
        raise t.fail("cable", "give either cable_stiffness or a [cable] table (area, modulus, length), not both")
    if "cable" in t:
        c = t.table("cable")
        value = (physical_quantity(c, "area", "area", positive=True) * physical_quantity(c, "modulus", "elastic modulus", positive=True)
                 / physical_quantity(c, "length", "length", positive=True))  # K_c = A E / L
        c.finish()
        return value
    return physical_quantity(t, "cable_stiffness", "linear stiffness", positive=True)


def read_cable_actuator(t: Table, name: str, catalog: Catalog, full: bool) -> CableActuator:
    """A motor–gearbox–cable unit from an [actuator]-like table (the table is finished)."""
    drive, curve, km = read_drive(t, name, catalog)
    actuator = CableActuator(
        drive=drive, gear_stiffness=km, gear_operating_torque=read_operating_torque(t),
        cable_stiffness=_cable_stiffness(t),
        wheel_radius=physical_quantity(t, "wheel_radius", "length", positive=True),
        wheel_inertia=physical_quantity(t, "wheel_inertia", "inertia", MISSING if full else 0.0, nonnegative=True),
        wheel_damping=physical_quantity(t, "wheel_damping", "rotational damping", 0.0, nonnegative=True),
        gear_curve=curve,
    )
    t.finish()
    return actuator


def _params(top: Table, builder: str, catalog: Catalog, name: str, electrical: str) -> Any:
    params_cls = BUILDERS[builder][1]
    common = dict(name=name, electrical=electrical)
    if builder == "single_drive":
        d = top.table("drive")
        drive, curve, km = read_drive(d, "m", catalog)
        gear_damping = physical_quantity(d, "gear_damping", "rotational damping", 0.0, nonnegative=True)
        d.finish()
        load = top.table("load")
        params = dict(drive=drive, gear_stiffness=km, gear_damping=gear_damping, load=_load(load), gear_curve=curve,
                      gear_operating_torque=read_operating_torque(d))
        load.finish()
    elif builder in ("cable_drive", "cable_drive_reduced"):
        full = builder == "cable_drive"
        load = top.table("load")
        params = dict(actuator=read_cable_actuator(top.table("actuator"), "m", catalog, full), load=_load(load),
                      pulley_radius=physical_quantity(top, "pulley_radius", "length", positive=True),
                      alpha=physical_quantity(top, "alpha", "damping time constant", 0.0, nonnegative=True))
        load.finish()
    elif builder in ("differential_drive", "differential_drive_reduced"):
        full = builder == "differential_drive"
        la, lb = top.table("load_a"), top.table("load_b")
        params = dict(actuator1=read_cable_actuator(top.table("actuator1"), "m1", catalog, full),
                      actuator2=read_cable_actuator(top.table("actuator2"), "m2", catalog, full),
                      load_a=_load(la), load_b=_load(lb),
                      pulley_radius_a=physical_quantity(top, "pulley_radius_a", "length", positive=True),
                      pulley_radius_b=physical_quantity(top, "pulley_radius_b", "length", positive=True),
                      alpha=physical_quantity(top, "alpha", "damping time constant", 0.0, nonnegative=True))
        la.finish(), lb.finish()
    else:  # waist_drive
        la, lb, lc = top.table("load_a"), top.table("load_b"), top.table("load_c")
        params = dict(actuator1=read_cable_actuator(top.table("actuator1"), "m1", catalog, False),
                      actuator2=read_cable_actuator(top.table("actuator2"), "m2", catalog, False),
                      actuator3=read_cable_actuator(top.table("actuator3"), "m3", catalog, False),
                      load_a=_load(la), load_b=_load(lb), load_c=_load(lc),
                      pulley_radius_a=physical_quantity(top, "pulley_radius_a", "length", positive=True),
                      pulley_radius_b=physical_quantity(top, "pulley_radius_b", "length", positive=True),
                      pulley_radius_c=physical_quantity(top, "pulley_radius_c", "length", positive=True),
                      yaw_drag_radius=physical_quantity(top, "yaw_drag_radius", "length", nonnegative=True),
                      alpha=physical_quantity(top, "alpha", "damping time constant", 0.0, nonnegative=True),
                      decoupling_gain=top.quantity("decoupling_gain", "1", 0.0),
                      coupling=top.string("coupling", "symmetric", choices=COUPLINGS))
        la.finish(), lb.finish(), lc.finish()
    try:
        return params_cls(**common, **params)
    except ParameterError as exc:
        raise PlantFileError(f"{top.source}: {exc}") from None


def read_plant(path: str | Path, *, catalog: Catalog | None = None) -> PlantSpec:
    """Read and validate a plant file without building the model.

    Parameters
    ----------
    path : str or Path
        The TOML plant file.
    catalog : Catalog, optional
        Parts to resolve names against (default: shipped catalog plus the file's ``catalog``).

    Raises
    ------
    PlantFileError
        Naming the file, the key path, the value and what was expected.
    """
    path = Path(path)
    data = read_toml(path, PlantFileError, "plant file")
    top = Table(data, str(path), "", PlantFileError)
    top.schema(PLANT_SCHEMA)
    builder = top.string("builder", choices=tuple(BUILDERS) + ("legs",))
    if builder == "legs":
        # multibody legs live in their own room (optional dependency: pin)
        from ..legs.plant_file import read_legs_plant
        return read_legs_plant(path, top)
    name = top.string("name", path.stem)
    description = top.string("description", "")
    electrical = top.string("electrical", "voltage", choices=ELECTRICAL_MODELS)
    top.raw("notes", None)  # free-form provenance notes (table or string), kept in the file only
    cat = catalog or default_catalog()
    if "catalog" in top:
        user = (path.parent / top.string("catalog")).resolve()
        try:
            cat = cat.merged(load_catalog(user))
        except CatalogError as exc:
            raise top.fail("catalog", str(exc)) from None
    params = _params(top, builder, cat, name, electrical)
    top.finish()
    return PlantSpec(path=path, builder=builder, params=params, description=description, sha256=file_sha256(path))


def load_plant(path: str | Path, *, catalog: Catalog | None = None) -> CompliantModel:
    """Load a plant file and return its model.

    Examples
    --------
    >>> import compliantctl
    >>> model = compliantctl.load_plant("plants/ccub-knee.toml")   # doctest: +SKIP
    >>> model.ss(outputs=["theta_L", "tau_gear"])                 # doctest: +SKIP
    """
    return read_plant(path, catalog=catalog).build()
