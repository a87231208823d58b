"""The model node in-process: every service against the core, every error code, parameters."""

import math

from conftest import arm
from diagnostic_msgs.msg import DiagnosticStatus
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
    assert 'design.l3' in response.message


def set_parameters(ros, *parameters):
    request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in parameters])
    return ros.call(SetParameters, PREFIX + 'model/set_parameters', request).results


def test_live_design_change_and_refusal(ros):
    results = set_parameters(ros, Parameter('design.l1', value=0.62))
    assert results[0].successful
    response = ros.call(SolveDGM, PREFIX + 'solve_dgm', SolveDGM.Request(q=[1.1, 1.9]))
    np.testing.assert_allclose([response.x, response.y], dgm([1.1, 1.9], Design(L1=0.62)))
    refused = set_parameters(ros, Parameter('design.l3', value=-1.0))
    assert not refused[0].successful and 'design.l3' in refused[0].reason
    refused = set_parameters(ros, Parameter('inertia', value='exact'))
    assert not refused[0].successful
    assert set_parameters(ros, Parameter('design.l1', value=0.6))[0].successful


# --- issue: every bad input refused, SUCCESS only with finite numbers ------------------------

def design_request(service_type, **design):
    """A request of `service_type` with the design override `design` (message field names)."""
    request = service_type.Request(use_design=True)
    for name, value in design.items():
        setattr(request.design, name, value)
    return request


@pytest.mark.parametrize('service_type, name, request_of, code, named', [
    # The inputs of the issue that were answered SUCCESS with NaN or inf, or with 255.
    (SolveIDM, 'solve_idm', lambda: SolveIDM.Request(q=[0.5, 1.2], qdd=[1e308, -1e308]),
     ResultCode.INVALID_INPUT, 'qdd[0]'),
    (SolveIDM, 'solve_idm', lambda: SolveIDM.Request(q=[0.5, 1.2], qdd=[1e308, 1e308]),
     ResultCode.INVALID_INPUT, 'qdd[0]'),
    (SolveIDM, 'solve_idm', lambda: SolveIDM.Request(q=[1e308, 1e308]),
     ResultCode.INVALID_INPUT, 'q[0]'),
    (SolveDGM, 'solve_dgm', lambda: SolveDGM.Request(q=[1e308, 1e308]),
     ResultCode.INVALID_INPUT, 'q[0]'),
    (SolveIGM, 'solve_igm', lambda: with_point(design_request(SolveIGM, l1=1e-200, l2=1e-200)),
     ResultCode.INVALID_DESIGN, 'design.l1'),
    (SolveIDM, 'solve_idm', lambda: with_q(design_request(SolveIDM, l1=1e155)),
     ResultCode.INVALID_DESIGN, 'design.l1'),
    (EvaluateDesign, 'evaluate_design', lambda: design_request(EvaluateDesign, alpha=1.6),
     ResultCode.INVALID_DESIGN, 'design.alpha'),
])
def test_absurd_inputs_are_refused_naming_the_field(ros, service_type, name, request_of,
                                                    code, named):
    response = ros.call(service_type, PREFIX + name, request_of())
    assert response.code == code
    assert named in response.message
    assert igm_call(ros, x=-0.5, y=0.4).code == ResultCode.SUCCESS


def with_point(request):
    request.x, request.y = -0.5, 0.4
    return request


def with_q(request):
    request.q = [0.5, 1.2]
    return request


def test_a_non_finite_result_is_never_a_success(ros, monkeypatch):
    # The request checks leave nothing that overflows: break the core to see the guard.
    from manip_design.ros import model_node
    monkeypatch.setattr(model_node, 'dgm', lambda q, design: (math.nan, 0.4))
    response = ros.call(SolveDGM, PREFIX + 'solve_dgm', SolveDGM.Request(q=[1.1, 1.9]))
    assert response.code == ResultCode.INVALID_INPUT
    assert 'x = nan' in response.message
    monkeypatch.undo()
    assert ros.call(SolveDGM, PREFIX + 'solve_dgm',
                    SolveDGM.Request(q=[1.1, 1.9])).code == ResultCode.SUCCESS


def test_a_fault_is_an_internal_error(ros, monkeypatch):
    from manip_design.ros import model_node

    def broken(*args):
        raise RuntimeError('a fault')

    monkeypatch.setattr(model_node, 'igm_point', broken)
    response = igm_call(ros, x=-0.5, y=0.4)
    assert response.code == ResultCode.INTERNAL_ERROR
    assert 'a fault' in response.message
    monkeypatch.undo()
    assert igm_call(ros, x=-0.5, y=0.4).code == ResultCode.SUCCESS


def test_a_design_that_misses_the_workspace_is_unreachable(ros):
    # Links 0.2 + 0.5 m long: the far half of the workspace is out of reach.
    response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design',
                        design_request(EvaluateDesign, l1=0.2))
    assert response.code == ResultCode.UNREACHABLE
    assert 'out of reach' in response.message
    assert response.min_j == 0.0 and not response.feasible
    reachable = [point.reachable for point in response.points]
    assert len(reachable) == 45 and 0 < sum(reachable) < 45
    first = reachable.index(False)
    assert f'point {first} ' in response.message


def test_long_text_is_quoted_short(ros):
    text = 'x' * 10_000
    for service_type, name, request in (
            (SolveIGM, 'solve_igm', SolveIGM.Request(x=-0.5, y=0.4, branch=text)),
            (SolveIDM, 'solve_idm', SolveIDM.Request(q=[0.5, 1.2], inertia=text)),
            (EvaluateDesign, 'evaluate_design', EvaluateDesign.Request(inertia=text))):
        response = ros.call(service_type, PREFIX + name, request)
        assert response.code == ResultCode.INVALID_INPUT
        assert '10000 characters' in response.message
        assert len(response.message) < 100


def test_a_long_array_is_refused_by_its_length(ros):
    # The most the interface carries (float64[<=16]); a longer q cannot be sent at all.
    response = ros.call(SolveIDM, PREFIX + 'solve_idm', SolveIDM.Request(q=[0.5] * 16))
    assert response.code == ResultCode.INVALID_INPUT
    assert response.message == 'q must hold 2 values, got 16'


def test_out_of_range_parameters_are_refused_by_rcl(ros):
    # design.l1 = 1e308 was accepted, after which IDM answered NaN as a success.
    for name, value in (('design.l1', 1e308), ('mass.m', -1.0), ('mass.rho', math.inf),
                        ('workspace.dx', 0.0)):
        [result] = set_parameters(ros, Parameter(name, value=value))
        assert not result.successful
        assert 'out of range' in result.reason
    response = ros.call(SolveIDM, PREFIX + 'solve_idm', SolveIDM.Request(q=[1.0, 1.3]))
    assert response.code == ResultCode.SUCCESS
    np.testing.assert_allclose(response.tau, inverse_dynamics(
        *arm(Design(), MassModel()), [1.0, 1.3], [0, 0], [0, 0]))


def test_mass_and_workspace_are_parameters(ros, report_params):
    heavier = MassModel(M=80.0)
    assert set_parameters(ros, Parameter('mass.m', value=80.0))[0].successful
    try:
        response = ros.call(SolveIDM, PREFIX + 'solve_idm', SolveIDM.Request(q=[1.0, 1.3]))
        np.testing.assert_allclose(response.tau, inverse_dynamics(
            *arm(Design(), heavier), [1.0, 1.3], [0, 0], [0, 0]), rtol=1e-12)
    finally:
        assert set_parameters(ros, Parameter('mass.m', value=50.0))[0].successful
    # A workspace of 2 x 3 points at the rectangle's lower left corner.
    narrow = [Parameter('workspace.x_max', value=-0.97 + 0.10625),
              Parameter('workspace.y_max', value=0.2 + 2 * 0.125)]
    assert all(result.successful for result in set_parameters(ros, *narrow))
    try:
        response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design',
                            EvaluateDesign.Request())
        assert len(response.points) == 6
        np.testing.assert_allclose([(p.x, p.y) for p in response.points],
                                   report_params.criterion.workspace.points()[[0, 1, 2, 5, 6, 7]])
    finally:
        restore = [Parameter('workspace.x_max', value=-0.12),
                   Parameter('workspace.y_max', value=0.7)]
        assert all(result.successful for result in set_parameters(ros, *restore))
    # More points than a criterion evaluation takes: refused by the core's check.
    assert set_parameters(ros, Parameter('workspace.dy', value=0.001))[0].successful
    try:
        [refused] = set_parameters(ros, Parameter('workspace.dx', value=0.001))
        assert not refused.successful and 'points' in refused.reason
    finally:
        assert set_parameters(ros, Parameter('workspace.dy', value=0.125))[0].successful


def test_diagnostics_report_the_last_error(ros):
    assert igm_call(ros, x=3.0, y=0.4).code == ResultCode.UNREACHABLE
    status = ros.diagnostics('manip_design/model: services',
                             lambda status: 'solve_igm' in values_of(status)['last error'])
    values = values_of(status)
    assert status.level == DiagnosticStatus.OK
    assert 'UNREACHABLE' in values['last error']
    assert int(values['requests answered with SUCCESS']) > 0
    assert int(values['requests answered with an error code']) > 0
    assert values['design'] == str(Design().xi.tolist())


def values_of(status):
    return {pair.key: pair.value for pair in status.values}
