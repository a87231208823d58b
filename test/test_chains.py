"""The report's general method (D-H chains, loop closure, constraint systems) against eq. (20)."""

from conftest import random_configurations, random_designs
import numpy as np
import pytest

from manip_design.errors import ConvergenceError, InputError
from manip_design.model.chains import (
    chain_1, chain_2, chain_coordinates, chain_frames, constraint_jacobian,
    constraint_jacobian_dot, dh_transform, end_frame, loop_residuals,
    passive_acceleration_bias, passive_jacobian, passive_motion, planar_transform,
    point_jacobian, point_jacobian_dot, SerialChain, solve_passive_joints)
from manip_design.model.kinematics import dgm, PASSIVE_JACOBIAN, passive_joints
from manip_design.model.params import Design

COUNT = 300
STEP = 1e-6
# Parallelogram angles below the criterion's gamma_min = 15 deg are outside the arm's
# operating range; near 0 the two assembly modes of each parallelogram meet.
GAMMA_MIN = np.radians(15.0)
# How far (rad) the Newton start lies from the solution, per joint. Near the angle limits
# the mirror assembly mode of the second parallelogram lies ~0.5 rad away in q3, and
# starts 0.1 rad off reach it about once in 500 cases.
GUESS_SPREAD = 0.05


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def operating_cases(rng, count):
    """Designs and configurations with both parallelograms open wider than gamma_min."""
    xi = random_designs(rng, count)
    q_active = random_configurations(rng, count)
    alpha = xi[:, 4]
    margin = np.minimum(np.abs(np.sin(q_active[:, 0] - alpha)),
                        np.abs(np.cos(q_active.sum(axis=1) - alpha)))
    keep = margin > np.sin(GAMMA_MIN)
    return xi[keep], q_active[keep]


def rotation_z(angle):
    return planar_transform(angle)


def translation(x=0.0, y=0.0, z=0.0):
    transform = np.eye(4)
    transform[:3, 3] = [x, y, z]
    return transform


def rotation_x(angle):
    transform = np.eye(4)
    transform[1:3, 1:3] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
    return transform


def test_dh_transform_composes_the_four_elementary_motions(rng):
    theta, a, d, alpha = rng.uniform(-3.0, 3.0, size=(4, 20))
    transforms = dh_transform(theta, a, d, alpha)
    assert transforms.shape == (20, 4, 4)
    for i in range(20):
        expected = (rotation_z(theta[i]) @ translation(z=d[i]) @ translation(x=a[i])
                    @ rotation_x(alpha[i]))
        np.testing.assert_allclose(transforms[i], expected, atol=1e-15)


def test_dh_transform_is_rigid(rng):
    transforms = dh_transform(*rng.uniform(-3.0, 3.0, size=(4, 5, 7)))
    rotations = transforms[..., :3, :3]
    np.testing.assert_allclose(rotations @ np.swapaxes(rotations, -1, -2),
                               np.broadcast_to(np.eye(3), rotations.shape), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-14)
    np.testing.assert_array_equal(transforms[..., 3, :], np.broadcast_to([0, 0, 0, 1], (5, 7, 4)))


def test_chain_1_ends_at_the_dgm_point_with_link_6_horizontal(rng):
    xi = random_designs(rng, COUNT)
    q_active = random_configurations(rng, COUNT)
    q_chain = np.column_stack([q_active, passive_joints(q_active, xi)[:, 0]])
    frame = end_frame(chain_1(xi), q_chain)
    np.testing.assert_allclose(frame[:, :2, 3], dgm(q_active, xi), atol=1e-14)
    # F3's x axis points along -x0: link 6 stays horizontal.
    np.testing.assert_allclose(frame[:, :2, 0], np.tile([-1.0, 0.0], (COUNT, 1)), atol=1e-14)


def test_chain_frames_start_at_the_base_offset():
    design = Design(alpha=0.3)
    frames = chain_frames(chain_2(design), np.zeros(4))
    assert frames.shape == (5, 4, 4)
    np.testing.assert_allclose(frames[0, :2, 3], 0.15 * np.array([np.cos(0.3), np.sin(0.3)]))


def test_loop_residuals_vanish_at_the_closed_form(rng):
    xi = random_designs(rng, COUNT)
    q_active = random_configurations(rng, COUNT)
    residuals = loop_residuals(q_active, passive_joints(q_active, xi), xi)
    assert residuals.shape == (COUNT, 5)
    np.testing.assert_allclose(residuals, 0.0, atol=1e-14)


def test_loop_residuals_see_a_wrong_passive_joint():
    design = Design()
    q_active = np.array([1.0, 1.2])
    q_passive = passive_joints(q_active, design)
    for joint in range(5):
        wrong = q_passive.copy()
        wrong[joint] += 0.01
        assert np.max(np.abs(loop_residuals(q_active, wrong, design))) > 1e-3


def test_newton_solution_equals_eq_20_modulo_two_pi(rng):
    xi, q_active = operating_cases(rng, COUNT)
    exact = passive_joints(q_active, xi)
    guess = exact + rng.uniform(-GUESS_SPREAD, GUESS_SPREAD, exact.shape)
    solved = solve_passive_joints(q_active, xi, guess)
    np.testing.assert_allclose(wrap(solved - exact), 0.0, atol=1e-9)
    np.testing.assert_allclose(loop_residuals(q_active, solved, xi), 0.0, atol=1e-12)


def test_newton_solves_a_single_configuration_of_the_default_design():
    design = Design()
    q_active = np.array([1.9, 1.1])
    exact = passive_joints(q_active, design)
    solved = solve_passive_joints(q_active, design, exact + 0.05)
    assert solved.shape == (5,)
    np.testing.assert_allclose(wrap(solved - exact), 0.0, atol=1e-10)


def test_newton_that_does_not_converge_raises():
    design = Design()
    q_active = np.array([1.9, 1.1])
    guess = passive_joints(q_active, design) + 0.3
    with pytest.raises(ConvergenceError, match='did not converge in 1 Newton'):
        solve_passive_joints(q_active, design, guess, max_iterations=1)


def test_newton_refuses_a_guess_of_the_wrong_length():
    with pytest.raises(InputError, match=r'\(\.\.\., 5\)'):
        solve_passive_joints([1.0, 1.0], Design(), np.zeros(4))


def test_constraint_jacobian_is_the_derivative_of_the_residuals(rng):
    # Away from the closed loops too: A and b are the residuals' exact derivatives.
    xi = random_designs(rng, 20)
    q_active = random_configurations(rng, 20)
    q_passive = passive_joints(q_active, xi) + rng.uniform(-0.5, 0.5, (20, 5))
    phi = constraint_jacobian(q_active, q_passive, xi)
    q_chains = chain_coordinates(q_active, q_passive)
    for column in range(7):
        step = np.zeros(7)
        step[column] = STEP
        plus, minus = q_chains + step, q_chains - step
        numeric = (loop_residuals(plus[:, :2], plus[:, 2:], xi)
                   - loop_residuals(minus[:, :2], minus[:, 2:], xi)) / (2.0 * STEP)
        np.testing.assert_allclose(phi[..., column], numeric, atol=1e-8)


def test_constraint_jacobian_dot_is_its_time_derivative(rng):
    xi = random_designs(rng, 20)
    q_active = random_configurations(rng, 20)
    q_passive = passive_joints(q_active, xi) + rng.uniform(-0.5, 0.5, (20, 5))
    qd_active, qd_passive = rng.normal(size=(20, 2)), rng.normal(size=(20, 5))
    numeric = (constraint_jacobian(q_active + STEP * qd_active, q_passive + STEP * qd_passive, xi)
               - constraint_jacobian(q_active - STEP * qd_active,
                                     q_passive - STEP * qd_passive, xi)) / (2.0 * STEP)
    analytic = constraint_jacobian_dot(q_active, q_passive, qd_active, qd_passive, xi)
    np.testing.assert_allclose(analytic, numeric, atol=1e-8)
    assert np.abs(analytic).max() > 0.1


def test_numeric_passive_jacobian_equals_eq_37(rng):
    xi, q_active = operating_cases(rng, COUNT)
    j_pa = passive_jacobian(q_active, passive_joints(q_active, xi), xi)
    np.testing.assert_allclose(j_pa, np.broadcast_to(PASSIVE_JACOBIAN, j_pa.shape), atol=1e-12)


def test_acceleration_bias_vanishes(rng):
    xi, q_active = operating_cases(rng, COUNT)
    qd_active = rng.normal(0.0, 2.0, q_active.shape)
    bias = passive_acceleration_bias(q_active, passive_joints(q_active, xi), qd_active, xi)
    np.testing.assert_allclose(bias, 0.0, atol=1e-11)


def test_passive_motion_follows_eqs_37_and_38(rng):
    xi, q_active = operating_cases(rng, 50)
    qd_active, qdd_active = rng.normal(0.0, 2.0, (2,) + q_active.shape)
    qd_passive, qdd_passive = passive_motion(
        q_active, passive_joints(q_active, xi), qd_active, qdd_active, xi)
    np.testing.assert_allclose(qd_passive, qd_active @ PASSIVE_JACOBIAN.T, atol=1e-11)
    np.testing.assert_allclose(qdd_passive, qdd_active @ PASSIVE_JACOBIAN.T, atol=1e-11)


def spatial_chain(rng):
    """A general 3D chain (offsets and twists), to test the Jacobians beyond the plane."""
    a, d, alpha = rng.uniform(-1.0, 1.0, (3, 4))
    base = planar_transform(0.4, 0.1, -0.2) @ rotation_x(0.7)
    return SerialChain(base=base, a=a, d=d, alpha=alpha, end=translation(0.1, 0.2, 0.3))


@pytest.mark.parametrize('moving', [2, 4])
def test_point_jacobian_and_its_derivative_match_finite_differences(rng, moving):
    chain = spatial_chain(rng)
    q_chain, qd_chain = rng.normal(size=(2, 4))

    def point(q):
        frames = chain_frames(chain, q)
        return (frames[moving] @ chain.end)[:3, 3]

    def jacobian(q):
        return point_jacobian(chain_frames(chain, q), point(q), moving)

    velocity = (point(q_chain + STEP * qd_chain) - point(q_chain - STEP * qd_chain)) / (2 * STEP)
    np.testing.assert_allclose(jacobian(q_chain)[:3] @ qd_chain, velocity, atol=1e-9)
    rotation = [chain_frames(chain, q_chain + s * STEP * qd_chain)[moving, :3, :3]
                for s in (1.0, -1.0)]
    current = chain_frames(chain, q_chain)[moving, :3, :3]
    spin = (rotation[0] - rotation[1]) / (2 * STEP) @ current.T
    omega = np.array([spin[2, 1], spin[0, 2], spin[1, 0]])
    np.testing.assert_allclose(jacobian(q_chain)[3:] @ qd_chain, omega, atol=1e-8)
    derivative = (jacobian(q_chain + STEP * qd_chain)
                  - jacobian(q_chain - STEP * qd_chain)) / (2 * STEP)
    analytic = point_jacobian_dot(chain_frames(chain, q_chain), point(q_chain), moving, qd_chain)
    np.testing.assert_allclose(analytic, derivative, atol=1e-8)
    np.testing.assert_array_equal(analytic[:, moving:], 0.0)
