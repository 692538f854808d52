"""The DAREX collection (SLICOT BB02AD): every example solved to its estimated accuracy or refused.

Reference solutions: the closed form where BB02AD gives one (examples 1.3, 2.1, 2.3, 2.4,
2.5, 4.1, see ``darex_collection``), and for every example of at most 30 states a second,
independent computation: Newton's iteration with the Riccati residual evaluated in 40-digit
arithmetic (mpmath) and the corrections solved by scipy's ``solve_discrete_lyapunov``,
started from the closed form or from scipy's ``solve_discrete_are``. It converges to the
exact stabilising solution of the stored (double) data, whatever the accuracy of the start.

Accepted accuracy, per example: the solver's own ``forward_error_estimate`` (at most
``FORWARD_ERROR_TOL`` = 1e-6); the test checks that the true relative error
‖S − X‖_F / ‖X‖_F is within it. Refused examples must raise a ``DesignError`` that names the
reason (R singular, not positive definite, ill conditioned).
"""

from __future__ import annotations

import control
import mpmath
import numpy as np
import pytest
import scipy.linalg as sla

from compliantctl import DesignError
from compliantctl.synthesis import dlqr, solve_dare
from compliantctl.synthesis.riccati import FORWARD_ERROR_TOL
from compliantctl.synthesis.stein import SteinOperator

from darex_collection import DarexExample, darex_examples, example

DIGITS = 40

#: Examples refused, and what the message must say.
REFUSED = {
    "1.1": "input weight R must be positive definite",   # R = 0
    "1.2": "input weight R is numerically singular",     # R = [[9, 3], [3, 1]], rank 1
    "1.4": "input weight R must be positive definite",   # R = diag(0, 1)
    # condition estimate 1e10: the closed-loop pole of the lag is 1 − 1e-10
    "2.5 (tau=1e+10, r=100)": r"cannot be computed accurately.*condition estimate.*almost on the unit circle",
}


def _mp(x) -> mpmath.matrix:
    return mpmath.matrix(np.atleast_2d(np.asarray(x, dtype=float)).tolist())


def _double(m: mpmath.matrix) -> np.ndarray:
    return np.array(m.tolist(), dtype=float)


def _relative_error(s: np.ndarray, x: mpmath.matrix) -> float:
    return float(mpmath.mnorm(_mp(s) - x, "f") / mpmath.mnorm(x, "f"))


def _reference(ex: DarexExample, start) -> tuple[mpmath.matrix, float]:
    """Newton with an extended-precision residual from ``start``: (X, last relative correction)."""
    a, b, q, r, s = (_mp(v) for v in (ex.A, ex.B, ex.Q, ex.R, ex.S))
    x = start if isinstance(start, mpmath.matrix) else _mp(start)
    last = np.inf
    for _ in range(30):
        asb = a.T * x * b + s
        residual = a.T * x * a - x - asb * (mpmath.inverse(r + b.T * x * b) * asb.T) + q
        xd = _double(x)
        k = np.linalg.solve(ex.R + ex.B.T @ xd @ ex.B, ex.B.T @ xd @ ex.A + ex.S.T)
        d = sla.solve_discrete_lyapunov((ex.A - ex.B @ k).T, _double(residual))
        x = x + _mp((d + d.T) / 2)
        last = float(np.linalg.norm(d) / np.linalg.norm(xd))
        if last < 1e-30:
            break
    return x, last


def _ids(ex: DarexExample) -> str:
    return ex.name


EXAMPLES = darex_examples()


def test_collection_is_complete():
    names = {ex.name for ex in darex_examples(variants=False)}
    # BB02AD: NEX1 = 13, NEX2 = 5, NEX3 = 0, NEX4 = 1
    expected = {f"1.{i}" for i in range(1, 14)} | {f"2.{i}" for i in range(1, 6)} | {"4.1"}
    assert names == expected, f"missing {expected - names}, extra {names - expected}"


@pytest.mark.parametrize("ex", [e for e in EXAMPLES if e.name in REFUSED], ids=_ids)
def test_darex_example_is_refused_with_the_reason(ex):
    with pytest.raises(DesignError, match=REFUSED[ex.name]):
        solve_dare(ex.A, ex.B, ex.Q, ex.R, ex.S)


@pytest.mark.parametrize("ex", [e for e in EXAMPLES if e.name not in REFUSED], ids=_ids)
def test_darex_example_is_solved_within_its_error_estimate(ex):
    with mpmath.workdps(DIGITS):
        sol = solve_dare(ex.A, ex.B, ex.Q, ex.R, ex.S)
        est = sol.forward_error_estimate
        assert est <= FORWARD_ERROR_TOL, f"{ex.name}: accepted with estimate {est:.2g}"
        assert sol.refinement_steps >= 1, "the solution is always refined"
        exact = ex.exact() if ex.exact is not None else None
        if ex.n <= 30:
            start = exact if exact is not None else sla.solve_discrete_are(ex.A, ex.B, ex.Q, ex.R, s=ex.S)
            x, last = _reference(ex, start)
            assert last < 1e-25, f"{ex.name}: the extended-precision reference did not converge ({last:.2g})"
            if exact is not None:
                # the closed form is for the data before rounding to double (2.4: V = I − 2/3 11ᵀ);
                # these examples are well enough conditioned that both agree to 1e-14
                assert _relative_error(_double(x), exact) < 1e-14, f"{ex.name}: reference vs closed form"
        else:
            x = exact   # 4.1: X = diag(1, ..., n), exact in double
        error = _relative_error(sol.S, x)
        assert error <= est, f"{ex.name}: true relative error {error:.3g} above the estimate {est:.3g}"
        xd = _double(x)
        if ex.n <= 30:
            a, b, r, s = (_mp(v) for v in (ex.A, ex.B, ex.R, ex.S))
            k_ref = _double(mpmath.inverse(r + b.T * x * b) * (b.T * x * a + s.T))
        else:
            # 4.1: Aᵀ X B = 0 exactly, so K = 0
            k_ref = np.linalg.solve(ex.R + ex.B.T @ xd @ ex.B, ex.B.T @ xd @ ex.A + ex.S.T)
    # the gain: to first order δK = (R + BᵀSB)⁻¹ Bᵀ δS (A − B K)
    ac = ex.A - ex.B @ k_ref
    assert np.max(np.abs(np.linalg.eigvals(ac))) < 1, f"{ex.name}: the reference must be the stabilising solution"
    assert np.max(np.abs(np.linalg.eigvals(ex.A - ex.B @ sol.K))) < 1, f"{ex.name}: closed loop must be stable"
    sensitivity = np.linalg.norm(np.linalg.solve(ex.R + ex.B.T @ xd @ ex.B, ex.B.T), 2) * np.linalg.norm(ac, 2)
    k_bound = 2 * sensitivity * est * np.linalg.norm(xd) + 4 * np.finfo(float).eps * np.linalg.norm(k_ref)
    assert np.linalg.norm(sol.K - k_ref) <= k_bound, (
        f"{ex.name}: gain error {np.linalg.norm(sol.K - k_ref):.3g} above {k_bound:.3g}")


def test_issue_example_slow_lag_gets_the_exact_gain():
    # issue #10: DAREX 2.5 with r = 100 (a = 1 − 1e-8, b = 1e-8 behind three delays) gave
    # S[0, 0] = 4.99999999e7 with relative residual 2.5e-11; the exact value is 4.98756211e7
    ex = example("2.5 (tau=1e+08, r=100)")
    sol = solve_dare(ex.A, ex.B, ex.Q, ex.R)
    with mpmath.workdps(DIGITS):
        x00 = float(ex.exact()[0, 0])
    assert x00 == pytest.approx(4.98756211e7, rel=1e-9), "closed form of BB02AD"
    assert sol.S[0, 0] == pytest.approx(x00, rel=1e-8), f"S[0, 0] = {sol.S[0, 0]!r}, exact {x00!r}"
    # the same through dlqr, with the estimate on the design
    plant = control.ss(ex.A, ex.B, np.eye(4), np.zeros((4, 1)), dt=1e-3)
    design = dlqr(plant, ex.Q, ex.R)
    assert design.S[0, 0] == pytest.approx(x00, rel=1e-8), "dlqr gives the exact S too"
    assert design.forward_error_estimate <= FORWARD_ERROR_TOL and design.refinement_steps >= 1, design


def test_numerically_singular_r_is_a_design_error():
    # DAREX 1.2 (Ionescu/Weiss 1992): R = [[9, 3], [3, 1]] has eigenvalues 0 and 10, but the
    # computed smallest one is +1e-16, so a positive-definite test alone lets it through
    ex = example("1.2")
    with pytest.raises(DesignError) as info:
        solve_dare(ex.A, ex.B, np.eye(2), ex.R, input_names=["V1", "V2"])
    msg = str(info.value)
    assert "numerically singular" in msg and "-0.3333*V1 +1*V2" in msg, msg
    plant = control.ss(ex.A, ex.B, np.eye(2), np.zeros((2, 2)), dt=0.01, inputs=["V1", "V2"])
    with pytest.raises(DesignError, match="numerically singular"):
        dlqr(plant, np.eye(2), ex.R)
    with pytest.raises(DesignError, match="measurement-noise covariance V is numerically singular"):
        solve_dare(ex.A, ex.B, np.eye(2), ex.R, role="estimator")


def test_system_without_states_is_a_design_error():
    with pytest.raises(DesignError, match="at least one state"):
        solve_dare(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), [[1.0]])
    empty = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], dt=0.01)
    with pytest.raises(DesignError, match="no states"):
        dlqr(empty, np.zeros((0, 0)), [[1.0]])


def test_stein_operator_against_scipy():
    rng = np.random.default_rng(3)
    cases = [np.diag(np.ones(5), 1),                                        # nilpotent (deadbeat)
             np.diag([0.0, 0.5, -0.9, 0.99]) + np.triu(rng.normal(size=(4, 4)), 1),
             rng.normal(size=(30, 30))]
    cases[2] *= 0.95 / np.max(np.abs(np.linalg.eigvals(cases[2])))             # complex pairs
    for f in cases:
        n = f.shape[0]
        c1, c2 = rng.normal(size=(2, n, n))
        c1, c2 = c1 + c1.T, c2 @ c2.T
        x1, x2 = SteinOperator(f).solve(c1, c2)
        for x, c in ((x1, c1), (x2, c2)):
            ref = sla.solve_discrete_lyapunov(f.T, c)
            # condition of the Stein operator here is at most ~1e3: 1e-11 relative
            np.testing.assert_allclose(x, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max(),
                                       err_msg=f"Stein solution against scipy (n = {n})")
            assert np.allclose(x, x.T), "symmetric"
