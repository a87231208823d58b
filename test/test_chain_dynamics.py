"""The report's IDM through Pinocchio against the closed-form dynamics, both inertia readings."""

from conftest import arm, random_configurations, random_designs
import numpy as np
import pytest

from manip_design.errors import InputError
from manip_design.model import chain_dynamics, dynamics
from manip_design.model.kinematics import CHAIN_JACOBIAN
from manip_design.model.mass_properties import link_inertias
from manip_design.model.params import Design, InertiaReading, MassModel

DESIGNS = 12
CONFIGURATIONS = 8
# Both derivations are exact; what is left is floating-point rounding (~4e-14 measured; the
# README's claim: within 1e-12).
RELATIVE_TOLERANCE = 1e-12


def assert_relative(actual, desired, tolerance=RELATIVE_TOLERANCE):
    error = np.linalg.norm(np.asarray(actual) - desired)
    assert error <= tolerance * np.linalg.norm(desired), (actual, desired)


def cases(rng, reading):
    """Yield (design, mass model, models, data, q, qd, qdd) over seeded random cases."""
    mass_model = MassModel(inertia=reading)
    for xi in random_designs(rng, DESIGNS):
        design = Design.from_xi(xi)
        models = chain_dynamics.build_model(design, mass_model)
        data = chain_dynamics.create_data(models)
        q_all = random_configurations(rng, CONFIGURATIONS)
        qd_all, qdd_all = rng.normal(0.0, 2.0, (2, CONFIGURATIONS, 2))
        for q, qd, qdd in zip(q_all, qd_all, qdd_all):
            yield design, mass_model, models, data, q, qd, qdd


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_pinocchio_chains_agree_with_the_closed_form(rng, reading):
    for design, mass_model, models, data, q, qd, qdd in cases(rng, reading):
        assert_relative(chain_dynamics.mass_matrix(models, data, q),
                        dynamics.mass_matrix(*arm(design, mass_model), q))
        assert_relative(chain_dynamics.velocity_torques(models, data, q, qd),
                        dynamics.velocity_torques(*arm(design, mass_model), q, qd))
        assert_relative(chain_dynamics.gravity_torques(models, data, q),
                        dynamics.gravity_torques(*arm(design, mass_model), q))
        assert_relative(chain_dynamics.inverse_dynamics(models, data, q, qd, qdd),
                        dynamics.inverse_dynamics(*arm(design, mass_model), q, qd, qdd))


def test_the_two_readings_give_different_torques():
    q, qd, qdd = np.array([1.0, 1.2]), np.array([0.5, -0.3]), np.array([1.0, 2.0])
    torques = []
    for reading in InertiaReading:
        models = chain_dynamics.build_model(Design(), MassModel(inertia=reading))
        data = chain_dynamics.create_data(models)
        torques.append(chain_dynamics.inverse_dynamics(models, data, q, qd, qdd))
    assert np.linalg.norm(torques[0] - torques[1]) > 1.0


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_mass_matrix_is_symmetric_positive_definite(rng, reading):
    for _, _, models, data, q, _, _ in cases(rng, reading):
        inertia = chain_dynamics.mass_matrix(models, data, q)
        np.testing.assert_allclose(inertia, inertia.T, rtol=1e-14)
        assert np.linalg.eigvalsh(inertia).min() > 0.0


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_idm_inverts_ddm(rng, reading):
    for _, _, models, data, q, qd, _ in cases(rng, reading):
        tau = rng.normal(0.0, 200.0, 2)
        qdd = chain_dynamics.forward_dynamics(models, data, q, qd, tau)
        assert_relative(chain_dynamics.inverse_dynamics(models, data, q, qd, qdd), tau)


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_mass_matrix_maps_accelerations_to_torques_beyond_the_bias(rng, reading):
    for _, _, models, data, q, qd, qdd in cases(rng, reading):
        tau = chain_dynamics.inverse_dynamics(models, data, q, qd, qdd)
        bias = chain_dynamics.inverse_dynamics(models, data, q, qd, np.zeros(2))
        assert_relative(chain_dynamics.mass_matrix(models, data, q) @ qdd, tau - bias)


def test_virtual_work_of_the_chains_equals_the_actuators(rng):
    models = chain_dynamics.build_model(Design(), MassModel())
    data = chain_dynamics.create_data(models)
    q, qd, qdd = rng.normal(size=(3, 2))
    tau_chains = chain_dynamics.chain_torques(models, data, q, qd, qdd)
    assert tau_chains.shape == (7,)
    power = tau_chains @ (CHAIN_JACOBIAN @ qd)
    tau = chain_dynamics.inverse_dynamics(models, data, q, qd, qdd)
    np.testing.assert_allclose(tau @ qd, power, rtol=1e-12)


def test_models_follow_the_design_and_gravity():
    mass_model = MassModel(gravity=3.0)
    models = chain_dynamics.build_model(Design(), mass_model)
    assert models.chain1.nq == 3 and models.chain2.nq == 4
    np.testing.assert_array_equal(models.chain1.gravity.linear, [0.0, -3.0, 0.0])
    # The cut link of Chain 2 carries no mass.
    assert models.chain2.inertias[4].mass == 0.0
    total = sum(inertia.mass for inertia in models.chain1.inertias) + sum(
        inertia.mass for inertia in models.chain2.inertias)
    links = link_inertias(Design().xi, mass_model)
    np.testing.assert_allclose(total, sum(float(link.mass) for link in links.values()))


def test_chain_dynamics_refuses_bad_input():
    models = chain_dynamics.build_model(Design(), MassModel())
    data = chain_dynamics.create_data(models)
    with pytest.raises(InputError, match=r'q_active must have shape \(\.\.\., 2\)'):
        chain_dynamics.gravity_torques(models, data, [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match=r'shape \(2,\)'):
        chain_dynamics.mass_matrix(models, data, np.zeros((3, 2)))
    with pytest.raises(InputError, match='finite'):
        chain_dynamics.forward_dynamics(models, data, [1.0, 1.0], [0.0, 0.0], [np.nan, 0.0])
    with pytest.raises(InputError, match='Design'):
        chain_dynamics.build_model(Design().xi, MassModel())
