"""The design criterion: the report's published values, computed, and its edge cases."""

from conftest import arm, random_designs
import numpy as np
import pytest

from manip_design.criteria.criterion import (
    angle_margin_point, angle_margins, evaluate_design, min_criterion, point_values,
    torque_bound)
from manip_design.model.dynamics import gravity_torques, mass_matrix
from manip_design.model.kinematics import igm, jacobian
from manip_design.model.params import Design, InertiaReading, MassModel

GRID_OPTIMUM = Design(0.62, 0.46, 0.28, 0.15, -0.1)
NELDER_MEAD_POINT = Design(0.5852, 0.4246, 0.3084, 0.15, -0.1857)


def test_nominal_design_reproduces_the_report(report_params):
    evaluation = evaluate_design(report_params.design, report_params.mass,
                                 report_params.criterion)
    assert f'{evaluation.min_J:.3e}' == '1.335e-03'
    assert f'{evaluation.tau_max:.1f}' == '749.1'
    assert evaluation.feasible
    # No penalty is active, so the bound is the torque term itself.
    assert evaluation.values.J_obj.max() == pytest.approx(evaluation.tau_max, rel=1e-12)


def test_grid_optimum_reproduces_the_report(report_params):
    evaluation = evaluate_design(GRID_OPTIMUM, report_params.mass, report_params.criterion)
    assert f'{evaluation.min_J:.3e}' == '1.478e-03'
    assert f'{evaluation.tau_max:.1f}' == '676.7'
    assert evaluation.feasible


def test_reports_nelder_mead_point_violates_one_angle_limit(report_params):
    # As printed (4 decimals) the point lies just outside the P3 limit at one point.
    evaluation = evaluate_design(NELDER_MEAD_POINT, report_params.mass,
                                 report_params.criterion)
    assert not evaluation.feasible
    assert np.sum(evaluation.values.margin < 0.0) == 1
    assert evaluation.min_margin == pytest.approx(-7.2e-5, abs=0.1e-5)
    assert f'{np.max(evaluation.values.J_obj):.1f}' == '653.0'


def test_torque_bound_matches_svd_of_b_times_inverse_jacobian(rng, report_params):
    xi = random_designs(rng, 30)
    points = report_params.criterion.workspace.points()[rng.integers(0, 45, 30)]
    q_active = igm(points, xi).q_active
    assert np.all(np.isfinite(q_active))
    for mass_model in (MassModel(), MassModel(inertia=InertiaReading.PHYSICAL)):
        product = mass_matrix(*arm(xi, mass_model), q_active) @ np.linalg.inv(
            jacobian(q_active, xi))
        expected = (np.linalg.svd(product, compute_uv=False)[:, 0] * 2.5
                    + np.linalg.norm(gravity_torques(*arm(xi, mass_model), q_active), axis=-1))
        np.testing.assert_allclose(torque_bound(q_active, xi, mass_model, 2.5), expected,
                                   rtol=1e-12)


def test_torque_bound_bounds_the_torque_of_every_unit_acceleration(report_params):
    design, mass_model = GRID_OPTIMUM, report_params.mass
    q_active = igm([-0.5, 0.45], design).q_active
    angles = np.linspace(0.0, 2.0 * np.pi, 721)
    xdd_ee = np.column_stack([np.cos(angles), np.sin(angles)])
    qdd = np.linalg.solve(jacobian(q_active, design), xdd_ee.T).T
    tau = (qdd @ mass_matrix(*arm(design, mass_model), q_active).T
           + gravity_torques(*arm(design, mass_model), q_active))
    bound = torque_bound(q_active, design.xi, mass_model, 1.0)
    assert np.linalg.norm(tau, axis=1).max() <= bound
    # The triangle inequality of eq. (61) is tight to within the gravity term.
    assert np.linalg.norm(tau, axis=1).max() > bound - 2 * np.linalg.norm(
        gravity_torques(*arm(design, mass_model), q_active))


def test_unreachable_points_get_zero(report_params):
    short = Design(0.3, 0.3, 0.2, 0.15, 0.0)
    evaluation = evaluate_design(short, report_params.mass, report_params.criterion)
    assert evaluation.min_J == 0.0
    assert evaluation.tau_max == float('inf')
    assert not evaluation.feasible
    assert np.isnan(evaluation.min_margin)
    unreachable = ~evaluation.values.reachable
    assert unreachable.any()
    assert np.all(evaluation.values.J[unreachable] == 0.0)
    assert np.all(np.isinf(evaluation.values.J_pen[unreachable]))


def test_penalty_weights_the_angle_violation(report_params):
    settings = report_params.criterion
    values = point_values(settings.workspace.points(), NELDER_MEAD_POINT.xi,
                          report_params.mass, settings)
    violated = values.margin < 0.0
    np.testing.assert_allclose(values.J_pen[violated], -settings.K3 * values.margin[violated])
    np.testing.assert_allclose(values.J[violated],
                               1.0 / (values.J_pen[violated] + values.J_obj[violated]))


def test_vectorised_minimum_equals_one_design_at_a_time(rng, report_params):
    xi = random_designs(rng, 40)
    xi[0] = [0.1, 0.1, 0.2, 0.15, 0.0]   # unreachable everywhere
    xi[1] = [0.6, 0.5, 0.05, 0.15, 1.2]  # cannot be assembled: L3 < l sin(alpha)
    vectorised = min_criterion(xi, report_params.mass, report_params.criterion)
    assert vectorised[0] == vectorised[1] == 0.0
    for k in range(2, len(xi)):
        one = evaluate_design(Design.from_xi(xi[k]), report_params.mass,
                              report_params.criterion)
        assert vectorised[k] == one.min_J


def test_one_point_margin_equals_the_vectorised_margins(rng, report_params):
    gamma_min = report_params.criterion.gamma_min
    for xi in random_designs(rng, 50):
        q_active = rng.uniform(-np.pi, np.pi, 2)
        expected = min(angle_margins(q_active, xi, gamma_min))
        assert angle_margin_point(*q_active, Design.from_xi(xi), gamma_min) == pytest.approx(
            expected, abs=1e-15)
