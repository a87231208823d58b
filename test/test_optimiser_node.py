"""The optimiser node in-process: the action against the core, feedback, cancel, BUSY, errors."""

from dataclasses import replace
import functools
import math

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from ros_helpers import RosHarness

from manip_design.action import OptimiseDesign
from manip_design.errors import ParameterError
from manip_design.model.params import Design, load_params
from manip_design.msg import Design as DesignMsg, OptimisationResult
from manip_design.optimise import Bounds, load_optimise_config, Method, optimise
from manip_design.optimise.results import summarise_design
from manip_design.ros import optimiser_node
from manip_design.ros.conversions import goal_name, ResultCode
from manip_design.ros.model_node import ModelNode
from manip_design.ros.optimiser_node import OptimiserNode, RESULT_QOS
from manip_design.srv import SolveIGM

ACTION = '/manip_design/optimise_design'
RESULT_TOPIC = '/manip_design/optimised_design'
FEEDBACK_RATE_HZ = 50.0
# A brute-force grid of 41^4 designs close to the nominal one: every design is valid and the
# full search would take far longer than the test, so it ends only by a cancel.
LONG_GOAL = {'method': 'brute', 'n_min': [20], 'n_max': [20], 'step': [0.001]}
LONG_GOAL_EVALUATIONS = 41 ** 4 * 45
# A pipeline on 3^4 designs around the report's grid centre.
SMALL_GOAL = {'n_min': [1], 'n_max': [1]}
GRID_OPTIMUM = DesignMsg(l1=0.62, l2=0.46, l3=0.28, l=0.15, alpha=-0.1)
OPTIMISER_STATUS = 'manip_design/optimiser: optimiser'


@pytest.fixture(scope='module')
def ros():
    optimiser = functools.partial(OptimiserNode, parameter_overrides=[
        Parameter('feedback_rate_hz', value=FEEDBACK_RATE_HZ)])
    harness = RosHarness([ModelNode, optimiser])
    harness.action = ActionClient(harness.client_node, OptimiseDesign, ACTION)
    harness.spin_until(harness.action.server_is_ready)
    yield harness
    # A goal left running by a failed test stops with the context, so the executor can end.
    harness.context.try_shutdown()
    harness.close()


@pytest.fixture(scope='module')
def core():
    """The packaged model and optimiser settings: the node's defaults."""
    return load_params(), load_optimise_config()


def optimiser(ros):
    return ros.nodes[1]


def send(ros, feedback=None, **fields):
    """Send a goal; return its client goal handle, accepted."""
    callback = None if feedback is None else (lambda message: feedback.append(message.feedback))
    future = ros.action.send_goal_async(OptimiseDesign.Goal(**fields), feedback_callback=callback)
    ros.spin_until(future.done)
    handle = future.result()
    assert handle.accepted
    return handle


def result_of(ros, handle):
    """Wait for a goal's result; return (status, result message)."""
    future = handle.get_result_async()
    ros.spin_until(future.done)
    return future.result().status, future.result().result


def run_goal(ros, feedback=None, **fields):
    return result_of(ros, send(ros, feedback, **fields))


def latched_result(ros):
    """Return the result a subscriber that comes now receives on the result topic."""
    received = []
    subscription = ros.client_node.create_subscription(
        OptimisationResult, RESULT_TOPIC, received.append, RESULT_QOS)
    try:
        ros.spin_until(lambda: received)
    finally:
        ros.client_node.destroy_subscription(subscription)
    return received[0]


def assert_serves(ros):
    status, result = run_goal(ros, **SMALL_GOAL)
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    return result


def xi_of(design_msg):
    return np.array([design_msg.l1, design_msg.l2, design_msg.l3, design_msg.l,
                     design_msg.alpha])


def test_default_goal_is_the_reports_problem(ros, core):
    params, config = core
    expected = optimise(Method.PIPELINE, config.grid.grid(params.design.xi), params, config)
    feedback = []
    status, result = run_goal(ros, feedback)

    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    outcome = result.outcome
    assert round(outcome.tau_max, 1) == round(expected.tau_max, 1)
    np.testing.assert_allclose(xi_of(outcome.design), expected.xi_full, rtol=0.0, atol=1e-9)
    assert outcome.min_j == pytest.approx(1.0 / outcome.tau_max, rel=1e-12)
    assert (outcome.method, list(outcome.optimised)) == ('pipeline', ['l1', 'l2', 'l3', 'alpha'])
    assert outcome.evaluations == expected.evaluations
    assert outcome.complete and outcome.feasible and outcome.min_margin >= 0.0
    # The run may end within one feedback period; the long goal of the cancel test is the
    # one that must get feedback.
    evaluations = [message.evaluations for message in feedback]
    assert evaluations == sorted(evaluations)
    assert all(0 < count <= outcome.evaluations for count in evaluations)

    assert latched_result(ros) == outcome


def test_local_method_starts_from_the_goals_centre(ros, core):
    params, config = core
    start = Design(L1=0.62, L2=0.46, L3=0.28, l=0.15, alpha=-0.1)
    config = replace(config, epigraph=replace(config.epigraph, bounds=Bounds.GRID))
    grid = config.grid.grid(start.xi, center=start.xi[[0, 1, 2, 4]])
    expected = optimise(Method.EPIGRAPH, grid, replace(params, design=start), config)
    status, result = run_goal(ros, method='epigraph', use_centre=True, centre=GRID_OPTIMUM,
                              bounds='grid')

    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    outcome = result.outcome
    assert round(outcome.tau_max, 1) == round(expected.tau_max, 1)
    np.testing.assert_allclose(xi_of(outcome.design), expected.xi_full, rtol=0.0, atol=1e-9)
    assert np.all(grid.lower - 1e-12 <= grid.optimised_part(xi_of(outcome.design)))
    assert np.all(grid.optimised_part(xi_of(outcome.design)) <= grid.upper + 1e-12)


def test_cancel_ends_with_the_best_design_so_far(ros, core):
    params, _ = core
    latched = latched_result(ros)
    feedback = []
    handle = send(ros, feedback, **LONG_GOAL)
    # Feedback arrives at a steady rate while the search runs; wait until it shows progress.
    ros.spin_until(lambda: len(feedback) >= 2
                   and feedback[-1].evaluations > feedback[0].evaluations)
    # The executor is free meanwhile: another node of the process answers at once.
    igm = ros.call(SolveIGM, '/manip_design/solve_igm', SolveIGM.Request(x=-0.5, y=0.4))
    assert igm.code == ResultCode.SUCCESS
    cancel = handle.cancel_goal_async()
    ros.spin_until(cancel.done)
    assert len(cancel.result().goals_canceling) == 1
    status, result = result_of(ros, handle)

    assert (status, result.code) == (GoalStatus.STATUS_CANCELED, ResultCode.CANCELED)
    assert result.message.startswith('stopped')
    outcome = result.outcome
    assert not outcome.complete
    assert feedback[-1].evaluations <= outcome.evaluations < LONG_GOAL_EVALUATIONS // 10
    evaluations = [message.evaluations for message in feedback]
    assert evaluations == sorted(evaluations)
    xi = xi_of(outcome.design)
    nominal = Design().xi
    assert np.all(np.abs(xi - nominal) <= 20 * 0.001 + 1e-12)
    assert xi[3] == nominal[3]
    summary = summarise_design(xi, params)
    assert outcome.feasible and summary.feasible
    assert outcome.tau_max == pytest.approx(summary.tau_max, rel=1e-12)
    # The best so far only improves: the result is at least as good as the last feedback.
    assert outcome.tau_max <= feedback[-1].best_tau_max
    # A cancelled run's best is less than a complete run's answer: the latch keeps that.
    assert latched.complete and latched_result(ros) == latched
    assert_serves(ros)


def test_a_goal_sent_while_one_runs_is_rejected_at_goal_time(ros):
    # It was accepted, then aborted BUSY: a client could not tell it from a failed run.
    feedback = []
    running = send(ros, feedback, **LONG_GOAL)
    try:
        ros.spin_until(lambda: feedback)
        future = ros.action.send_goal_async(OptimiseDesign.Goal(**SMALL_GOAL))
        ros.spin_until(future.done)
        assert not future.result().accepted
        assert not running.get_result_async().done()
        status = ros.diagnostics(OPTIMISER_STATUS, lambda status: 'rejected a goal' in
                                 dict((v.key, v.value) for v in status.values)['last error'])
        assert goal_name(running.goal_id) in status.values[-1].value
    finally:
        cancel = running.cancel_goal_async()
        ros.spin_until(cancel.done)
    status, result = result_of(ros, running)
    assert (status, result.code) == (GoalStatus.STATUS_CANCELED, ResultCode.CANCELED)
    assert_serves(ros)


def set_optimiser(ros, **values):
    results = optimiser(ros).set_parameters(
        [Parameter(name, value=value) for name, value in values.items()])
    assert all(result.successful for result in results), results


def test_a_goal_past_its_deadline_ends_with_the_best_design_so_far(ros):
    set_optimiser(ros, goal_deadline_s=1.0)
    try:
        status, result = run_goal(ros, **LONG_GOAL)
    finally:
        set_optimiser(ros, goal_deadline_s=optimiser_node.DEFAULT_GOAL_DEADLINE_S)
    assert (status, result.code) == (GoalStatus.STATUS_ABORTED, ResultCode.LIMIT_REACHED)
    assert 'deadline of 1 s (goal_deadline_s)' in result.message
    assert 0 < result.outcome.evaluations < LONG_GOAL_EVALUATIONS
    assert not result.outcome.complete and result.outcome.feasible
    assert_serves(ros)


def test_a_goals_evaluations_are_bounded(ros):
    # A path-peak brute force on a 258-point path (1.4e9 evaluations, 24 minutes) was accepted.
    set_optimiser(ros, max_goal_evaluations=3000)
    try:
        # 3^4 designs x 45 points = 3645 evaluations: refused before any.
        status, result = run_goal(ros, method='brute', **SMALL_GOAL)
        assert (status, result.code) == (GoalStatus.STATUS_ABORTED, ResultCode.INVALID_GRID)
        assert '3645 criterion evaluations' in result.message
        assert 'max_goal_evaluations' in result.message
        # Culling's count is not known before: it ends on reaching the budget.
        status, culled = run_goal(ros, method='culling', n_min=[3], n_max=[3])
    finally:
        set_optimiser(ros, max_goal_evaluations=optimiser_node.DEFAULT_MAX_GOAL_EVALUATIONS)
    assert (status, culled.code) == (GoalStatus.STATUS_ABORTED, ResultCode.LIMIT_REACHED)
    assert '3000 criterion evaluations' in culled.message
    assert 3000 <= culled.outcome.evaluations
    assert_serves(ros)


@pytest.mark.parametrize('fields, code, named', [
    ({'method': 'bogus'}, ResultCode.INVALID_INPUT, 'bogus'),
    ({'optimise': ['L9']}, ResultCode.INVALID_INPUT, 'L9'),
    ({'optimise': ['l1'], 'step': [300.0], 'n_min': [0]}, ResultCode.INVALID_GRID, 'domain'),
    ({'n_min': [1000], 'n_max': [1000]}, ResultCode.INVALID_GRID, '1.603e+13 designs'),
    ({'method': 'x' * 200}, ResultCode.INVALID_INPUT, '200 characters'),
    ({'bounds': 'box'}, ResultCode.INVALID_INPUT, 'box'),
    ({'inertia': 'bogus'}, ResultCode.INVALID_INPUT, 'bogus'),
    ({'step': [-0.02]}, ResultCode.INVALID_GRID, '-0.02'),
    ({'step': [math.nan]}, ResultCode.INVALID_GRID, 'finite'),
    ({'n_min': [1, 2]}, ResultCode.INVALID_GRID, '4'),
    ({'use_centre': True, 'centre': DesignMsg(l3=-1.0)}, ResultCode.INVALID_DESIGN,
     'centre.l3'),
])
def test_bad_goal_is_aborted_with_its_code(ros, fields, code, named):
    served = assert_serves(ros)
    status, result = run_goal(ros, **fields)
    assert (status, result.code) == (GoalStatus.STATUS_ABORTED, code)
    assert named in result.message
    assert len(result.message) <= 300
    # A failed goal is not published: the topic keeps the last good result.
    assert latched_result(ros) == served.outcome
    assert_serves(ros)


def test_fault_is_an_internal_error(ros, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError('a fault')

    monkeypatch.setattr(optimiser_node, 'optimise', broken)
    status, result = run_goal(ros, **SMALL_GOAL)
    assert (status, result.code) == (GoalStatus.STATUS_ABORTED, ResultCode.INTERNAL_ERROR)
    assert 'a fault' in result.message
    monkeypatch.undo()
    assert_serves(ros)


def test_run_stopped_before_any_evaluation_is_not_published(ros, monkeypatch):
    served = assert_serves(ros)

    def stopped_at_once(method, grid, params, config, on_progress, should_stop, cluster=None):
        return optimise(method, grid, params, config, on_progress, lambda: True)

    monkeypatch.setattr(optimiser_node, 'optimise', stopped_at_once)
    status, result = run_goal(ros, **SMALL_GOAL)
    assert (result.code, result.outcome.evaluations) == (ResultCode.CANCELED, 0)
    # Not cancelled by the client: the goal ends aborted, its result says why.
    assert status == GoalStatus.STATUS_ABORTED
    assert latched_result(ros) == served.outcome


def test_local_method_parameter(ros, core):
    params, config = core
    node = optimiser(ros)
    [refused] = node.set_parameters([Parameter('local_method', value='simplex')])
    assert not refused.successful and 'simplex' in refused.reason
    [refused] = node.set_parameters([Parameter('feedback_rate_hz', value=5.0)])
    assert not refused.successful
    [accepted] = node.set_parameters([Parameter('local_method', value='nelder-mead')])
    assert accepted.successful
    try:
        status, result = run_goal(ros, **SMALL_GOAL)
    finally:
        node.set_parameters([Parameter('local_method', value='epigraph')])
    grid = config.grid.grid(params.design.xi, count=3)
    expected = optimise(Method.PIPELINE, grid, params,
                        replace(config, pipeline_local=Method.NELDER_MEAD))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    assert 'nelder-mead' in result.message
    assert round(result.outcome.tau_max, 1) == round(expected.tau_max, 1)
    assert result.outcome.evaluations == expected.evaluations


@pytest.mark.parametrize('name, value', [('feedback_rate_hz', 0.0),
                                         ('local_method', 'simplex')])
def test_invalid_start_parameters_are_refused(monkeypatch, name, value):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(ParameterError, match=name):
            OptimiserNode(context=context, parameter_overrides=[Parameter(name, value=value)])
    finally:
        context.try_shutdown()


def values_of(status):
    return {pair.key: pair.value for pair in status.values}


def test_cancel_at_once_keeps_the_latched_result(ros):
    # Cancelling a brute-force goal at once latched a result with tau_max inf over the
    # previous good one.
    served = assert_serves(ros)
    handle = send(ros, **LONG_GOAL)
    cancel = handle.cancel_goal_async()
    ros.spin_until(cancel.done)
    status, result = result_of(ros, handle)
    assert (status, result.code) == (GoalStatus.STATUS_CANCELED, ResultCode.CANCELED)
    assert latched_result(ros) == served.outcome


def test_diagnostics_show_the_state_and_the_last_result(ros):
    name = 'manip_design/optimiser: optimiser'
    served = assert_serves(ros)
    idle = values_of(ros.diagnostics(name, lambda s: values_of(s)['state'] == 'idle'))
    assert idle['last result code'] == 'SUCCESS (0)'
    assert idle['last result message'] == served.message
    assert idle['latched result'] == 'a complete run'
    feedback = []
    handle = send(ros, feedback, **LONG_GOAL)
    try:
        running = ros.diagnostics(name, lambda s: values_of(s)['state'] == 'running')
        assert values_of(running)['goal'] == goal_name(handle.goal_id)
        assert running.message.startswith('running goal')
    finally:
        cancel = handle.cancel_goal_async()
        ros.spin_until(cancel.done)
        result_of(ros, handle)
    _, bad = run_goal(ros, method='bogus')
    after = ros.diagnostics(name, lambda s: 'INVALID_INPUT' in values_of(s)['last result code'])
    assert 'bogus' in values_of(after)['last error']
    assert after.level == DiagnosticStatus.OK
