"""The body-free contact solve (compliantctl.contact.impulses) against independent solutions.

- frictionless: the linear complementarity problem in the normal impulses, solved by
  enumerating every active set (2^m linear solves) and keeping the one that satisfies it;
- sticking: impulses chosen inside their cones, the free velocities made from them, so the
  solution is known (unique for a positive definite W);
- a point mass sliding: Coulomb's law by hand.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliantctl.contact.impulses import solve_contact_impulses


def random_delassus(rng, m: int) -> np.ndarray:
    a = rng.normal(size=(3 * m, 3 * m + 2))
    return a @ a.T / (3 * m)


def enumerated_lcp(w: np.ndarray, q: np.ndarray) -> np.ndarray:
    """λ ≥ 0 ⊥ w λ + q ≥ 0 by trying every active set."""
    n = q.size
    for active in itertools.product([False, True], repeat=n):
        idx = np.flatnonzero(active)
        lam = np.zeros(n)
        if idx.size:
            lam[idx] = np.linalg.solve(w[np.ix_(idx, idx)], -q[idx])
        if np.all(lam >= -1e-12) and np.all(w @ lam + q >= -1e-12):
            return lam
    raise AssertionError("no active set solves the LCP")


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2 ** 31 - 1))
def test_frictionless_impulses_solve_the_lcp(seed):
    rng = np.random.default_rng(seed)
    m = 3
    w = random_delassus(rng, m)
    u0 = rng.normal(size=3 * m)
    bias = rng.normal(size=m) * 0.3
    solved = solve_contact_impulses(w, u0, bias, 0.0, limit=1e-13)
    normal = slice(2, None, 3)
    expected = enumerated_lcp(w[normal, normal], u0[normal] + bias)
    assert solved.exact, "the law holds to the tolerance"
    np.testing.assert_allclose(solved.impulses[:, 2], expected, atol=1e-8, err_msg="normal impulses: the LCP's")
    np.testing.assert_array_equal(solved.impulses[:, :2], 0.0, err_msg="no friction without mu")


def coulomb_law_residual(w, u0, bias, mu, lam) -> float:
    """Largest violation of the contact law by impulses lam (m, 3) [velocity or impulse units]."""
    u = (u0 + w @ lam.reshape(-1)).reshape(-1, 3)
    worst = [max(0.0, -lam[:, 2].min()), max(0.0, -(u[:, 2] + bias).min())]
    worst.append(float(np.max(np.minimum(np.abs(lam[:, 2]), np.abs(u[:, 2] + bias)))))  # complementarity
    tangential = np.hypot(lam[:, 0], lam[:, 1])
    worst.append(max(0.0, float(np.max(tangential - mu * lam[:, 2]))))
    for i in range(lam.shape[0]):
        speed = float(np.hypot(*u[i, :2]))
        if speed > 1e-9:  # sliding: friction mu lambda_n against the velocity
            worst.append(float(np.linalg.norm(lam[i, :2] + mu * lam[i, 2] * u[i, :2] / speed)))
    return max(worst)


def sticking_problem(seed: int, mu: float):
    """A random W and free velocities made from impulses inside their cones (the solution)."""
    rng = np.random.default_rng(seed)
    m = 4
    w = random_delassus(rng, m)
    lam = np.zeros((m, 3))
    lam[:, 2] = rng.uniform(0.5, 2.0, size=m)
    angle = rng.uniform(0, 2 * np.pi, size=m)
    radius = mu * lam[:, 2] * rng.uniform(0.0, 0.9, size=m)
    lam[:, 0], lam[:, 1] = radius * np.cos(angle), radius * np.sin(angle)
    bias = rng.uniform(-0.1, 0.1, size=m)
    target = np.zeros((m, 3))
    target[:, 2] = -bias  # sticking points end at u = (0, 0, -g/h)
    return w, target.reshape(-1) - w @ lam.reshape(-1), bias, lam


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2 ** 31 - 1))
def test_sticking_impulses_are_recovered(seed):
    # mu = 0.3: small enough for a unique solution here (1000 of 1000 seeds); at mu = 0.7 a random
    # W admits a second solution now and then (1 in 1000), which must still obey the law
    w, u0, bias, lam = sticking_problem(seed, 0.3)
    solved = solve_contact_impulses(w, u0, bias, 0.3, limit=1e-13)
    np.testing.assert_allclose(solved.impulses, lam, atol=1e-8, err_msg="the impulses the velocities came from")
    w, u0, bias, lam = sticking_problem(seed, 0.7)
    solved = solve_contact_impulses(w, u0, bias, 0.7, limit=1e-13)
    assert solved.exact and coulomb_law_residual(w, u0, bias, 0.7, solved.impulses) < 1e-8, "obeys the law"


@pytest.mark.parametrize("push, slides", [(0.002, False), (2.0, True)], ids=["sticks", "slides"])  # capacity mu lambda_n / m = 4.9 mm/s
def test_point_mass_coulomb_by_hand(push, slides):
    mass, mu, weight_impulse = 2.0, 0.5, 2.0 * 9.81 * 1e-3
    w = np.eye(3) / mass
    tangential = np.array([push, 0.3 * push])  # velocity the point would gain without friction [m/s]
    u0 = np.array([*tangential, -weight_impulse / mass])
    solved = solve_contact_impulses(w, u0, np.zeros(1), mu, limit=1e-15)
    (lam,) = solved.impulses
    assert lam[2] == pytest.approx(weight_impulse, rel=1e-12), "the normal impulse stops the fall"
    if slides:
        np.testing.assert_allclose(lam[:2], -mu * lam[2] * tangential / np.linalg.norm(tangential), rtol=1e-9,
                                   err_msg="friction mu lambda_n against the sliding")
    else:
        np.testing.assert_allclose(lam[:2], -mass * tangential, rtol=1e-9, err_msg="friction stops the point")
