"""Managed (lifecycle) nodes, driven through the lifecycle services' own message types.

With autostart false each node waits unconfigured; `ros2 lifecycle set NODE configure`,
then `activate`, make it serve (lifecycle_msgs/srv/ChangeState, GetState). Until it is
active every service answers NOT_ACTIVE, goals are rejected, and /diagnostics says its state.
"""

import functools
import subprocess

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from ros_helpers import RosHarness
from ros_processes import CLI, node_environment, stop_processes

from manip_design.action import OptimiseDesign
from manip_design.ros.client import Kind, RosClient
from manip_design.ros.codes import ResultCode
from manip_design.ros.model_node import ModelNode
from manip_design.ros.optimiser_node import OptimiserNode
from manip_design.srv import SolveIGM

PREFIX = '/manip_design/'
IGM = SolveIGM.Request(x=-0.5, y=0.4)
MANUAL = [Parameter('autostart', value=False)]
# Runs far longer than the test: ends by the deactivation.
LONG_GOAL = {'method': 'brute', 'n_min': [20], 'n_max': [20], 'step': [0.001]}
START_DEADLINE_S = 30.0
STOP_DEADLINE_S = 15.0


@pytest.fixture
def ros():
    harness = RosHarness([functools.partial(ModelNode, parameter_overrides=MANUAL),
                          functools.partial(OptimiserNode, parameter_overrides=MANUAL)])
    yield harness
    harness.context.try_shutdown()
    harness.close()


def state_of(ros, node):
    return ros.call(GetState, f'{PREFIX}{node}/get_state', GetState.Request()).current_state


def transition(ros, node, label):
    return ros.call(ChangeState, f'{PREFIX}{node}/change_state',
                    ChangeState.Request(transition=Transition(label=label))).success


def model_status(ros, state):
    return ros.diagnostics('manip_design/model: services', lambda status: dict(
        (value.key, value.value) for value in status.values)['lifecycle state'] == state)


def test_the_model_node_serves_only_while_active(ros):
    assert state_of(ros, 'model').id == State.PRIMARY_STATE_UNCONFIGURED
    refused = ros.call(SolveIGM, PREFIX + 'solve_igm', IGM)
    assert refused.code == ResultCode.NOT_ACTIVE
    assert 'unconfigured, not active' in refused.message
    status = model_status(ros, 'unconfigured')
    assert status.level == DiagnosticStatus.WARN
    assert status.message.startswith('unconfigured, not serving')

    assert transition(ros, 'model', 'configure')
    assert state_of(ros, 'model').label == 'inactive'
    assert ros.call(SolveIGM, PREFIX + 'solve_igm', IGM).code == ResultCode.NOT_ACTIVE
    assert transition(ros, 'model', 'activate')
    assert state_of(ros, 'model').id == State.PRIMARY_STATE_ACTIVE
    served = ros.call(SolveIGM, PREFIX + 'solve_igm', IGM)
    assert served.code == ResultCode.SUCCESS and served.reachable
    assert model_status(ros, 'active').level == DiagnosticStatus.OK

    assert transition(ros, 'model', 'deactivate')
    assert ros.call(SolveIGM, PREFIX + 'solve_igm', IGM).code == ResultCode.NOT_ACTIVE
    assert transition(ros, 'model', 'cleanup')
    assert state_of(ros, 'model').label == 'unconfigured'
    # Not a transition of this state: refused, the state kept.
    assert not transition(ros, 'model', 'deactivate')
    assert transition(ros, 'model', 'shutdown')
    assert state_of(ros, 'model').id == State.PRIMARY_STATE_FINALIZED
    assert ros.call(SolveIGM, PREFIX + 'solve_igm', IGM).code == ResultCode.NOT_ACTIVE


def send(ros, action, **fields):
    future = action.send_goal_async(OptimiseDesign.Goal(**fields))
    ros.spin_until(future.done)
    return future.result()


def test_an_inactive_optimiser_rejects_goals_and_deactivate_aborts_a_running_one(ros):
    action = ActionClient(ros.client_node, OptimiseDesign, PREFIX + 'optimise_design')
    ros.spin_until(action.server_is_ready)
    assert not send(ros, action, n_min=[1], n_max=[1]).accepted
    assert transition(ros, 'optimiser', 'configure')
    assert not send(ros, action, n_min=[1], n_max=[1]).accepted
    assert transition(ros, 'optimiser', 'activate')
    handle = send(ros, action, **LONG_GOAL)
    assert handle.accepted
    assert transition(ros, 'optimiser', 'deactivate')
    # The deactivation returned once the goal had ended: its result is there.
    result = handle.get_result_async()
    ros.spin_until(result.done)
    assert result.result().status == GoalStatus.STATUS_ABORTED
    assert result.result().result.code == ResultCode.CANCELED
    assert 'aborted: the node was deactivated' in result.result().result.message
    assert transition(ros, 'optimiser', 'activate')
    handle = send(ros, action, method='brute', n_min=[1], n_max=[1])
    result = handle.get_result_async()
    ros.spin_until(result.done)
    assert result.result().result.code == ResultCode.SUCCESS


@pytest.mark.slow
@pytest.mark.usefixtures('private_ros_domain')
def test_bringup_without_autostart_waits_then_exits_when_every_node_is_shut_down(tmp_path):
    log_path = tmp_path / 'bringup.log'
    with open(log_path, 'wb') as log:
        process = subprocess.Popen(CLI + ['bringup', '--autostart', 'false'],
                                   env=node_environment(), stdout=log, stderr=subprocess.STDOUT)
    try:
        with RosClient() as client:
            client.find('solve_igm', [Kind.SERVICE], START_DEADLINE_S)
            for node in ('model', 'optimiser', 'trajectory'):
                state = client.call(GetState, f'{node}/get_state', GetState.Request(),
                                    START_DEADLINE_S).current_state
                assert state.label == 'unconfigured', node
            assert client.call(SolveIGM, 'solve_igm', IGM).code == ResultCode.NOT_ACTIVE
            for label in ('configure', 'activate'):
                assert client.call(ChangeState, 'model/change_state', ChangeState.Request(
                    transition=Transition(label=label))).success
            assert client.call(SolveIGM, 'solve_igm', IGM).code == ResultCode.SUCCESS
            for node in ('model', 'optimiser', 'trajectory'):
                assert client.call(ChangeState, f'{node}/change_state', ChangeState.Request(
                    transition=Transition(label='shutdown'))).success
        assert process.wait(timeout=STOP_DEADLINE_S) == 0, log_path.read_text()
        assert 'never retrieved' not in log_path.read_text()
    finally:
        stop_processes([process], STOP_DEADLINE_S)
