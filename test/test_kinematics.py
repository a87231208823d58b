"""Closed-form kinematics: round trips, finite differences and the parallelogram's geometry."""

from conftest import random_configurations, random_designs
import numpy as np
import pytest

from manip_design.errors import InputError, SingularityError
from manip_design.model.kinematics import (
    Branch, CHAIN_JACOBIAN, dgm, dik, igm, igm_point, iik, jacobian, jacobian_dot,
    PASSIVE_JACOBIAN, passive_joints, passive_joints_point)
from manip_design.model.params import Design

STEP = 1e-6


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


@pytest.mark.parametrize('branch', list(Branch))
def test_igm_inverts_dgm_on_both_branches(rng, branch):
    xi = random_designs(rng, 200)
    q_active = random_configurations(rng, 200)
    if branch is Branch.OTHER:
        q_active[:, 1] *= -1.0
    solution = igm(dgm(q_active, xi), xi, branch)
    assert solution.reachable.all()
    np.testing.assert_allclose(wrap(solution.q_active - q_active), 0.0, atol=1e-9)


def test_report_branch_keeps_q2_in_zero_to_pi(report_params):
    points = report_params.criterion.workspace.points()
    q_active = igm(points, report_params.design).q_active
    assert np.all((q_active[:, 1] > 0.0) & (q_active[:, 1] < np.pi))


def test_both_branches_reach_the_same_point():
    design = Design()
    point = np.array([-0.5, 0.4])
    for branch in Branch:
        np.testing.assert_allclose(dgm(igm(point, design, branch).q_active, design), point)


def test_unreachable_points_are_flagged_not_raised():
    design = Design()
    solution = igm([[5.0, 0.0], [-0.5, 0.4], [-0.2, 0.0]], design)
    np.testing.assert_array_equal(solution.reachable, [False, True, False])
    assert np.isnan(solution.q_active[0]).all()


def test_jacobian_matches_finite_differences(rng):
    xi = random_designs(rng, 50)
    q_active = random_configurations(rng, 50)
    numeric = np.stack([
        (dgm(q_active + STEP * e, xi) - dgm(q_active - STEP * e, xi)) / (2 * STEP)
        for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(jacobian(q_active, xi), numeric, atol=1e-8)


def test_jacobian_dot_matches_finite_differences(rng):
    xi = random_designs(rng, 50)
    q_active = random_configurations(rng, 50)
    qd_active = rng.normal(size=(50, 2))
    numeric = (jacobian(q_active + STEP * qd_active, xi)
               - jacobian(q_active - STEP * qd_active, xi)) / (2 * STEP)
    np.testing.assert_allclose(jacobian_dot(q_active, qd_active, xi), numeric, atol=1e-7)


def test_dik_iik_round_trip(rng):
    xi = random_designs(rng, 100)
    q_active = random_configurations(rng, 100)
    qd_active, qdd_active = rng.normal(size=(2, 100, 2))
    xd_ee, xdd_ee = dik(q_active, qd_active, qdd_active, xi)
    qd_back, qdd_back = iik(q_active, xd_ee, xdd_ee, xi)
    np.testing.assert_allclose(qd_back, qd_active, atol=1e-9)
    np.testing.assert_allclose(qdd_back, qdd_active, atol=1e-8)


def test_dik_acceleration_matches_second_difference(rng):
    design = Design()
    q0, qd, qdd = np.array([1.2, 1.4]), np.array([0.3, -0.5]), np.array([0.7, 0.2])
    h = 1e-4

    def point_at(t):
        return dgm(q0 + qd * t + 0.5 * qdd * t ** 2, design)

    numeric = (point_at(h) - 2 * point_at(0.0) + point_at(-h)) / h ** 2
    np.testing.assert_allclose(dik(q0, qd, qdd, design)[1], numeric, atol=1e-6)


def test_iik_refuses_a_singular_configuration():
    with pytest.raises(SingularityError, match='singular'):
        iik([1.0, 0.0], [0.1, 0.0], [0.0, 0.0], Design())


def test_passive_joints_keep_the_parallelograms(rng):
    xi = random_designs(rng, 100)
    q_active = random_configurations(rng, 100)
    q3, q1b, q2b, q3b, q4b = np.moveaxis(passive_joints(q_active, xi), -1, 0)
    q1, q12 = q_active[:, 0], q_active.sum(axis=1)
    # Link 6 horizontal, link 2 parallel to link 1, link 3 translating, link 5 parallel to 4.
    np.testing.assert_allclose(wrap(q12 + q3 - np.pi), 0.0, atol=1e-12)
    np.testing.assert_allclose(q1b, q1)
    np.testing.assert_allclose(q1b + q2b, 0.75 * np.pi + xi[:, 4])
    np.testing.assert_allclose(q1b + q2b + q3b, q12)


def test_passive_velocity_map_is_the_derivative_of_eq_20(rng):
    xi = random_designs(rng, 10)
    q_active = random_configurations(rng, 10)
    numeric = np.stack([
        (passive_joints(q_active + STEP * e, xi) - passive_joints(q_active - STEP * e, xi))
        / (2 * STEP) for e in np.eye(2)], axis=-1)
    np.testing.assert_allclose(numeric, np.broadcast_to(PASSIVE_JACOBIAN, numeric.shape),
                               atol=1e-8)
    np.testing.assert_array_equal(CHAIN_JACOBIAN[:2], np.eye(2))


@pytest.mark.parametrize('bad', [[1.0], [1.0, 2.0, 3.0], [np.nan, 1.0], [np.inf, 0.0], 'ab'])
def test_bad_joint_arrays_are_refused(bad):
    with pytest.raises(InputError, match='q_active'):
        dgm(bad, Design())


@pytest.mark.parametrize('branch', list(Branch))
def test_one_point_path_equals_the_vectorised_igm(rng, branch):
    xi = random_designs(rng, 300)
    points = rng.uniform([-1.3, -0.4], [0.4, 1.2], size=(300, 2))
    vectorised = igm(points, xi, branch)
    assert 0 < vectorised.reachable.sum() < len(points)
    for k in range(len(points)):
        design = Design.from_xi(xi[k])
        one = igm_point(*points[k], design, branch)
        if vectorised.reachable[k]:
            np.testing.assert_allclose(one, vectorised.q_active[k], rtol=0, atol=1e-14)
            np.testing.assert_allclose(passive_joints_point(*one, design),
                                       passive_joints(vectorised.q_active[k], design),
                                       rtol=0, atol=1e-14)
        else:
            assert one is None
