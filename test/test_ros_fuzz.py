"""Fuzz: random and adversarial requests, goals, parameter sets and results, in-process.

Every service, the action, the parameter services and the trajectory node's subscription
get property-based inputs (hypothesis): NaN, inf, 1e308, denormals, wrong lengths, long
arrays and long strings among sensible values. Each answer must carry a typed code of its
interface (never INTERNAL_ERROR), a short message, and with SUCCESS only finite numbers that
agree with the core; no exception may reach the executor (it would be raised here by
spin_once); and a good request right after is answered correctly. The examples are
derandomized and few, so the file runs in well under a minute.
"""

import functools
import math

from action_msgs.msg import GoalStatus
from conftest import arm
from geometry_msgs.msg import Point
from hypothesis import event, given, HealthCheck, Phase, settings, strategies as st
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from ros_helpers import RosHarness
from std_srvs.srv import Trigger
import yaml

from manip_design.action import OptimiseDesign
from manip_design.model.dynamics import inverse_dynamics
from manip_design.model.kinematics import dgm, igm
from manip_design.model.params import Design, DESIGN_NAMES, load_params, MassModel
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.msg import Design as DesignMsg, OptimisationResult
from manip_design.ros.codes import MAX_MESSAGE_CHARS, non_finite_fields, ResultCode
from manip_design.ros.model_node import ModelNode
from manip_design.ros.names import RESULT_QOS
from manip_design.ros.optimiser_node import OptimiserNode
from manip_design.ros.trajectory_node import TrajectoryNode
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM

PREFIX = '/manip_design/'
# No shrinking: a failure reports the example that failed, in bounded time.
FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                phases=[Phase.explicit, Phase.generate],
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
FEW = settings(FUZZ, max_examples=50)
# A goal still running after this is cancelled: the fuzz tests the answers, not the search.
GOAL_WAIT_S = 2.0
# Agreement with the core for a SUCCESS answer (different summation orders only).
RTOL = 1e-9
# A 0.01 m hop: a short cycle, so that restarts cost little.
SHORT_PATH = {'points': [[-0.85, 0.60], [-0.84, 0.60]], 'rate': 100.0}

ADVERSARIAL = [0.0, -0.0, 1.0, -1.0, 1e-308, 5e-324, 1e308, -1e308, 1e155, 1e-200, 1e9,
               math.pi, 1.57, 1.6, math.nan, math.inf, -math.inf]
JUNK_TEXT = st.one_of(st.text(max_size=20), st.just('x' * 5000))


def mostly(good, bad):
    """Draw from `good` about seven times in ten, else from `bad`."""
    return st.integers(0, 9).flatmap(lambda k: good if k < 7 else bad)


def numbers(low, high):
    """Mostly values in [low, high], else adversarial ones or any float."""
    return mostly(st.floats(low, high), st.one_of(st.sampled_from(ADVERSARIAL), st.floats()))


def choices(*valid):
    """Mostly one of `valid` or '' (the default), else junk: long, unicode, empty."""
    return mostly(st.sampled_from(('',) + valid), JUNK_TEXT)


floats = numbers(-2.0, 2.0)
vectors = mostly(st.lists(floats, min_size=2, max_size=2),
                 st.one_of(st.lists(floats, max_size=4),
                           # Up to the interfaces' bound (float64[<=16]): a longer array
                           # cannot be sent (test_interfaces).
                           st.integers(5, 16).map(lambda n: [0.5] * n)))
inertias = choices('report', 'physical')


@st.composite
def designs(draw):
    """A Design message: the nominal one, a near one, or any five numbers."""
    nominal = Design().xi
    choice = draw(st.integers(0, 2))
    if choice == 0:
        xi = nominal
    elif choice == 1:
        xi = nominal + np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=5, max_size=5)))
    else:
        xi = [draw(floats) for _ in DESIGN_NAMES]
    return DesignMsg(**{name.lower(): float(value) for name, value in zip(DESIGN_NAMES, xi)})


@pytest.fixture(scope='module')
def short_path(tmp_path_factory):
    path = tmp_path_factory.mktemp('fuzz') / 'short.yaml'
    path.write_text(yaml.safe_dump(SHORT_PATH), encoding='utf-8')
    return str(path)


@pytest.fixture(scope='module')
def ros(short_path):
    trajectory = functools.partial(TrajectoryNode, parameter_overrides=[
        Parameter('trajectory_file', value=short_path), Parameter('loop', value=False)])
    harness = RosHarness([ModelNode, OptimiserNode, trajectory])
    harness.action = ActionClient(harness.client_node, OptimiseDesign,
                                  PREFIX + 'optimise_design')
    harness.spin_until(harness.action.server_is_ready)
    harness.results = harness.client_node.create_publisher(
        OptimisationResult, PREFIX + 'optimised_design', RESULT_QOS)
    yield harness
    # A goal left running by a failed test stops with the context.
    harness.context.try_shutdown()
    harness.close()


def interface_codes(message_type):
    names = type(message_type).__prepare__(message_type.__name__, ())
    return {value for name, value in names.items()
            if isinstance(value, int) and name.isupper() and not name.endswith('__DEFAULT')}


def check_answer(response, response_type):
    """Assert the properties every answer has; return whether it is a SUCCESS."""
    assert response.code in interface_codes(response_type)
    # Shown by pytest --hypothesis-show-statistics: what the examples reached.
    event(f'{response_type.__name__}: {ResultCode(response.code).name}')
    assert response.code != ResultCode.INTERNAL_ERROR, response.message
    assert response.message and len(response.message) <= MAX_MESSAGE_CHARS
    if response.code != ResultCode.SUCCESS:
        return False
    assert list(non_finite_fields(response)) == []
    return True


def request_design(request, default):
    if not request.use_design:
        return default
    return Design(**{name: getattr(request.design, name.lower()) for name in DESIGN_NAMES})


def good_igm(ros):
    """A good request right after: answered, and as the core answers it."""
    response = ros.call(SolveIGM, PREFIX + 'solve_igm', SolveIGM.Request(x=-0.5, y=0.4))
    assert response.code == ResultCode.SUCCESS
    np.testing.assert_allclose(response.q, igm([-0.5, 0.4], Design()).q_active, rtol=RTOL)


@FUZZ
@given(x=numbers(-1.2, 0.2), y=numbers(-0.2, 1.2), branch=choices('report', 'other'),
       use_design=st.booleans(), design=designs())
def test_solve_igm(ros, x, y, branch, use_design, design):
    request = SolveIGM.Request(x=x, y=y, branch=branch, use_design=use_design, design=design)
    response = ros.call(SolveIGM, PREFIX + 'solve_igm', request)
    if check_answer(response, SolveIGM.Response):
        # The joints found put X where it was asked (eq. 21 undoes eq. 22).
        np.testing.assert_allclose(dgm(response.q, request_design(request, Design())), [x, y],
                                   rtol=1e-6, atol=1e-9)
        assert branch in ('', 'report', 'other')
    good_igm(ros)


@FUZZ
@given(q=vectors, use_design=st.booleans(), design=designs())
def test_solve_dgm(ros, q, use_design, design):
    request = SolveDGM.Request(q=q, use_design=use_design, design=design)
    response = ros.call(SolveDGM, PREFIX + 'solve_dgm', request)
    if check_answer(response, SolveDGM.Response):
        np.testing.assert_allclose([response.x, response.y],
                                   dgm(q, request_design(request, Design())), rtol=RTOL,
                                   atol=1e-12)
    good_igm(ros)


@FUZZ
@given(q=vectors, qd=vectors, qdd=vectors, inertia=inertias, use_design=st.booleans(),
       design=designs())
def test_solve_idm(ros, q, qd, qdd, inertia, use_design, design):
    request = SolveIDM.Request(q=q, qd=qd, qdd=qdd, inertia=inertia, use_design=use_design,
                               design=design)
    response = ros.call(SolveIDM, PREFIX + 'solve_idm', request)
    if check_answer(response, SolveIDM.Response):
        mass = MassModel(inertia=inertia or 'report')
        expected = inverse_dynamics(*arm(request_design(request, Design()), mass), q,
                                    qd or [0.0, 0.0], qdd or [0.0, 0.0])
        np.testing.assert_allclose(response.tau, expected, rtol=RTOL,
                                   atol=RTOL * np.max(np.abs(expected)))
    good_igm(ros)


@FEW
@given(inertia=inertias, use_design=st.booleans(), design=designs())
def test_evaluate_design(ros, inertia, use_design, design):
    request = EvaluateDesign.Request(inertia=inertia, use_design=use_design, design=design)
    response = ros.call(EvaluateDesign, PREFIX + 'evaluate_design', request)
    if check_answer(response, EvaluateDesign.Response):
        assert len(response.points) == 45
        assert response.tau_max == pytest.approx(1.0 / response.min_j, rel=1e-12)
    good_igm(ros)


points = st.builds(Point, x=numbers(-1.0, -0.1), y=numbers(0.2, 0.7), z=floats)
paths = mostly(st.lists(points, min_size=2, max_size=4),
               st.one_of(st.lists(points, max_size=1), st.just([Point(x=-0.5, y=0.4)] * 1024)))


@FEW
@given(path=paths, v_max=mostly(st.sampled_from([0.0]), numbers(0.05, 1.0)),
       a_max=mostly(st.sampled_from([0.0]), numbers(0.5, 5.0)),
       rate_hz=mostly(st.sampled_from([0.0]), numbers(1.0, 200.0)), inertia=inertias,
       use_design=st.booleans(), design=designs())
def test_plan_trajectory(ros, path, v_max, a_max, rate_hz, inertia, use_design, design):
    request = PlanTrajectory.Request(points=path, v_max=v_max, a_max=a_max, rate_hz=rate_hz,
                                     inertia=inertia, use_design=use_design, design=design)
    response = ros.call(PlanTrajectory, PREFIX + 'plan_trajectory', request)
    if check_answer(response, PlanTrajectory.Response):
        trajectory = response.trajectory
        assert list(trajectory.joint_names) == ['q1', 'q2']
        assert len(trajectory.points) >= 2 and response.segment == 0
        assert response.duration > 0.0
    good = ros.call(PlanTrajectory, PREFIX + 'plan_trajectory', PlanTrajectory.Request())
    assert good.code == ResultCode.SUCCESS


goals = st.builds(
    OptimiseDesign.Goal,
    method=choices('brute', 'culling', 'nelder-mead', 'epigraph', 'pipeline'),
    optimise=mostly(st.lists(st.sampled_from(['l1', 'L2', 'l3', 'l', 'alpha']), max_size=2,
                             unique=True),
                    st.lists(st.sampled_from(['l1', 'L9', '', 'x' * 5000]), max_size=6)),
    use_centre=st.booleans(),
    centre=designs(),
    step=mostly(st.lists(numbers(0.001, 0.05), max_size=1), st.lists(floats, max_size=5)),
    n_min=mostly(st.lists(st.integers(0, 2), min_size=1, max_size=1),
                 st.lists(st.sampled_from([0, 1000, 2 ** 32 - 1]), max_size=5)),
    n_max=mostly(st.lists(st.integers(0, 2), min_size=1, max_size=1),
                 st.lists(st.sampled_from([0, 1000, 2 ** 32 - 1]), max_size=5)),
    bounds=choices('grid', 'none'),
    inertia=inertias)


def result_of(ros, goal):
    """Send a goal; cancel it if it runs past GOAL_WAIT_S; return (status, result)."""
    future = ros.action.send_goal_async(goal)
    ros.spin_until(future.done)
    handle = future.result()
    assert handle.accepted
    result = handle.get_result_async()
    try:
        ros.spin_until(result.done, GOAL_WAIT_S)
    except AssertionError:
        cancel = handle.cancel_goal_async()
        ros.spin_until(cancel.done)
        ros.spin_until(result.done)
    return result.result().status, result.result().result


@FEW
@given(goal=goals)
def test_optimise_design(ros, goal):
    status, result = result_of(ros, goal)
    succeeded = check_answer(result, OptimiseDesign.Result)
    assert succeeded == (status == GoalStatus.STATUS_SUCCEEDED)
    if succeeded:
        outcome = result.outcome
        assert outcome.complete and outcome.evaluations > 0
        assert outcome.tau_max == pytest.approx(1.0 / outcome.min_j, rel=1e-12)
    elif result.code != ResultCode.CANCELED:
        assert status == GoalStatus.STATUS_ABORTED
    # A small good goal right after: the 3^4 grid's optimum, by brute force.
    status, good = result_of(ros, OptimiseDesign.Goal(method='brute', n_min=[1], n_max=[1]))
    assert (status, good.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    assert good.outcome.evaluations == 3 ** 4 * 45


PARAMETER_NAMES = ['design.l1', 'design.alpha', 'mass.m', 'mass.rho', 'workspace.dx',
                   'workspace.x_min', 'inertia', 'local_method', 'max_grid_designs',
                   'feedback_rate_hz', 'rate_hz', 'loop', 'params_file', 'no.such', '']
values = st.one_of(floats.map(lambda v: ParameterValue(
                       type=ParameterType.PARAMETER_DOUBLE, double_value=v)),
                   st.integers(-2 ** 63, 2 ** 63 - 1).map(lambda v: ParameterValue(
                       type=ParameterType.PARAMETER_INTEGER, integer_value=v)),
                   choices('report', 'epigraph', 'nelder-mead').map(lambda v: ParameterValue(
                       type=ParameterType.PARAMETER_STRING, string_value=v)),
                   st.booleans().map(lambda v: ParameterValue(
                       type=ParameterType.PARAMETER_BOOL, bool_value=v)))
NODE_NAMES = ['model', 'optimiser', 'trajectory']


@FUZZ
@given(node=st.sampled_from(NODE_NAMES),
       parameters=st.lists(st.tuples(st.sampled_from(PARAMETER_NAMES), values), max_size=3))
def test_parameter_sets(ros, node, parameters):
    nodes = dict(zip(NODE_NAMES, ros.nodes))
    before = {name: value for name, value in
              ((p, nodes[node].get_parameter(p).value) for p in nodes[node]._parameters)}
    request = SetParameters.Request(parameters=[
        ParameterMsg(name=name, value=value) for name, value in parameters])
    results = ros.call(SetParameters, f'{PREFIX}{node}/set_parameters', request).results
    assert len(results) == len(parameters)
    for result in results:
        assert result.successful or result.reason
        event(f'parameter set {"accepted" if result.successful else "refused"}')
    # Whatever was accepted is a valid model: put the node back, and it serves as before.
    restore = [Parameter(name, value=value) for name, value in before.items()
               if nodes[node].get_parameter(name).value != value]
    assert all(result.successful for result in nodes[node].set_parameters(restore))
    good_igm(ros)


@FEW
@given(complete=st.booleans(), design=designs())
def test_the_stream_only_takes_feasible_designs(ros, short_path, complete, design):
    trajectory = ros.nodes[2]
    ros.spin_until(lambda: ros.results.get_subscription_count() > 0)
    ros.results.publish(OptimisationResult(complete=complete, design=design))
    # The restart runs after the result's callback: the executor takes them in order.
    response = ros.call(Trigger, PREFIX + 'restart_trajectory', Trigger.Request())
    assert response.success
    xi = [trajectory.get_parameter(f'design.{name.lower()}').value for name in DESIGN_NAMES]
    followed = np.allclose(xi, [getattr(design, name.lower()) for name in DESIGN_NAMES])
    event('followed' if followed and xi != list(Design().xi) else 'kept the design')
    samples = sample_trajectory(load_trajectory_config(short_path).plan(),
                                load_params().with_design(Design(*xi)), SHORT_PATH['rate'])
    assert np.all(samples.angle_margin >= 0.0)
    restore = [Parameter(f'design.{name.lower()}', value=float(value))
               for name, value in zip(DESIGN_NAMES, Design().xi)]
    assert trajectory.set_parameters_atomically(restore).successful
