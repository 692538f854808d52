"""The quasi-dancing pattern's entry from standing and exit back to it (``entry_shape``, ``exit_shape``, ``exit_time``).

Independent sources: the convex-combination bound of the envelope p = p_s + e(τ)(p_path − p_s),
0 <= e <= 1 (the reference stays in the range spanned by the standing ZMP and eqs. (3.1)–(3.2)
evaluated here); for the COM, the cart-table model's bounded solution c = ∫ (a/2) e^{−a|t−s|} p(s) ds,
a = √(g/z_c), a positive kernel of unit area, so the planned COM stays in the ZMP's range up to the
preview's truncation; the path's own derivatives, written out here, at the joins; one-sided finite
differences of the sampled reference with a stated step.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.errors import PatternError
from compliantctl.io.pattern_file import read_pattern
from compliantctl.walking.patterns import DancingSpec, FootGeometry
from compliantctl.walking.reference import smoothstep, zmp_reference
from compliantctl.walking.stage1 import plan_com

REPO = Path(__file__).resolve().parents[1]
DOUBLE = REPO / "designs" / "ccub-dance-double.toml"
DELIVERABLE = REPO / "designs" / "ccub-dance.toml"


def _range(m: DancingSpec) -> tuple[np.ndarray, np.ndarray]:
    """Low and high corners of the box spanned by the standing ZMP (0, 0) and the path (eqs. 3.1-3.2) [m]."""
    centre = np.array([m.offset, m.offset_y])
    half = np.array([m.amplitude_x, m.amplitude_y])
    return np.minimum(0.0, centre - half), np.maximum(0.0, centre + half)


def _windows(m: DancingSpec, t: np.ndarray) -> dict[str, np.ndarray]:
    t_on = m.start_standing + m.entry_time
    t_off = t_on + m.path_time
    return {"entry": (t >= m.start_standing - 1e-9) & (t < t_on + 1e-9),
            "exit": (t > t_off - 1e-9) & (t <= t_off + getattr(m, "exit_time", m.entry_time) + 1e-9)}


def _with(m: DancingSpec, **changes) -> DancingSpec:
    return DancingSpec(**{**{f: getattr(m, f) for f in m.__dataclass_fields__}, **changes})


def test_the_deliverables_file_keeps_its_splines_and_the_double_support_file_leaves_under_the_envelope():
    deliverable = read_pattern(DELIVERABLE).motion
    assert (deliverable.entry_shape, deliverable.exit_shape) == ("spline", "spline"), \
        "seed-models.md section 7: 'a spline moves the ZMP from 0 to the path'"
    assert deliverable.exit_time == deliverable.entry_time, "exit_time defaults to entry_time (one spline time)"
    double = read_pattern(DOUBLE).motion
    assert (double.entry_shape, double.exit_shape) == ("spline", "envelope"), "designs/ccub-dance-double.toml"


@pytest.mark.parametrize("entry_time, exit_time", [(1.0, 1.0), (1.5, 0.6)], ids=["1s-1s", "1.5s-0.6s"])
def test_the_envelopes_keep_the_reference_zmp_and_the_com_within_standing_and_the_path(entry_time, exit_time):
    shipped = read_pattern(DOUBLE)
    m = _with(shipped.motion, entry_time=entry_time, exit_time=exit_time, entry_shape="envelope",
              exit_shape="envelope")
    plan = plan_com(replace(shipped, motion=m))
    low, high = _range(m)
    for name, window in _windows(m, plan.reference.time).items():
        zmp = plan.reference.zmp[window]
        assert np.all(zmp >= low - 1e-12) and np.all(zmp <= high + 1e-12), \
            f"{name}: reference ZMP {zmp.min(axis=0)} .. {zmp.max(axis=0)} m outside {low} .. {high} m"
        # the bounded cart-table COM is a positive-kernel average of the ZMP; the causal preview
        # (1.6 s, e^{-a 1.6 s} ~ 2e-4) and its sub-mm cart error leave it within 1 mm of that
        com = plan.com[window, :2]
        assert np.all(com >= low - 1e-3) and np.all(com <= high + 1e-3), \
            f"{name}: COM {com.min(axis=0)} .. {com.max(axis=0)} m outside {low} .. {high} m (1 mm)"


def test_the_shipped_double_support_exit_stays_within_standing_and_the_path():
    spec = read_pattern(DOUBLE)
    plan = plan_com(spec)
    low, high = _range(spec.motion)
    window = _windows(spec.motion, plan.reference.time)["exit"]
    zmp, com = plan.reference.zmp[window], plan.com[window, :2]
    assert np.all(zmp >= low - 1e-12) and np.all(zmp <= high + 1e-12), f"exit ZMP {zmp.max(axis=0)} m"
    assert np.all(com >= low - 1e-3) and np.all(com <= high + 1e-3), f"exit COM {com.max(axis=0)} m"


def test_the_deliverables_splines_overshoot_the_path_that_the_envelope_keeps():
    """The measurement behind the option: the same dance with the splines leaves the range (it is no bound)."""
    spec = read_pattern(DOUBLE)
    splines = _with(spec.motion, entry_time=1.0, entry_shape="spline", exit_shape="spline")
    ref = zmp_reference(splines, spec.foot, spec.preview.sample_time)
    low, high = _range(splines)
    windows = _windows(splines, ref.time)
    assert ref.zmp[windows["entry"], 0].min() < low[0] - 0.03, "the entry spline dips 34 mm behind the path"
    assert ref.zmp[windows["exit"], 0].max() > high[0] + 0.02, "the exit spline reaches 66 mm, the path 40 mm"


def _one_sided(p: np.ndarray, j: int, h: float, side: int) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration at sample j from samples j, j+side, ... only (second order in h)."""
    q = [p[j + side * i] for i in range(4)]
    velocity = side * (-3 * q[0] + 4 * q[1] - q[2]) / (2 * h)
    acceleration = (2 * q[0] - 5 * q[1] + 4 * q[2] - q[3]) / h ** 2
    return velocity, acceleration


@pytest.mark.parametrize("shape", ["envelope", "spline"])
def test_the_joins_are_continuous_in_position_velocity_and_acceleration(shape):
    """Both shapes join C2 (eqs. 3.1-3.2 differentiated here); the envelope also in jerk."""
    m = DancingSpec(amplitude_x=0.02, amplitude_y=0.01, k=2, omega=2 * np.pi, offset=0.02, offset_y=0.018, cycles=1,
                    entry_time=0.5, exit_time=0.75, entry_shape=shape, exit_shape=shape, step_width=0.068,
                    start_standing=0.25, stop_standing=0.25)
    h = 1e-4
    ref = zmp_reference(m, FootGeometry(), h)
    kw = m.k * m.omega
    # the path at its start and (after whole cycles) its end, from eqs. (3.1)-(3.2): p, p', p''
    on_path = (np.array([m.offset, m.offset_y]), np.array([m.amplitude_x * kw, m.amplitude_y * m.omega]), np.zeros(2))
    standing = (np.zeros(2), np.zeros(2), np.zeros(2))
    t_on = m.start_standing + m.entry_time
    t_off = t_on + m.path_time
    joins = [(m.start_standing, standing, "standing | entry"), (t_on, on_path, "entry | path"),
             (t_off, on_path, "path | exit"), (t_off + m.exit_time, standing, "exit | standing")]
    # one-sided differences with h = 0.1 ms: truncation h^2/3 p''' ~ 1e-7 m/s and 11/12 h^2 p'''' ~ 1e-5 m/s^2
    # on this path (p''' <= A_x (k w)^3 = 40 m/s^3); round-off 4 eps |p| / h^2 ~ 1e-9 m/s^2
    for tj, (p, v, a), name in joins:
        j = int(round(tj / h))
        np.testing.assert_allclose(ref.zmp[j], p, atol=1e-12, err_msg=f"{shape}: position at {name}")
        for side in (-1, 1):
            velocity, acceleration = _one_sided(ref.zmp, j, h, side)
            np.testing.assert_allclose(velocity, v, atol=1e-5, err_msg=f"{shape}: velocity at {name}, side {side}")
            np.testing.assert_allclose(acceleration, a, atol=1e-3,
                                       err_msg=f"{shape}: acceleration at {name}, side {side}")
            if shape == "envelope":
                # and the jerk (the spline's jumps): the path's -A (k w)^3, -A_y w^3 at s = 0 and after whole
                # cycles, 0 standing; every 10th sample (1 ms): truncation ~ h^2 A_x (k w)^5 ~ 1e-2 m/s^3,
                # round-off ~ 60 eps |p| / h^3 ~ 1e-4 m/s^3
                q = [ref.zmp[j + side * 10 * i] for i in range(5)]
                jerk = side * (-5 * q[0] + 18 * q[1] - 24 * q[2] + 14 * q[3] - 3 * q[4]) / (2 * (10 * h) ** 3)
                expected = np.zeros(2) if p is standing[0] else \
                    -np.array([m.amplitude_x * kw ** 3, m.amplitude_y * m.omega ** 3])
                np.testing.assert_allclose(jerk, expected, atol=0.1, err_msg=f"jerk at {name}, side {side}")


def test_the_septic_envelope_has_no_jerk_at_its_ends():
    # e = 35t^4 - 84t^5 + 70t^6 - 20t^7: e(1) = 35 - 84 + 70 - 20 = 1; e' = 140 t^3 (1 - t)^3
    tau = np.linspace(0.0, 1.0, 2001)
    e = smoothstep(tau, continuity=3)
    assert e[0] == 0.0 and e[-1] == pytest.approx(1.0, abs=1e-15)
    slope = np.gradient(e, tau)
    np.testing.assert_allclose(slope[1:-1], 140 * tau[1:-1] ** 3 * (1 - tau[1:-1]) ** 3, atol=1e-5,
                               err_msg="e' = 140 tau^3 (1 - tau)^3 >= 0: monotone, and e', e'', e''' vanish at 0 and 1")
    assert np.all(np.diff(e) >= 0), "monotone: the blend never leaves [0, 1]"


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("lines, words", [
    ('exit_time = "0 s"', ["exit_time", "0 s", "> 0"]),
    ('exit_time = "-1 s"', ["exit_time", "-1 s", "> 0"]),
    ('exit_time = "3 s"\nexit_shape = "spline"', ["exit_time", "3 s", "longer than the soles allow",
                                                  'exit_shape = "envelope"']),
    ('entry_shape = "spline"\nentry_time = "2 s"', ["entry_time", "2 s", "longer than the soles allow"]),
    ('exit_time = "1e300 s"\nexit_shape = "spline"', ["exit_time", "1e+300 s", "longer than the soles allow"]),
    ('exit_shape = "ramp"', ["exit_shape", "ramp", "envelope"]),
], ids=["exit-zero", "exit-negative", "exit-spline-too-long", "entry-spline-too-long", "exit-spline-absurd",
        "unknown-shape"])
def test_bad_transitions_exit_2_naming_the_file_key_and_value(tmp_path, capsys, lines, words):
    text = DOUBLE.read_text().replace('plant = "../plants/ccub-legs.toml"',
                                      f'plant = "{(REPO / "plants" / "ccub-legs.toml").as_posix()}"')
    keys = [line.split("=")[0].strip() for line in lines.splitlines()]
    kept = [line for line in text.splitlines() if line.split("=")[0].strip() not in keys]
    at = kept.index("[dancing]") + 1
    path = tmp_path / "dance.toml"
    path.write_text("\n".join(kept[:at] + lines.splitlines() + kept[at:]) + "\n")
    with pytest.raises(PatternError) as err:
        read_pattern(path)
    rc = main(["pattern", str(path), "-o", str(tmp_path / "out.npz")])
    stderr = capsys.readouterr().err
    assert rc == 2, f"bad input exits 2, got {rc}: {stderr}"
    for w in [str(path), *words]:
        assert w in str(err.value) and w in stderr, f"{w!r} not in: {err.value}"
    assert not (tmp_path / "out.npz").exists(), "nothing written"
