"""The optimiser node's actions for a declared mechanism (the five-bar), in-process.

OptimiseDesign's brute force and culling and OptimisePareto's grid front on small grids,
against the core's generic path; feedback and cancel; the goals it refuses.
"""

from dataclasses import replace
import functools

from action_msgs.msg import GoalStatus
import numpy as np
import pytest
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from ros_helpers import RosHarness

from manip_design.action import OptimiseDesign, OptimisePareto
from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.registry import load_mechanism
from manip_design.msg import Design as DesignMsg, OptimisationResult
from manip_design.optimise.mechanism_front import (
    mechanism_grid_front, mechanism_measured_beside_grid, mechanism_nsga2_front)
from manip_design.optimise.nsga2 import Nsga2Settings
from manip_design.ros.conversions import ResultCode
from manip_design.ros.names import RESULT_QOS
from manip_design.ros.optimiser_node import OptimiserNode

OPTIMISE = '/manip_design/optimise_design'
PARETO = '/manip_design/optimise_pareto'
RESULT_TOPIC = '/manip_design/optimised_design'
FIVE_BAR = load_mechanism('five-bar')
NAMES = ['a1', 'b1', 'a2', 'b2']
# 3^4 designs of the file's grid (a few milliseconds of the generic path).
SMALL_GOAL = {'n_min': [1], 'n_max': [1]}
# 31^4 designs at 0.001 m: half a minute of brute force on a quiet machine, ended by a cancel.
LONG_GOAL = {'method': 'brute', 'n_min': [15], 'n_max': [15], 'step': [0.001]}
CANCEL_WAIT_S = 60.0


@pytest.fixture(scope='module')
def ros():
    optimiser = functools.partial(OptimiserNode, parameter_overrides=[
        Parameter('mechanism', value='five-bar'), Parameter('feedback_rate_hz', value=50.0)])
    harness = RosHarness([optimiser])
    harness.optimise = ActionClient(harness.client_node, OptimiseDesign, OPTIMISE)
    harness.pareto = ActionClient(harness.client_node, OptimisePareto, PARETO)
    harness.spin_until(lambda: harness.optimise.server_is_ready()
                       and harness.pareto.server_is_ready())
    yield harness
    harness.context.try_shutdown()
    harness.close()


def run(ros, client, goal, feedback=None, cancel_when=None):
    """Send a goal; cancel it once cancel_when(feedback) holds; return (status, result)."""
    callback = None if feedback is None else (lambda message: feedback.append(message.feedback))
    future = client.send_goal_async(goal, feedback_callback=callback)
    ros.spin_until(future.done)
    handle = future.result()
    assert handle.accepted
    if cancel_when is not None:
        try:
            # The generic path holds the interpreter's lock for long stretches: on a loaded
            # machine the first feedback can take seconds.
            ros.spin_until(lambda: cancel_when(feedback), CANCEL_WAIT_S)
        finally:
            # Cancelled even if the wait failed: a goal left running refuses the next ones.
            cancelled = handle.cancel_goal_async()
            ros.spin_until(cancelled.done)
    result = handle.get_result_async()
    ros.spin_until(result.done, 60.0)
    return result.result().status, result.result().result


def small_grid(**changes):
    return replace(generic.default_grid(FIVE_BAR), count=(3, 3, 3, 3), **changes)


@pytest.mark.parametrize('method', ['brute', 'culling'])
def test_grid_searches_equal_the_core(ros, method):
    expected = generic.grid_search(FIVE_BAR, small_grid(), generic.MechanismCriterion(),
                                   method)
    status, result = run(ros, ros.optimise, OptimiseDesign.Goal(method=method, **SMALL_GOAL))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    outcome = result.outcome
    assert outcome.design.mechanism == 'five-bar'
    assert list(outcome.design.names) == list(FIVE_BAR.spec.parameter_names)
    np.testing.assert_allclose(outcome.design.xi, expected.xi_full, rtol=0.0, atol=1e-12)
    assert outcome.tau_max == pytest.approx(expected.summary.tau_max, rel=1e-12)
    assert (outcome.method, list(outcome.optimised)) == (method, NAMES)
    assert outcome.evaluations == expected.evaluations and outcome.complete
    assert result.criterion == 'torque-bound' and list(result.designs) == []


def test_the_shortlist_of_culling_is_the_core_brute_forces(ros):
    expected = generic.grid_search(FIVE_BAR, small_grid(), generic.MechanismCriterion(),
                                   'brute', top=4)
    status, result = run(ros, ros.optimise, OptimiseDesign.Goal(method='culling', top=4,
                                                                **SMALL_GOAL))
    assert result.code == ResultCode.SUCCESS, result.message
    assert [entry.rank for entry in result.designs] == [1, 2, 3, 4]
    for entry, core in zip(result.designs, expected.designs, strict=True):
        assert entry.grid_index == core.index and entry.design.mechanism == 'five-bar'
        np.testing.assert_allclose(entry.design.xi, core.xi_full, rtol=0.0, atol=1e-12)
        assert entry.tau_max == pytest.approx(core.tau_max, rel=1e-12)
        assert entry.feasible == core.feasible
    assert result.designs[0].tau_max == pytest.approx(result.outcome.tau_max, rel=1e-12)
    # Ranked: each no better than the one before.
    assert all(a.min_j >= b.min_j for a, b in zip(result.designs, result.designs[1:]))


def test_the_pipeline_equals_the_core_culling_then_nelder_mead(ros):
    grid = replace(generic.default_grid(FIVE_BAR, None, ['a1', 'a2']), count=(3, 3))
    expected = generic.optimise_mechanism(FIVE_BAR, grid, generic.MechanismCriterion(),
                                          'pipeline')
    status, result = run(ros, ros.optimise, OptimiseDesign.Goal(
        method='pipeline', optimise=['a1', 'a2'], **SMALL_GOAL))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    outcome = result.outcome
    np.testing.assert_allclose(outcome.design.xi, expected.xi_full, rtol=0.0, atol=1e-12)
    assert outcome.tau_max == pytest.approx(expected.summary.tau_max, rel=1e-12)
    assert outcome.evaluations == expected.evaluations
    # Nelder-Mead improved on the grid optimum it started from.
    assert outcome.tau_max < expected.stages[0].summary.tau_max


def test_a_centre_and_fewer_parameters(ros):
    centre = [0.42, 0.7, 0.46, 0.74, 0.2]
    grid = replace(generic.default_grid(FIVE_BAR, centre, ['a1', 'b2'], [0.02]),
                   count=(5, 5))
    expected = generic.grid_search(FIVE_BAR, grid, generic.MechanismCriterion(), 'culling')
    status, result = run(ros, ros.optimise, OptimiseDesign.Goal(
        method='culling', optimise=['b2', 'a1'], step=[0.02], n_min=[2], n_max=[2],
        use_centre=True, centre=DesignMsg(xi=centre)))
    assert result.code == ResultCode.SUCCESS, result.message
    np.testing.assert_allclose(result.outcome.design.xi, expected.xi_full, atol=1e-12)
    assert list(result.outcome.optimised) == ['a1', 'b2']
    received = []
    subscription = ros.client_node.create_subscription(
        OptimisationResult, RESULT_TOPIC, received.append, RESULT_QOS)
    ros.spin_until(lambda: received)
    ros.client_node.destroy_subscription(subscription)
    assert received[0].design.mechanism == 'five-bar'


def test_cancel_ends_with_the_best_five_bar_design_so_far(ros):
    feedback = []
    status, result = run(ros, ros.optimise, OptimiseDesign.Goal(**LONG_GOAL), feedback,
                         cancel_when=lambda seen: len(seen) >= 2 and seen[-1].evaluations > 0
                         and len(seen[-1].best_design.xi) == 5)
    assert (status, result.code) == (GoalStatus.STATUS_CANCELED, ResultCode.CANCELED)
    assert feedback[-1].best_design.mechanism == 'five-bar'
    assert not result.outcome.complete and result.outcome.design.mechanism == 'five-bar'
    assert 0 < result.outcome.evaluations < 31 ** 4 * 45
    value = generic.min_criterion(FIVE_BAR, np.array(result.outcome.design.xi)[None],
                                  generic.MechanismCriterion())[0]
    assert result.outcome.min_j == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize('fields, code, text', [
    ({'method': 'epigraph'}, ResultCode.INVALID_INPUT, 'generic path takes'),
    ({'use_centre': True, 'centre': DesignMsg(mechanism='pallet-loader')},
     ResultCode.INVALID_DESIGN, 'this node serves five-bar'),
    ({'use_centre': True, 'centre': DesignMsg()}, ResultCode.INVALID_DESIGN, 'xi is empty'),
    ({'n_min': [1], 'n_max': [2]}, ResultCode.INVALID_GRID, 'centred'),
    ({'optimise': ['l1']}, ResultCode.INVALID_INPUT, 'unknown parameter'),
    ({'payloads': [10.0]}, ResultCode.INVALID_INPUT, 'payloads'),
    ({'top': 0}, ResultCode.INVALID_INPUT, 'top must be at least 1'),
    ({'optimise': ['d']}, ResultCode.INVALID_GRID, 'no grid step'),
    ({'step': [1.0]}, ResultCode.INVALID_GRID, 'beyond its interval'),
])
def test_goals_the_five_bar_refuses(ros, fields, code, text):
    status, result = run(ros, ros.optimise, OptimiseDesign.Goal(**fields))
    assert (status, result.code) == (GoalStatus.STATUS_ABORTED, code)
    assert text in result.message


def test_the_trade_off_front_equals_the_core(ros):
    expected = mechanism_grid_front(FIVE_BAR, small_grid(), generic.MechanismCriterion())
    status, result = run(ros, ros.pareto, OptimisePareto.Goal(**SMALL_GOAL))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    front = result.front
    assert list(front.optimised) == NAMES and len(front.members) == len(expected.members)
    for member, core in zip(front.members, expected.members):
        assert member.design.mechanism == 'five-bar' and member.grid_index == core.index
        np.testing.assert_allclose(member.design.xi, core.xi_full, atol=1e-12)
        assert (member.tau_max, member.moving_mass) == pytest.approx(
            (core.tau_max, core.moving_mass), rel=1e-12)
    assert front.hypervolume == pytest.approx(expected.hypervolume, rel=1e-12)


def test_the_nsga2_front_equals_the_cores_with_its_seed(ros):
    settings = Nsga2Settings(population=8, generations=3, seed=4)
    runs = (FIVE_BAR, small_grid(), generic.MechanismCriterion())
    expected = mechanism_measured_beside_grid(
        mechanism_nsga2_front(*runs, settings=settings), *runs)
    status, result = run(ros, ros.pareto, OptimisePareto.Goal(
        method='nsga2', population=8, generations=3, seed=4, **SMALL_GOAL))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    front = result.front
    assert len(front.members) == len(expected.members) > 0
    for member, core in zip(front.members, expected.members):
        assert member.design.mechanism == 'five-bar' and member.grid_index == -1
        np.testing.assert_allclose(member.design.xi, core.xi_full, atol=1e-12)
    assert front.grid_hypervolume == pytest.approx(expected.extra['grid_hypervolume'],
                                                   rel=1e-12)
