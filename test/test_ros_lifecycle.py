"""The node suite's life as real processes: namespaces, one suite per namespace, Ctrl-C.

Nodes run as ros2 launch runs them (one process each, started with launch_ros's command
line, in one process group, as a terminal's foreground job) or in one `manip-design
bringup` process. A terminal's Ctrl-C sends SIGINT to the whole process group and ros2
launch forwards another to each node: every node must exit with code 0 and no traceback, and
a goal running then must end aborted, its client told why.
"""

import json
import os
import select
import signal
import subprocess
import time

from conftest import arm
import pytest
from rcl_interfaces.srv import GetParameters
from ros_processes import (
    CLI, node_command, node_environment, NODE_EXECUTABLES, stop_processes)
import yaml

from manip_design.action import OptimiseDesign
from manip_design.model.dynamics import inverse_dynamics
from manip_design.model.params import InertiaReading, load_params, MassModel
from manip_design.ros.client import Kind, RosClient
from manip_design.srv import SolveIDM

pytestmark = pytest.mark.usefixtures('private_ros_domain')

START_DEADLINE_S = 20.0
STOP_DEADLINE_S = 15.0
CALL_DEADLINE_S = 10.0
# ros2 launch forwards the terminal's SIGINT to each node a moment after the terminal's own.
FORWARD_DELAY_S = 0.05
# Long enough for a second suite to discover the first: Fast DDS now and then discovers
# another process only at its next announcement, every 3 s.
DUPLICATE_WAIT_S = 6.0
# A brute-force grid of 41^4 designs: it runs far longer than the test.
LONG_GOAL = '{method: brute, n_min: [20], n_max: [20], step: [0.001]}'
# Lines that must never reach a node's output on a clean stop.
FAULTS = ('Traceback', 'KeyboardInterrupt', 'Goal state not set', "'NoneType'", 'Error',
          'Failed')
PARAMS_FILE = os.path.join(os.path.dirname(os.path.dirname(__file__)), 'config', 'nodes.yaml')


class Suite:
    """The three nodes as ros2 launch runs them, or one bring-up process; logs in files."""

    def __init__(self, tmp_path, how, namespace='/manip_design', params_files=(PARAMS_FILE,),
                 duplicate_wait_s=None):
        self.logs = {}
        self.processes = {}
        env = node_environment(duplicate_wait_s=duplicate_wait_s)
        if how == 'launch':
            commands = {node: node_command(node, namespace, params_files)
                        for node in NODE_EXECUTABLES}
        else:
            files = [arg for path in params_files for arg in ('--params-file', str(path))]
            if len(files) > 2:
                raise ValueError('the bring-up takes one parameter file')
            commands = {'bringup': CLI + ['bringup', '--namespace', namespace] + files}
        group = 0
        for name, command in commands.items():
            self.logs[name] = tmp_path / f'{name}.log'
            with open(self.logs[name], 'wb') as log:
                # One new process group for all, as a terminal's foreground job.
                process = subprocess.Popen(command, env=env, stdout=log,
                                           stderr=subprocess.STDOUT, process_group=group)
            self.processes[name] = process
            group = group or process.pid
        self.group = group

    def interrupt(self, signals):
        """Send each signal to the process group, then (as ros2 launch does) to each node."""
        for index, number in enumerate(signals):
            if index == 0:
                os.killpg(self.group, number)
            else:
                time.sleep(FORWARD_DELAY_S)
                for process in self.processes.values():
                    process.send_signal(number)

    def wait(self):
        """Return each process's exit code (None: it had to be killed) and its output."""
        deadline = time.monotonic() + STOP_DEADLINE_S
        codes = {}
        for name, process in self.processes.items():
            try:
                codes[name] = process.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                codes[name] = None
        return codes, {name: path.read_text() for name, path in self.logs.items()}

    def close(self):
        stop_processes(list(self.processes.values()), STOP_DEADLINE_S)


@pytest.fixture
def suites(tmp_path):
    """Return a factory of Suite; every suite left running is stopped after the test."""
    made = []

    def make(how, **kwargs):
        logs = tmp_path / f'suite{len(made)}'
        logs.mkdir()
        made.append(Suite(logs, how, **kwargs))
        return made[-1]

    yield make
    for suite in made:
        suite.close()


def wait_for_suite(namespace='/manip_design'):
    with RosClient(namespace=namespace) as client:
        for name, kind in (('solve_igm', Kind.SERVICE), ('optimise_design', Kind.ACTION),
                           ('restart_trajectory', Kind.SERVICE)):
            client.find(name, [kind], START_DEADLINE_S)
        client.echo('joint_states', lambda state: None, 1, START_DEADLINE_S)


def start_goal():
    """Start `manip-design call optimise_design` with a long goal; return it once accepted."""
    client = subprocess.Popen(CLI + ['call', 'optimise_design', LONG_GOAL, '--wait', '10'],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=node_environment())
    ready, _, _ = select.select([client.stdout], [], [], START_DEADLINE_S)
    assert ready, 'no answer to the goal'
    assert client.stdout.readline().startswith('goal accepted')
    return client


def assert_clean(codes, outputs):
    assert all(code == 0 for code in codes.values()), (codes, outputs)
    for name, output in outputs.items():
        assert not any(fault in output for fault in FAULTS), (name, output)


@pytest.mark.parametrize('how', ['launch', 'bringup'])
def test_ctrl_c_mid_goal_aborts_it_and_every_node_exits_0(suites, how):
    suite = suites(how)
    client = None
    try:
        wait_for_suite()
        client = start_goal()
        # Let the optimisation find something first.
        time.sleep(0.5)
        suite.interrupt([signal.SIGINT, signal.SIGINT])
        codes, outputs = suite.wait()
        out, err = client.communicate(timeout=STOP_DEADLINE_S)
    finally:
        if client is not None and client.poll() is None:
            client.kill()
            client.wait()
    assert_clean(codes, outputs)
    log = '\n'.join(outputs.values())
    assert 'aborted: the node is shutting down (SIGINT)' in log
    # The client got the result, knows why, and exits non-zero.
    assert client.returncode == 1, err
    lines = out.splitlines()
    assert lines[0] == 'status: aborted', out
    result = yaml.safe_load('\n'.join(lines[1:]))['result']
    assert result['code'] == OptimiseDesign.Result.CANCELED
    assert result['message'].startswith('aborted: the node is shutting down (SIGINT)')
    assert result['outcome']['evaluations'] > 0 and result['outcome']['tau_max'] > 0.0
    assert 'Traceback' not in err


@pytest.mark.parametrize('how, signals', [
    ('launch', [signal.SIGTERM]), ('bringup', [signal.SIGINT, signal.SIGINT, signal.SIGTERM])])
def test_signals_without_a_goal_stop_every_node_with_exit_0(suites, how, signals):
    suite = suites(how)
    wait_for_suite()
    suite.interrupt(signals)
    assert_clean(*suite.wait())


@pytest.mark.serial
@pytest.mark.parametrize('delay_s', [0.3, 0.8, 1.5])
def test_ctrl_c_while_a_node_starts_is_quiet_too(tmp_path, delay_s):
    """Ctrl-C while the modules import, while the node looks for duplicates, or once it runs:
    whichever it hits, exit code 0 and nothing on stderr but log lines."""
    log = tmp_path / 'node.log'
    with open(log, 'wb') as stream:
        process = subprocess.Popen(node_command('trajectory'), env=node_environment(),
                                   stdout=stream, stderr=subprocess.STDOUT, process_group=0)
    try:
        time.sleep(delay_s)
        os.killpg(process.pid, signal.SIGINT)
        time.sleep(FORWARD_DELAY_S)
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=STOP_DEADLINE_S)
    finally:
        stop_processes([process], STOP_DEADLINE_S)
    assert_clean({'trajectory': code}, {'trajectory': log.read_text()})
    assert 'Exception' not in log.read_text()


def test_a_second_suite_in_the_same_namespace_refuses_to_start(suites):
    first = suites('bringup')
    wait_for_suite()
    started = time.monotonic()
    second = subprocess.run(CLI + ['bringup'], capture_output=True, text=True,
                            env=node_environment(duplicate_wait_s=DUPLICATE_WAIT_S),
                            timeout=START_DEADLINE_S)
    assert time.monotonic() - started < START_DEADLINE_S
    assert second.returncode == 2, second.stderr
    assert second.stderr.count('\n') == 1 and second.stdout == ''
    assert second.stderr.startswith(
        'manip_design: error: /manip_design/model, /manip_design/optimiser, '
        '/manip_design/trajectory already running on ROS domain ')
    # A single node too, started as ros2 run starts it.
    model = subprocess.run(node_command('model'), capture_output=True, text=True,
                           env=node_environment(duplicate_wait_s=DUPLICATE_WAIT_S),
                           timeout=START_DEADLINE_S)
    assert model.returncode == 2
    assert '/manip_design/model already running' in model.stderr
    # The first suite is untouched, and a suite in another namespace starts beside it.
    other = suites('launch', namespace='/cell2')
    wait_for_suite('/cell2')
    with RosClient() as client:
        def both_seen():
            names = client.node.get_node_names_and_namespaces()
            return {('model', '/manip_design'), ('model', '/cell2')} <= set(names)

        assert client.wait_until(both_seen, START_DEADLINE_S)
        names = client.node.get_node_names_and_namespaces()
        assert names.count(('model', '/manip_design')) == names.count(('model', '/cell2')) == 1
        call_idm(client)
    first.interrupt([signal.SIGINT])
    other.interrupt([signal.SIGINT])
    assert_clean(*first.wait())
    assert_clean(*other.wait())


def call_idm(client, namespace=None):
    name = 'solve_idm' if namespace is None else f'{namespace}/solve_idm'
    request = SolveIDM.Request(q=[1.0, 1.3], qd=[0.4, -0.2], qdd=[1.5, 0.5])
    response = client.call(SolveIDM, name, request, CALL_DEADLINE_S)
    assert response.code == 0, response.message
    return list(response.tau)


def get_parameters(client, node, names):
    response = client.call(GetParameters, f'{node}/get_parameters',
                           GetParameters.Request(names=names), CALL_DEADLINE_S)
    return [value.double_value or value.string_value for value in response.values]


def test_a_pushed_namespace_keeps_the_parameter_files(suites, tmp_path):
    """Under /cell1, the packaged YAML and a file keyed /**/NODE both reach their nodes."""
    overrides = tmp_path / 'cell1.yaml'
    overrides.write_text(yaml.safe_dump({
        '/**/model': {'ros__parameters': {'inertia': 'physical'}},
        '/**/optimiser': {'ros__parameters': {'local_method': 'nelder-mead'}},
        '/**/trajectory': {'ros__parameters': {'rate_hz': 250.0}},
    }))
    suite = suites('launch', namespace='/cell1', params_files=(PARAMS_FILE, overrides))
    wait_for_suite('/cell1')
    with RosClient(namespace='/cell1') as client:
        assert get_parameters(client, 'model', ['inertia']) == ['physical']
        assert get_parameters(client, 'optimiser', ['local_method']) == ['nelder-mead']
        assert get_parameters(client, 'trajectory', ['rate_hz', 'inertia']) == [250.0, 'report']
        params = load_params()
        physical = MassModel.from_mu(params.mass.mu, gravity=params.mass.gravity,
                                     inertia=InertiaReading.PHYSICAL)
        assert call_idm(client) == pytest.approx(list(inverse_dynamics(
            *arm(params.design, physical), [1.0, 1.3], [0.4, -0.2], [1.5, 0.5])), rel=1e-12)
        services = dict(client.node.get_service_names_and_types())
        assert '/cell1/solve_idm' in services and '/manip_design/solve_idm' not in services
    # The command line's names are relative to --namespace.
    echo = subprocess.run(CLI + ['echo', 'joint_states', '--namespace', 'cell1', '--count',
                                 '1', '--json'], capture_output=True, text=True,
                          env=node_environment(), timeout=START_DEADLINE_S)
    assert echo.returncode == 0, echo.stderr
    assert len(json.loads(echo.stdout)['effort']) == 7
    suite.interrupt([signal.SIGINT, signal.SIGINT])
    assert_clean(*suite.wait())
