"""The arm visible and drivable: JointTrajectory, markers, the planning service, the node's
robot_description. Conversions without rclpy.init(), then the trajectory node in-process."""

from pathlib import Path
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_helpers import SpinThread
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray
import yaml

from manip_design.criteria.criterion import evaluate_design
from manip_design.errors import AngleLimitError, ParameterError, SegmentUnreachableError
from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.registry import load_mechanism
from manip_design.mechanisms.urdf import mechanism_description
from manip_design.model.kinematics import dgm
from manip_design.model.params import Design, load_params
from manip_design.model.urdf import base_link_points, robot_description
from manip_design.motion.mechanism_trajectory import checked_mechanism_trajectory
from manip_design.motion.planning import checked_trajectory
from manip_design.motion.trajectory import (
    load_trajectory_config, plan_trajectory, sample_trajectory)
from manip_design.report.mechanism_scene import mechanism_scene
from manip_design.report.scene import (
    arm_scene, criterion_colours, PENALISED_RGBA, UNREACHABLE_RGBA)
from manip_design.ros import conversions
from manip_design.ros.conversions import RequestError, ResultCode
from manip_design.ros.names import DESCRIPTION_TOPIC, LATCHED_QOS, MARKER_TOPIC
from manip_design.ros.trajectory_node import TrajectoryNode
from manip_design.srv import PlanTrajectory

PREFIX = '/manip_design/'
NOMINAL = Design()
OPTIMUM = Design(0.62, 0.46, 0.28, 0.15, -0.1)
# A 0.01 m hop at the far top of the workspace: a 0.2 s cycle at 250 Hz.
SHORT_PATH = {'points': [[-0.85, 0.60], [-0.84, 0.60]], 'rate': 250.0}
# A path that ends out of reach on its second segment, one that crosses the angle limits
# low at the near side of the workspace on its first.
OUT_OF_REACH = [[-0.85, 0.25], [-0.85, 0.6], [-0.85, 1.6]]
OUTSIDE_LIMITS = [[-0.5, 0.4], [-0.1, 0.05]]
DEADLINE_S = 10.0
POLL_S = 0.005
HALF_NANOSECOND_S = 0.5e-9


@pytest.fixture(scope='module')
def params():
    return load_params()


@pytest.fixture(scope='module')
def demo(params):
    config = load_trajectory_config()
    return config, sample_trajectory(config.plan(), params, config.rate_hz)


# --- conversions, without rclpy.init() ------------------------------------------------------


def assert_same_samples(arrays, samples):
    """A JointTrajectory read back holds the trajectory module's samples, every point."""
    np.testing.assert_allclose(arrays.t_s, samples.t_s, rtol=0, atol=HALF_NANOSECOND_S)
    for field in ('q_active', 'qd_active', 'qdd_active', 'tau_nm'):
        np.testing.assert_array_equal(getattr(arrays, field), getattr(samples, field))


def test_joint_trajectory_holds_every_sample(demo):
    _, samples = demo
    msg = conversions.joint_trajectory(samples)
    assert list(msg.joint_names) == ['q1', 'q2']
    assert len(msg.points) == len(samples.t_s)
    assert msg.header.stamp == Time()  # zero: start when received
    assert_same_samples(conversions.joint_trajectory_arrays(msg), samples)
    # The effort is the feed-forward: the IDM's torques, not zero.
    assert np.max(np.abs(conversions.joint_trajectory_arrays(msg).tau_nm)) > 100.0


def test_joint_trajectory_read_back_in_any_joint_order(demo):
    _, samples = demo
    msg = conversions.joint_trajectory(samples)
    msg.joint_names = ['q2', 'q1']
    for point in msg.points:
        for field in ('positions', 'velocities', 'accelerations', 'effort'):
            setattr(point, field, list(getattr(point, field))[::-1])
    assert_same_samples(conversions.joint_trajectory_arrays(msg), samples)
    msg.joint_names = ['q1', 'q3']
    with pytest.raises(RequestError, match='q1 and q2'):
        conversions.joint_trajectory_arrays(msg)


@pytest.mark.parametrize('t_s', [0.0, 0.004, 1.999999999, 5.3875, 12345.000000001])
def test_durations_to_the_nanosecond(t_s):
    duration = conversions.duration_msg(t_s)
    assert 0 <= duration.nanosec < 1_000_000_000
    assert abs(duration.sec + duration.nanosec * 1e-9 - t_s) <= HALF_NANOSECOND_S


def test_markers_are_the_scene_in_base_link(params, demo):
    config, samples = demo
    evaluation = evaluate_design(params.design, params.mass, params.criterion)
    index = len(samples.t_s) // 3
    scene = arm_scene(params, samples, index, evaluation, config.points)
    # The scene's arm is the pose of that sample: link 6 ends on the trajectory's X.
    np.testing.assert_allclose(scene.pose.O3, samples.x_ee[index], atol=1e-12)
    np.testing.assert_allclose(scene.pose.O3, dgm(samples.q_active[index], params.design),
                               atol=1e-12)
    markers = conversions.marker_array(scene, Time(sec=3)).markers
    assert {marker.header.frame_id for marker in markers} == {'base_link'}
    assert len({(marker.ns, marker.id) for marker in markers}) == len(markers)
    by_name = {(marker.ns, marker.id): marker for marker in markers}

    def points(marker):
        return np.array([[p.x, p.y, p.z] for p in marker.points])

    links = by_name['arm', 0]
    assert links.type == Marker.LINE_STRIP and links.scale.x == 2.0 * params.mass.r1
    np.testing.assert_allclose(points(links), base_link_points(
        [scene.pose.O0, scene.pose.O1, scene.pose.O2]), atol=1e-15)
    plates = by_name['arm', 2]
    assert plates.type == Marker.TRIANGLE_LIST and len(plates.points) == 6
    grid = by_name['workspace', 0]
    assert len(grid.points) == len(grid.colors) == len(evaluation.points) == 45
    np.testing.assert_allclose(points(grid), base_link_points(evaluation.points), atol=1e-15)
    # base_link is z-up: the workspace lies in its x-z plane, y = 0, z = the height.
    np.testing.assert_allclose(points(grid)[:, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(points(grid)[:, 2], evaluation.points[:, 1], atol=1e-15)
    colours = np.array([[c.r, c.g, c.b, c.a] for c in grid.colors])
    np.testing.assert_allclose(colours, criterion_colours(evaluation), atol=1e-7)
    path = by_name['path', 0]
    assert len(path.points) == len(samples.t_s)
    np.testing.assert_allclose(points(by_name['path', 1]), base_link_points(config.points),
                               atol=1e-15)
    assert f'{evaluation.tau_max:.1f} N m' in by_name['label', 0].text


def marker_points(marker):
    """The points of a marker, shape (n, 3) (m, base_link)."""
    return np.array([[p.x, p.y, p.z] for p in marker.points])


def five_bar_scene(trajectory_file, index):
    """The five-bar's nominal design along a trajectory file's path, at sample `index`."""
    mechanism = load_mechanism('five-bar')
    config = load_trajectory_config(trajectory_file)
    motion = checked_mechanism_trajectory(mechanism, mechanism.spec.nominal, config.plan(),
                                          config.rate_hz)
    x_ee = motion.samples.x_ee
    return mechanism, mechanism_scene(mechanism, mechanism.spec.nominal, x_ee[index], x_ee,
                                      config.points)


def test_a_declared_mechanisms_markers_are_its_chains_bodies_and_grid():
    mechanism, scene = five_bar_scene(None, 40)
    # Both legs end where the end effector is, on the path; each starts at its base joint.
    for chain in scene.chains:
        np.testing.assert_allclose(chain[-1], scene.path_points[40], atol=1e-9)
    d = mechanism.spec.nominal[4]
    np.testing.assert_allclose([scene.chains[0][0], scene.chains[1][0]],
                               [[-0.545 - d / 2, -0.2], [-0.545 + d / 2, -0.2]], atol=1e-12)
    markers = conversions.mechanism_marker_array(scene, Time(sec=3)).markers
    by_name = {(marker.ns, marker.id): marker for marker in markers}
    assert len(by_name) == len(markers) and {m.header.frame_id for m in markers} == {'base_link'}
    links = by_name['arm', 0]
    assert links.type == Marker.LINE_LIST
    segments = np.vstack([np.repeat(chain, 2, axis=0)[1:-1] for chain in scene.chains])
    np.testing.assert_allclose(marker_points(links), base_link_points(segments), atol=1e-15)
    grid = by_name['workspace', 0]
    values = generic.evaluate(mechanism, mechanism.spec.nominal, generic.MechanismCriterion())
    assert len(grid.colors) == 45
    reachable = np.array([colour.r for colour in grid.colors]) != UNREACHABLE_RGBA[0]
    np.testing.assert_array_equal(reachable, values.reachable[0])
    assert by_name['label', 0].text.startswith('five-bar [a1 b1 a2 b2 d] = [0.5 0.7 0.5 0.7 0.2]')


def test_criterion_colours_order_the_torque_bound(params):
    evaluation = evaluate_design(params.design, params.mass, params.criterion)
    colours = criterion_colours(evaluation)
    bound = evaluation.values.J_obj
    best, worst = int(np.nanargmin(bound)), int(np.nanargmax(bound))
    # The ramp runs from dark violet (low) to yellow (high): brightness grows with J_obj.
    assert colours[best, :3].sum() < colours[worst, :3].sum()
    # A design that violates an angle limit somewhere shows those points in red.
    tilted = evaluate_design(Design(0.6, 0.5, 0.2, 0.15, 0.6), params.mass, params.criterion)
    penalised = tilted.values.J_pen > 0.0
    assert penalised.any()
    np.testing.assert_array_equal(criterion_colours(tilted)[penalised],
                                  np.tile(PENALISED_RGBA, (penalised.sum(), 1)))


def plan_request(points=(), **fields):
    request = PlanTrajectory.Request(**fields)
    request.points = [Point(x=float(x), y=float(y)) for x, y in points]
    return request


def test_plan_requests_fall_back_to_the_node(params, demo):
    config, _ = demo
    query = conversions.plan_request(plan_request(), params, config)
    np.testing.assert_array_equal(query.plan.points, config.points)
    assert (query.plan.v_max_mps, query.plan.a_max_mps2, query.rate_hz) == (
        config.v_max_mps, config.a_max_mps2, config.rate_hz)
    assert query.params == params
    query = conversions.plan_request(
        plan_request([[-0.5, 0.4], [-0.4, 0.4]], v_max=0.1, a_max=0.5, rate_hz=50.0,
                     inertia='physical', use_design=True,
                     design=conversions.design_to_msg(OPTIMUM)), params, config)
    np.testing.assert_array_equal(query.plan.points, [[-0.5, 0.4], [-0.4, 0.4]])
    assert (query.plan.v_max_mps, query.plan.a_max_mps2, query.rate_hz) == (0.1, 0.5, 50.0)
    assert query.params.design == OPTIMUM and query.params.mass.inertia.value == 'physical'


@pytest.mark.parametrize('fields, code', [
    ({'points': [[-0.5, 0.4]]}, ResultCode.INVALID_INPUT),
    ({'points': [[-0.5, 0.4], [-0.5, 0.4]]}, ResultCode.INVALID_INPUT),
    ({'points': [[-0.5, float('nan')], [-0.5, 0.4]]}, ResultCode.INVALID_INPUT),
    ({'v_max': -1.0}, ResultCode.INVALID_INPUT),
    ({'a_max': float('inf')}, ResultCode.INVALID_INPUT),
    ({'inertia': 'wrong'}, ResultCode.INVALID_INPUT),
    ({'use_design': True, 'design': conversions.design_to_msg([0.6, 0.5, 0.2, 0.15, 1.6])},
     ResultCode.INVALID_DESIGN),
])
def test_bad_plan_requests_are_typed(params, demo, fields, code):
    config, _ = demo
    fields = dict(fields)
    request = plan_request(fields.pop('points', ()), **fields)
    with pytest.raises(RequestError) as raised:
        conversions.plan_request(request, params, config)
    assert raised.value.code == code


def test_checked_trajectory_names_the_failing_segment(params):
    plan = plan_trajectory(OUT_OF_REACH, 0.25, 1.0)
    with pytest.raises(SegmentUnreachableError, match='segment 2') as raised:
        checked_trajectory(plan, params, 100.0)
    assert raised.value.segment == 2
    answer = conversions.plan_error(raised.value)
    assert (answer.code, answer.segment) == (ResultCode.UNREACHABLE, 2)
    plan = plan_trajectory(OUTSIDE_LIMITS, 0.25, 1.0)
    with pytest.raises(AngleLimitError, match='angle limits') as raised:
        checked_trajectory(plan, params, 100.0)
    assert raised.value.segment == 1
    answer = conversions.plan_error(raised.value)
    assert (answer.code, answer.segment) == (ResultCode.OUTSIDE_LIMITS, 1)
    # The samples really leave the limits there, and reach every point.
    samples = sample_trajectory(plan, params, 100.0)
    assert samples.angle_margin.min() < 0.0
    # Between two reachable points, a segment through the hole around the base joint.
    plan = plan_trajectory([[-0.5, 0.4], [-0.5, 0.0], [0.1, 0.0]], 0.25, 1.0)
    with pytest.raises(SegmentUnreachableError, match='segment 2.* at X = ') as raised:
        checked_trajectory(plan, params, 100.0)
    assert raised.value.segment == 2
    # An unreachable stop is found although no sample time falls on it.
    plan = plan_trajectory([[-0.5, 0.4], [-0.5, 0.45], [-1.3, 0.45], [-0.5, 0.45]], 0.25, 1.0)
    with pytest.raises(SegmentUnreachableError) as raised:
        checked_trajectory(plan, params, 0.5)
    assert raised.value.segment == 2
    with pytest.raises(ParameterError, match='rate'):
        checked_trajectory(plan_trajectory(OUTSIDE_LIMITS, 0.25, 1.0), params, 0.0)
    assert conversions.plan_error(ParameterError('rate')).code == ResultCode.INVALID_INPUT


def test_checked_trajectory_of_a_good_path_is_the_sampled_one(params, demo):
    config, samples = demo
    checked = checked_trajectory(config.plan(), params, config.rate_hz)
    for field in ('t_s', 'q_active', 'qd_active', 'qdd_active', 'tau_nm'):
        np.testing.assert_array_equal(getattr(checked, field), getattr(samples, field))


# --- the trajectory node, in-process ---------------------------------------------------------


class Harness:
    """The trajectory node and a listener of its latched topics, spun in a thread."""

    def __init__(self, trajectory_file, **parameters):
        self.context = rclpy.Context()
        # The node's namespace, as the launch file gives it.
        rclpy.init(context=self.context, args=['test', '--ros-args', '-r', '__ns:=/manip_design'])
        self.listener = rclpy.create_node('visualisation_listener', context=self.context)
        self.received = {'robot_description': [], 'joint_trajectory': [], 'markers': []}
        for topic, kind in (('robot_description', String),
                            ('joint_trajectory', JointTrajectory), ('markers', MarkerArray)):
            self.listener.create_subscription(kind, PREFIX + topic,
                                              self.received[topic].append, LATCHED_QOS)
        self.plan_client = self.listener.create_client(PlanTrajectory,
                                                       PREFIX + 'plan_trajectory')
        self.node = TrajectoryNode(context=self.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in
            {'trajectory_file': trajectory_file, **parameters}.items()])
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in (self.node, self.listener):
            self.executor.add_node(node)
        self.spinning = SpinThread(self.executor)

    def wait_until(self, done, deadline_s=DEADLINE_S):
        deadline = time.monotonic() + deadline_s
        while not done():
            assert time.monotonic() < deadline, 'timed out'
            time.sleep(POLL_S)

    def plan(self, request):
        self.wait_until(self.plan_client.service_is_ready)
        future = self.plan_client.call_async(request)
        self.wait_until(future.done)
        return future.result()

    def close(self):
        self.spinning.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        self.listener.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def node(tmp_path, monkeypatch):
    # In-process tests: nothing leaves the process.
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump(SHORT_PATH))
    harness = Harness(str(path))
    yield harness, load_trajectory_config(str(path))
    harness.close()


def test_the_node_latches_description_trajectory_and_markers(node, params):
    ros, config = node
    received = ros.received
    ros.wait_until(lambda: all(received.values()))
    assert received['robot_description'][-1].data == robot_description(
        params.design, params.mass, params.criterion)
    samples = sample_trajectory(config.plan(), params, config.rate_hz)
    assert_same_samples(conversions.joint_trajectory_arrays(received['joint_trajectory'][-1]),
                        samples)
    # The markers come again at their low rate, the arm at the sample being streamed.
    count = len(received['markers'])
    ros.wait_until(lambda: len(received['markers']) > count, 3.0)
    arm = next(marker for marker in received['markers'][-1].markers
               if (marker.ns, marker.id) == ('arm', 0))
    elbow = np.array([arm.points[1].x, arm.points[1].y, arm.points[1].z])
    assert np.min(np.linalg.norm(base_link_points(
        np.array([dgm_elbow(q) for q in samples.q_active])) - elbow, axis=1)) < 1e-12


def dgm_elbow(q_active, design=NOMINAL):
    return design.L1 * np.array([np.cos(q_active[0]), np.sin(q_active[0])])


def test_a_new_design_is_described_when_the_stream_switches(node, params):
    ros, config = node
    received = ros.received
    ros.wait_until(lambda: received['robot_description'])
    refused = ros.node.set_parameters_atomically([Parameter('design.alpha', value=1.6)])
    assert not refused.successful
    accepted = ros.node.set_parameters_atomically(
        [Parameter(f'design.{name.lower()}', value=float(getattr(OPTIMUM, name)))
         for name in ('L1', 'L2', 'L3', 'alpha')])
    assert accepted.successful
    optimum = params.with_design(OPTIMUM)
    expected = robot_description(OPTIMUM, params.mass, params.criterion)
    ros.wait_until(lambda: received['robot_description'][-1].data == expected)
    # Only valid designs were described: the nominal one, then the optimum.
    nominal = robot_description(NOMINAL, params.mass, params.criterion)
    assert [msg.data for msg in received['robot_description']] == [nominal, expected]
    ros.wait_until(lambda: len(received['joint_trajectory']) == 2)
    assert_same_samples(conversions.joint_trajectory_arrays(received['joint_trajectory'][-1]),
                        sample_trajectory(config.plan(), optimum, config.rate_hz))


def test_plan_trajectory_service(node, params):
    ros, config = node
    points = [[-0.85, 0.25], [-0.85, 0.6], [-0.25, 0.6]]
    response = ros.plan(plan_request(points, v_max=0.2, a_max=0.8, rate_hz=50.0))
    assert response.code == ResultCode.SUCCESS, response.message
    assert response.segment == 0
    expected = sample_trajectory(plan_trajectory(points, 0.2, 0.8), params, 50.0)
    assert_same_samples(conversions.joint_trajectory_arrays(response.trajectory), expected)
    assert response.duration == pytest.approx(expected.t_s[-1], abs=1e-12)
    np.testing.assert_allclose(response.peak_tau, expected.peak_tau_nm, rtol=0, atol=0)
    # Defaults: the node's path at the node's rate.
    response = ros.plan(plan_request())
    assert_same_samples(conversions.joint_trajectory_arrays(response.trajectory),
                        sample_trajectory(config.plan(), params, config.rate_hz))

    response = ros.plan(plan_request(OUT_OF_REACH))
    assert (response.code, response.segment) == (ResultCode.UNREACHABLE, 2)
    assert 'segment 2' in response.message and not response.trajectory.points
    response = ros.plan(plan_request(OUTSIDE_LIMITS))
    assert (response.code, response.segment) == (ResultCode.OUTSIDE_LIMITS, 1)
    response = ros.plan(plan_request([[-0.5, 0.4]]))
    assert (response.code, response.segment) == (ResultCode.INVALID_INPUT, 0)
    response = ros.plan(plan_request(rate_hz=float('nan')))
    assert response.code == ResultCode.INVALID_INPUT
    response = ros.plan(plan_request(use_design=True, design=conversions.design_to_msg(
        [0.6, 0.5, 0.1, 0.15, 1.4])))
    assert response.code == ResultCode.INVALID_DESIGN
    # And the node keeps serving.
    assert ros.plan(plan_request(points)).code == ResultCode.SUCCESS


def test_the_rviz_view_shows_the_nodes_topics():
    config = Path(__file__).resolve().parents[1] / 'config' / 'manip_design.rviz'
    view = yaml.safe_load(config.read_text(encoding='utf-8'))['Visualization Manager']
    assert view['Global Options']['Fixed Frame'] == conversions.MARKER_FRAME_ID
    topics = {display['Class'].split('/')[-1]: display.get('Topic', display.get(
        'Description Topic', {})) for display in view['Displays']}
    for display, topic in (('RobotModel', DESCRIPTION_TOPIC), ('MarkerArray', MARKER_TOPIC)):
        assert topics[display]['Value'] == PREFIX + topic
        # The node latches both: a late RViz gets them only as a transient-local subscriber.
        assert topics[display]['Durability Policy'] == 'Transient Local'


def test_a_five_bar_node_shows_its_own_description_trajectory_and_markers(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    ros = Harness('', mechanism='five-bar')
    try:
        received = ros.received
        ros.wait_until(lambda: all(received.values()))
        mechanism = load_mechanism('five-bar')
        assert received['robot_description'][-1].data == mechanism_description(
            mechanism, mechanism.spec.nominal)
        assert list(received['joint_trajectory'][-1].joint_names) == ['q1', 'q2']
        # The legs at the sample streamed when the markers were made: where they meet is
        # a sample of the path, and the whole scene is that sample's.
        markers = {(m.ns, m.id): m for m in received['markers'][-1].markers}
        meeting = marker_points(markers['arm', 0])[-1]
        _, scene = five_bar_scene(None, 0)
        index = int(np.argmin(np.linalg.norm(
            base_link_points(scene.path_points) - meeting, axis=1)))
        _, scene = five_bar_scene(None, index)
        np.testing.assert_allclose(
            marker_points(markers['arm', 0]), marker_points(
                conversions.mechanism_marker_array(scene, Time()).markers[0]), atol=1e-9)
    finally:
        ros.close()
