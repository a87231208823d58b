"""The view's follow mode: a ROS node that listens to a running suite (rclpy imported here).

Topics, relative to the namespace given (the trajectory node's, /manip_design by default):

  joint_states       sensor_msgs/JointState   the arm's pose: q1, q2 by name, and their
                                              efforts, the actuator torques (N m)
  robot_description  std_msgs/String          the streamed design's URDF (transient local):
                                              each new one is a design switch, its design
                                              read back by state.design_from_description

The node spins in its own context and thread, so the view's frame loop only reads the
latest values (`SuiteFollower.__call__`).
"""

from __future__ import annotations

import threading

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from .state import design_from_description, FollowedState
from ..errors import ManipDesignError
from ..model.kinematics import ACTIVE_JOINT_NAMES
from ..model.params import Design
from ..ros.names import DESCRIPTION_TOPIC, JOINT_STATES_TOPIC, LATCHED_QOS, STREAM_QUEUE_DEPTH

NODE_NAME = 'view'
SPIN_TIMEOUT_S = 0.1


class SuiteFollower:
    """Subscribes to a suite's joint states and robot description in its own ROS context.

    Parameters
    ----------
    namespace : str
        The suite's namespace ('manip_design' or '/manip_design').
    """

    def __init__(self, namespace: str) -> None:
        self._context = rclpy.Context()
        self._context.init()
        self._lock = threading.Lock()
        self._design: Design | None = None
        self._state: tuple[np.ndarray, np.ndarray, float] | None = None
        self.refused = ''
        self._node = Node(NODE_NAME, namespace='/' + namespace.strip('/'),
                          context=self._context)
        self._node.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_state,
                                       STREAM_QUEUE_DEPTH)
        self._node.create_subscription(String, DESCRIPTION_TOPIC, self._on_description,
                                       LATCHED_QOS)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name='view-follow', daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            while self._context.ok():
                self._executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        except ExternalShutdownException:
            pass

    def _on_description(self, msg):
        try:
            design = design_from_description(msg.data)
        except ManipDesignError as error:
            self._node.get_logger().warning(f'robot description ignored: {error}')
            self.refused = str(error)
            return
        with self._lock:
            self._design = design

    def _on_joint_state(self, msg):
        names = list(msg.name)
        try:
            index = [names.index(name) for name in ACTIVE_JOINT_NAMES]
        except ValueError:
            return
        q_active = np.array([msg.position[i] for i in index], dtype=float)
        tau = (np.array([msg.effort[i] for i in index], dtype=float)
               if len(msg.effort) == len(names) else np.full(2, np.nan))
        stamp_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        with self._lock:
            self._state = (q_active, tau, stamp_s)

    def __call__(self) -> FollowedState | None:
        """Return the latest joint state with the latest design; None before both arrived."""
        with self._lock:
            design, state = self._design, self._state
        if design is None or state is None:
            return None
        q_active, tau, stamp_s = state
        return FollowedState(design=design, q_active=q_active, tau_nm=tau, stamp_s=stamp_s)

    def close(self) -> None:
        """Stop spinning and shut the node's context down."""
        self._context.try_shutdown()
        self._thread.join(timeout=2.0)
        self._executor.shutdown()
        self._node.destroy_node()
