"""The table of SI factors (io/unit_table.py) converts as pint does, entry by entry and for every
quantity string of the shipped files, without building pint's registry.

pint's own conversion is the independent reference: each result must equal it exactly or within
one unit in the last place (the table multiplies the scales of a definition in pint's order, so
in practice the results are identical; 1 ulp is what a reordered product of three factors can
differ by, far below any tolerance of the toolbox).
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from compliantctl.errors import PlantFileError
from compliantctl.io.unit_table import DIMENSIONS, UNIT_TABLE
from compliantctl.io.units import SI_UNITS, _to_si_with_pint, is_dimensionless, registry, to_si, to_si_base

REPO = Path(__file__).resolve().parents[1]
SHIPPED_FILES = (sorted((REPO / "plants").glob("*.toml")) + sorted((REPO / "designs").glob("*.toml"))
                 + sorted((REPO / "docs" / "reference" / "examples").glob("*.toml"))
                 + [REPO / "compliantctl" / "parts" / "data" / "catalog.toml"])


def _within_one_ulp(ours: float, pints: float) -> bool:
    return ours == pints or abs(ours - pints) <= math.ulp(pints)


def _pint_dimension(quantity) -> tuple[int, ...]:
    dims = quantity.dimensionality
    assert set(dims) <= set(DIMENSIONS), f"{quantity}: a dimension outside {DIMENSIONS}"
    return tuple(int(dims.get(d, 0)) for d in DIMENSIONS)


def _pint_reads(text: str) -> bool:
    try:
        registry().Quantity(text)
    except Exception:  # noqa: BLE001 - pint raises many types; these strings are descriptions
        return False
    return True


def _shipped_quantity_strings() -> list[str]:
    """Every string of the shipped files that starts with a number and that pint reads as a quantity."""
    found: set[str] = set()

    def walk(node):
        if isinstance(node, dict):
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)
        elif isinstance(node, str) and re.match(r"\s*[-+]?\.?\d", node) and _pint_reads(node):
            found.add(node)

    for f in SHIPPED_FILES:
        walk(tomllib.loads(f.read_text()))
    return sorted(found)


SHIPPED = _shipped_quantity_strings()


def test_the_shipped_files_hold_quantity_strings_of_the_table():
    assert len(SHIPPED) > 80, f"the shipped files hold many quantity strings; found {len(SHIPPED)}"
    names = {n for text in SHIPPED for n in re.findall(r"[^\W\d]\w*|%|°", text.split(maxsplit=1)[-1])}
    missing = sorted(names - set(UNIT_TABLE))
    assert not missing, f"units of the shipped files that the table lacks (pint would be built for them): {missing}"


@pytest.mark.parametrize("name", sorted(UNIT_TABLE))
def test_each_entry_is_pints_unit_of_that_name(name):
    ureg = registry()
    reference = ureg.Quantity(1.0, ureg.Unit(ureg.get_name({"%": "percent", "°": "degree"}.get(name, name))))
    base = reference.to_base_units()
    entry = UNIT_TABLE[name]
    assert entry.dimension == _pint_dimension(base), f"{name}: dimension {entry.dimension} vs pint {base.dimensionality}"
    assert _within_one_ulp(entry.factor, float(base.magnitude)), \
        f"{name}: factor {entry.factor!r} vs pint's {float(base.magnitude)!r}"
    # and back: pint converts the SI value of one unit into that unit as 1
    back = ureg.Quantity(entry.factor, base.units).to(reference.units).magnitude
    assert _within_one_ulp(float(back), 1.0), f"{name}: {entry.factor!r} SI is {back!r} {name} by pint"


@pytest.mark.parametrize("name, expected", [("deg", math.pi / 180), ("arcmin", math.pi / 180 / 60),
                                            ("rpm", 2 * math.pi / 60), ("%", 0.01), ("g", 1e-3), ("h", 3600.0),
                                            ("GPa", 1e9), ("mN", 1e-3), ("µm", 1e-6)])
def test_entries_against_their_definitions(name, expected):
    # closed forms (SI brochure, 9th ed.: degree = π/180 rad, minute of arc = degree/60)
    assert UNIT_TABLE[name].factor == pytest.approx(expected, rel=4 * 2.0 ** -52), name


def _si_targets(dimension: tuple[int, ...]) -> dict[str, str]:
    """The SI units of the schemas with this dimension, and the coherent product of base units
    (``kg^1*m^2*s^-2``): target unit as to_si takes it -> the same unit in pint's words."""
    ureg = registry()
    targets = {key: full for key, full in SI_UNITS.items()
               if _pint_dimension(ureg.Quantity(1.0, ureg.Unit(full))) == dimension}
    powers = [(symbol, name, e) for (symbol, name), e in zip(
        (("kg", "kilogram"), ("m", "meter"), ("s", "second"), ("A", "ampere"), ("K", "kelvin")), dimension) if e]
    if powers:
        targets["*".join(f"{symbol}^{e}" for symbol, _, e in powers)] = " * ".join(f"{name} ** {e}" for _, name, e in powers)
    return targets


@pytest.mark.parametrize("text", SHIPPED)
def test_a_shipped_quantity_converts_as_pint_converts_it(text):
    ureg = registry()
    reference = ureg.Quantity(text)  # pint's own parser: an independent reading of our own strings
    base = float(reference.to_base_units().magnitude)
    ours = to_si_base(text, "shipped", PlantFileError)
    assert _within_one_ulp(ours, base), f"{text!r}: {ours!r} SI vs pint's {base!r}"
    targets = _si_targets(_pint_dimension(reference))
    assert targets, f"{text!r}: no SI unit of the schemas has its dimension"
    for unit, pint_unit in targets.items():
        pints = float(reference.to(ureg.Unit(pint_unit)).magnitude)
        ours = to_si(text, unit, "shipped", PlantFileError)
        assert _within_one_ulp(ours, pints), f"{text!r} in {unit}: {ours!r} vs pint's {pints!r}"
        assert ours == _to_si_with_pint(text, unit, "shipped", PlantFileError) or _within_one_ulp(
            ours, _to_si_with_pint(text, unit, "shipped", PlantFileError)), f"{text!r}: table and pint routes"


@pytest.mark.parametrize("text, unit", [("3 mN*m*s/rad", "N*m*s/rad"), ("2 kg cm^2", "kg*m^2"), ("5 /s", "Hz"),
                                        ("1.2 (kg*m)^2/(s^2)", "N^2*s^2"), ("7 V/(rpm)", "V*s/rad"),
                                        ("0.5 mohm", "ohm"), ("40 uH", "H"), ("3 arcsec", "rad"), ("2 mrad", "1")])
def test_compound_expressions_convert_as_pint(text, unit):
    ureg = registry()
    pints = float(ureg.Quantity(text.replace("^", "**")).to(ureg.Unit(SI_UNITS.get(unit, unit.replace("^", "**"))))
                  .magnitude)
    ours = to_si(text, unit, "f: k", PlantFileError)
    assert _within_one_ulp(ours, pints), f"{text!r} in {unit}: {ours!r} vs pint's {pints!r}"


@pytest.mark.parametrize("text, unit, fragment", [
    ("2 m", "kg*m^2", "has dimension [length], expected kg*m^2"),        # dimension error worded by pint
    ("3 Hz", "s", "has dimension 1 / [time], expected s"),
    ("0.09 kg*m^5", "kg*m^2", "exponent 5 on a unit"),                  # grammar error without pint
    ("1e300 km^4", "m^2*m^2", "not a finite number in m^2*m^2"),        # overflow in the table route
    ("2 inch", "m", None),                                              # outside the table: pint converts it
])
def test_errors_and_units_outside_the_table(text, unit, fragment):
    if fragment is None:
        assert to_si(text, unit, "f: k", PlantFileError) == pytest.approx(2 * 0.0254, rel=1e-12)  # 1 inch = 25.4 mm exactly
        return
    with pytest.raises(PlantFileError) as info:
        to_si(text, unit, "f: k", PlantFileError)
    assert fragment in str(info.value) and "f: k" in str(info.value), str(info.value)


@pytest.mark.parametrize("text, expected", [("1.2", True), ("25 %", True), ("0.1 rad", True), ("3 deg", True),
                                            ("2 m", False), ("5 N*m/rad", False), ("2 inch/m", True),
                                            ("2 inch", False), ("2^3", True), ("1 kg*__x", True)])
def test_is_dimensionless_reads_by_the_grammar(text, expected):
    # a string outside the grammar counts as dimensionless: to_si in "1" then words its error
    assert is_dimensionless(text) is expected, text


def test_a_sweep_factor_is_not_evaluated_by_pints_parser(tmp_path):
    """A sweep's `factors` entry "10**10**10" is refused by the grammar at once; pint's expression
    parser (which the sweep reader used to ask whether it was dimensionless) computes 10^(10^10)."""
    path = tmp_path / "bomb-verify.toml"
    path.write_text('schema = "compliantctl-verify/1"\n[verify]\nduration = "0.4 s"\n'
                    '[[verify.scenario]]\nname = "step"\n'
                    'step = [{ output = "theta_L", amplitude = "0.05 rad", time = "0.05 s" }]\n'
                    '[verify.sweep]\nmethod = "grid"\n[verify.sweep.parameters]\n'
                    '"load.inertia" = { distribution = "grid", factors = ["10**10**10"] }\n')
    code = ("import sys\nfrom compliantctl.errors import ScenarioError\n"
            "from compliantctl.io.scenario_file import load_scenario_file\n"
            "try:\n    load_scenario_file(sys.argv[1])\nexcept ScenarioError as exc:\n    print('ERROR', exc)\n")
    try:
        done = subprocess.run([sys.executable, "-c", code, str(path)], cwd=REPO, capture_output=True, text=True,
                              timeout=120, check=False)
    except subprocess.TimeoutExpired:
        pytest.fail("reading the sweep factor '10**10**10' did not finish in 120 s (pint evaluated it)")
    assert done.stdout.startswith("ERROR") and "exponents apply to units only" in done.stdout, \
        done.stdout + done.stderr[-2000:]
