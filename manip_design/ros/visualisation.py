"""The arm visible and drivable: robot description, markers, JointTrajectory, planning service.

`ArmVisualisation` is composed into the trajectory node; its topics and service are the
node's (in its namespace, /manip_design in the launch file and the bring-up):

  robot_description  std_msgs/String                   the URDF of the streamed design
                                                       (transient local, depth 1: what
                                                       robot_state_publisher offers)
  markers            visualization_msgs/MarkerArray    the arm at the streamed sample, the
                                                       workspace grid coloured by the
                                                       criterion, the demo path; frame
                                                       base_link (transient local)
  joint_trajectory   trajectory_msgs/JointTrajectory   the demo motion of q1, q2 with the
                                                       torques as effort (transient local)
  plan_trajectory    manip_design/srv/PlanTrajectory   the same for given points and limits

Everything follows the design the node streams: `show` (the pallet loader) or
`show_mechanism` (a declared mechanism: its URDF from mechanisms.urdf, its chains and bodies
as markers) is called with each design the stream switches to, and the three topics are
published again; the markers are also published every MARKER_PERIOD_S, with the arm at the
sample being streamed. A design whose robot description cannot be made (one that cannot be
assembled) is refused with a warning and the last valid description stays published.
"""

from dataclasses import dataclass, replace
import threading
from typing import Any, Callable, Optional

from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from manip_design.srv import PlanTrajectory
from . import conversions
from .codes import answer, RequestError, ResultCode
from .names import (
    DESCRIPTION_TOPIC, LATCHED_QOS, MARKER_TOPIC, PLAN_SERVICE, SERVICE_QOS, TRAJECTORY_TOPIC)
from ..criteria.criterion import evaluate_design
from ..errors import ManipDesignError
from ..mechanisms.urdf import mechanism_description
from ..model.kinematics import ACTIVE_JOINT_NAMES
from ..model.urdf import load_actuator_limits, robot_description
from ..motion.mechanism_trajectory import checked_mechanism_trajectory
from ..motion.planning import checked_trajectory
from ..report.mechanism_scene import mechanism_scene
from ..report.scene import arm_scene

# The markers' low rate: the moving arm is robot_state_publisher's job.
MARKER_PERIOD_S = 1.0


@dataclass(frozen=True)
class Shown:
    """The design on display and what was made of it.

    `key` tells designs apart (the pallet loader's ModelParams, or a declared mechanism's
    name and xi); `params` is the pallet loader's (None for a declared mechanism);
    `markers(index, stamp)` makes the MarkerArray with the arm at sample index.
    """

    key: Any
    params: Optional[Any]
    samples: Any
    description: str
    markers: Callable[[int, Any], MarkerArray]


class ArmVisualisation:
    """Publishers, timer and service that show a node's streamed design.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the entities.
    config : trajectory.TrajectoryConfig
        The demo path and limits: what the planning service's empty fields fall back to.
    rate_hz : float
        The stream's sampling rate, the default rate of planned trajectories (Hz).
    pose_index : callable() -> int
        The index of the sample being streamed, for the arm's markers.
    mechanism : callable() -> conversions.Served or None
        The declared mechanism the node streams on the generic path (None: the pallet
        loader): plan_trajectory plans its motion.
    """

    def __init__(self, node, config, rate_hz, pose_index, mechanism=lambda: None):
        self._node = node
        self._mechanism = mechanism
        self._config = replace(config, rate_hz=rate_hz)
        self._pose_index = pose_index
        self._actuators = load_actuator_limits()
        self._lock = threading.Lock()
        self._shown = None
        self._pending = None
        self._wake = node.create_guard_condition(self._show_pending)
        self._description = node.create_publisher(String, DESCRIPTION_TOPIC, LATCHED_QOS)
        self._markers = node.create_publisher(MarkerArray, MARKER_TOPIC, LATCHED_QOS)
        self._trajectory = node.create_publisher(JointTrajectory, TRAJECTORY_TOPIC,
                                                 LATCHED_QOS)
        node.create_service(PlanTrajectory, PLAN_SERVICE, self._plan, qos_profile=SERVICE_QOS)
        node.create_timer(MARKER_PERIOD_S, self._publish_markers)

    def show(self, params, samples):
        """Publish the robot description, demo trajectory and markers of a design.

        Safe from any thread, and cheap: the work (the URDF, the criterion over the grid,
        the messages; a few milliseconds) runs in the node's executor, so a stream thread
        that calls this at a switch of design keeps its pace.

        Parameters
        ----------
        params : ModelParams
            The design streamed from now on.
        samples : trajectory.TrajectorySamples
            Its demo trajectory, as streamed.
        """
        with self._lock:
            self._pending = (params, samples, None)
        self._wake.trigger()

    def show_mechanism(self, served: conversions.Served, xi: Any, samples: Any) -> None:
        """Publish the robot description, demo trajectory and markers of a declared design.

        As `show`, for the mechanism `served` at design `xi` (the file's parameter order)
        and its demo trajectory's samples.
        """
        with self._lock:
            self._pending = (None, samples, (served, tuple(float(v) for v in xi)))
        self._wake.trigger()

    def _show_pending(self):
        with self._lock:
            pending, self._pending = self._pending, None
            shown = self._shown
        if pending is None:
            return
        params, samples, declared = pending
        key = params if declared is None else (declared[0].name, declared[1])
        if shown is not None and shown.key == key and shown.samples is samples:
            return
        try:
            made = (self._pallet_loader(params, samples) if declared is None
                    else self._declared(*declared, samples))
        except ManipDesignError as error:
            design = params.design.xi.tolist() if declared is None else list(declared[1])
            self._node.get_logger().warning(
                f'no robot description of design {design}: {error}; keeping the last one')
            return
        description, markers, joint_names = made
        with self._lock:
            self._shown = Shown(key, params, samples, description, markers)
        self._description.publish(conversions.robot_description_msg(description))
        self._trajectory.publish(conversions.joint_trajectory(samples, joint_names=joint_names))
        self._publish_markers()

    def _pallet_loader(self, params, samples):
        description = robot_description(
            params.design, params.mass, params.criterion, self._actuators)
        evaluation = evaluate_design(params.design, params.mass, params.criterion)

        def markers(index, stamp):
            scene = arm_scene(params, samples, index, evaluation, self._config.points)
            return conversions.marker_array(scene, stamp)
        return description, markers, ACTIVE_JOINT_NAMES

    def _declared(self, served, xi, samples):
        mechanism = served.mechanism
        description = mechanism_description(mechanism, xi, self._actuators)

        def markers(index, stamp):
            scene = mechanism_scene(mechanism, xi, samples.x_ee[index], samples.x_ee,
                                    self._config.points)
            return conversions.mechanism_marker_array(scene, stamp)
        return description, markers, served.active_names

    def _publish_markers(self):
        with self._lock:
            shown = self._shown
        # A managed node that is not active publishes nothing (lifecycle.py).
        if shown is None or not self._node.is_active:
            return
        index = min(self._pose_index(), len(shown.samples.t_s) - 1)
        stamp = self._node.get_clock().now().to_msg()
        self._markers.publish(shown.markers(index, stamp))

    def _plan(self, request, response):
        if not self._node.is_active:
            return self._node.not_active(response)
        return answer(response, lambda: self._planned(request, response),
                      self._node.get_logger(), PLAN_SERVICE)

    def _planned(self, request, response):
        served = self._mechanism()
        if served is not None:
            return self._planned_mechanism(request, response, served)
        shown = self._shown
        if shown is None:
            raise RequestError(ResultCode.INTERNAL_ERROR, 'no design is streamed yet')
        query = conversions.plan_request(request, shown.params, self._config)
        try:
            samples = checked_trajectory(query.plan, query.params, query.rate_hz)
        except ManipDesignError as error:
            raise conversions.plan_error(error) from None
        return conversions.fill_plan_response(response, query.plan, samples)

    def _planned_mechanism(self, request, response, served):
        """Plan a declared mechanism's motion by the generic path."""
        query = conversions.generic_plan_request(request, served, self._config)
        try:
            motion = checked_mechanism_trajectory(served.mechanism, query.xi, query.plan,
                                                  query.rate_hz)
        except ManipDesignError as error:
            raise conversions.plan_error(error) from None
        return conversions.fill_plan_response(response, query.plan, motion.samples,
                                              served.active_names)
