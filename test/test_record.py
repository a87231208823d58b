"""Bags: message definitions, the MCAP writer read back by an independent reader (rosbags),
bad input of `manip-design record`, and one recording of a running trajectory node."""

from pathlib import Path
import subprocess
import sys
import time

from conftest import run_cli as run
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from ros_processes import node_environment, start_node, stop_processes
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

from manip_design.errors import InputError, ParameterError
from manip_design.model.params import load_params
from manip_design.model.urdf import robot_description
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.ros import conversions
from manip_design.ros.client import ClientTimeout, RosClient
from manip_design.ros.message_definitions import message_definition, own_text, used_types
from manip_design.ros.names import LATCHED_QOS
from manip_design.ros.record import (
    bag_summary, BagWriter, check_duration, check_output, default_topic, qos_profiles_yaml,
    record)

# A 0.01 m hop at the far top of the workspace: a 0.2 s cycle, 51 samples at 250 Hz.
SHORT_PATH = {'points': [[-0.85, 0.60], [-0.84, 0.60]], 'rate': 250.0}
START_DEADLINE_S = 20.0
STOP_DEADLINE_S = 10.0
RECORD_S = 4.0
CLI = [sys.executable, '-c', 'import sys; from manip_design.cli import main; sys.exit(main())']


def read_bag(path):
    """Read an MCAP file with rosbags: its connections and every message decoded.

    rosbags has its own MCAP parser and CDR decoder; the types come from the definitions
    stored in the file, so those are checked too.
    """
    store = get_typestore(Stores.EMPTY)
    with Reader(Path(path)) as reader:
        connections = {c.topic: c for c in reader.connections}
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        messages = {topic: [] for topic in connections}
        for connection, log_time, raw in reader.messages():
            messages[connection.topic].append(
                (log_time, store.deserialize_cdr(raw, connection.msgtype)))
    return connections, messages


@pytest.fixture(scope='module')
def demo():
    params = load_params()
    config = load_trajectory_config()
    return params, config, sample_trajectory(config.plan(), params, config.rate_hz)


# --- message definitions ------------------------------------------------------------------


def test_definitions_hold_every_type_they_use_once():
    text = message_definition('sensor_msgs/msg/JointState')
    sections = text.split('=' * 80 + '\n')
    assert 'float64[] position' in sections[0]
    assert [section.splitlines()[0] for section in sections[1:]] == [
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    text = message_definition('visualization_msgs/msg/MarkerArray')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(headers) == len(set(headers))
    assert {'MSG: visualization_msgs/Marker', 'MSG: geometry_msgs/Point',
            'MSG: std_msgs/ColorRGBA'} <= set(headers)


def test_inner_messages_of_services_and_actions():
    response = own_text('manip_design/srv/PlanTrajectory_Response')
    assert 'uint8 OUTSIDE_LIMITS=7' in response and 'geometry_msgs/Point[]' not in response
    request = own_text('manip_design/srv/PlanTrajectory_Request')
    assert 'geometry_msgs/Point[<=1024] points' in request
    result = message_definition('manip_design/action/OptimiseDesign_Result')
    assert 'MSG: manip_design/Design' in result
    with pytest.raises(InputError, match='no definition'):
        own_text('manip_design/msg/NoSuchMessage')
    with pytest.raises(InputError, match='package/kind/Name'):
        message_definition('JointState')


def test_used_types_read_fields_not_constants():
    text = ('# a comment\nuint8 CODE=3\nstring NAME="a # b"\nHeader header\n'
            'geometry_msgs/Point[] points\nDesign[<=4] some\nstring<=8 short\n'
            'float64[2] pair\nbool flag true\n')
    assert used_types(text, 'pkg') == ['pkg/msg/Header', 'geometry_msgs/msg/Point',
                                       'pkg/msg/Design']


# --- the writer, read back by rosbags --------------------------------------------------------


def test_written_bag_reads_back_with_an_independent_reader(tmp_path, demo):
    params, config, samples = demo
    path = tmp_path / 'demo.mcap'
    stamp = conversions.duration_msg(0.0)
    with open(path, 'wb') as stream:
        writer = BagWriter(stream, 'test')
        states = writer.add_topic('/manip_design/joint_states', 'sensor_msgs/msg/JointState')
        description = writer.add_topic('/manip_design/robot_description', 'std_msgs/msg/String',
                                       qos_profiles_yaml([LATCHED_QOS]))
        frames = conversions.stream_frames(samples)
        for index, t_s in enumerate(samples.t_s):
            time_ns = int(round(t_s * 1e9)) + 1
            msg = conversions.joint_state(frames, index, stamp)
            writer.write(states, serialize_message(msg), time_ns, time_ns, index)
        text = robot_description(params.design, params.mass, params.criterion)
        writer.write(description, serialize_message(conversions.robot_description_msg(text)),
                     1, 1)
        writer.finish()
    connections, messages = read_bag(path)
    assert {topic: c.msgtype for topic, c in connections.items()} == {
        '/manip_design/joint_states': 'sensor_msgs/msg/JointState',
        '/manip_design/robot_description': 'std_msgs/msg/String'}
    qos = connections['/manip_design/robot_description'].ext.offered_qos_profiles[0]
    assert (qos.durability.name, qos.reliability.name, qos.depth) == (
        'TRANSIENT_LOCAL', 'RELIABLE', 1)
    decoded = [msg for _, msg in messages['/manip_design/joint_states']]
    assert len(decoded) == len(samples.t_s)
    np.testing.assert_array_equal([msg.position[:2] for msg in decoded], samples.q_active)
    np.testing.assert_array_equal([msg.position[2:] for msg in decoded], samples.q_passive)
    np.testing.assert_array_equal([msg.effort[:2] for msg in decoded], samples.tau_nm)
    assert messages['/manip_design/robot_description'][0][1].data == text
    summary = bag_summary(path)
    assert summary.profile == 'ros2' and summary.message_count == len(samples.t_s) + 1


# --- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize('duration', [0.0, -1.0, float('nan'), float('inf'), True, '3'])
def test_durations_must_be_positive_and_finite(duration):
    with pytest.raises(ParameterError, match='duration'):
        check_duration(duration)


def test_outputs_must_be_new_files_in_existing_folders(tmp_path):
    existing = tmp_path / 'old.mcap'
    existing.write_bytes(b'')
    with pytest.raises(InputError, match='exists'):
        check_output(existing)
    with pytest.raises(InputError, match='does not exist'):
        check_output(tmp_path / 'missing' / 'new.mcap')
    assert check_output(tmp_path / 'new.mcap') == tmp_path / 'new.mcap'


@pytest.mark.parametrize('argv', [
    ['--duration', '0'], ['--duration', '-2'], ['--duration', 'nan'], ['--duration', 'inf'],
    ['--duration', 'soon'],
])
def test_record_refuses_a_bad_duration(capsys, tmp_path, argv):
    out = tmp_path / 'bag.mcap'
    code, printed, error = run(capsys, 'record', '--out', out, *argv)
    assert code == 2 and printed == '' and len(error.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('out', ['/proc/manip_design_test.mcap', '/nonexistent/dir/bag.mcap'])
def test_record_refuses_an_unwritable_path(capsys, out):
    code, printed, error = run(capsys, 'record', '--out', out, '--duration', '1')
    assert code == 2 and printed == '' and len(error.splitlines()) == 1
    assert 'cannot write' in error
    assert not Path(out).exists()


def test_a_topic_that_never_appears_leaves_no_file(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    out = tmp_path / 'bag.mcap'
    code, printed, error = run(capsys, 'record', '--out', out, '--duration', '1',
                               '--topic', 'no_such_topic', '--wait', '0.3')
    assert code == 2 and len(error.splitlines()) == 1 and 'no_such_topic' in error
    assert list(tmp_path.iterdir()) == []  # no file, no temporary


def test_bag_info_of_what_is_not_a_finished_bag(capsys, tmp_path):
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(b'\x89MCAP0\r\n' + bytes(40))
    code, _, error = run(capsys, 'bag-info', broken)
    assert code == 2 and len(error.splitlines()) == 1
    with pytest.raises(InputError):
        bag_summary(tmp_path / 'missing.mcap')


def test_bag_info_of_an_empty_file_says_why(capsys, tmp_path):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    code, _, error = run(capsys, 'bag-info', empty)
    # It ended at a colon: the reader's error had no text.
    assert code == 2 and error.strip().endswith('is not a readable MCAP file: EndOfFile')


@pytest.mark.slow
@pytest.mark.usefixtures('private_ros_domain')
def test_a_recorder_killed_by_sigkill_leaves_no_file(tmp_path):
    out = tmp_path / 'killed.mcap'
    # It waits for a suite that does not run: killed while its file is open.
    recorder = subprocess.Popen(CLI + ['record', '--out', str(out), '--wait', '30'],
                                env=node_environment(), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
    try:
        time.sleep(3.0)
        assert recorder.poll() is None, recorder.communicate()
    finally:
        recorder.kill()
        recorder.wait()
    assert list(tmp_path.iterdir()) == []


def test_default_topics_are_those_of_the_namespace():
    assert default_topic('/manip_design/joint_states')
    assert default_topic('/cell1/joint_states', '/cell1')
    assert default_topic('/diagnostics', '/cell1')
    assert not default_topic('/manip_design/joint_states', '/cell1')
    assert not default_topic('/cell10/joint_states', '/cell1')
    assert not default_topic('/cell1/optimise_design/_action/status', '/cell1')


# --- recording a running node --------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.serial
@pytest.mark.usefixtures('private_ros_domain')
def test_record_a_cycle_of_the_running_node(tmp_path):
    trajectory_file = tmp_path / 'short.yaml'
    trajectory_file.write_text(yaml.safe_dump(SHORT_PATH))
    out = tmp_path / 'cycle.mcap'
    log = open(tmp_path / 'node.log', 'wb')
    node = start_node('trajectory', {'trajectory_file': str(trajectory_file), 'loop': False,
                                     'autostart': False}, stdout=log, stderr=subprocess.STDOUT)
    recorder = None
    try:
        with RosClient() as client:
            recorder = subprocess.Popen(
                CLI + ['record', '--out', str(out), '--duration', str(RECORD_S)],
                env=node_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                text=True)
            topic = '/manip_design/joint_states'
            deadline = time.monotonic() + START_DEADLINE_S
            while client.node.count_subscribers(topic) < 1:
                assert time.monotonic() < deadline, 'the recorder did not subscribe'
                assert recorder.poll() is None, recorder.communicate()
                time.sleep(0.05)
            # Every default topic is subscribed once the stream's is.
            time.sleep(0.5)
            # The stream starts from its first sample when the node is activated.
            for label in ('configure', 'activate'):
                assert client.call(ChangeState, 'trajectory/change_state', ChangeState.Request(
                    transition=Transition(label=label)), START_DEADLINE_S).success
            printed, errors = recorder.communicate(timeout=RECORD_S + START_DEADLINE_S)
        assert recorder.returncode == 0, errors
    finally:
        if recorder is not None and recorder.poll() is None:
            recorder.kill()
        stop_processes([node], STOP_DEADLINE_S)
        log.close()
    assert sorted(path.name for path in tmp_path.iterdir()) == [
        'cycle.mcap', 'node.log', 'short.yaml']
    assert '/manip_design/joint_states' in printed

    params = load_params()
    config = load_trajectory_config(str(trajectory_file))
    samples = sample_trajectory(config.plan(), params, config.rate_hz)
    connections, messages = read_bag(out)
    types = {topic: connection.msgtype for topic, connection in connections.items()}
    assert types['/manip_design/joint_states'] == 'sensor_msgs/msg/JointState'
    assert types['/manip_design/end_effector'] == 'geometry_msgs/msg/PointStamped'
    assert types['/manip_design/robot_description'] == 'std_msgs/msg/String'
    assert types['/manip_design/markers'] == 'visualization_msgs/msg/MarkerArray'
    assert types['/manip_design/joint_trajectory'] == 'trajectory_msgs/msg/JointTrajectory'
    # One cycle in real time: from its first sample to its last, in order (a tick a loaded
    # machine missed is skipped, never played late); the latched topics once each.
    states = [msg for _, msg in messages['/manip_design/joint_states']]
    indices = [int(np.argmin(np.linalg.norm(samples.q_active - msg.position[:2], axis=1)))
               for msg in states]
    assert len(samples.t_s) == 51
    assert indices[0] == 0 and indices[-1] == 50 and np.all(np.diff(indices) > 0)
    assert len(messages['/manip_design/end_effector']) == len(states)
    assert len(messages['/manip_design/robot_description']) == 1
    assert len(messages['/manip_design/joint_trajectory']) == 1
    assert len(messages['/manip_design/markers']) >= 1
    np.testing.assert_array_equal([msg.position[:2] for msg in states],
                                  samples.q_active[indices])
    np.testing.assert_array_equal([msg.position[2:] for msg in states],
                                  samples.q_passive[indices])
    np.testing.assert_array_equal([msg.effort[:2] for msg in states], samples.tau_nm[indices])
    np.testing.assert_array_equal([msg.effort[2:] for msg in states], 0.0)
    np.testing.assert_array_equal(
        [[msg.point.x, msg.point.y] for _, msg in messages['/manip_design/end_effector']],
        samples.x_ee[indices])
    assert messages['/manip_design/robot_description'][0][1].data == robot_description(
        params.design, params.mass, params.criterion)
    times = [log_time for log_time, _ in messages['/manip_design/joint_states']]
    assert times == sorted(times)
    summary = bag_summary(out)
    assert summary.profile == 'ros2'
    assert {topic.name: topic.count for topic in summary.topics}[
        '/manip_design/joint_states'] == len(states)


def test_record_in_process_needs_its_topics(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    with pytest.raises(ClientTimeout, match='within'):
        record(tmp_path / 'bag.mcap', 1.0, ['/nothing'], wait_s=0.2)
    assert list(tmp_path.iterdir()) == []
