"""The compass-gait walker: dynamics, impact, Poincaré map, fixed point (Goswami et al. 1998).

Independent sources: the fixed point Goswami, Thuilot and Espiau report for their walker
(a = b = 0.5 m, m = 5 kg, m_H = 10 kg, φ = 3°), their closed-form transition matrices Q±(α),
scipy's DOP853 with event location at tight tolerances, the energy balance of a periodic gait
(the kinetic energy lost at impact is the potential energy released by one step), complex-step
and finite-difference derivatives.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from compliantctl.errors import ParameterError, WalkerParameterError
from compliantctl.walking import CompassGait
from compliantctl.walking.poincare import complex_step_jacobian

SLOPE = math.radians(3.0)


@pytest.fixture(scope="module")
def walker() -> CompassGait:
    return CompassGait(5.0, 10.0, 0.5, 0.5, SLOPE)


@pytest.fixture(scope="module")
def gait(walker):
    return walker.fixed_point()


def dop853_step(walker: CompassGait, state: np.ndarray):
    """One step by scipy's DOP853 with its event location (rtol = atol = 1e-13): (period, P(state))."""
    def heel_strike(t, x):
        return walker.guard(x) if x[1] > x[0] else 1.0

    heel_strike.terminal, heel_strike.direction = True, -1
    sol = solve_ivp(lambda t, x: walker.vector_field(x), (0.0, 3.0), state, method="DOP853",
                    rtol=1e-13, atol=1e-13, events=heel_strike)
    return float(sol.t_events[0][0]), walker.impact(sol.y_events[0][0])


def test_the_fixed_point_is_goswamis():
    # Goswami et al. 1998 give the 3° gait of this walker as (θ_ns, θ_s, θ'_ns, θ'_s) =
    # (−0.3234, 0.2187, −0.3772, −1.0918) rad, rad/s with g = 9.8 m/s² (4 decimals: tolerance 1e-4,
    # half a unit of the last digit plus the rounding of the published velocities). These are the
    # values as widely quoted from the paper; the paper's text was not at hand to re-read here, so
    # the DOP853 event-located fixed point and the energy balance below check them independently.
    gait = CompassGait(5.0, 10.0, 0.5, 0.5, SLOPE, gravity=9.8).fixed_point()
    assert gait.converged, gait.reason
    published = {"theta_swing": -0.3234, "theta_stance": 0.2187, "theta_swing_dot": -0.3772, "theta_stance_dot": -1.0918}
    for name, value in published.items():
        assert gait[name] == pytest.approx(value, abs=1e-4), f"{name}: {gait[name]:.5f}, published {value}"


def test_the_velocities_scale_with_the_square_root_of_gravity(gait):
    # time scales as sqrt(l/g): the angles stay and the velocities scale by sqrt(g'/g)
    other = CompassGait(5.0, 10.0, 0.5, 0.5, SLOPE, gravity=4.0).fixed_point()
    assert other.converged, other.reason
    np.testing.assert_allclose(other.state[:2], gait.state[:2], atol=1e-8, err_msg="angles of the gait depend on g")
    np.testing.assert_allclose(other.state[2:], gait.state[2:] * math.sqrt(4.0 / 9.81), atol=1e-8)
    assert other.period == pytest.approx(gait.period * math.sqrt(9.81 / 4.0), rel=1e-8)


def test_the_fixed_point_is_a_fixed_point_of_dop853(walker, gait):
    # the fixed-step Runge–Kutta (h = 20 ms) with located events against scipy's adaptive DOP853
    period, after = dop853_step(walker, gait.state)
    np.testing.assert_allclose(after, gait.state, atol=1e-8, err_msg="P(x*) by DOP853 is not x*")
    assert gait.period == pytest.approx(period, abs=1e-8), "step period against DOP853"


def test_the_poincare_map_agrees_with_dop853_off_the_gait(walker, gait):
    start = gait.state + np.array([0.01, -0.01, 0.05, -0.03])
    period, after = dop853_step(walker, start)
    step = walker.step(start, step_size=2e-3)
    assert step.impacted, step.reason
    np.testing.assert_allclose(step.final_state, after, atol=1e-9)
    assert step.duration == pytest.approx(period, abs=1e-9)


def test_energy_lost_at_impact_is_the_potential_energy_released_by_a_step(walker, gait):
    kinetic_lost = walker.kinetic_energy(gait.pre_impact_state) - walker.kinetic_energy(gait.state)
    released = walker.total_mass * walker.gravity * gait.step_length * math.sin(walker.slope)
    assert kinetic_lost > 0.0, "the impact must dissipate energy"
    assert kinetic_lost == pytest.approx(released, rel=1e-7), "energy balance of the periodic gait"


def test_energy_is_conserved_in_the_swing_phase(walker, gait):
    step = walker.step(gait.state)
    energies = np.array([walker.energy(x) for x in step.states])
    assert np.ptp(energies) < 1e-8 * abs(energies[0]), f"swing-phase energy drifts by {np.ptp(energies):.3g} J"


def test_the_impact_is_goswamis_transition_equation(walker):
    # Goswami's Q−(α), Q+(α) in his order (non-support, support), α the half inter-leg angle
    m, mh, a, b, l = 5.0, 10.0, 0.5, 0.5, 1.0
    pre = np.array([-0.3, 0.2 - 2 * SLOPE + 0.3 - 0.2, -1.2, 0.9])
    pre[1] = -pre[0] - 2 * SLOPE
    c = math.cos(pre[1] - pre[0])
    q_minus = np.array([[-m * a * b, -m * a * b + (mh * l * l + 2 * m * a * l) * c], [0.0, -m * a * b]])
    q_plus = np.array([[m * b * (b - l * c), m * l * (l - b * c) + m * a * a + mh * l * l], [m * b * b, -m * b * l * c]])
    ns_s = np.linalg.solve(q_plus, q_minus @ pre[[3, 2]])
    after = walker.impact(pre)
    np.testing.assert_allclose(after[:2], pre[[1, 0]], atol=0, err_msg="the legs swap")
    np.testing.assert_allclose(after[2:], ns_s[::-1], rtol=1e-12, err_msg="Q+ θ'+ = Q− θ'−")


def test_the_state_jacobian_against_complex_steps_and_finite_differences(walker):
    rng = np.random.default_rng(13)
    for _ in range(5):
        x = rng.uniform([-0.5, -0.5, -2.0, -2.0], [0.5, 0.5, 2.0, 2.0])
        u = float(rng.uniform(-3.0, 3.0))
        f, a = walker.vector_field_and_jacobian(x, u)
        f_cs, a_cs = complex_step_jacobian(lambda z: walker.vector_field(z, u), x)
        np.testing.assert_allclose(f, f_cs, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(a, a_cs, rtol=1e-12, atol=1e-12, err_msg="closed form against complex steps")
        eps = 1e-6  # central differences: error ~ eps² |f'''| ~ 1e-11, rounding ~ 1e-16/eps
        fd = np.column_stack([(walker.vector_field(x + eps * e, u) - walker.vector_field(x - eps * e, u)) / (2 * eps)
                              for e in np.eye(4)])
        np.testing.assert_allclose(a, fd, atol=1e-8, err_msg="closed form against finite differences")


def test_the_poincare_jacobian_against_finite_differences(walker, gait):
    # central differences of P (each a full hybrid step, events located), eps = 1e-6: error ~1e-9
    eps, h = 1e-6, 2e-3
    step = walker.step(gait.state, step_size=h, variational=True)
    columns = []
    for e in np.eye(4):
        plus, minus = walker.step(gait.state + eps * e, step_size=h), walker.step(gait.state - eps * e, step_size=h)
        columns.append((plus.final_state - minus.final_state) / (2 * eps))
    np.testing.assert_allclose(step.jacobian, np.column_stack(columns), atol=1e-6,
                               err_msg="variational Jacobian with saltation against finite differences")


def test_the_gait_is_stable_with_one_zero_eigenvalue(gait):
    # the post-impact states lie on the 3-dimensional image of the guard: one eigenvalue is 0
    moduli = np.abs(gait.eigenvalues)
    assert moduli.min() < 1e-8, f"no zero eigenvalue: {gait.eigenvalues}"
    assert gait.stable and gait.spectral_radius < 1.0, f"the 3° gait is stable in the paper: {gait.eigenvalues}"
    assert gait.period > 0 and 0.3 < gait.step_length < 1.0


@pytest.mark.parametrize("slope", [0.0, -0.02, 0.35], ids=["flat", "uphill", "steep"])
def test_a_slope_without_a_gait_gives_a_result_not_an_exception(slope):
    result = CompassGait(5.0, 10.0, 0.5, 0.5, slope).fixed_point()
    assert result.converged is False
    assert result.reason, "the result must say why"
    assert not result.stable
    assert result.residual > 0 or math.isinf(result.residual)


@pytest.mark.parametrize("changes, key", [({"leg_mass": -5.0}, "leg_mass"), ({"hip_mass": -1.0}, "hip_mass"),
                                          ({"a": 0.0}, "a (leg mass to foot)"), ({"b": -0.5}, "b (leg mass"),
                                          ({"slope": 2.0}, "slope"), ({"gravity": float("nan")}, "gravity"),
                                          ({"leg_mass": "5"}, "leg_mass")],
                         ids=["negative leg mass", "negative hip mass", "zero a", "negative b", "slope beyond 90°",
                              "nan gravity", "text mass"])
def test_non_physical_parameters_are_named_errors(changes, key):
    values = {"leg_mass": 5.0, "hip_mass": 10.0, "a": 0.5, "b": 0.5, "slope": SLOPE, "gravity": 9.81} | changes
    with pytest.raises(WalkerParameterError, match=re.escape(key)) as info:
        CompassGait(**values)
    assert isinstance(info.value, ParameterError) and isinstance(info.value, ValueError)


def test_an_unknown_state_name_lists_the_names(gait):
    from compliantctl.errors import SignalNameError
    with pytest.raises(SignalNameError, match="theta_stance_dot"):
        gait["theta_hip"]


def test_the_model_is_frozen(walker):
    with pytest.raises(AttributeError):
        walker.slope = 0.1


# ---------------------------------------------------------------------- slope sweep, period doubling
@pytest.fixture(scope="module")
def sweep(walker):
    from compliantctl.walking.gait_sweep import slope_sweep
    return slope_sweep(walker, np.radians(np.arange(3.0, 5.01, 0.25)))


def test_the_sweep_finds_the_period_doubling_where_an_eigenvalue_crosses_minus_one(sweep):
    assert sweep.converged.all(), [g.reason for g in sweep.gaits if not g.converged]
    slope = sweep.period_doubling_slope
    assert math.radians(4.0) < slope < math.radians(4.75), f"period doubling at {math.degrees(slope):.3f}°"
    below, above = sweep.slopes < slope, sweep.slopes > slope
    assert sweep.stable[below].all() and not sweep.stable[above].any()
    # past it the leaving eigenvalue is real and negative (a flip, not a fold or a Neimark-Sacker)
    leaving = sweep.eigenvalues[above][:, 0]
    assert np.all(np.abs(leaving.imag) < 1e-9) and np.all(leaving.real < -1.0)


@pytest.mark.parametrize("degrees, distinct", [(4.0, False), (4.6, True)], ids=["before", "after"])
def test_a_long_walk_settles_on_one_or_two_step_periods(sweep, degrees, distinct):
    # independent of the eigenvalues: walk 60 steps from a pushed gait and look at the last periods
    from compliantctl.walking.compass_walk import walk
    model = CompassGait(5.0, 10.0, 0.5, 0.5, math.radians(degrees))
    gait = model.fixed_point()
    run = walk(model, gait.state + np.array([0.0, 0.0, 0.01, 0.0]), 60)
    assert not run.fell, run.reason
    last = run.periods[-4:]
    spread = abs(last[-1] - last[-2])
    assert abs(last[-1] - last[-3]) < 1e-6, f"not periodic with period at most two: {last}"
    assert (spread > 1e-3) == distinct, f"{degrees}°: last step periods {last}"


def test_the_period_two_gait_past_the_doubling(walker):
    from compliantctl.walking.compass_walk import walk
    from compliantctl.walking.gait_sweep import period_two_gait
    model = CompassGait(5.0, 10.0, 0.5, 0.5, math.radians(4.6))
    one = model.fixed_point()
    two = period_two_gait(model, one)
    assert two.converged, two.reason
    assert two.stable, f"the period-two gait just past the flip is the attractor: {two.eigenvalues}"
    run = walk(model, two.state, 2)
    np.testing.assert_allclose(run.post_impact_states[2], two.state, atol=1e-9, err_msg="P(P(x)) = x")
    assert abs(run.periods[0] - run.periods[1]) > 1e-3, "two different steps"
    assert two.period == pytest.approx(run.periods.sum(), abs=1e-12)


def test_a_walk_is_continuous_in_world_coordinates(walker, gait):
    from compliantctl.walking.compass_walk import walk
    run = walk(walker, gait.state, 3)
    for k in (1, 2):
        before, after = np.flatnonzero(run.step_index == k - 1)[-1], np.flatnonzero(run.step_index == k)[0]
        np.testing.assert_allclose(run.hip[after], run.hip[before], atol=1e-12, err_msg="the hip jumps at impact")
        np.testing.assert_allclose(run.stance_foot[after], run.swing_foot[before], atol=1e-12)
        np.testing.assert_allclose(run.swing_foot[after], run.stance_foot[before], atol=1e-12)
    drop = run.stance_foot[-1] - run.stance_foot[0]
    assert drop[1] == pytest.approx(-math.tan(walker.slope) * drop[0], abs=1e-12), "the feet stay on the slope"


def test_the_sweep_plot_draws_every_slope(sweep):
    from compliantctl.plotting.compass_gait import slope_sweep_plot
    fig = slope_sweep_plot(sweep)
    assert len(fig.axes) == 3
    assert len(fig.axes[1].lines[0].get_xdata()) == sweep.slopes.size


def test_the_animation_writes_the_expected_frames(tmp_path, walker, gait):
    image = pytest.importorskip("PIL.Image")
    from compliantctl.plotting.compass_gait import animate_walk
    from compliantctl.walking.compass_walk import walk
    run = walk(walker, gait.state, 1)
    movie = animate_walk(run, walker.slope, tmp_path / "walk.gif", fps=5.0, dpi=30)
    expected = math.floor(run.times[-1] * 5.0 + 1e-9) + 1
    assert movie.frames == expected
    with image.open(movie.path) as gif:
        assert gif.n_frames == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.gif"], "no temporary file left"


# ---------------------------------------------------------------------- linearisation along the gait
@pytest.fixture(scope="module")
def linearised(walker, gait):
    from compliantctl.walking.orbit_linearisation import linearise_gait
    return linearise_gait(walker, gait)


def test_a_and_b_along_the_gait_against_finite_differences(walker, linearised):
    eps = 1e-6  # central differences, error ~ eps² f''' ~ 1e-11
    for k in range(0, linearised.times.size, 5):
        x = linearised.states[k]
        fd_a = np.column_stack([(walker.vector_field(x + eps * e) - walker.vector_field(x - eps * e)) / (2 * eps)
                                for e in np.eye(4)])
        fd_b = (walker.vector_field(x, eps) - walker.vector_field(x, -eps)) / (2 * eps)
        np.testing.assert_allclose(linearised.A[k], fd_a, atol=1e-7, err_msg=f"A(t) at t = {linearised.times[k]:.3f} s")
        np.testing.assert_allclose(linearised.B[k, :, 0], fd_b, atol=1e-7, err_msg=f"B(t) at t = {linearised.times[k]:.3f} s")


def test_the_transition_matrices_against_perturbed_runs(walker, gait, linearised):
    # the fixed-step nodes are the same for a perturbed start (before the heel strike)
    eps = 1e-6
    plus = [walker.step(gait.state + eps * e).states for e in np.eye(4)]
    minus = [walker.step(gait.state - eps * e).states for e in np.eye(4)]
    for k in (3, linearised.times.size // 2, linearised.times.size - 3):
        fd = np.column_stack([(p[k] - m[k]) / (2 * eps) for p, m in zip(plus, minus)])
        np.testing.assert_allclose(linearised.transitions[k], fd, atol=1e-6, err_msg=f"Φ at node {k}")


def test_the_monodromy_is_the_poincare_jacobian(gait, linearised):
    np.testing.assert_allclose(linearised.monodromy, gait.jacobian, atol=1e-12)
    assert linearised.period == pytest.approx(gait.period, abs=1e-12)
    with pytest.raises(ValueError, match="did not converge"):
        from compliantctl.walking.orbit_linearisation import linearise_gait
        linearise_gait(CompassGait(5.0, 10.0, 0.5, 0.5, 0.0), CompassGait(5.0, 10.0, 0.5, 0.5, 0.0).fixed_point())


@pytest.mark.parametrize("module", ["compass_gait", "compliant_compass_gait"])
def test_the_examples_run(module):
    import doctest
    import importlib
    result = doctest.testmod(importlib.import_module(f"compliantctl.walking.{module}"), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result


def test_the_runge_kutta_step_is_of_order_six():
    # a nonlinear test problem (a pendulum): halving h divides the error by 2⁶
    from compliantctl.walking.poincare import runge_kutta_step

    class Pendulum:
        def vector_field(self, x):
            return np.array([x[1], -math.sin(x[0])])

        def vector_field_and_jacobian(self, x):
            return self.vector_field(x), np.array([[0.0, 1.0], [-math.cos(x[0]), 0.0]])

    pendulum, start, duration = Pendulum(), np.array([2.0, 0.3]), 2.0
    exact = solve_ivp(lambda t, x: pendulum.vector_field(x), (0, duration), start, method="DOP853",
                      rtol=1e-13, atol=1e-14).y[:, -1]
    errors = []
    for n in (10, 20, 40):
        x, phi = start.copy(), np.eye(2)
        for _ in range(n):
            x, phi = runge_kutta_step(pendulum, x, phi, duration / n)
        errors.append(np.max(np.abs(x - exact)))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > 5.7), f"convergence rates {rates} (errors {errors})"
