"""Design checks flag poles that ring at or near the Nyquist frequency and print them as what they are."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from compliantctl.synthesis import DiscreteController, check_design
from compliantctl.synthesis.checks import describe_pole, is_ringing

TS = 0.5e-3  # s: f_s = 2 kHz, the sampling at which z = -0.755 read "1004 Hz, zeta 0.089"


def _loop_with_poles(plant_a: np.ndarray):
    """A discrete plant x+ = A x + B u, y = x1, under a controller with no feedback.

    The closed-loop poles are then the plant's eigenvalues (and the controller's deadbeat
    state): a loop whose poles are known in closed form.
    """
    n = plant_a.shape[0]
    plant = control.ss(plant_a, np.eye(n)[:, [0]], np.eye(n)[[0]], [[0.0]], dt=TS, inputs=["u"], outputs=["y"],
                       states=[f"x{i}" for i in range(n)])
    ctrl = DiscreteController(Ts=TS, A=[[0.0]], B=[[0.0, 0.0]], C=[[0.0]], D=[[0.0, 0.0]],
                              states=("xc",), inputs=("y", "ref_y"), outputs=("u",))
    return plant, ctrl


def test_negative_real_pole_is_flagged_and_printed_as_alternating():
    # a feedback gain of 1.255 on the plant z = 0.5 puts the closed-loop pole at 0.5 - 1.255 = -0.755
    plant = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=TS, inputs=["u"], outputs=["y"], states=["x"])
    ctrl = DiscreteController(Ts=TS, A=[[0.0]], B=[[0.0, 0.0]], C=[[0.0]], D=[[-1.255, 1.255]],
                              states=("xc",), inputs=("y", "ref_y"), outputs=("u",))
    report = check_design(plant, ctrl, n_frequencies=200)
    np.testing.assert_allclose(report.ringing_poles, [-0.755], atol=1e-12,
                               err_msg="the closed-loop pole 0.5 - 1.255 = -0.755 is flagged as ringing")
    formal = abs(np.log(complex(-0.755))) / TS / (2 * np.pi)  # the old reading: ln(z)/Ts as a frequency
    zeta = -math.log(0.755) / abs(np.log(complex(-0.755)))
    assert formal == pytest.approx(1004.0, abs=0.1) and zeta == pytest.approx(0.089, abs=1e-3), \
        "the misleading continuous 'equivalent' is 1004 Hz, zeta 0.089 (the issue's reading)"
    text = "\n".join(report.summary_lines())
    assert "alternating (f_s/2 = 1000 Hz ringing), decays by 0.755 per sample" in text, text
    assert "1004" not in text and "1003" not in text, f"no continuous-time (f, zeta) reading of it:\n{text}"
    assert len(report.warnings) == 1 and "ringing pole z = -0.755" in report.warnings[0], report.warnings


@pytest.mark.parametrize("angle_over_pi, radius, ringing", [
    (0.9, 0.6, True),    # 0.45 f_s: rings near Nyquist
    (0.81, 0.3, True),   # just beyond 0.8 pi
    (0.5, 0.9, False),   # f_s/4: an ordinary oscillatory mode
    (0.79, 0.9, False),  # just inside 0.8 pi
    (0.95, 0.05, False), # falls below 1 % within two samples: not flagged
])
def test_near_nyquist_complex_pair(angle_over_pi, radius, ringing):
    th = angle_over_pi * np.pi
    a = radius * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])  # eigenvalues r e^{+-j th}
    report = check_design(*_loop_with_poles(a), n_frequencies=200)
    assert (report.ringing_poles.size == 2) == ringing, (
        f"pair r = {radius}, arg = {angle_over_pi} pi: ringing {ringing}, flagged {report.ringing_poles}")
    z = radius * np.exp(1j * th)
    assert is_ringing(z) == ringing
    if ringing:
        f = angle_over_pi / 2 / TS  # Hz: arg z / (2 pi Ts)
        assert describe_pole(z, TS) == f"ringing at {f:.4g} Hz ({angle_over_pi / 2:.2f} f_s), decays by {radius:.3g} " \
                                       "per sample"
        assert len(report.warnings) == 1, "one warning per conjugate pair"
    else:
        assert report.warnings == ()


def test_ordinary_pole_keeps_its_continuous_equivalent():
    s = complex(-0.7 * 2 * np.pi * 50, 2 * np.pi * 50 * math.sqrt(1 - 0.49))  # 50 Hz, zeta 0.7
    z = np.exp(s * TS)
    assert describe_pole(z, TS) == "fn = 50 Hz, zeta = 0.700", describe_pole(z, TS)
    assert describe_pole(1e-12, TS) == "deadbeat"


def test_design_command_prints_the_waist_ringing_poles(capsys, tmp_path):
    from pathlib import Path
    from compliantctl.cli.main import main
    root = Path(__file__).resolve().parents[1]
    assert main(["design", str(root / "designs" / "waist-lqg.toml"), "-o", str(tmp_path / "w.json")]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.strip().startswith("-0.74")]
    assert rows and "alternating (f_s/2 = 500 Hz ringing), decays by 0.742 per sample" in rows[0], \
        f"the waist's z = -0.742 is printed as what it is:\n{rows}"
    assert "Hz" not in rows[0].split("alternating")[0], "no (f, zeta) columns for it"
    assert "warning: ringing pole z = -0.741992" in out, "and flagged"
