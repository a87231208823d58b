"""The design trade-offs as the optimiser node's action: the core's fronts, feedback, cancel."""

from action_msgs.msg import GoalStatus
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from rclpy.action import ActionClient
from ros_helpers import RosHarness

from manip_design.action import OptimisePareto
from manip_design.msg import ParetoFront
from manip_design.optimise import load_optimise_config
from manip_design.optimise.nsga2 import measured_beside_grid, nsga2_front, Nsga2Settings
from manip_design.optimise.pareto import grid_front
from manip_design.ros.codes import MAX_MESSAGE_CHARS, non_finite_fields
from manip_design.ros.conversions import ResultCode
from manip_design.ros.names import RESULT_QOS
from manip_design.ros.optimiser_node import OptimiserNode

ACTION = '/manip_design/optimise_pareto'
TOPIC = '/manip_design/pareto_front'
# 41^4 designs near the nominal one: a grid front of minutes, ended only by a cancel.
LONG_GOAL = {'n_min': [20], 'n_max': [20], 'step': [0.001]}
LONG_GOAL_DESIGNS = 41 ** 4


@pytest.fixture(scope='module')
def ros():
    harness = RosHarness([OptimiserNode])
    harness.action = ActionClient(harness.client_node, OptimisePareto, ACTION)
    harness.spin_until(harness.action.server_is_ready)
    yield harness
    harness.context.try_shutdown()
    harness.close()


@pytest.fixture(scope='module')
def core(params, config):
    """The node's defaults (conftest's shared model and settings) and their grid."""
    return params, config, config.grid.grid(params.design.xi)


def send(ros, feedback=None, **fields):
    callback = None if feedback is None else (lambda message: feedback.append(message.feedback))
    future = ros.action.send_goal_async(OptimisePareto.Goal(**fields),
                                        feedback_callback=callback)
    ros.spin_until(future.done)
    assert future.result().accepted
    return future.result()


def result_of(ros, handle, deadline_s=60.0):
    future = handle.get_result_async()
    ros.spin_until(future.done, deadline_s)
    return future.result().status, future.result().result


def latched(ros):
    received = []
    subscription = ros.client_node.create_subscription(ParetoFront, TOPIC, received.append,
                                                       RESULT_QOS)
    try:
        ros.spin_until(lambda: received)
    finally:
        ros.client_node.destroy_subscription(subscription)
    return received[0]


def members(front_msg):
    return [(member.grid_index, member.design.l1, member.design.l2, member.design.l3,
             member.design.l, member.design.alpha, member.tau_max, member.moving_mass,
             member.min_margin, member.feasible) for member in front_msg.members]


def core_members(front):
    return [(member.index, *member.xi_full, member.tau_max, member.moving_mass,
             member.min_margin, member.feasible) for member in front.members]


def test_the_default_goal_is_the_exact_front_of_the_reports_grid(ros, core):
    params, config, grid = core
    expected = grid_front(grid, params)
    feedback = []
    status, result = result_of(ros, send(ros, feedback))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    front = result.front
    assert members(front) == core_members(expected)
    assert front.members[0].tau_max == pytest.approx(676.73, abs=0.005)
    assert (front.method, list(front.objectives)) == ('grid', ['tau_max', 'moving_mass'])
    assert list(front.optimised) == ['l1', 'l2', 'l3', 'alpha']
    assert front.hypervolume == expected.hypervolume and front.knee == expected.knee
    assert list(front.reference_point) == list(expected.reference_point)
    assert front.complete and front.evaluations == 45 * grid.size
    assert front.criterion == 'torque-bound' and front.grid_hypervolume == 0.0
    # Feedback as chunks complete: the designs done grow to the whole grid.
    designs = [message.designs for message in feedback]
    assert designs == sorted(designs) and designs[-1] == grid.size
    assert all(message.total_designs == grid.size for message in feedback)
    assert latched(ros) == front


def test_nsga2_is_the_cores_under_its_seed_beside_the_grid_front(ros, core):
    params, config, grid = core
    settings = Nsga2Settings(population=20, generations=6, seed=3)
    expected = measured_beside_grid(nsga2_front(grid, params, THREE, settings), grid, params)
    feedback = []
    status, result = result_of(ros, send(ros, feedback, method='nsga2',
                                         objectives=list(THREE), population=20,
                                         generations=6, seed=3))
    assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    front = result.front
    assert members(front) == core_members(expected)
    assert all(member.grid_index == -1 for member in front.members)
    assert front.hypervolume == expected.hypervolume
    assert front.grid_hypervolume == expected.extra['grid_hypervolume'] > 0.0
    assert [message.generation for message in feedback] == list(range(1, 7))
    assert front.designs == 120


THREE = ('tau_max', 'moving_mass', 'min_margin')


def test_cancel_returns_the_front_so_far_and_a_second_goal_is_rejected(ros, core):
    params, _, _ = core
    feedback = []
    handle = send(ros, feedback, **LONG_GOAL)
    ros.spin_until(lambda: len(feedback) >= 2)
    # Refused at goal time, as the optimiser's own action refuses a second goal.
    second = ros.action.send_goal_async(OptimisePareto.Goal())
    ros.spin_until(second.done)
    assert not second.result().accepted
    cancel = handle.cancel_goal_async()
    ros.spin_until(cancel.done)
    status, result = result_of(ros, handle)
    assert (status, result.code) == (GoalStatus.STATUS_CANCELED, ResultCode.CANCELED)
    front = result.front
    assert not front.complete
    assert feedback[-1].designs <= front.designs < LONG_GOAL_DESIGNS
    assert front.members and all(0 <= member.grid_index < front.designs
                                 for member in front.members)
    # The front so far is the exact front of the designs done.
    grid = load_optimise_config().grid.grid(params.design.xi, step=0.001, n_min=20, n_max=20)
    prefix = grid_front(grid, params, should_stop=_after(front.designs))
    assert [m.grid_index for m in front.members] == [m.index for m in prefix.members]
    assert latched(ros) == front


def _after(designs):
    """Return a should_stop that stops the default chunks once `designs` are done."""
    per_chunk = load_optimise_config().search.chunk_evaluations // 45
    calls = []
    return lambda: calls.append(1) or (len(calls) - 1) * per_chunk >= designs


@pytest.mark.parametrize('fields, code, words', [
    ({'objectives': ['tau_max']}, ResultCode.INVALID_INPUT, 'at least two'),
    ({'objectives': ['tau_max', 'cost']}, ResultCode.INVALID_INPUT, "unknown objective 'cost'"),
    ({'method': 'simplex'}, ResultCode.INVALID_INPUT, 'method must be one of'),
    ({'reference_point': [700.0]}, ResultCode.INVALID_INPUT, 'reference_point needs 2'),
    ({'reference_point': [np.nan, 70.0]}, ResultCode.INVALID_INPUT, 'finite'),
    ({'step': [0.0]}, ResultCode.INVALID_GRID, 'step'),
    ({'step': [0.001], 'n_min': [30], 'n_max': [30]}, ResultCode.INVALID_GRID,
     'max_grid_designs'),
    ({'step': [0.0001], 'n_min': [200], 'n_max': [200]}, ResultCode.INVALID_GRID,
     'more than the 20000000'),
    ({'method': 'nsga2', 'population': 2}, ResultCode.INVALID_INPUT, 'population'),
])
def test_bad_goals_get_a_typed_code_and_the_node_keeps_serving(ros, fields, code, words):
    status, result = result_of(ros, send(ros, **fields))
    assert (status, result.code) == (GoalStatus.STATUS_ABORTED, code)
    assert words in result.message and not result.front.members
    status, result = result_of(ros, send(ros, n_min=[1], n_max=[1]))
    assert result.code == ResultCode.SUCCESS


def test_the_interfaces_share_the_packages_codes_and_carry_msg_types():
    result = OptimisePareto.Result
    codes = {name: getattr(result, name) for name in dir(result)
             if name.isupper() and isinstance(getattr(result, name), int)}
    assert codes == {name: int(ResultCode[name]) for name in (
        'SUCCESS', 'INVALID_INPUT', 'INVALID_DESIGN', 'INVALID_GRID', 'CANCELED', 'BUSY',
        'INTERNAL_ERROR')}
    goal = OptimisePareto.Goal()
    assert (goal.METHOD_GRID, goal.METHOD_NSGA2) == ('grid', 'nsga2')
    assert {goal.OBJECTIVE_TAU_MAX, goal.OBJECTIVE_MOVING_MASS, goal.OBJECTIVE_MIN_MARGIN} == {
        'tau_max', 'moving_mass', 'min_margin'}
    assert (goal.method, list(goal.objectives), goal.seed) == ('', [], 1)
    # The latched topic's type is a msg/ type (ros2cli cannot look up an action's inner one).
    assert ParetoFront.__module__.startswith('manip_design.msg')
    assert OptimisePareto.Result.get_fields_and_field_types()['front'] == (
        'manip_design/ParetoFront')


def some(good, bad):
    """Mostly `good` values, sometimes `bad` ones."""
    return st.one_of(good, good, good, bad)


goals = st.builds(
    OptimisePareto.Goal,
    method=some(st.sampled_from(['', 'grid', 'nsga2']), st.text(max_size=40)),
    objectives=some(st.lists(st.sampled_from(THREE), min_size=2, max_size=3, unique=True),
                    st.lists(st.sampled_from([*THREE, '', 'mass', 'x' * 5000]), max_size=5)),
    n_min=some(st.lists(st.integers(0, 2), min_size=1, max_size=1),
               st.lists(st.sampled_from([0, 1000, 2 ** 32 - 1]), max_size=5)),
    n_max=st.lists(st.integers(0, 2), min_size=1, max_size=1),
    step=some(st.lists(st.floats(0.001, 0.05), max_size=1),
              st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5)),
    reference_point=some(st.just([]), st.lists(st.floats(allow_nan=True, allow_infinity=True),
                                               max_size=4)),
    population=some(st.integers(0, 30), st.integers(0, 2 ** 32 - 1)),
    # 0 would ask for the default 200 generations: seconds of NSGA-II per example, not what
    # this test is about.
    generations=st.integers(1, 3),
    seed=st.integers(0, 2 ** 32 - 1),
    inertia=some(st.sampled_from(['', 'report', 'physical']), st.text(max_size=40)))


@pytest.mark.slow
@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(goal=goals)
def test_any_goal_gets_a_code_of_the_interface_and_the_node_keeps_serving(ros, goal):
    handle = ros.action.send_goal_async(goal)
    ros.spin_until(handle.done)
    status, result = result_of(ros, handle.result(), deadline_s=120.0)
    assert result.code in {getattr(OptimisePareto.Result, name) for name in dir(
        OptimisePareto.Result) if name.isupper() and name != 'SLOT_TYPES'}
    assert result.code != ResultCode.INTERNAL_ERROR, result.message
    assert result.message and len(result.message) <= MAX_MESSAGE_CHARS
    if result.code == ResultCode.SUCCESS:
        assert status == GoalStatus.STATUS_SUCCEEDED
        assert list(non_finite_fields(result)) == []
        assert all(member.feasible for member in result.front.members)
    else:
        assert status == GoalStatus.STATUS_ABORTED and not result.front.members
    status, good = result_of(ros, send(ros, n_min=[1], n_max=[1]))
    assert good.code == ResultCode.SUCCESS
