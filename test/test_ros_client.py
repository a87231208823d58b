"""The ROS client and `manip-design call` / `echo`: message fields, then the commands against
the three nodes running as child processes (over loopback)."""

import json
import select
import signal
import subprocess
import time

from conftest import run_cli
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from ros_processes import CLI, node_environment, start_node, stop_processes
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
import yaml

from manip_design.action import OptimiseDesign
from manip_design.cli.ros_commands import message_text, parse_fields
from manip_design.criteria.criterion import evaluate_design
from manip_design.errors import InputError
from manip_design.model.kinematics import igm
from manip_design.model.params import Design, load_params
from manip_design.msg import CriterionPoint
from manip_design.ros.client import (
    interface_type, Kind, message_to_dict, resolve_name, RosClient, set_fields)
from manip_design.srv import EvaluateDesign, SolveIDM, SolveIGM

NODES = ('model', 'optimiser', 'trajectory')
START_DEADLINE_S = 20.0
STOP_DEADLINE_S = 10.0
# A brute-force grid of 41^4 designs: it runs far longer than the test, so only a cancel ends
# it.
LONG_GOAL = '{method: brute, n_min: [20], n_max: [20], step: [0.001]}'
# Nodes and clients talk over loopback, in a ROS domain of the module's own.
# Nodes as real processes: slow, skipped by scripts/test.sh --fast.
pytestmark = [pytest.mark.slow, pytest.mark.usefixtures('private_ros_domain')]


# --- message fields, without a ROS context ------------------------------------------------


def test_set_fields_fills_nested_messages_and_arrays():
    request = set_fields(SolveIDM.Request(), {
        'q': [1, 1.3], 'qd': [0.5, -0.25], 'inertia': 'physical', 'use_design': True,
        'design': {'l1': 0.7, 'alpha': -0.1}})
    assert list(request.q) == [1.0, 1.3] and isinstance(request.q[0], float)
    assert list(request.qd) == [0.5, -0.25] and list(request.qdd) == []
    assert request.inertia == 'physical' and request.use_design
    assert (request.design.l1, request.design.l2, request.design.alpha) == (0.7, 0.5, -0.1)


def test_set_fields_fills_sequences_of_messages():
    response = set_fields(EvaluateDesign.Response(), {
        'code': 3, 'points': [{'x': -0.5, 'reachable': True}, {'y': 0.4}]})
    assert response.code == 3
    assert response.points == [CriterionPoint(x=-0.5, reachable=True), CriterionPoint(y=0.4)]


@pytest.mark.parametrize('message_type, fields, named', [
    (SolveIGM.Request, {'z': 0.4}, "unknown field 'z' of SolveIGM_Request; its fields: x, y,"),
    (SolveIGM.Request, {'design': {'L1': 0.6}}, "unknown field 'design.L1' of Design"),
    (SolveIGM.Request, {'x': 'left'}, "x takes a number, got 'left'"),
    (SolveIGM.Request, {'x': True}, 'x takes a number, got True'),
    (SolveIGM.Request, {'use_design': 1}, 'use_design takes true or false, got 1'),
    (SolveIGM.Request, {'branch': 2}, 'branch takes a string, got 2'),
    (SolveIGM.Request, {'design': 0.6}, 'design takes a mapping of field names, got 0.6'),
    (SolveIDM.Request, {'q': 1.0}, 'q takes a list, got 1.0'),
    (SolveIDM.Request, {'q': [1.0, None]}, 'q[1] takes a number, got None'),
    (SolveIDM.Response, {'tau': [1.0, 2.0, 3.0]}, 'tau takes exactly 2 values, got 3'),
    (SolveIDM.Response, {'code': 256}, 'code is a uint8: it takes 0 to 255, got 256'),
    (OptimiseDesign.Goal, {'n_max': [-1]}, 'n_max[0] is a uint32: it takes 0 to 4294967295'),
    (OptimiseDesign.Goal, {'n_min': [1.5]}, 'n_min[0] takes an integer, got 1.5'),
    (EvaluateDesign.Response, {'points': [{'q3': 1.0}]}, "unknown field 'points[0].q3'"),
])
def test_set_fields_names_what_is_wrong(message_type, fields, named):
    with pytest.raises(InputError, match='^' + named.replace('[', r'\[').replace('(', r'\(')):
        set_fields(message_type(), fields)


def test_message_to_dict_round_trips(rng):
    message = JointState(name=['q1', 'q2'], position=rng.normal(size=2).tolist(),
                         effort=rng.normal(size=2).tolist())
    message.header.stamp.sec, message.header.frame_id = 17, 'base'
    plain = message_to_dict(message)
    assert plain['header'] == {'stamp': {'sec': 17, 'nanosec': 0}, 'frame_id': 'base'}
    assert plain['position'] == list(message.position) and plain['velocity'] == []
    assert all(type(value) is float for value in plain['effort'])
    assert set_fields(JointState(), plain) == message
    # Fixed-size arrays (numpy arrays in the message) become lists of floats too.
    tau = message_to_dict(SolveIDM.Response(tau=[1.5, -2.0]))['tau']
    assert tau == [1.5, -2.0] and type(tau[0]) is float
    json.dumps(plain)


def test_a_byte_field_prints_as_its_number_in_json_and_yaml():
    # echo /diagnostics --json crashed (bytes not JSON serialisable); YAML showed !!binary AA==.
    array = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='n')])
    plain = message_to_dict(array)
    assert plain['status'][0]['level'] == 1
    assert json.loads(json.dumps(plain))['status'][0]['level'] == 1
    text = message_text(array)
    assert 'level: 1' in text and 'binary' not in text


def test_resolve_name():
    assert resolve_name('solve_igm') == '/manip_design/solve_igm'
    assert resolve_name('/other/solve_igm') == '/other/solve_igm'
    assert resolve_name('trajectory/get_parameters') == '/manip_design/trajectory/get_parameters'
    for bad in ('', 'solve_igm/'):
        with pytest.raises(InputError):
            resolve_name(bad)


def test_interface_type():
    assert interface_type('manip_design/srv/SolveIGM') is SolveIGM
    assert interface_type('std_srvs/srv/Trigger') is Trigger
    assert interface_type('manip_design/action/OptimiseDesign_Result') is OptimiseDesign.Result
    for bad in ('SolveIGM', 'manip_design/srv/SolveIK', 'no_such_package/msg/Thing'):
        with pytest.raises(InputError):
            interface_type(bad)


def test_parse_fields():
    assert parse_fields('') == {} and parse_fields('{}') == {}
    assert parse_fields('{x: -0.5, y: 4}') == {'x': -0.5, 'y': 4}
    for bad, named in (('[1, 2]', 'must be a YAML mapping'), ('{x: ', 'not YAML')):
        with pytest.raises(InputError, match=named):
            parse_fields(bad)


# --- the commands against the nodes ---------------------------------------------------------


@pytest.fixture(scope='module')
def nodes(tmp_path_factory, private_ros_domain):
    """The three nodes as child processes, each logging to a file; stopped at the end."""
    logs = tmp_path_factory.mktemp('node_logs')
    processes = []
    try:
        for node in NODES:
            with open(logs / f'{node}.log', 'wb') as log:
                processes.append(start_node(node, stdout=log, stderr=subprocess.STDOUT))
        with RosClient() as client:
            for name, kind in (('solve_igm', Kind.SERVICE), ('optimise_design', Kind.ACTION),
                               ('restart_trajectory', Kind.SERVICE)):
                client.find(name, [kind], START_DEADLINE_S)
        yield processes
    finally:
        codes = stop_processes(processes, STOP_DEADLINE_S)
    assert codes == [0] * len(NODES), [(logs / f'{n}.log').read_text() for n in NODES]


def run_cli_lines(capsys, *argv):
    """Run manip-design in this process; return (exit code, stdout lines, stderr)."""
    code, out, err = run_cli(capsys, *argv)
    return code, out.splitlines(), err


def test_call_a_service_as_json_and_as_text(nodes, capsys):
    code, lines, _ = run_cli_lines(capsys, 'call', 'solve_igm', '{x: -0.5, y: 0.4}', '--json')
    assert code == 0 and len(lines) == 1
    answer = json.loads(lines[0])
    np.testing.assert_allclose(answer['q'], igm([-0.5, 0.4], Design()).q_active, rtol=1e-12)
    code, lines, _ = run_cli_lines(capsys, 'call', '/manip_design/solve_igm', 'x: -0.5\ny: 0.4')
    assert code == 0
    assert yaml.safe_load('\n'.join(lines)) == answer


def test_call_evaluate_design_with_defaults(nodes, capsys):
    code, lines, _ = run_cli_lines(capsys, 'call', 'evaluate_design', '--json')
    assert code == 0
    params = load_params()
    expected = evaluate_design(params.design, params.mass, params.criterion)
    answer = json.loads(lines[0])
    assert answer['tau_max'] == pytest.approx(expected.tau_max, rel=1e-12)
    assert len(answer['points']) == len(expected.points)


def test_a_refused_request_prints_its_code_and_exits_1(nodes, capsys):
    code, lines, _ = run_cli_lines(capsys, 'call', 'solve_igm', '{x: 5.0, y: 0.4}', '--json')
    assert code == 1
    assert json.loads(lines[0])['code'] == SolveIGM.Response.UNREACHABLE


@pytest.mark.parametrize('argv, named', [
    (['call', 'solve_igm', '{x: -0.5, z: 0.4}'], "unknown field 'z'"),
    (['call', 'solve_igm', '[1, 2]'], 'must be a YAML mapping'),
    (['call', 'no_such_service', '--wait', '0.3'],
     'no service or action /manip_design/no_such_service within 0.3 s'),
    (['echo', 'no_such_topic', '--timeout', '0.3'], 'no topic /manip_design/no_such_topic'),
])
def test_errors_are_one_line_and_exit_2(nodes, capsys, argv, named):
    code, lines, error = run_cli_lines(capsys, *argv)
    assert code == 2 and lines == []
    assert error.startswith('manip-design: error: ') and named in error
    assert error.count('\n') == 1


def test_echo_joint_states(nodes, capsys):
    code, lines, _ = run_cli_lines(capsys, 'echo', 'joint_states', '--count', '3', '--json')
    assert code == 0 and len(lines) == 3
    for line in lines:
        state = json.loads(line)
        assert state['name'][:2] == ['q1', 'q2'] and len(state['effort']) == 7
    code, lines, _ = run_cli_lines(capsys, 'echo', 'end_effector', '--count', '2')
    assert code == 0 and lines.count('---') == 2
    point = yaml.safe_load('\n'.join(lines[:lines.index('---')]))
    assert point['header']['frame_id'] == 'base' and set(point['point']) == {'x', 'y', 'z'}


def test_action_goal_with_feedback_then_the_latched_result(nodes, capsys):
    goal = '{method: culling, n_min: [1], n_max: [1]}'
    code, lines, _ = run_cli_lines(capsys, 'call', 'optimise_design', goal, '--feedback', '--json')
    assert code == 0
    objects = [json.loads(line) for line in lines]
    assert objects[0] == {'goal': 'accepted'}
    assert objects[-2] == {'status': 'succeeded'}
    result = objects[-1]['result']
    assert result['code'] == 0 and result['outcome']['method'] == 'culling'
    # The latched topic, a msg/ type, hands the same outcome to a subscriber that comes later.
    code, lines, _ = run_cli_lines(capsys, 'echo', 'optimised_design', '--count', '1', '--json')
    assert code == 0 and json.loads(lines[0]) == result['outcome']


def test_ctrl_c_cancels_the_goal(nodes):
    command = CLI + ['call', 'optimise_design', LONG_GOAL]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=node_environment())
    try:
        # Bounded: a child that says nothing must not hang the suite.
        ready, _, _ = select.select([process.stdout], [], [], START_DEADLINE_S)
        assert ready, 'no answer to the goal'
        assert process.stdout.readline().startswith('goal accepted')
        # Let the optimisation find something before the cancel.
        time.sleep(0.5)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=STOP_DEADLINE_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, err
    assert 'cancelling the goal' in err
    assert out.splitlines()[0] == 'status: canceled'
    result = yaml.safe_load('\n'.join(out.splitlines()[1:]))['result']
    assert result['code'] == OptimiseDesign.Result.CANCELED
    assert result['outcome']['evaluations'] > 0
