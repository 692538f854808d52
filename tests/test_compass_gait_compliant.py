"""The compass gait with a series-elastic hip actuator from the catalog (issue 13's compliant variant).

Independent sources: the passive walker (a free spring must leave its gait untouched), a
hip-spring walker written here on scipy's DOP853 and fsolve (the limit of a locked rotor),
complex-step and finite-difference derivatives, the physics of the impact (the spring transmits
no impulse: the motor keeps its velocity, the spring its deflection).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from compliantctl.errors import WalkerParameterError
from compliantctl.io.catalog_file import default_catalog
from compliantctl.parts import reflect, signed_ratio
from compliantctl.walking import CompassGait
from compliantctl.walking.poincare import complex_step_jacobian
from compliantctl.walking.compliant_compass_gait import SeriesElasticCompassGait

LEGS = [0, 1, 3, 4]


@pytest.fixture(scope="module")
def walker() -> CompassGait:
    return CompassGait(5.0, 10.0, 0.5, 0.5, math.radians(3.0))


@pytest.fixture(scope="module")
def drive():
    # the csd17-sea joint's motor side: RBE-01211 (B) + CSD-17-100-2A-GR, N = -100
    catalog = default_catalog()
    return reflect("hip", catalog.motor("RBE-01211"), "B", catalog.gearbox("CSD-17-100-2A-GR"),
                   signed_ratio(100, "circular_spline_fixed"))


@pytest.fixture(scope="module")
def sea(walker, drive) -> SeriesElasticCompassGait:
    return SeriesElasticCompassGait.from_drive(walker, drive, 400.0)  # the csd17-sea spring


def test_the_catalog_drive_is_reflected(sea):
    assert sea.rotor_inertia == pytest.approx(100.0 ** 2 * (8.47e-6 + 5.4e-6), rel=1e-12)
    assert sea.rotor_damping == pytest.approx(100.0 ** 2 * 1.9958e-5, rel=1e-12)


def test_the_state_jacobian_against_complex_steps_and_finite_differences(sea):
    rng = np.random.default_rng(7)
    for _ in range(4):
        x = rng.uniform(-0.6, 0.6, 6)
        u = float(rng.uniform(-2.0, 2.0))
        f, a = sea.vector_field_and_jacobian(x, u)
        f_cs, a_cs = complex_step_jacobian(lambda z: sea.vector_field(z, u), x)
        np.testing.assert_allclose(f, f_cs, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(a, a_cs, rtol=1e-11, atol=1e-9, err_msg="closed form against complex steps")
        eps = 1e-6
        fd = np.column_stack([(sea.vector_field(x + eps * e, u) - sea.vector_field(x - eps * e, u)) / (2 * eps)
                              for e in np.eye(6)])
        np.testing.assert_allclose(a, fd, atol=1e-6, err_msg="closed form against finite differences")


def test_the_motor_does_not_jump_at_impact(sea):
    pre = np.array([-0.32, 0.32 - 2 * sea.slope + 0.0, -0.5, -1.2, 0.9, 0.7])
    pre[1] = -pre[0] - 2 * sea.slope
    post = sea.impact(pre)
    legs = sea.walker.impact(pre[LEGS])
    np.testing.assert_allclose(post[LEGS], legs, atol=0, err_msg="the legs jump as the passive walker's")
    assert abs(post[5]) == pytest.approx(abs(pre[5]), abs=0), "the motor speed must not jump"
    assert sea.spring_torque(post) == pytest.approx(-sea.spring_torque(pre), abs=1e-12), \
        "the spring deflection is continuous (its torque on the new swing leg is the reaction)"


def test_a_free_spring_leaves_the_passive_gait(walker, drive):
    passive = walker.fixed_point()
    free = SeriesElasticCompassGait.from_drive(walker, drive, 0.0).fixed_point()
    assert free.converged, free.reason
    np.testing.assert_allclose(free.state[LEGS], passive.state, atol=1e-8, err_msg="legs of the free-spring gait")
    assert free.period == pytest.approx(passive.period, abs=1e-8)
    for value in passive.eigenvalues:
        assert np.min(np.abs(free.eigenvalues - value)) < 1e-6, f"passive eigenvalue {value} missing: {free.eigenvalues}"
    # the motor side: θ'_m decays by exp(-B T / J) each step, its angle flips sign with the labels
    motor = {-1.0, -math.exp(-drive.viscous_damping * passive.period / drive.rotor_inertia)}
    for value in motor:
        assert np.min(np.abs(free.eigenvalues - value)) < 1e-5, f"motor eigenvalue {value}: {free.eigenvalues}"


def hip_spring_gait(walker: CompassGait, stiffness: float, guess: np.ndarray) -> tuple[np.ndarray, float]:
    """Reference: the passive walker with a hip spring of rest angle 0, by DOP853 and fsolve."""
    def step(x):
        def heel(t, y):
            return walker.guard(y) if y[1] > y[0] else 1.0
        heel.terminal, heel.direction = True, -1
        sol = solve_ivp(lambda t, y: walker.vector_field(y, -stiffness * (y[1] - y[0])), (0.0, 3.0), x,
                        method="DOP853", rtol=1e-12, atol=1e-12, events=heel)
        return walker.impact(sol.y_events[0][0]), float(sol.t_events[0][0])

    state = fsolve(lambda x: step(x)[0] - x, guess, xtol=1e-12)
    return state, step(state)[1]


def test_a_locked_rotor_makes_the_spring_a_hip_spring(walker):
    stiffness = 20.0
    locked = SeriesElasticCompassGait(walker, stiffness, 1e8).fixed_point(step_size=4e-3)
    assert locked.converged, locked.reason
    reference, period = hip_spring_gait(walker, stiffness, locked.state[LEGS])
    np.testing.assert_allclose(locked.state[LEGS], reference, atol=1e-6, err_msg="legs against the hip-spring walker")
    assert locked.period == pytest.approx(period, abs=1e-6)
    assert abs(locked.state[2]) < 1e-6 and abs(locked.state[5]) < 1e-6, "the locked rotor stays at 0"


def test_the_compliant_gait_and_what_the_spring_changes(walker, sea):
    passive = walker.fixed_point()
    gait = sea.fixed_point()
    assert gait.converged, gait.reason
    step = sea.step(gait.state)
    np.testing.assert_allclose(step.final_state, gait.state, atol=1e-9, err_msg="P(x*) = x*")
    # the catalog SEA follows the inter-leg angle within a few degrees, and still changes the gait
    deflection = np.array([sea.spring_torque(x) for x in step.states]) / sea.spring_stiffness
    assert np.max(np.abs(deflection)) < math.radians(5.0)
    assert abs(gait.period - passive.period) > 1e-4
    assert gait.spectral_radius != pytest.approx(passive.spectral_radius, abs=1e-3)
    assert np.min(np.abs(gait.eigenvalues)) < 1e-8, "the structural zero eigenvalue"


def test_the_compliant_poincare_jacobian_against_finite_differences(sea):
    gait = sea.fixed_point(step_size=4e-3)
    eps, columns = 1e-6, []
    for e in np.eye(6):
        plus, minus = sea.step(gait.state + eps * e, step_size=4e-3), sea.step(gait.state - eps * e, step_size=4e-3)
        columns.append((plus.final_state - minus.final_state) / (2 * eps))
    # the saltation uses the exact dt*/dx, the differences the Runge–Kutta step's: they differ by
    # O(h⁴) relative (the spring rings at 54 rad/s, ωh = 0.2): 5e-5 relative, 1e-6 absolute
    np.testing.assert_allclose(gait.jacobian, np.column_stack(columns), rtol=5e-5, atol=1e-6)


@pytest.mark.parametrize("values, key", [((-1.0, 0.1, 0.0), "spring_stiffness"), ((10.0, 0.0, 0.0), "rotor_inertia"),
                                         ((10.0, 0.1, -0.2), "rotor_damping")],
                         ids=["negative stiffness", "zero inertia", "negative damping"])
def test_non_physical_actuators_are_named_errors(walker, values, key):
    with pytest.raises(WalkerParameterError, match=key):
        SeriesElasticCompassGait(walker, *values)
