"""`manip-design call`: a service call whose response is lost is sent again, an action goal
never; deadlines and retries must make sense; bad input is quoted by a short prefix."""

import contextlib
import re
import threading
import time

from conftest import run_cli
import pytest
import rclpy
from rclpy.action import ActionServer, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from ros_helpers import SpinThread
from std_srvs.srv import Trigger

from manip_design.action import OptimiseDesign
from manip_design.cli.ros_commands import parse_fields
from manip_design.errors import InputError
from manip_design.ros.client import RosClient, set_fields
from manip_design.srv import SolveIDM, SolveIGM

NAMESPACE = '/call_options'
# The first request's response comes this late: after the client's first attempt gave up.
LATE_S = 2.5
WAIT_S = 3.0
RETRIES = 2
# Each attempt waits its share of --wait: 1 s here, less than LATE_S.
ATTEMPT_S = WAIT_S / (RETRIES + 1)
HUGE = 'x' * 10000


class FlakyServers:
    """A Trigger service whose first response is late, and an action server that is slow to
    accept goals; each counts the requests it got. Spun in a context and thread of their own.
    """

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('flaky', namespace=NAMESPACE, context=self.context)
        group = ReentrantCallbackGroup()
        self.requests = 0
        self.goals = 0
        # Callbacks still sleeping: the node is destroyed only after them.
        self.idle = threading.Condition()
        self.active = 0
        self.node.create_service(Trigger, 'trigger', self._trigger, callback_group=group)
        self.server = ActionServer(self.node, OptimiseDesign, 'slow_goal', self._execute,
                                   goal_callback=self._goal, callback_group=group)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self.spinning = SpinThread(self.executor)

    def _trigger(self, request, response):
        with self._busy():
            self.requests += 1
            count = self.requests
            if count == 1:
                time.sleep(LATE_S)
        response.success = True
        response.message = f'answer to request {count}'
        return response

    def _goal(self, goal_request):
        with self._busy():
            self.goals += 1
            time.sleep(LATE_S)
        return GoalResponse.ACCEPT

    @contextlib.contextmanager
    def _busy(self):
        with self.idle:
            self.active += 1
        try:
            yield
        finally:
            with self.idle:
                self.active -= 1
                self.idle.notify_all()

    def _execute(self, goal_handle):
        goal_handle.succeed()
        return OptimiseDesign.Result(message='done')

    def close(self):
        with self.idle:
            self.idle.wait_for(lambda: self.active == 0, timeout=2 * LATE_S)
        # Let the executor send what the last callbacks returned.
        time.sleep(0.1)
        self.spinning.stop()
        self.executor.shutdown()
        self.server.destroy()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def servers(private_ros_domain):
    made = FlakyServers()
    try:
        yield made
    finally:
        made.close()


def test_a_lost_response_is_answered_by_the_next_attempt(servers, capsys):
    code, out, err = run_cli(capsys, 'call', 'trigger', '--namespace', NAMESPACE, '--wait',
                             str(WAIT_S), '--retries', str(RETRIES))
    assert code == 0, err
    assert 'message: answer to request 2' in out
    # Each attempt gets an even share of what is left once the server is found, so the
    # first one waits a little less than WAIT_S / (RETRIES + 1) after a slow discovery.
    notice = re.fullmatch(r'manip-design: no response within ([0-9.]+) s: sending the request '
                          rf'again \(2 of {RETRIES + 1}\)\n', err)
    assert notice is not None, err
    assert 0.5 * ATTEMPT_S <= float(notice.group(1)) <= ATTEMPT_S
    assert servers.requests == 2


def test_without_retries_a_lost_response_is_a_timeout(servers, capsys):
    code, out, err = run_cli(capsys, 'call', f'{NAMESPACE}/trigger', '--wait', '1',
                             '--retries', '0')
    assert code == 2 and out == ''
    assert err == f'manip-design: error: {NAMESPACE}/trigger did not answer within 1 s\n'
    assert servers.requests == 1


def test_the_client_counts_what_it_sent_again(servers):
    with RosClient(namespace=NAMESPACE) as client:
        response = client.call(Trigger, 'trigger', Trigger.Request(), WAIT_S, RETRIES)
        assert response.message == 'answer to request 2'
        assert client.resent_calls == 1
        # The server answers at once now: nothing more is sent again.
        client.call(Trigger, 'trigger', Trigger.Request(), WAIT_S, RETRIES)
        assert client.resent_calls == 1


def test_an_action_goal_is_never_sent_again(servers, capsys):
    code, out, err = run_cli(capsys, 'call', 'slow_goal', '--namespace', NAMESPACE, '--wait',
                             '1', '--retries', '5')
    assert code == 2 and out == ''
    assert err == (f'manip-design: error: {NAMESPACE}/slow_goal did not answer the goal '
                   'within 1 s\n')
    # The server's late acceptance arrives after the client gave up; the goal came once.
    time.sleep(LATE_S)
    assert servers.goals == 1


def test_a_goal_accepted_late_still_runs_once(servers, capsys):
    code, out, _ = run_cli(capsys, 'call', 'slow_goal', '--namespace', NAMESPACE, '--wait',
                           str(LATE_S + 2.0), '--json')
    assert code == 0
    assert '"status": "succeeded"' in out
    assert servers.goals == 1


@pytest.mark.parametrize('argv, named', [
    (['--wait', '-1'], 'argument --wait: a deadline must be more than 0 and at most 604800 s, '
                       "got '-1'"),
    (['--wait', '0'], 'argument --wait: a deadline must be more than 0'),
    (['--wait', 'nan'], 'argument --wait: a deadline must be more than 0'),
    (['--wait', 'inf'], 'argument --wait: a deadline must be more than 0'),
    (['--wait', '1e9'], 'argument --wait: a deadline must be more than 0'),
    (['--wait', 'soon'], "argument --wait: not a number of seconds: 'soon'"),
    (['--timeout', '-5'], 'argument --timeout: a deadline must be more than 0'),
    (['--retries', '-1'], 'argument --retries: retries must be 0 to 100, got -1'),
    (['--retries', '1000'], 'argument --retries: retries must be 0 to 100, got 1000'),
    (['--retries', '1.5'], "argument --retries: not an integer: '1.5'"),
    (['--wait', HUGE], "argument --wait: not a number of seconds: 'xxxxxxxx"),
    (['--namespace', 'bad name'], "not a ROS namespace: 'bad name'"),
])
def test_nonsense_options_are_one_line_and_exit_2(capsys, argv, named):
    code, out, err = run_cli(capsys, 'call', 'solve_igm', *argv)
    assert code == 2 and out == ''
    assert err.startswith('manip-design') and named in err
    assert err.count('\n') == 1 and len(err) < 300


def test_echo_takes_only_sensible_deadlines(capsys):
    for bad in ('-1', '0', 'nan', HUGE):
        code, out, err = run_cli(capsys, 'echo', 'joint_states', '--timeout', bad)
        assert code == 2 and out == ''
        assert err.count('\n') == 1 and len(err) < 300


@pytest.mark.parametrize('make_error', [
    lambda: parse_fields('[' + ', '.join(['1'] * 5000) + ']'),
    lambda: parse_fields(HUGE),
    lambda: parse_fields('x: ' + '9' * 5000),
    lambda: set_fields(SolveIGM.Request(), {'x': HUGE}),
    lambda: set_fields(SolveIGM.Request(), {HUGE: 1.0}),
    lambda: set_fields(SolveIDM.Request(), {'q': list(range(10 ** 5)) + [HUGE]}),
    lambda: set_fields(SolveIDM.Request(), {'q': {'a': HUGE}}),
    lambda: set_fields(SolveIGM.Request(), {'design': [1.0] * 10 ** 5}),
])
def test_errors_quote_a_short_prefix_of_huge_input(make_error):
    with pytest.raises(InputError) as error:
        make_error()
    message = str(error.value)
    assert len(message) < 200, message[:300]
