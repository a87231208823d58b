"""The trajectory node in-process: the stream against the core, one-shot, design switches."""

import threading
import time

from builtin_interfaces.msg import Time
from conftest import arm
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import SpinThread
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
import yaml

from manip_design.mechanisms.dynamics import idm
from manip_design.mechanisms.registry import load_mechanism
from manip_design.model.dynamics import inverse_dynamics
from manip_design.model.kinematics import dgm, PASSIVE_JACOBIAN
from manip_design.model.params import Design, load_params
from manip_design.motion.mechanism_trajectory import checked_mechanism_trajectory
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.msg import OptimisationResult
from manip_design.ros import conversions
from manip_design.ros.trajectory_node import tick_due, TrajectoryNode
from manip_design.srv import PlanTrajectory

PREFIX = '/manip_design/'
JOINT_NAMES = ['q1', 'q2', 'q3', 'q1b', 'q2b', 'q3b', 'q4b']
NOMINAL = Design()
OPTIMUM = Design(0.62, 0.46, 0.28, 0.15, -0.1)
# Reaches no point of the path below: its links are 0.66 m long together.
SHORT_L1 = Design(0.2, 0.46, 0.28, 0.15, -0.1)
MASS = load_params().mass
# A 0.01 m hop at the far top of the workspace: a 0.2 s cycle, 51 samples at 250 Hz.
SHORT_PATH = {'points': [[-0.85, 0.60], [-0.84, 0.60]], 'rate': 250.0}
# Deep enough that the listener never drops a sample of a test's window.
LISTEN_DEPTH = 2000
DEADLINE_S = 10.0
POLL_S = 0.005
# The stream copies float64 values: a sample matches its message to the last bit.
MATCH_TOLERANCE = 1e-12
# Effort against the core's inverse dynamics: different summation orders only.
EFFORT_RTOL = 1e-9
# The machine is noisy: counts and mean periods need only be right within this factor.
RATE_FACTOR = 2.0
RESULT_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)


class StreamHarness:
    """The node under test and a listener in a private context, spun in a thread."""

    def __init__(self, **parameters):
        self.context = rclpy.Context()
        # The node's namespace, as the launch file gives it.
        rclpy.init(context=self.context, args=['test', '--ros-args', '-r', '__ns:=/manip_design'])
        self.listener = rclpy.create_node('trajectory_listener', context=self.context)
        self.joint_states, self.points = [], []
        self.listener.create_subscription(JointState, PREFIX + 'joint_states',
                                          self.joint_states.append, LISTEN_DEPTH)
        self.listener.create_subscription(PointStamped, PREFIX + 'end_effector',
                                          self.points.append, LISTEN_DEPTH)
        self.results = self.listener.create_publisher(
            OptimisationResult, PREFIX + 'optimised_design', RESULT_QOS)
        self.diagnostics = []
        self.listener.create_subscription(DiagnosticArray, '/diagnostics',
                                          self.diagnostics.append, 10)
        self.restart_client = self.listener.create_client(Trigger,
                                                          PREFIX + 'restart_trajectory')
        self.change_state = self.listener.create_client(ChangeState,
                                                        PREFIX + 'trajectory/change_state')
        self.node = TrajectoryNode(context=self.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        # rclpy's MultiThreadedExecutor takes a whole core and falls far behind a 200 Hz
        # subscription here; the node streams from a thread of its own either way.
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in (self.node, self.listener):
            self.executor.add_node(node)
        self.spinning = SpinThread(self.executor)

    def wait_until(self, done, deadline_s=DEADLINE_S):
        """Poll done() until it holds; fail after deadline_s."""
        deadline = time.monotonic() + deadline_s
        while not done():
            assert time.monotonic() < deadline, 'timed out'
            time.sleep(POLL_S)

    def wait_for_listener(self):
        """Wait until the node's stream reaches the listener."""
        self.wait_until(lambda: self.node.count_subscribers(PREFIX + 'joint_states') > 0)

    def restart(self):
        """Call restart_trajectory and return its response."""
        self.wait_until(self.restart_client.service_is_ready)
        future = self.restart_client.call_async(Trigger.Request())
        self.wait_until(future.done)
        return future.result()

    def transition(self, label):
        """Ask for a lifecycle transition by its label; return whether it succeeded."""
        self.wait_until(self.change_state.service_is_ready)
        future = self.change_state.call_async(
            ChangeState.Request(transition=Transition(label=label)))
        self.wait_until(future.done)
        return future.result().success

    def activate(self):
        """Configure and activate a node started with autostart false."""
        assert self.transition('configure') and self.transition('activate')

    def publish_result(self, design, complete=True):
        """Publish an optimiser outcome for `design` (a Design or xi) on optimised_design."""
        self.wait_until(lambda: self.results.get_subscription_count() > 0)
        result = OptimisationResult(complete=complete, method='brute',
                                    design=conversions.design_to_msg(design))
        self.results.publish(result)

    def stream_status(self, accept=lambda status: True):
        """Wait for the node's stream status on /diagnostics for which accept() holds."""
        def found():
            return [status for array in list(self.diagnostics) for status in array.status
                    if status.name == 'manip_design/trajectory: stream' and accept(status)]
        self.wait_until(found, DEADLINE_S)
        return found()[-1]

    def close(self):
        """Stop spinning, destroy the nodes, shut the context down."""
        self.spinning.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        self.listener.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def harness(monkeypatch):
    """Return a factory of StreamHarness; every harness is closed after the test."""
    # In-process tests: nothing leaves the process.
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    made = []

    def make(**parameters):
        made.append(StreamHarness(**parameters))
        return made[-1]

    yield make
    for one in made:
        one.close()


@pytest.fixture
def short_path_file(tmp_path):
    """A trajectory file with the short path."""
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump(SHORT_PATH))
    return str(path)


def core_samples(design, rate_hz, trajectory_file=None):
    """The core's samples of the trajectory for `design`."""
    plan = load_trajectory_config(trajectory_file).plan()
    return sample_trajectory(plan, load_params().with_design(design), rate_hz)


def sample_index(samples, msg):
    """Return the index of the sample at the message's active joints, or None."""
    distances = np.linalg.norm(samples.q_active - np.asarray(msg.position[:2]), axis=1)
    index = int(np.argmin(distances))
    return index if distances[index] < MATCH_TOLERANCE else None


def check_against_core(msg, samples, index, design):
    """Assert that a JointState is sample `index`, torques from the core's dynamics."""
    assert list(msg.name) == JOINT_NAMES
    assert len(msg.position) == len(msg.velocity) == len(msg.effort) == len(JOINT_NAMES)
    q, qd = np.asarray(msg.position[:2]), np.asarray(msg.velocity[:2])
    np.testing.assert_allclose(msg.position[2:], samples.q_passive[index],
                               atol=MATCH_TOLERANCE)
    np.testing.assert_allclose(qd, samples.qd_active[index], atol=MATCH_TOLERANCE)
    np.testing.assert_allclose(msg.velocity[2:], PASSIVE_JACOBIAN @ qd, atol=MATCH_TOLERANCE)
    tau = inverse_dynamics(*arm(design, MASS), q, qd, samples.qdd_active[index])
    np.testing.assert_allclose(msg.effort[:2], tau, rtol=EFFORT_RTOL)
    assert list(msg.effort[2:]) == [0.0] * 5


def stamp_s(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def check_stamps(messages, indices, samples):
    """Assert that within one cycle each message is stamped with its sample's time (1 ns)."""
    first_ns, first_t = stamp_ns(messages[0]), samples.t_s[indices[0]]
    for msg, index in zip(messages, indices):
        assert abs(stamp_ns(msg) - first_ns - round((samples.t_s[index] - first_t) * 1e9)) <= 1


def classify(messages, samples_by_design):
    """Return (design, index) of each message; each must match one design's samples."""
    labels = []
    for msg in messages:
        matches = [(design, sample_index(samples, msg))
                   for design, samples in samples_by_design.items()]
        matches = [(design, index) for design, index in matches if index is not None]
        assert len(matches) == 1, f'{list(msg.position)} matches {len(matches)} designs'
        labels.append(matches[0])
    return labels


def test_conversions_of_a_sample():
    samples = core_samples(NOMINAL, 100.0)
    index = 123
    stamp = Time(sec=17, nanosec=250)
    frames = conversions.stream_frames(samples)
    assert len(frames) == len(samples.t_s)
    assert frames.t_ns[index] == round(samples.t_s[index] * 1e9)
    msg = conversions.joint_state(frames, index, stamp)
    check_against_core(msg, samples, index, NOMINAL)
    assert msg.header.stamp == stamp
    assert conversions.stamp_of(17_000_000_250) == stamp
    point = conversions.end_effector_point(frames, index, stamp)
    assert point.header.frame_id == 'base'
    assert point.header.stamp == stamp
    np.testing.assert_allclose([point.point.x, point.point.y, point.point.z],
                               [*dgm(msg.position[:2], NOMINAL), 0.0], atol=MATCH_TOLERANCE)


def test_the_tick_due_is_the_latest_whose_time_has_come():
    assert tick_due(1.0, 0.01, 1.0) == 0
    assert tick_due(1.0, 0.01, 1.0099) == 0
    # On time to the float: 1.0 + 3 x 0.01 is 1.0299999999999998.
    assert tick_due(1.0, 0.01, 1.03) == 3
    # 35 ms late: ticks 1 to 2 were missed, tick 3 is published for its own time.
    assert tick_due(1.0, 0.01, 1.035) == 3


def test_stream_matches_the_core(harness):
    rate_hz = 200.0
    ros = harness(rate_hz=rate_hz, autostart=False)
    assert ros.node.get_parameter('loop').value is True
    assert not ros.node.set_parameters_atomically(
        [Parameter('rate_hz', value=50.0)]).successful
    ros.wait_for_listener()
    time.sleep(0.2)
    assert ros.joint_states == [], 'autostart false must wait for the activation'
    assert not ros.restart().success, 'an unconfigured node does not stream'

    ros.activate()
    started = time.monotonic()
    window_s = 1.0
    time.sleep(window_s)
    elapsed_s = time.monotonic() - started
    messages, points = list(ros.joint_states), list(ros.points)

    expected = rate_hz * elapsed_s
    assert expected / RATE_FACTOR <= len(messages) <= expected * RATE_FACTOR
    mean_period_s = (stamp_s(messages[-1]) - stamp_s(messages[0])) / (len(messages) - 1)
    assert 1.0 / (RATE_FACTOR * rate_hz) <= mean_period_s <= RATE_FACTOR / rate_hz

    samples = core_samples(NOMINAL, rate_hz)
    indices = [sample_index(samples, msg) for msg in messages]
    # The stream plays the motion in real time from its first sample: each message is the
    # sample of its stamp, and a tick the machine missed is skipped, never played late.
    assert indices[0] == 0
    assert np.all(np.diff(indices) >= 1)
    check_stamps(messages, indices, samples)
    for msg, index in zip(messages, indices):
        check_against_core(msg, samples, index, NOMINAL)

    by_stamp = {(p.header.stamp.sec, p.header.stamp.nanosec): p for p in points}
    paired = [(msg, by_stamp.get((msg.header.stamp.sec, msg.header.stamp.nanosec)))
              for msg in messages]
    paired = [(msg, point) for msg, point in paired if point is not None]
    # The window may close between a joint state and its point.
    assert len(paired) >= len(messages) - 1
    for msg, point in paired:
        assert point.header.frame_id == 'base'
        np.testing.assert_allclose([point.point.x, point.point.y],
                                   dgm(msg.position[:2], NOMINAL), atol=MATCH_TOLERANCE)


def test_one_shot_stops_after_one_cycle(harness, short_path_file):
    ros = harness(trajectory_file=short_path_file, loop=False, autostart=False)
    rate_hz = ros.node.get_parameter('rate_hz').value
    assert rate_hz == SHORT_PATH['rate'], "rate_hz defaults to the trajectory file's rate"
    samples = core_samples(NOMINAL, rate_hz, short_path_file)
    cycle = len(samples.t_s)
    ros.wait_for_listener()

    def ends():
        return [k for k, msg in enumerate(ros.joint_states)
                if sample_index(samples, msg) == cycle - 1]

    for cycles in (1, 2):
        if cycles == 1:
            ros.activate()
        else:
            assert ros.restart().success
        ros.wait_until(lambda: len(ends()) >= cycles)
        # Half a cycle more: nothing comes after the last sample.
        time.sleep(0.5 * cycle / rate_hz + 0.1)
        assert ends()[-1] == len(ros.joint_states) - 1
    first_end = ends()[0]
    for messages in (ros.joint_states[:first_end + 1], ros.joint_states[first_end + 1:]):
        indices = [sample_index(samples, msg) for msg in messages]
        # From the first sample to the last, in real time: a tick the machine missed is
        # skipped, never played later.
        assert indices[0] == 0 and indices[-1] == cycle - 1
        assert np.all(np.diff(indices) >= 1)
        check_stamps(messages, indices, samples)
    last = ros.joint_states[first_end]
    check_against_core(last, samples, cycle - 1, NOMINAL)
    np.testing.assert_allclose(last.velocity, 0.0, atol=MATCH_TOLERANCE)


def test_switch_to_an_optimised_design_at_the_next_cycle(harness, short_path_file):
    ros = harness(trajectory_file=short_path_file)
    rate_hz = SHORT_PATH['rate']
    samples = {design: core_samples(design, rate_hz, short_path_file)
               for design in (NOMINAL, OPTIMUM)}
    cycle = len(samples[NOMINAL].t_s)
    ros.wait_until(lambda: len(ros.joint_states) >= cycle // 2)
    ros.publish_result(OPTIMUM)
    ros.wait_until(lambda: sum(sample_index(samples[OPTIMUM], msg) is not None
                               for msg in ros.joint_states) >= 0.8 * cycle)
    labels = classify(list(ros.joint_states), samples)

    designs = [design for design, _ in labels]
    switch = designs.index(OPTIMUM)
    assert switch > 0
    assert designs[switch:] == [OPTIMUM] * (len(designs) - switch), 'one switch, no return'
    # The old cycle ends on its last sample; the new one starts on its first.
    assert labels[switch - 1] == (NOMINAL, cycle - 1)
    assert labels[switch] == (OPTIMUM, 0)
    for msg, (design, index) in zip(ros.joint_states, labels):
        check_against_core(msg, samples[design], index, design)
    # The check means something: at every sample the two designs' torques differ by more
    # than 60 N m at q1 and 20 N m at q2.
    gap_nm = np.min(np.abs(samples[OPTIMUM].tau_nm - samples[NOMINAL].tau_nm), axis=0)
    assert np.all(gap_nm > [60.0, 20.0])
    assert ros.node.get_parameter('design.l1').value == pytest.approx(OPTIMUM.L1)
    assert ros.node.get_parameter('design.alpha').value == pytest.approx(OPTIMUM.alpha)


def test_unusable_designs_are_refused(harness, short_path_file):
    ros = harness(trajectory_file=short_path_file)
    rate_hz = SHORT_PATH['rate']
    samples = {design: core_samples(design, rate_hz, short_path_file)
               for design in (NOMINAL, OPTIMUM)}
    two_cycles_s = 2.0 * len(samples[NOMINAL].t_s) / rate_hz
    ros.wait_until(lambda: len(ros.joint_states) > 0)

    refused = ros.node.set_parameters_atomically([Parameter('design.l1', value=SHORT_L1.L1)])
    assert not refused.successful
    assert 'is out of reach' in refused.reason
    # A design that is no mechanism at all (L1 < 0), then one that cannot reach the path;
    # the subscription keeps one result, so the node takes each before the next comes.
    ros.publish_result([-0.5, 0.46, 0.28, 0.15, -0.1])
    time.sleep(two_cycles_s)
    ros.publish_result(SHORT_L1)
    time.sleep(two_cycles_s)
    # A cancelled optimisation's best design is not followed.
    ros.publish_result(OPTIMUM, complete=False)
    time.sleep(two_cycles_s)
    assert ros.node.set_parameters_atomically(
        [Parameter('follow_optimiser', value=False)]).successful
    ros.publish_result(OPTIMUM)
    time.sleep(two_cycles_s)
    before = len(ros.joint_states)
    assert ros.node.get_parameter('design.l1').value == NOMINAL.L1
    assert {design for design, _ in classify(ros.joint_states[:before], samples)} == {NOMINAL}

    # A design change through the parameters that can follow the path is taken.
    accepted = ros.node.set_parameters_atomically(
        [Parameter(f'design.{name.lower()}', value=float(getattr(OPTIMUM, name)))
         for name in ('L1', 'L2', 'L3', 'alpha')])
    assert accepted.successful
    ros.wait_until(lambda: sample_index(samples[OPTIMUM], ros.joint_states[-1]) is not None)
    labels = classify(list(ros.joint_states), samples)
    switch = [design for design, _ in labels].index(OPTIMUM)
    assert switch >= before
    assert labels[switch] == (OPTIMUM, 0)


def values_of(status):
    return {pair.key: pair.value for pair in status.values}


def test_a_stall_skips_ticks_and_never_slows_the_motion(harness, monkeypatch):
    rate_hz, stall_s = 200.0, 0.1
    ros = harness(rate_hz=rate_hz)
    ros.wait_until(lambda: len(ros.joint_states) >= 40)
    stalled = threading.Event()
    publish = conversions.joint_state

    def once_late(*args):
        # The stream thread stops as a loaded process would, in the middle of a cycle.
        if not stalled.is_set():
            stalled.set()
            time.sleep(stall_s)
        return publish(*args)

    monkeypatch.setattr(conversions, 'joint_state', once_late)
    ros.wait_until(stalled.is_set)
    count = len(ros.joint_states)
    ros.wait_until(lambda: len(ros.joint_states) >= count + 60)
    monkeypatch.undo()
    messages = list(ros.joint_states)
    samples = core_samples(NOMINAL, rate_hz)
    indices = [sample_index(samples, msg) for msg in messages]
    steps = np.diff(indices)
    # A jump over the stalled ticks: the sample after the stall is that of its real time,
    # stamped with that time, and the motion went on from there.
    assert np.all(steps >= 1)
    assert steps.max() >= 0.8 * stall_s * rate_hz
    check_stamps(messages, indices, samples)
    status = ros.stream_status(lambda s: int(values_of(s)['ticks skipped in all']) >= 15)
    assert int(values_of(status)['ticks skipped in all']) >= int(np.sum(steps - 1)) - 2


def test_an_infeasible_optimised_design_is_refused_and_reported(harness):
    ros = harness()
    ros.wait_until(lambda: len(ros.joint_states) > 0)
    # A loaded machine may miss ticks in a window (WARN): one window at the rate is enough.
    healthy = ros.stream_status(lambda s: s.level == DiagnosticStatus.OK)
    values = values_of(healthy)
    assert float(values['rate achieved (Hz)']) >= 90.0
    assert values['rate requested (Hz)'] == '100'
    assert values['design'] == str(NOMINAL.xi.tolist())
    assert values['design feasible'] == 'true'
    assert values['last error'] == 'none'
    # The result: a brute force over L3 around alpha = 1.2 "succeeded" with
    # feasible false, and the node streamed this design, whose path breaks the angle limits
    # on 188 of its 476 samples.
    infeasible = Design(0.6, 0.5, 0.14, 0.15, 1.2)
    assert np.sum(core_samples(infeasible, 100.0).angle_margin < 0.0) == 188
    ros.publish_result(infeasible)
    status = ros.stream_status(lambda s: 'angle limits' in s.message)
    assert status.level == DiagnosticStatus.WARN
    assert 'segment 2' in values_of(status)['last refused design']
    assert values_of(status)['design'] == str(NOMINAL.xi.tolist())
    assert ros.node.get_parameter('design.alpha').value == 0.0
    samples = core_samples(NOMINAL, 100.0)
    count = len(ros.joint_states)
    ros.wait_until(lambda: len(ros.joint_states) >= count + 20)
    assert all(sample_index(samples, msg) is not None for msg in ros.joint_states[count:])


def test_the_rate_is_bounded(harness):
    ros = harness(autostart=False)
    [descriptor] = ros.node.describe_parameters(['rate_hz'])
    assert descriptor.floating_point_range[0].to_value == 1000.0
    assert descriptor.read_only


# --- a declared mechanism: the five-bar on the generic path ---------------------------------

FIVE_BAR_OPTIMUM = (0.38, 0.7, 0.38, 0.7, 0.2)


def five_bar_samples(xi, trajectory_file):
    """The core's checked samples of the five-bar along the trajectory file's path."""
    config = load_trajectory_config(trajectory_file)
    return checked_mechanism_trajectory(load_mechanism('five-bar'), xi, config.plan(),
                                        config.rate_hz)


def five_bar_index(motion, msg):
    """Return the index of the sample at the message's positions (file order), or None."""
    mechanism = load_mechanism('five-bar')
    q = np.asarray(msg.position)
    distances = np.linalg.norm(motion.samples.q_active - q[mechanism.active], axis=1)
    index = int(np.argmin(distances))
    return index if distances[index] < MATCH_TOLERANCE else None


def test_a_five_bar_streams_its_joints_with_the_generic_torques(harness, short_path_file):
    ros = harness(mechanism='five-bar', trajectory_file=short_path_file)
    mechanism = load_mechanism('five-bar')
    xi = np.array(mechanism.spec.nominal)
    motion = five_bar_samples(xi, short_path_file)
    ros.wait_until(lambda: len(ros.joint_states) >= 10)
    for msg in list(ros.joint_states)[:10]:
        assert list(msg.name) == ['q1', 't1', 'q2', 't2']
        index = five_bar_index(motion, msg)
        assert index is not None
        q, qd = np.asarray(msg.position), np.asarray(msg.velocity)
        np.testing.assert_allclose(q[mechanism.passive], motion.samples.q_passive[index],
                                   atol=MATCH_TOLERANCE)
        # Torques and passive rates from the generic IDM at the message's own joints.
        configuration = mechanism.solve_passive(xi[None], q[mechanism.active][:, None])
        qdd = motion.samples.qdd_active[index][:, None]
        tau, _ = idm(mechanism, mechanism.values(xi[None]), configuration.q, configuration.H,
                     configuration.jacobian, qd[mechanism.active][:, None], qdd)
        np.testing.assert_allclose(np.asarray(msg.effort)[mechanism.active], tau[:, 0],
                                   rtol=EFFORT_RTOL)
        assert list(np.asarray(msg.effort)[mechanism.passive]) == [0.0, 0.0]
        np.testing.assert_allclose(qd, configuration.H[..., 0] @ qd[mechanism.active],
                                   atol=1e-9)
    status = ros.stream_status()
    values = {item.key: item.value for item in status.values}
    assert values['design'] == str(xi.tolist()) and values['inertia'] == 'declared'
    # The pallet loader's visualisation topics stay silent; plan_trajectory plans the five-bar.
    client = ros.listener.create_client(PlanTrajectory, PREFIX + 'plan_trajectory')
    ros.wait_until(client.service_is_ready)
    future = client.call_async(PlanTrajectory.Request())
    ros.wait_until(future.done)
    plan = future.result()
    assert plan.code == PlanTrajectory.Response.SUCCESS, plan.message
    assert list(plan.trajectory.joint_names) == ['q1', 'q2']
    np.testing.assert_allclose(plan.peak_tau, motion.samples.peak_tau_nm, rtol=1e-12)


def test_a_five_bar_follows_its_optimiser_and_refuses_other_designs(harness, short_path_file):
    ros = harness(mechanism='five-bar', trajectory_file=short_path_file)
    mechanism = load_mechanism('five-bar')
    motion = five_bar_samples(FIVE_BAR_OPTIMUM, short_path_file)
    ros.wait_until(lambda: len(ros.joint_states) >= 5)
    ros.wait_until(lambda: ros.results.get_subscription_count() > 0)
    ros.results.publish(OptimisationResult(
        complete=True, method='brute', design=conversions.mechanism_design_msg(
            mechanism, FIVE_BAR_OPTIMUM)))
    ros.wait_until(lambda: any(five_bar_index(motion, msg) is not None
                               for msg in list(ros.joint_states)))
    ros.publish_result(OPTIMUM)
    status = ros.stream_status(lambda status: 'this node serves five-bar' in status.message)
    assert status.level == DiagnosticStatus.WARN


def test_a_five_bar_whose_path_is_out_of_reach_fails_configure(harness, short_path_file):
    ros = harness(mechanism='five-bar', trajectory_file=short_path_file, autostart=False,
                  **{'design.xi': [0.3, 0.3, 0.3, 0.3, 0.2]})
    assert not ros.transition('configure')
    assert 'outside the reach of five-bar' in str(ros.node.configure_error)
    assert ros.node.lifecycle_state == 'unconfigured'


def test_design_xi_sets_the_pallet_loaders_design_or_fails_configure(harness, short_path_file):
    ros = harness(trajectory_file=short_path_file, **{'design.xi': list(OPTIMUM.xi)})
    assert ros.node.get_parameter('design.l1').value == pytest.approx(OPTIMUM.L1)
    refused = harness(trajectory_file=short_path_file, autostart=False,
                      **{'design.xi': list(SHORT_L1.xi)})
    assert not refused.transition('configure')
    assert 'design.xi' in str(refused.node.configure_error)
