"""The criterion family through the ROS layer: conversions, EvaluateDesign and the action."""

from dataclasses import replace
import functools
import math

from action_msgs.msg import GoalStatus
import numpy as np
import pytest
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from ros_helpers import RosHarness

from manip_design.action import OptimiseDesign
from manip_design.criteria.criterion import evaluate_design
from manip_design.model.criterion_settings import CriterionName
from manip_design.optimise import load_optimise_config, optimise
from manip_design.ros import conversions
from manip_design.ros.conversions import RequestError, ResultCode
from manip_design.ros.model_node import ModelNode
from manip_design.ros.optimiser_node import OptimiserNode
from manip_design.srv import EvaluateDesign

PREFIX = '/manip_design/'
FORCE = [0.0, -200.0]
# 3^4 designs around the report's grid centre.
SMALL_GOAL = {'n_min': [1], 'n_max': [1]}
BAD_FIELDS = [
    ({'criterion': 'bogus'}, 'bogus'),
    ({'aggregate': 'median'}, 'median'),
    ({'criterion': 'path-rms', 'aggregate': 'mean'}, 'path-rms'),
    ({'force': [math.nan, 0.0]}, 'finite'),
    ({'force': [math.inf, 0.0]}, 'finite'),
    ({'force': [0.0, 1e13]}, 'force must lie in'),
    ({'force': [1.0]}, 'force must hold 2 values'),
    ({'payloads': [50.0, -5.0]}, 'M[1]'),
    ({'payloads': [math.nan]}, 'finite'),
    ({'criterion': 'path-peak', 'path': [-0.85, 0.25, -1.3, 0.25]}, 'leaves the workspace'),
    ({'path': [-0.85, 0.25, -0.5]}, 'pairs'),
    ({'path': [-0.5, 0.3, -0.5, 0.3]}, 'same point'),
]


def test_requests_select_the_criterion(params):
    request = EvaluateDesign.Request(criterion='worst-case', aggregate='mean', force=FORCE,
                                     payloads=[0.0, 80.0],
                                     path=[-0.8, 0.3, -0.3, 0.3])
    settings = conversions.requested_criterion(request, params.criterion)
    assert settings == replace(
        params.criterion, name=CriterionName.WORST_CASE, aggregate='mean',
        force=tuple(FORCE), payloads=(0.0, 80.0),
        path=replace(params.criterion.path, points=((-0.8, 0.3), (-0.3, 0.3))))
    # Empty fields keep the node's criterion.
    assert conversions.requested_criterion(EvaluateDesign.Request(),
                                           params.criterion) is params.criterion


@pytest.mark.parametrize('fields, named', BAD_FIELDS)
def test_bad_criterion_fields_are_invalid_input(params, fields, named):
    with pytest.raises(RequestError, match=named.replace('[', r'\[')) as caught:
        conversions.requested_criterion(EvaluateDesign.Request(**fields), params.criterion)
    assert caught.value.code is ResultCode.INVALID_INPUT


@pytest.mark.parametrize('top', [0, -3])
def test_a_shortlist_of_no_designs_is_invalid_input(params, top):
    defaults = conversions.OptimiserDefaults(design=params.design, mass=params.mass,
                                             grid=load_optimise_config().grid)
    with pytest.raises(RequestError, match='top') as caught:
        conversions.optimise_request(OptimiseDesign.Goal(top=top), defaults)
    assert caught.value.code is ResultCode.INVALID_INPUT
    assert conversions.optimise_request(OptimiseDesign.Goal(), defaults).top == 1


def test_the_result_carries_the_shortlist(params):
    config = load_optimise_config()
    grid = config.grid.grid(params.design.xi, count=3)
    result = optimise('culling', grid, params, replace(
        config, search=replace(config.search, top=3)))
    message = conversions.fill_optimise_result(OptimiseDesign.Result(), result)
    assert [entry.rank for entry in message.designs] == [1, 2, 3]
    assert [entry.grid_index for entry in message.designs] == [
        entry.index for entry in result.designs]
    assert message.designs[0].tau_max == message.outcome.tau_max == result.tau_max
    assert message.designs[0].design == message.outcome.design
    assert message.criterion == 'torque-bound'


@pytest.fixture(scope='module')
def ros():
    optimiser = functools.partial(OptimiserNode, parameter_overrides=[
        Parameter('feedback_rate_hz', value=50.0)])
    harness = RosHarness([ModelNode, optimiser])
    harness.action = ActionClient(harness.client_node, OptimiseDesign,
                                  PREFIX + 'optimise_design')
    harness.spin_until(harness.action.server_is_ready)
    yield harness
    harness.context.try_shutdown()
    harness.close()


def evaluate(ros, **fields):
    return ros.call(EvaluateDesign, PREFIX + 'evaluate_design', EvaluateDesign.Request(**fields))


def run_goal(ros, **fields):
    future = ros.action.send_goal_async(OptimiseDesign.Goal(**fields))
    ros.spin_until(future.done)
    handle = future.result()
    assert handle.accepted
    result = handle.get_result_async()
    ros.spin_until(result.done)
    return result.result().status, result.result().result


@pytest.mark.parametrize('name', [name.value for name in CriterionName])
def test_evaluate_design_with_every_criterion(ros, params, name):
    response = evaluate(ros, criterion=name, force=FORCE, payloads=[0.0, 80.0])
    settings = replace(params.criterion, name=name, force=tuple(FORCE), payloads=(0.0, 80.0))
    expected = evaluate_design(params.design, params.mass, settings)
    assert response.code == ResultCode.SUCCESS
    assert (response.criterion, response.unit) == (name, CriterionName(name).unit)
    assert response.tau_max == pytest.approx(expected.tau_max, rel=1e-12)
    assert len(response.points) == len(expected.points)
    np.testing.assert_allclose([point.torque for point in response.points],
                               expected.values.J_obj, rtol=1e-12)


@pytest.mark.parametrize('fields, named', BAD_FIELDS)
def test_bad_criterion_requests_get_invalid_input_and_keep_the_node_serving(
        ros, fields, named):
    response = evaluate(ros, **fields)
    assert response.code == ResultCode.INVALID_INPUT
    assert named in response.message
    assert evaluate(ros).code == ResultCode.SUCCESS


def test_the_action_returns_the_shortlist_of_the_criterion(ros, params):
    status, result = run_goal(ros, method='culling', criterion='worst-case', force=FORCE,
                              payloads=[0.0, 50.0, 80.0], top=4, **SMALL_GOAL)
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    config = load_optimise_config()
    run_params = replace(params, criterion=replace(
        params.criterion, name=CriterionName.WORST_CASE, force=tuple(FORCE),
        payloads=(0.0, 50.0, 80.0)))
    expected = optimise('brute', config.grid.grid(params.design.xi, n_min=1, n_max=1),
                        run_params, replace(config, search=replace(config.search, top=4)))
    assert [entry.grid_index for entry in result.designs] == [
        entry.index for entry in expected.designs]
    assert [entry.tau_max for entry in result.designs] == pytest.approx(
        [entry.tau_max for entry in expected.designs], rel=1e-12)
    assert result.criterion == 'worst-case'


@pytest.mark.parametrize('fields, named', BAD_FIELDS[:5] + BAD_FIELDS[7:10] + [
    ({'top': 0}, 'top'), ({'top': -2}, 'top')])
def test_bad_criterion_goals_are_aborted_with_invalid_input(ros, fields, named):
    status, result = run_goal(ros, **fields, **SMALL_GOAL)
    assert (status, result.code) == (GoalStatus.STATUS_ABORTED, ResultCode.INVALID_INPUT)
    assert named in result.message
    status, result = run_goal(ros, method='culling', **SMALL_GOAL)
    assert result.code == ResultCode.SUCCESS
