"""The end-effector force F of eq. (44) through the closed form and the cut chains."""

import itertools

from conftest import arm, random_configurations, random_designs
import numpy as np
import pytest

from manip_design.errors import InputError
from manip_design.model import chain_dynamics, domain, dynamics
from manip_design.model.kinematics import dgm, force_torques, jacobian
from manip_design.model.params import Design, InertiaReading, MassModel

DESIGNS = 12
CONFIGURATIONS = 8
# Both derivations are exact; what is left is floating-point rounding.
RELATIVE_TOLERANCE = 1e-9
# Central differences of the DGM with this step (rad): the error is O(STEP^2) times the
# third derivative of X (~1 m), so ~1e-12 of the virtual work.
STEP = 1e-6
VIRTUAL_WORK_TOLERANCE = 1e-8


def assert_relative(actual, desired, tolerance=RELATIVE_TOLERANCE):
    error = np.linalg.norm(np.asarray(actual) - desired)
    assert error <= tolerance * np.linalg.norm(desired), (actual, desired)


def random_forces(rng, count):
    """Forces of a few hundred N in every direction, shape (count, 2)."""
    return rng.normal(0.0, 300.0, (count, 2))


def cases(rng, mass_model):
    """Yield (design, chain models, chain data, q, qd, qdd, F) over seeded random cases."""
    for xi in random_designs(rng, DESIGNS):
        design = Design.from_xi(xi)
        models = chain_dynamics.build_model(design, mass_model)
        data = chain_dynamics.create_data(models)
        q_all = random_configurations(rng, CONFIGURATIONS)
        qd_all, qdd_all = rng.normal(0.0, 2.0, (2, CONFIGURATIONS, 2))
        for q, qd, qdd, force in zip(q_all, qd_all, qdd_all,
                                     random_forces(rng, CONFIGURATIONS)):
            yield design, models, data, q, qd, qdd, force


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_closed_form_with_force_equals_the_cut_chains_through_pinocchio(rng, reading):
    mass_model = MassModel(inertia=reading)
    for design, models, data, q, qd, qdd, force in cases(rng, mass_model):
        closed_form = dynamics.inverse_dynamics(*arm(design, mass_model), q, qd, qdd, force)
        pinocchio = chain_dynamics.inverse_dynamics(models, data, q, qd, qdd, force)
        assert_relative(pinocchio, closed_form)
        point = dynamics.inverse_dynamics_point(*arm(design, mass_model), q, qd, qdd, force)
        assert_relative(point, closed_form)
        # The force changes the torques by far more than the tolerance.
        unloaded = dynamics.inverse_dynamics(*arm(design, mass_model), q, qd, qdd)
        assert np.linalg.norm(closed_form - unloaded) > 1e-6 * np.linalg.norm(closed_form)


def test_at_rest_the_torques_are_gravity_plus_the_transposed_jacobian_times_f(rng):
    mass_model = MassModel()
    zero = np.zeros(2)
    for design, models, data, q, _, _, force in cases(rng, mass_model):
        model, arm_data = arm(design, mass_model)
        expected = dynamics.gravity_torques(model, arm_data, q) + jacobian(q, design).T @ force
        assert_relative(chain_dynamics.inverse_dynamics(models, data, q, zero, zero, force),
                        expected)
        assert_relative(dynamics.inverse_dynamics(model, arm_data, q, zero, zero, force),
                        expected)
        assert_relative(chain_dynamics.force_torques(models, data, q, force),
                        jacobian(q, design).T @ force)


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_without_gravity_the_torque_that_holds_f_obeys_virtual_work(rng, reading):
    # tau^T dq = F^T dX for a small motion dq, with dX from the DGM alone (no Jacobian).
    mass_model = MassModel(gravity=0.0, inertia=reading)
    zero = np.zeros(2)
    for design, models, data, q, _, _, force in cases(rng, mass_model):
        tau = chain_dynamics.inverse_dynamics(models, data, q, zero, zero, force)
        for direction in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), rng.normal(size=2)):
            dq = STEP * direction
            dx = 0.5 * (dgm(q + dq, design) - dgm(q - dq, design))
            work = force @ dx
            assert abs(tau @ dq - work) <= VIRTUAL_WORK_TOLERANCE * (
                np.linalg.norm(tau) * np.linalg.norm(dq))
        closed_form = dynamics.inverse_dynamics(*arm(design, mass_model), q, zero, zero, force)
        assert_relative(closed_form, tau)


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_the_ddm_with_f_inverts_the_idm_with_f(rng, reading):
    mass_model = MassModel(inertia=reading)
    for design, models, data, q, qd, _, force in cases(rng, mass_model):
        tau = rng.normal(0.0, 200.0, 2)
        qdd = chain_dynamics.forward_dynamics(models, data, q, qd, tau, force)
        assert_relative(chain_dynamics.inverse_dynamics(models, data, q, qd, qdd, force), tau)
        model, arm_data = arm(design, mass_model)
        qdd_closed = dynamics.forward_dynamics(model, arm_data, q, qd, tau, force)
        assert_relative(qdd_closed, qdd)
        assert_relative(dynamics.inverse_dynamics(model, arm_data, q, qd, qdd_closed, force),
                        tau)
        # Without the force the same torques accelerate the arm differently.
        assert np.linalg.norm(dynamics.forward_dynamics(model, arm_data, q, qd, tau)
                              - qdd_closed) > 1e-6


def test_the_force_is_vectorised_over_designs_states_and_forces(rng):
    xi = random_designs(rng, 50)
    q = random_configurations(rng, 50)
    qd, qdd = rng.normal(size=(2, 50, 2))
    forces = random_forces(rng, 50)
    model, data = arm(xi, MassModel())
    tau = dynamics.inverse_dynamics(model, data, q, qd, qdd, forces)
    np.testing.assert_allclose(data.force_torques,
                               np.einsum('nji,nj->ni', jacobian(q, xi), forces), rtol=1e-13)
    np.testing.assert_array_equal(force_torques(q, forces, xi), data.force_torques)
    np.testing.assert_array_equal(dynamics.force_torques(model, data, q, forces),
                                  data.force_torques)
    for k in range(0, 50, 7):
        one = dynamics.inverse_dynamics(*arm(xi[k], MassModel()), q[k], qd[k], qdd[k], forces[k])
        np.testing.assert_allclose(tau[k], one, rtol=1e-13)
    # One force for many configurations of one design broadcasts.
    many = force_torques(q, forces[0], Design())
    assert many.shape == (50, 2)
    np.testing.assert_allclose(many[3], jacobian(q[3], Design()).T @ forces[0], rtol=1e-13)


def test_no_force_leaves_every_torque_bit_identical(rng):
    xi = random_designs(rng, 20)
    q = random_configurations(rng, 20)
    qd, qdd = rng.normal(size=(2, 20, 2))
    model, data = arm(xi, MassModel())
    unloaded = dynamics.inverse_dynamics(model, data, q, qd, qdd)
    np.testing.assert_array_equal(data.force_torques, np.zeros((20, 2)))
    np.testing.assert_array_equal(dynamics.inverse_dynamics(model, data, q, qd, qdd, None),
                                  unloaded)
    np.testing.assert_array_equal(
        dynamics.inverse_dynamics(model, data, q, qd, qdd, np.zeros(2)), unloaded)
    models = chain_dynamics.build_model(Design(), MassModel())
    chain_data = chain_dynamics.create_data(models)
    np.testing.assert_array_equal(
        chain_dynamics.inverse_dynamics(models, chain_data, q[0], qd[0], qdd[0], [0.0, 0.0]),
        chain_dynamics.inverse_dynamics(models, chain_data, q[0], qd[0], qdd[0]))
    point_model, point_data = arm(Design(), MassModel())
    plain = dynamics.inverse_dynamics_point(point_model, point_data, q[0], qd[0], qdd[0])
    assert point_data.force_torques == (0.0, 0.0)
    assert dynamics.inverse_dynamics_point(point_model, point_data, q[0], qd[0], qdd[0],
                                           (0.0, 0.0)) == plain


def test_the_force_bound_keeps_every_torque_finite():
    # The domain's corners: the longest arms, the largest force, the heaviest load.
    lengths = (domain.LENGTH_M.lower, domain.LENGTH_M.upper)
    xi = np.array([[l1, l2, 1.0, 0.1, 0.0] for l1, l2 in itertools.product(lengths, lengths)])
    bound = domain.FORCE_N.upper
    forces = np.array(list(itertools.product((-bound, bound), (-bound, bound))))
    q = np.array([[0.3, 1.0], [domain.JOINT_POSITION_RAD.upper, -domain.JOINT_POSITION_RAD.upper]])
    heavy = MassModel(M=domain.MASS_KG.upper, gravity=domain.MASS_INTERVALS['gravity'].upper)
    model, data = arm(xi[:, None, None, :], heavy)
    tau = dynamics.inverse_dynamics(model, data, q[None, :, None, :], np.zeros(2), np.zeros(2),
                                    forces[None, None, :, :])
    assert tau.shape == (4, 2, 4, 2) and np.all(np.isfinite(tau))
    assert np.all(np.abs(data.force_torques) <= domain.JOINT_TORQUE_NM.upper)
    # The bound is the weight of the heaviest payload under the strongest gravity.
    assert bound == domain.MASS_KG.upper * domain.MASS_INTERVALS['gravity'].upper


@pytest.mark.parametrize('force, message', [
    ([np.nan, 0.0], 'f_ee_n must'),
    ([0.0, np.inf], 'f_ee_n must'),
    ([2e12, 0.0], r'f_ee_n must lie in \[-1e\+12, 1e\+12\] N'),
    ([0.0, 'heavy'], 'f_ee_n must'),
    ([1.0, 2.0, 3.0], 'f_ee_n must'),
])
def test_bad_forces_are_input_errors_everywhere(force, message):
    q, zero = [0.5, 1.2], [0.0, 0.0]
    model, data = arm(Design(), MassModel())
    models = chain_dynamics.build_model(Design(), MassModel())
    chain_data = chain_dynamics.create_data(models)
    calls = [
        lambda: dynamics.inverse_dynamics(model, data, q, zero, zero, force),
        lambda: dynamics.inverse_dynamics_point(model, data, q, zero, zero, force),
        lambda: dynamics.forward_dynamics(model, data, q, zero, zero, force),
        lambda: dynamics.force_torques(model, data, q, force),
        lambda: force_torques(q, force, Design()),
        lambda: chain_dynamics.inverse_dynamics(models, chain_data, q, zero, zero, force),
        lambda: chain_dynamics.forward_dynamics(models, chain_data, q, zero, zero, force),
    ]
    for call in calls:
        with pytest.raises(InputError, match=message):
            call()


def test_the_cut_chains_take_one_force():
    models = chain_dynamics.build_model(Design(), MassModel())
    with pytest.raises(InputError, match=r'f_ee_n must have shape \(2,\)'):
        chain_dynamics.inverse_dynamics(models, chain_dynamics.create_data(models), [0.5, 1.2],
                                        [0.0, 0.0], [0.0, 0.0], [[1.0, 2.0], [3.0, 4.0]])
