"""The harmonic-drive torque–deflection curve exists once (``compliantctl.parts.stiffness``).

Numbers: CSD-17-100-2A-GR of AMARSi D2.2 Table 2.3, transcribed here independently of the
catalog file: K = 0.84e4, 0.94e4, 1.30e4 N m/rad, break torques 3.9 and 12 N m.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.io.catalog_file import default_catalog
from compliantctl.parts import StiffnessCurve

ca = pytest.importorskip("casadi")

K1, K2, K3 = 0.84e4, 0.94e4, 1.30e4
T1, T2 = 3.9, 12.0
PHI1 = T1 / K1
PHI2 = PHI1 + (T2 - T1) / K2


def table_torque(phi: float) -> float:
    """T(φ) from Table 2.3 segment by segment (the closed form, written independently)."""
    a = abs(phi)
    if a < PHI1:
        t = K1 * a
    elif a < PHI2:
        t = T1 + K2 * (a - PHI1)
    else:
        t = T2 + K3 * (a - PHI2)
    return float(np.sign(phi) * t)


def table_slope(phi: float) -> float:
    a = abs(phi)
    return K1 if a < PHI1 else (K2 if a < PHI2 else K3)


@pytest.fixture(scope="module")
def curve() -> StiffnessCurve:
    return default_catalog().gearbox("CSD-17-100-2A-GR").stiffness_curve


def _deflections() -> np.ndarray:
    """Both signs, zero, the breaks exactly and 1e-9 rad either side, and the far segment."""
    grid = np.linspace(0.0, 3.0 * PHI2, 301)
    near = [b + d for b in (PHI1, PHI2) for d in (-1e-9, 0.0, 1e-9)]
    pos = np.concatenate([grid, near, [1e-12, 0.05]])
    return np.concatenate([-pos[::-1], pos])


def test_casadi_and_numpy_curves_equal_table_2_3(curve):
    phi = _deflections()
    expected = np.array([table_torque(p) for p in phi])
    scale = T2  # N m: round-off of the segment sums is a few ulp of the torques reached
    numpy_values = curve.torque(phi)
    assert np.allclose(numpy_values, expected, rtol=0, atol=1e-12 * scale * 10), "numpy T(φ) vs Table 2.3"
    sx, mx = ca.SX.sym("phi"), ca.MX.sym("phi")
    for sym in (sx, mx):
        fn = ca.Function("T", [sym], [curve.torque(sym, ops=ca)])
        values = np.array(fn(ca.DM(phi).T)).ravel()
        assert np.allclose(values, expected, rtol=0, atol=1e-12 * scale * 10), f"{type(sym).__name__} T(φ) vs Table 2.3"
        assert np.array_equal(values, numpy_values), f"{type(sym).__name__} and numpy evaluate the same formula"
    assert curve.torque(0.0) == 0.0 and curve.torque(-PHI1) == pytest.approx(-T1, rel=1e-14), "odd, through zero"


def test_casadi_derivative_is_the_segment_stiffness(curve):
    sym = ca.SX.sym("phi")
    slope = ca.Function("dT", [sym], [ca.jacobian(curve.torque(sym, ops=ca), sym)])
    phi = _deflections()
    away = np.min(np.abs(np.abs(phi)[:, None] - np.array([PHI1, PHI2])[None, :]), axis=1) > 1e-10
    for p in phi[away]:
        expected = table_slope(p)
        assert float(slope(p)) == pytest.approx(expected, rel=1e-12), f"dT/dφ at {p} rad"
        assert curve.torque_slope(p) == pytest.approx(expected, rel=1e-12), f"torque_slope at {p} rad"
    # at zero the odd curve's tangent is K1, as automatic differentiation must see it
    assert float(slope(0.0)) == pytest.approx(K1, rel=1e-12), "dT/dφ at φ = 0 is K1"


def test_deflection_inverts_torque(curve):
    phi = _deflections()
    assert np.allclose(curve.deflection(curve.torque(phi)), phi, rtol=0, atol=1e-15), "φ(T(φ)) = φ"
    torque = np.concatenate([np.linspace(-30.0, 30.0, 601), [T1, -T1, T2, -T2, 0.0]])
    assert np.allclose(curve.torque(curve.deflection(torque)), torque, rtol=0, atol=1e-12), "T(φ(T)) = T"
    assert curve.deflection(T2) == pytest.approx(PHI2, rel=1e-14), "deflection at T2 from Table 2.3"
    assert [curve.segment(t) for t in (0.0, T1, -T1, 8.0, T2, 30.0)] == [0, 1, 1, 1, 2, 2], \
        "segments (upper one at a break, Table 2.3: K2 for T1 <= T <= T2)"


def test_legs_spring_torque_is_the_curve_in_numpy_and_casadi(curve):
    """The legs' CasADi dynamics and its numpy reference use the curve (slope K1 at zero, too)."""
    from compliantctl.legs.actuators import JointActuator
    from compliantctl.legs.fast_dynamics import _spring_torque_expr
    from compliantctl.parts import reflect
    cat = default_catalog()
    drive = reflect("knee", cat.motor("RBE-01210"), "B", cat.gearbox("CSD-17-100-2A-GR"), 100.0)
    act = JointActuator(joint="knee", kind="harmonic", drive=drive, stiffness=K2, curve=curve,
                        tangent_at_equilibrium=True)
    sym = ca.SX.sym("delta")
    expr = _spring_torque_expr(ca, act, sym)
    fn = ca.Function("tau", [sym], [expr, ca.jacobian(expr, sym)])
    for p in _deflections():
        tau, k = (float(v) for v in fn(p))
        assert tau == pytest.approx(table_torque(p), abs=1e-10), f"legs CasADi τ_s({p})"
        assert act.spring_torque(p) == pytest.approx(table_torque(p), abs=1e-10), f"legs numpy τ_s({p})"
    assert float(fn(0.0)[1]) == pytest.approx(K1, rel=1e-12), "legs CasADi spring: tangent K1 at zero deflection"


def test_nonlinear_plant_spring_follows_the_curve_behind_its_backlash(repo):
    """x₀ solves T(z(x₀)) = T₀; outside the gap T(z(x)) is the curve at x − h (dead zone)."""
    knee = compliantctl.load_plant(repo / "plants/ccub-knee.toml")
    from compliantctl.verify import NonlinearOptions
    from compliantctl.verify.engine.nonlinear_plant import gap_curve_torque, nonlinear_plant
    t0 = 8.0
    plant = nonlinear_plant(knee, NonlinearOptions.none(stiffness_curve=True, backlash=True,
                                                        operating_torques={"gear": t0}), step=1e-3)
    law = plant.springs[0]
    curve = knee.springs[0].curve
    assert law.operating_torque == pytest.approx(t0, rel=1e-12), "operating torque reached"
    x0, h, eps = law.operating_deflection, law.half_gap, law.corner
    # the dead zone of the module docstring, written out: z(x₀) must be the curve's φ(T₀)
    z0 = 0.5 * ((x0 - h) + np.hypot(x0 - h, eps)) + 0.5 * ((x0 + h) - np.hypot(x0 + h, eps))
    assert z0 == pytest.approx(curve.deflection(t0), rel=1e-12), "z(x₀) = φ(T₀)"
    assert x0 == pytest.approx(curve.deflection(t0) + h, rel=1e-3), "x₀ ≈ φ(T₀) + h (the corner moves it by ~ε²/h)"
    x = np.linspace(-0.01, 0.01, 41)
    outside = np.abs(x) > law.half_gap + 20 * law.corner
    sym = ca.SX.sym("x")
    t_sym, c_sym = gap_curve_torque(sym, law.segment_stiffnesses, law.break_deflections, law.gap, ca)
    fn = ca.Function("Tz", [sym], [t_sym, c_sym])
    for xi in x:
        t_ca, c_ca = (float(v) for v in fn(xi))
        assert t_ca == pytest.approx(float(law.total_torque(xi)), rel=1e-14, abs=1e-14), "CasADi = numpy T(z(x))"
        assert c_ca == pytest.approx(float(law.contact(xi)), rel=1e-14, abs=1e-14), "CasADi = numpy contact"
    flank = np.array([table_torque(xi - np.sign(xi) * law.half_gap) for xi in x[outside]])
    assert np.allclose(law.total_torque(x[outside]), flank, rtol=1e-3), "flanks: T(|x| − h) sign x"


# ---------------------------------------------------------------------- one implementation
#: Functions outside parts/stiffness.py allowed to read a curve's break points, and why: none
#: of them computes a torque from them (that is :func:`curve_torque`'s job).
CURVE_DATA_READERS = {
    ("verify/engine/nonlinear_plant.py", "_spring_curve"): "builds the series curve from the gearbox's break torques",
    ("verify/engine/nonlinear_plant.py", "_default_operating_torque"): "picks the middle of a segment",
    ("verify/engine/nonlinear_plant.py", "break_deflections"): "SpringLaw hands its curve's breaks on",
    ("verify/engine/nonlinear_plant.py", "total_torque"): "SpringLaw passes its breaks to gap_curve_torque",
    ("verify/engine/dynamics.py", "_spring_terms"): "packs the breaks as parameters of gap_curve_torque",
    ("legs/fast_dynamics.py", "_step_key"): "the compile-cache key",
    ("hybrid/compiled_modes.py", "mode_key"): "the compile-cache key",
    ("impact/compiled.py", "parameter_vector"): "packs the breaks as parameters of curve_torque in the generated C",
    ("cli/parts_cmd.py", "_show"): "prints the catalog's break torques",
}


def _break_readers(path: Path) -> set[tuple[str, str]]:
    """(file, enclosing function) of every read of ``.break_deflections`` / ``.break_torques``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()

    def walk(node: ast.AST, func: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else func
            if isinstance(child, ast.Attribute) and child.attr in ("break_deflections", "break_torques"):
                found.add(name)
            walk(child, name)
    walk(tree, "<module>")
    return found


def test_no_module_reimplements_the_curve():
    root = Path(compliantctl.__file__).parent
    readers = set()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel == "parts/stiffness.py":
            continue
        readers |= {(rel, func) for func in _break_readers(path)}
    unexpected = sorted(readers - set(CURVE_DATA_READERS))
    assert not unexpected, (
        f"{unexpected} read a stiffness curve's break points: evaluate the curve with "
        "StiffnessCurve.torque/deflection/segment (numpy or ops=casadi) or parts.stiffness.curve_torque "
        "instead of re-implementing it (or add the reader to CURVE_DATA_READERS with its reason)")
    source = "\n".join(p.read_text(encoding="utf-8") for p in root.rglob("*.py") if p.name != "stiffness.py")
    assert "def curve_torque" not in source, "curve_torque is defined once, in parts/stiffness.py"


def test_a_curve_in_series_equals_the_checked_curve_of_its_segments_and_its_compliances_add(curve):
    # in_series builds the derived curve without checking again what its source checked (a sweep
    # run draws a cable and builds its series curves): the same curve as the checked constructor's
    cable = 3.0e4
    series = curve.in_series(cable)
    checked = StiffnessCurve(stiffnesses=tuple(k * cable / (k + cable) for k in curve.stiffnesses),
                             break_torques=curve.break_torques)
    assert series == checked and hash(series) == hash(checked)
    np.testing.assert_allclose(series.break_deflections, checked.break_deflections, rtol=1e-15, atol=0)
    torques = np.linspace(-3.0, 3.0, 41) * max(curve.break_torques)
    np.testing.assert_allclose(series.deflection(torques), curve.deflection(torques) + torques / cable, rtol=1e-12)
    # the breaks' deflections φᵢ = Σ (Tⱼ − Tⱼ₋₁)/Kⱼ (cumulative sum of the segments' compliances)
    steps = np.diff(np.concatenate(([0.0], series.break_torques))) / np.array(series.stiffnesses[:-1])
    np.testing.assert_allclose(series.break_deflections, np.cumsum(steps), rtol=1e-15, atol=0)
    with pytest.raises(compliantctl.errors.ParameterError, match="series spring stiffness"):
        curve.in_series(-1.0)
