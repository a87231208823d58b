"""The model node serving any declared mechanism (its `mechanism` parameter), in-process.

The five-bar through every service, against the core's generic path; designs for another
mechanism; a bad mechanism file failing configure in one line; design.xi.
"""

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from ros_helpers import RosHarness

from manip_design.errors import ManipDesignError
from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.dynamics import idm
from manip_design.mechanisms.registry import load_mechanism
from manip_design.msg import Design as DesignMsg
from manip_design.ros.conversions import ResultCode
from manip_design.ros.model_node import ModelNode
from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM

PREFIX = '/manip_design/'
FIVE_BAR = load_mechanism('five-bar')
NOMINAL = np.array(FIVE_BAR.spec.nominal)
# The five-bar's nominal torque bound (README, structures table), from the core below.
FIVE_BAR_NOMINAL_TAU_MAX = 363.11


def five_bar_node(*overrides):
    """Return a ModelNode factory serving the five-bar (more parameters: `overrides`)."""
    def factory(**kwargs):
        return ModelNode(parameter_overrides=[Parameter('mechanism', value='five-bar'),
                                              *overrides], **kwargs)
    return factory


@pytest.fixture(scope='module')
def ros():
    harness = RosHarness([five_bar_node()])
    yield harness
    harness.close()


def xi_design(xi, mechanism='five-bar', names=None):
    return DesignMsg(mechanism=mechanism, xi=[float(v) for v in xi],
                     names=list(names) if names is not None else [])


# --- the model node serving the five-bar ----------------------------------------------------


def test_igm_in_the_declared_modes(ros):
    response = ros.call(SolveIGM, PREFIX + 'solve_igm', SolveIGM.Request(x=-0.5, y=0.4))
    assert response.code == ResultCode.SUCCESS, response.message
    expected = FIVE_BAR.solve_inverse(NOMINAL[None], np.array([[-0.5], [0.4]]))
    np.testing.assert_allclose(response.q, expected.q[FIVE_BAR.active, 0], rtol=1e-12)
    np.testing.assert_allclose(response.q_passive, expected.q[FIVE_BAR.passive, 0],
                               rtol=1e-12)
    assert list(response.passive_names) == ['t1', 't2']
    assert response.reachable and response.within_limits
    declared = ros.call(SolveIGM, PREFIX + 'solve_igm',
                        SolveIGM.Request(x=-0.5, y=0.4, branch='declared'))
    assert list(declared.q) == list(response.q)


def test_dgm_returns_to_the_igm_point(ros):
    q = list(ros.call(SolveIGM, PREFIX + 'solve_igm', SolveIGM.Request(x=-0.6, y=0.5)).q)
    response = ros.call(SolveDGM, PREFIX + 'solve_dgm', SolveDGM.Request(q=q))
    assert response.code == ResultCode.SUCCESS, response.message
    assert [response.x, response.y] == pytest.approx([-0.6, 0.5], abs=1e-10)
    configuration = FIVE_BAR.solve_passive(NOMINAL[None], np.array(q)[:, None])
    np.testing.assert_allclose(response.jacobian, configuration.jacobian[..., 0].ravel(),
                               rtol=1e-10)
    assert list(response.passive_names) == ['t1', 't2']


def test_idm_against_the_generic_core(ros):
    q = list(ros.call(SolveIGM, PREFIX + 'solve_igm', SolveIGM.Request(x=-0.5, y=0.4)).q)
    qd, qdd, force = [0.4, -0.2], [1.5, 0.5], [40.0, -250.0]
    response = ros.call(SolveIDM, PREFIX + 'solve_idm',
                        SolveIDM.Request(q=q, qd=qd, qdd=qdd, force=force))
    assert response.code == ResultCode.SUCCESS, response.message
    configuration = FIVE_BAR.solve_passive(NOMINAL[None], np.array(q)[:, None])
    tau, terms = idm(FIVE_BAR, FIVE_BAR.values(NOMINAL[None]), configuration.q,
                     configuration.H, configuration.jacobian, np.array(qd)[:, None],
                     np.array(qdd)[:, None], np.array(force)[:, None])
    np.testing.assert_allclose(response.tau, tau[:, 0], rtol=1e-12)
    np.testing.assert_allclose(response.mass_matrix, terms.B[..., 0].ravel(), rtol=1e-12)
    np.testing.assert_allclose(response.gravity, terms.G[:, 0], rtol=1e-12)
    np.testing.assert_allclose(response.force_torques,
                               configuration.jacobian[..., 0].T @ force, rtol=1e-12)


def test_evaluate_design_on_the_nominal_five_bar(ros):
    response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design', EvaluateDesign.Request())
    assert response.code == ResultCode.SUCCESS, response.message
    expected = generic.evaluate(FIVE_BAR, NOMINAL, generic.MechanismCriterion())
    assert response.min_j == pytest.approx(float(expected.J.min()), rel=1e-12)
    assert response.tau_max == pytest.approx(FIVE_BAR_NOMINAL_TAU_MAX, abs=0.005)
    assert len(response.points) == 45 and response.criterion == 'torque-bound'


def test_evaluate_a_design_override_and_a_static_criterion(ros):
    xi = [0.38, 0.7, 0.38, 0.7, 0.2]
    response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design', EvaluateDesign.Request(
        use_design=True, design=xi_design(xi, names=FIVE_BAR.spec.parameter_names),
        criterion='static', force=[0.0, -100.0]))
    assert response.code == ResultCode.SUCCESS, response.message
    expected = generic.evaluate(FIVE_BAR, xi, generic.MechanismCriterion(
        name='static', force=(0.0, -100.0)))
    assert response.min_j == pytest.approx(float(expected.J.min()), rel=1e-12)


@pytest.mark.parametrize('service_type, name, fields, code, text', [
    (EvaluateDesign, 'evaluate_design',
     {'use_design': True, 'design': DesignMsg(mechanism='pallet-loader')},
     ResultCode.INVALID_DESIGN, 'this node serves five-bar'),
    (SolveDGM, 'solve_dgm', {'q': [2.7, 0.45], 'use_design': True, 'design': DesignMsg()},
     ResultCode.INVALID_DESIGN, 'xi is empty'),
    (SolveIGM, 'solve_igm', {'x': -0.5, 'y': 0.4, 'branch': 'other'},
     ResultCode.INVALID_INPUT, 'declares'),
    (SolveIGM, 'solve_igm', {'x': 3.0, 'y': 0.4}, ResultCode.UNREACHABLE, 'out of reach'),
    (SolveIDM, 'solve_idm', {'q': [2.7, 0.45], 'inertia': 'physical'},
     ResultCode.INVALID_INPUT, 'declares its masses'),
    (EvaluateDesign, 'evaluate_design', {'criterion': 'path-peak'},
     ResultCode.INVALID_INPUT, 'generic path takes'),
    (EvaluateDesign, 'evaluate_design', {'payloads': [10.0]}, ResultCode.INVALID_INPUT,
     'payloads'),
])
def test_requests_the_five_bar_refuses(ros, service_type, name, fields, code, text):
    response = ros.call(service_type, PREFIX + name, service_type.Request(**fields))
    assert response.code == code
    assert text in response.message
    assert ros.call(SolveIGM, PREFIX + 'solve_igm',
                    SolveIGM.Request(x=-0.5, y=0.4)).code == ResultCode.SUCCESS


def test_the_pallet_loader_names_its_passive_joints():
    harness = RosHarness([ModelNode])
    try:
        response = harness.call(SolveIGM, PREFIX + 'solve_igm', SolveIGM.Request(x=-0.5, y=0.4))
        assert list(response.passive_names) == ['q3', 'q1b', 'q2b', 'q3b', 'q4b']
        assert len(response.q_passive) == 5
    finally:
        harness.close()


def test_a_node_given_design_xi_serves_it():
    xi = [0.38, 0.7, 0.38, 0.7, 0.2]
    harness = RosHarness([five_bar_node(Parameter('design.xi', value=xi))])
    try:
        response = harness.call(EvaluateDesign, PREFIX + 'evaluate_design',
                                EvaluateDesign.Request())
        expected = generic.evaluate(FIVE_BAR, xi, generic.MechanismCriterion())
        assert response.min_j == pytest.approx(float(expected.J.min()), rel=1e-12)
    finally:
        harness.close()


def test_a_bad_mechanism_fails_configure_in_one_line(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('name: broken\nparameters: []\n')
    context = rclpy.Context()
    rclpy.init(context=context, args=['test'])
    try:
        with pytest.raises(ManipDesignError) as caught:
            ModelNode(context=context,
                      parameter_overrides=[Parameter('mechanism', value=str(path))])
    finally:
        context.try_shutdown()
    assert '\n' not in str(caught.value) and 'broken.yaml' in str(caught.value)
    manual = RosHarness([lambda **kwargs: ModelNode(parameter_overrides=[
        Parameter('mechanism', value=str(path)), Parameter('autostart', value=False)],
        **kwargs)])
    try:
        node = manual.nodes[0]
        node.trigger_configure()
        assert node.lifecycle_state == 'unconfigured'
        assert 'broken.yaml' in str(node.configure_error)
    finally:
        manual.close()


def test_the_pallet_loader_by_the_generic_solver_equals_its_closed_forms():
    generic_node = RosHarness([lambda **kwargs: ModelNode(
        parameter_overrides=[Parameter('solver', value='generic')], **kwargs)])
    closed = RosHarness([ModelNode], namespace='/closed_form')
    try:
        by_generic = generic_node.call(EvaluateDesign, PREFIX + 'evaluate_design',
                                       EvaluateDesign.Request())
        by_closed = closed.call(EvaluateDesign, '/closed_form/evaluate_design',
                                EvaluateDesign.Request())
        assert by_generic.code == by_closed.code == ResultCode.SUCCESS
        assert by_generic.tau_max == pytest.approx(by_closed.tau_max, rel=1e-10)
        assert round(by_generic.tau_max, 2) == 749.05
        request = SolveIGM.Request(x=-0.5, y=0.4)
        generic_igm = generic_node.call(SolveIGM, PREFIX + 'solve_igm', request)
        closed_igm = closed.call(SolveIGM, '/closed_form/solve_igm', request)
        np.testing.assert_allclose(generic_igm.q, closed_igm.q, rtol=1e-10)
        assert list(generic_igm.passive_names) == list(closed_igm.passive_names)
        np.testing.assert_allclose(generic_igm.q_passive, closed_igm.q_passive, atol=1e-10)
    finally:
        generic_node.close()
        closed.close()
