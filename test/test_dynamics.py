"""Closed-form dynamics against a link-by-link Lagrangian built from the D-H chains."""

from conftest import arm, random_configurations, random_designs
import numpy as np
import pytest

from manip_design.model.dynamics import (
    forward_dynamics, gravity_torques, inverse_dynamics, inverse_dynamics_point,
    kinetic_energy, mass_matrix, potential_energy, velocity_torques)
from manip_design.model.kinematics import passive_joints
from manip_design.model.mass_properties import link_inertias
from manip_design.model.params import Design, InertiaReading, MassModel

READINGS = [MassModel(), MassModel(inertia=InertiaReading.PHYSICAL)]
STEP = 1e-6


def dh(theta, length):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, length * c], [s, c, length * s], [0.0, 0.0, 1.0]])


def link_frames(q_active, xi):
    """Planar frames (3 x 3) of the six links from the D-H chains, keyed by link name."""
    L1, L2, L3, l, alpha = xi  # noqa: E741
    q3, q1b, q2b, q3b, _ = passive_joints(q_active, xi)
    f1 = dh(q_active[0], L1)
    f2 = f1 @ dh(q_active[1], L2)
    f1b = dh(0.0, 0.0)
    f1b[:2, 2] = l * np.cos(alpha), l * np.sin(alpha)
    f1b = f1b @ dh(q1b, L1)
    f2b = f1b @ dh(q2b, l * np.sqrt(2.0))
    return {'link1': f1, 'link2': f1b, 'link3': f2b, 'link4': f2,
            'link5': f2b @ dh(q3b, L2), 'link6': f2 @ dh(q3, L3)}


def link_states(q_active, xi, mass_model):
    """Each link's (mass, CoM position, angle, izz) at q_active."""
    links = link_inertias(xi, mass_model)
    for name, frame in link_frames(q_active, xi).items():
        com = frame @ np.array([*links[name].com[:2], 1.0])
        angle = np.arctan2(frame[1, 0], frame[0, 0])
        yield links[name].mass, com[:2], angle, links[name].inertia_diag[2]


def lagrangian_mass_matrix(q_active, xi, mass_model):
    """B = sum of m Jv^T Jv + Izz Jw^T Jw with the link Jacobians by central differences."""
    plus = [list(link_states(q_active + STEP * e, xi, mass_model)) for e in np.eye(2)]
    minus = [list(link_states(q_active - STEP * e, xi, mass_model)) for e in np.eye(2)]
    inertia = np.zeros((2, 2))
    for k, (mass, _, _, izz) in enumerate(link_states(q_active, xi, mass_model)):
        jv = np.column_stack([(plus[i][k][1] - minus[i][k][1]) / (2 * STEP) for i in range(2)])
        jw = np.array([np.angle(np.exp(1j * (plus[i][k][2] - minus[i][k][2]))) / (2 * STEP)
                       for i in range(2)])
        inertia += mass * jv.T @ jv + izz * np.outer(jw, jw)
    return inertia


def lagrangian_gravity(q_active, xi, mass_model):
    """G = dV/dq with V = sum m g y_com, by central differences."""
    def energy(q):
        return sum(mass_model.gravity * mass * com[1]
                   for mass, com, _, _ in link_states(q, xi, mass_model))
    return np.array([(energy(q_active + STEP * e) - energy(q_active - STEP * e)) / (2 * STEP)
                     for e in np.eye(2)])


@pytest.mark.parametrize('mass_model', READINGS, ids=lambda m: m.inertia.value)
def test_mass_matrix_matches_link_by_link_lagrangian(rng, mass_model):
    for xi, q_active in zip(random_designs(rng, 10), random_configurations(rng, 10)):
        np.testing.assert_allclose(mass_matrix(*arm(xi, mass_model), q_active),
                                   lagrangian_mass_matrix(q_active, xi, mass_model),
                                   rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize('mass_model', READINGS, ids=lambda m: m.inertia.value)
def test_gravity_matches_the_potential_energy_gradient(rng, mass_model):
    for xi, q_active in zip(random_designs(rng, 10), random_configurations(rng, 10)):
        expected = lagrangian_gravity(q_active, xi, mass_model)
        np.testing.assert_allclose(gravity_torques(*arm(xi, mass_model), q_active), expected,
                                   rtol=1e-7, atol=1e-6)
        numeric = np.array([
            (potential_energy(*arm(xi, mass_model), q_active + STEP * e)
             - potential_energy(*arm(xi, mass_model), q_active - STEP * e)) / (2 * STEP)
            for e in np.eye(2)])
        np.testing.assert_allclose(numeric, expected, rtol=1e-7, atol=1e-6)


def test_mass_matrix_is_symmetric_positive_definite(rng):
    xi = random_designs(rng, 500)
    q_active = rng.uniform(-np.pi, np.pi, size=(500, 2))
    for mass_model in READINGS:
        inertia = mass_matrix(*arm(xi, mass_model), q_active)
        np.testing.assert_array_equal(inertia, np.swapaxes(inertia, -1, -2))
        assert np.all(np.linalg.eigvalsh(inertia) > 0.0)


def test_velocity_torques_are_power_free(rng):
    # qd^T C qd = 1/2 qd^T dB/dt qd: the Christoffel form of C.
    xi = random_designs(rng, 100)
    q_active = random_configurations(rng, 100)
    qd_active = rng.normal(size=(100, 2))
    b_dot = (mass_matrix(*arm(xi, MassModel()), q_active + STEP * qd_active)
             - mass_matrix(*arm(xi, MassModel()), q_active - STEP * qd_active)) / (2 * STEP)
    power = np.einsum('ni,ni->n', qd_active,
                      velocity_torques(*arm(xi, MassModel()), q_active, qd_active))
    np.testing.assert_allclose(power, 0.5 * np.einsum('ni,nij,nj->n', qd_active, b_dot,
                                                      qd_active), rtol=1e-6, atol=1e-6)


def test_energy_balance_along_a_motion():
    # d(T + V)/dt = qd^T tau for the torques of the inverse dynamics.
    design, mass_model = Design(), MassModel()
    q0, qd0, qdd = np.array([1.0, 1.2]), np.array([0.4, -0.3]), np.array([0.8, 0.5])
    h = 1e-5

    def energy(t):
        q, qd = q0 + qd0 * t + 0.5 * qdd * t ** 2, qd0 + qdd * t
        return (kinetic_energy(*arm(design, mass_model), q, qd)
                + potential_energy(*arm(design, mass_model), q))

    power = (energy(h) - energy(-h)) / (2 * h)
    tau = inverse_dynamics(*arm(design, mass_model), q0, qd0, qdd)
    assert power == pytest.approx(qd0 @ tau, rel=1e-7)


def test_forward_dynamics_inverts_inverse_dynamics(rng):
    xi = random_designs(rng, 100)
    q_active = random_configurations(rng, 100)
    qd_active, tau = rng.normal(size=(100, 2)), rng.normal(scale=200.0, size=(100, 2))
    for mass_model in READINGS:
        qdd = forward_dynamics(*arm(xi, mass_model), q_active, qd_active, tau)
        np.testing.assert_allclose(
            inverse_dynamics(*arm(xi, mass_model), q_active, qd_active, qdd), tau, atol=1e-9)


def test_inertia_readings_differ():
    q_active = np.array([1.0, 1.5])
    report = mass_matrix(*arm(Design(), READINGS[0]), q_active)
    physical = mass_matrix(*arm(Design(), READINGS[1]), q_active)
    assert not np.allclose(report, physical, rtol=1e-3)
    # Gravity does not depend on how inertias are read.
    np.testing.assert_allclose(gravity_torques(*arm(Design(), READINGS[0]), q_active),
                               gravity_torques(*arm(Design(), READINGS[1]), q_active))


@pytest.mark.parametrize('mass_model', READINGS, ids=lambda m: m.inertia.value)
def test_one_point_path_equals_the_vectorised_dynamics(rng, mass_model):
    for xi in random_designs(rng, 30):
        design = Design.from_xi(xi)
        q, qd, qdd = rng.normal(size=(3, 2))
        model, terms = arm(design, mass_model)
        tau_nm = inverse_dynamics_point(model, terms, tuple(q), tuple(qd), tuple(qdd))
        vectorised = arm(xi, mass_model)
        np.testing.assert_allclose(tau_nm, inverse_dynamics(*vectorised, q, qd, qdd),
                                   rtol=1e-13, atol=1e-10)
        np.testing.assert_allclose(terms.tau, tau_nm, rtol=0.0)
        np.testing.assert_allclose(terms.mass_matrix, mass_matrix(*vectorised, q), rtol=1e-13)
        np.testing.assert_allclose(terms.velocity_torques, velocity_torques(*vectorised, q, qd),
                                   rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(terms.gravity_torques, gravity_torques(*vectorised, q),
                                   rtol=1e-13, atol=1e-10)
