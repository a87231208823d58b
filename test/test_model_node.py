"""The model node in-process: every service against the core, every error code, parameters."""

import math

from conftest import arm
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_helpers import RosHarness

from manip_design.criteria.criterion import evaluate_design
from manip_design.model.dynamics import (
    gravity_torques, inverse_dynamics, mass_matrix, velocity_torques)
from manip_design.model.kinematics import Branch, dgm, igm, jacobian, passive_joints
from manip_design.model.params import Design, InertiaReading, MassModel
from manip_design.ros.conversions import ResultCode
from manip_design.ros.model_node import ModelNode
from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM

PREFIX = '/manip_design/'


@pytest.fixture(scope='module')
def ros():
    harness = RosHarness([ModelNode])
    yield harness
    harness.close()


def igm_call(ros, **fields):
    return ros.call(SolveIGM, PREFIX + 'solve_igm', SolveIGM.Request(**fields))


def test_igm_with_defaults(ros):
    response = igm_call(ros, x=-0.5, y=0.4)
    assert response.code == ResultCode.SUCCESS
    expected = igm([-0.5, 0.4], Design()).q_active
    np.testing.assert_allclose(response.q, expected, rtol=1e-12)
    np.testing.assert_allclose(response.q_passive, passive_joints(expected, Design()))
    assert response.reachable and response.within_limits


def test_igm_other_branch_is_outside_the_limits(ros):
    response = igm_call(ros, x=-0.5, y=0.4, branch='other')
    assert response.code == ResultCode.SUCCESS
    np.testing.assert_allclose(response.q, igm([-0.5, 0.4], Design(), Branch.OTHER).q_active)
    assert not response.within_limits


def test_dgm_and_jacobian(ros):
    response = ros.call(SolveDGM, PREFIX + 'solve_dgm', SolveDGM.Request(q=[1.1, 1.9]))
    assert response.code == ResultCode.SUCCESS
    np.testing.assert_allclose([response.x, response.y], dgm([1.1, 1.9], Design()))
    np.testing.assert_allclose(response.jacobian, jacobian([1.1, 1.9], Design()).ravel())


@pytest.mark.parametrize('inertia', ['', 'physical'])
def test_idm_against_the_core(ros, inertia):
    q, qd, qdd = [1.0, 1.3], [0.4, -0.2], [1.5, 0.5]
    response = ros.call(SolveIDM, PREFIX + 'solve_idm',
                        SolveIDM.Request(q=q, qd=qd, qdd=qdd, inertia=inertia))
    mass = MassModel(inertia=InertiaReading(inertia or 'report'))
    assert response.code == ResultCode.SUCCESS
    np.testing.assert_allclose(response.tau, inverse_dynamics(*arm(Design(), mass), q, qd, qdd))
    np.testing.assert_allclose(response.mass_matrix, mass_matrix(*arm(Design(), mass), q).ravel())
    np.testing.assert_allclose(response.gravity, gravity_torques(*arm(Design(), mass), q))
    np.testing.assert_allclose(response.velocity_torques,
                               velocity_torques(*arm(Design(), mass), q, qd))


def test_idm_with_an_end_effector_force(ros):
    q, qd, qdd, force = [1.0, 1.3], [0.4, -0.2], [1.5, 0.5], [40.0, -250.0]
    response = ros.call(SolveIDM, PREFIX + 'solve_idm',
                        SolveIDM.Request(q=q, qd=qd, qdd=qdd, force=force))
    assert response.code == ResultCode.SUCCESS
    np.testing.assert_allclose(response.tau,
                               inverse_dynamics(*arm(Design(), MassModel()), q, qd, qdd, force),
                               rtol=1e-12)
    np.testing.assert_allclose(response.force_torques, jacobian(q, Design()).T @ force,
                               rtol=1e-12)
    unloaded = ros.call(SolveIDM, PREFIX + 'solve_idm', SolveIDM.Request(q=q, qd=qd, qdd=qdd))
    assert list(unloaded.force_torques) == [0.0, 0.0]
    np.testing.assert_allclose(np.subtract(response.tau, unloaded.tau), response.force_torques,
                               rtol=1e-9)


def test_evaluate_design_reproduces_the_core(ros, report_params):
    response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design', EvaluateDesign.Request())
    expected = evaluate_design(report_params.design, report_params.mass,
                               report_params.criterion)
    assert response.code == ResultCode.SUCCESS
    assert response.tau_max == pytest.approx(expected.tau_max, rel=1e-12)
    assert len(response.points) == 45 and response.feasible


@pytest.mark.parametrize('service_type, name, fields, code', [
    (SolveIGM, 'solve_igm', {'x': math.nan, 'y': 0.4}, ResultCode.INVALID_INPUT),
    (SolveIGM, 'solve_igm', {'x': math.inf, 'y': 0.4}, ResultCode.INVALID_INPUT),
    (SolveIGM, 'solve_igm', {'x': 3.0, 'y': 0.4}, ResultCode.UNREACHABLE),
    (SolveIGM, 'solve_igm', {'x': -0.5, 'y': 0.4, 'branch': 'up'}, ResultCode.INVALID_INPUT),
    (SolveDGM, 'solve_dgm', {'q': [1.0]}, ResultCode.INVALID_INPUT),
    (SolveIDM, 'solve_idm', {'q': [1.0, 1.0, 1.0]}, ResultCode.INVALID_INPUT),
    (SolveIDM, 'solve_idm', {'q': [1.0, 1.0], 'qd': [math.nan, 0.0]},
     ResultCode.INVALID_INPUT),
    (SolveIDM, 'solve_idm', {'q': [1.0, 1.0], 'inertia': 'exact'}, ResultCode.INVALID_INPUT),
    (SolveIDM, 'solve_idm', {'q': [1.0, 1.0], 'force': [math.nan, 0.0]},
     ResultCode.INVALID_INPUT),
    (SolveIDM, 'solve_idm', {'q': [1.0, 1.0], 'force': [0.0, 1e300]}, ResultCode.INVALID_INPUT),
    (SolveIDM, 'solve_idm', {'q': [1.0, 1.0], 'force': [1.0]}, ResultCode.INVALID_INPUT),
    (EvaluateDesign, 'evaluate_design', {'inertia': 'exact'}, ResultCode.INVALID_INPUT),
])
def test_bad_requests_get_codes_and_the_node_keeps_serving(ros, service_type, name, fields,
                                                           code):
    response = ros.call(service_type, PREFIX + name, service_type.Request(**fields))
    assert response.code == code
    assert response.message
    assert igm_call(ros, x=-0.5, y=0.4).code == ResultCode.SUCCESS


def test_invalid_design_override(ros):
    request = EvaluateDesign.Request(use_design=True)
    request.design.l3 = -0.2
    response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design', request)
    assert response.code == ResultCode.INVALID_DESIGN
    assert 'L3' in response.message


def set_parameters(ros, *parameters):
    request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in parameters])
    return ros.call(SetParameters, PREFIX + 'model/set_parameters', request).results


def test_live_design_change_and_refusal(ros):
    results = set_parameters(ros, Parameter('design.L1', value=0.62))
    assert results[0].successful
    response = ros.call(SolveDGM, PREFIX + 'solve_dgm', SolveDGM.Request(q=[1.1, 1.9]))
    np.testing.assert_allclose([response.x, response.y], dgm([1.1, 1.9], Design(L1=0.62)))
    refused = set_parameters(ros, Parameter('design.L3', value=-1.0))
    assert not refused[0].successful and 'L3' in refused[0].reason
    refused = set_parameters(ros, Parameter('inertia', value='exact'))
    assert not refused[0].successful
    assert set_parameters(ros, Parameter('design.L1', value=0.6))[0].successful
