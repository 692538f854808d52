"""The linear part's discretisation from one matrix exponential, against independent sources.

:func:`~compliantctl.verify.engine.compiled_run.half_step_exponentials` gives e^{Ah/2},
Φ(h/2) and Φ(h) (Φ(τ) = ∫₀^τ e^{As} ds B) from one exponential (the full step by the
semigroup property). The references here are computed another way: SciPy's zero-order-hold
discretisation (``scipy.signal.cont2discrete``, method ``"zoh"``) at h/2 and h, the Taylor
series of e^{Mτ} of the block matrix M = [[A, B], [0, 0]] summed term by term (scaled and
squared back), and for an invertible A the closed form A⁻¹(e^{Ah} − I)B. Compared to a
tolerance, never bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete

import compliantctl

from compliantctl.verify.engine.compiled_run import half_step_exponentials
from compliantctl.verify.engine.nonlinear_plant import nonlinear_plant
from compliantctl.verify.scenarios.scenario import NonlinearOptions

ROOT = Path(__file__).resolve().parents[1]


def _series_exponential(m: np.ndarray, tau: float, squarings: int = 12, terms: int = 30) -> np.ndarray:
    """e^{M τ} from its Taylor series at τ/2^s, squared s times (the series alone, no Padé)."""
    x = m * (tau / 2.0 ** squarings)
    out, term = np.eye(m.shape[0]), np.eye(m.shape[0])
    for k in range(1, terms):
        term = term @ x / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def _plants():
    rng = np.random.default_rng(15)
    # a lightly damped, stiff two-mass spring (ω ≈ 500 rad/s), grounded by k0, with a fast current pole
    k, k0, j1, j2, b, r_over_l = 9.0e3, 50.0, 0.1, 0.05, 0.2, 2.0e3
    a = np.array([[0, 0, 1, 0, 0], [0, 0, 0, 1, 0],
                  [-(k + k0) / j1, k / j1, -b / j1, b / j1, 1 / j1], [k / j2, -k / j2, b / j2, -b / j2, 0],
                  [0, 0, -5.0, 0, -r_over_l]])
    bb = np.array([[0, 0], [0, 0], [0, 0], [0, 1 / j2], [50.0, 0]])
    yield "two-mass spring", a, bb, 1e-3
    yield "random", rng.normal(size=(6, 6)) * 20.0, rng.normal(size=(6, 3)), 2.5e-3
    # the waist's linear part as the engine integrates it: stiff cables, winding currents, free joints
    model = compliantctl.load_plant(ROOT / "plants" / "waist.toml")
    plant = nonlinear_plant(model, NonlinearOptions(), step=1e-3 / 3)
    yield "waist", *plant.linear_part(), plant.step


@pytest.mark.parametrize("name,a,b,step", list(_plants()), ids=[p[0] for p in _plants()])
def test_one_exponential_gives_the_zero_order_hold_of_the_half_and_the_full_step(name, a, b, step):
    exp_half, phi_half, phi_full = half_step_exponentials(a, b, step)
    n, m = b.shape
    c, d = np.eye(n), np.zeros((n, m))
    ad_half, bd_half, *_ = cont2discrete((a, b, c, d), step / 2, method="zoh")
    ad_full, bd_full, *_ = cont2discrete((a, b, c, d), step, method="zoh")
    block = np.block([[a, b], [np.zeros((m, n + m))]])
    series_half, series_full = _series_exponential(block, step / 2), _series_exponential(block, step)
    for got, zoh, series, what in ((exp_half, ad_half, series_half[:n, :n], "e^{Ah/2}"),
                                   (phi_half, bd_half, series_half[:n, n:], "Φ(h/2)"),
                                   (phi_full, bd_full, series_full[:n, n:], "Φ(h)")):
        scale = max(float(np.max(np.abs(zoh))), 1e-300)
        assert np.max(np.abs(got - zoh)) <= 1e-12 * scale, f"{name}: {what} against cont2discrete"
        assert np.max(np.abs(got - series)) <= 1e-10 * scale, f"{name}: {what} against the Taylor series"


@pytest.mark.parametrize("name,a,b,step", [p for p in _plants() if p[0] != "waist"],
                         ids=[p[0] for p in _plants() if p[0] != "waist"])
def test_the_full_step_input_matrix_is_the_integral_of_the_exponential(name, a, b, step):
    """With A invertible, Φ(h) = A⁻¹ (e^{Ah} − I) B: the integral in closed form, no splitting at h/2."""
    _, _, phi_full = half_step_exponentials(a, b, step)
    analytic = np.linalg.solve(a, (expm(a * step) - np.eye(a.shape[0])) @ b)
    assert np.linalg.cond(a) < 1e8, "the closed form needs a well-conditioned A"
    assert np.max(np.abs(phi_full - analytic)) <= 1e-9 * float(np.max(np.abs(analytic)))
