"""The trajectory node: the demo trajectory of section 6 streamed as joint states.

Topics and services (in the node's namespace, /manip_design in the launch file and the bring-up):
  joint_states        sensor_msgs/JointState                  published at rate_hz (reliable,
                                                              depth 10: ROS's default)
  end_effector        geometry_msgs/PointStamped              X of each joint state (frame base)
  optimised_design    manip_design/action/OptimiseDesign.Result   subscribed (transient local)
  restart_trajectory  std_srvs/Trigger                        the cycle again from its start
  robot_description, markers, joint_trajectory, plan_trajectory: the streamed design made
  visible and drivable (visualisation.ArmVisualisation)

One cycle is the path of the trajectory file sampled at rate_hz by the core, computed before
it is streamed; a loop on the steady clock publishes the next sample every 1 / rate_hz s,
stamped with the node clock's now (ticks missed in a stall are skipped, not bunched). A
JointState names the seven joints [q1 q2 q3 q1b q2b q3b q4b] and holds their positions
(rad) and rates (rad/s); its efforts are the actuator torques of q1 and q2 (N m) and 0 for
the five passive joints, which no actuator drives (the forces they transmit are constraint
forces, not efforts). Every cycle starts at rest on the first point and ends at rest on the
last: a looping stream jumps back to the first point between cycles unless the path ends
where it starts. With loop false the stream stops after one cycle; restart_trajectory
starts it again (and starts a node with autostart false).

A new design (a successful optimiser result, when follow_optimiser is set, or a change of
the design.* or inertia parameters) is sampled at once and streamed from the start of the
next cycle, so the stream never jumps mid-path. An optimiser result is applied through the
design.* parameters, so they always name the design streamed or about to be. A design
that cannot follow the path is refused with one warning, and the current one kept.
"""

import math
import threading
import time

from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from manip_design.action import OptimiseDesign
from . import conversions
from .conversions import ResultCode
# The optimiser's latched result topic: a late subscriber still gets the latest result.
from .optimiser_node import RESULT_QOS, RESULT_TOPIC
from .parameters import (
    declare, declare_model, model_params_from_values, model_specs, ParameterSpec, positive)
from .runtime import run_nodes
from .visualisation import ArmVisualisation
from ..errors import ManipDesignError
from ..model.params import DESIGN_NAMES
from ..motion.trajectory import load_trajectory_config, sample_trajectory

NODE_NAME = 'trajectory'
# Reliable, keep last 10: the default of ROS 2 publishers, which every subscriber matches.
STREAM_QUEUE_DEPTH = 10

TRAJECTORY_FILE = ParameterSpec(
    'trajectory_file', '', 'YAML file overriding the packaged config/trajectory.yaml (points, '
    'v_max, a_max, rate); empty: the packaged defaults', read_only=True)


def stream_specs(config):
    """Return the specs of the stream's parameters, defaults from the TrajectoryConfig."""
    return [
        ParameterSpec('rate_hz', float(config.rate_hz),
                      'rate of the samples and of the joint-state stream (Hz); default: the '
                      "trajectory file's rate", read_only=True, validate=positive),
        ParameterSpec('loop', True, 'true: repeat the cycle; false: stream it once, then stop '
                      'until restart_trajectory is called'),
        ParameterSpec('follow_optimiser', True,
                      'switch to the design of each successful result on optimised_design'),
        ParameterSpec('autostart', True, 'start streaming at start-up; false: wait for '
                      'restart_trajectory', read_only=True),
    ]


def design_parameters(design):
    """Return the design.* parameters of a Design."""
    return [Parameter(f'design.{name}', value=float(getattr(design, name)))
            for name in DESIGN_NAMES]


def next_tick_s(deadline_s, period_s, now_s):
    """Return the first instant deadline_s + k period_s, k >= 1, after now_s (s, monotonic).

    A stream that fell behind (the process stalled) skips the ticks it missed, as ROS
    timers do, rather than publishing them in a burst.
    """
    deadline_s += period_s
    if deadline_s <= now_s:
        deadline_s += period_s * (math.floor((now_s - deadline_s) / period_s) + 1)
    return deadline_s


def describe(params, samples):
    """Return a one-line account of a model's design and its peak torques along the path."""
    peak = samples.peak_tau_nm
    return (f'design {params.design.xi.tolist()} ({params.mass.inertia.value} inertias), '
            f'peak |tau1| {peak[0]:.1f} N m, |tau2| {peak[1]:.1f} N m')


class TrajectoryNode(Node):
    """Streams the demo trajectory's joint states, torques and end-effector point."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        trajectory_file = declare(self, [TRAJECTORY_FILE])[TRAJECTORY_FILE.name]
        config = load_trajectory_config(trajectory_file or None)
        options = declare(self, stream_specs(config), on_change=self._set_options)
        # Declared last: declaring a parameter runs the change callbacks of those before it.
        self._base = declare_model(self, on_change=self._set_params)
        self._model_names = {spec.name for spec in model_specs(self._base)}
        self._plan = config.plan()
        self._rate_hz = options['rate_hz']
        self._loop = options['loop']
        self._follow = options['follow_optimiser']
        # A design that cannot follow the path refuses the node's start-up.
        self._sampled = (self._base, sample_trajectory(self._plan, self._base, self._rate_hz))
        self._streamed = self._sampled
        self._next = None
        # Guards the stream's state; the stream thread waits on it for its next tick.
        self._condition = threading.Condition()
        self._index = 0
        self._running = options['autostart']
        self._closing = False
        self._deadline_s = time.monotonic()
        self.add_on_set_parameters_callback(self._check_model_change)
        self._joint_states = self.create_publisher(JointState, 'joint_states',
                                                   STREAM_QUEUE_DEPTH)
        self._end_effector = self.create_publisher(PointStamped, 'end_effector',
                                                   STREAM_QUEUE_DEPTH)
        self.create_subscription(OptimiseDesign.Result, RESULT_TOPIC,
                                 self._on_optimised_design, RESULT_QOS)
        self.create_service(Trigger, 'restart_trajectory', self._restart)
        # robot_description, markers, joint_trajectory and plan_trajectory, of the streamed
        # design.
        self._visualisation = ArmVisualisation(self, config, self._rate_hz, lambda: self._index)
        self._visualisation.show(*self._streamed)
        # A thread of its own rather than an executor timer: rclpy's MultiThreadedExecutor
        # starves timers while subscriptions in the same executor are busy (rclpy issue
        # 1223), which would stall the stream in a process that also receives messages.
        self._stream_thread = threading.Thread(target=self._stream, name='trajectory_stream',
                                               daemon=True)
        self._stream_thread.start()
        self.get_logger().info(
            f'{self._cycle_text()} of {describe(*self._streamed)}; '
            + ('streaming' if self._running else 'waiting for restart_trajectory'))

    def destroy_node(self):
        """Stop the stream, then destroy the node."""
        with self._condition:
            self._closing = True
            self._condition.notify_all()
        self._stream_thread.join()
        return super().destroy_node()

    def _cycle_text(self):
        samples = self._streamed[1]
        mode = 'looping' if self._loop else 'one-shot'
        return (f'{mode} trajectory through {len(self._plan.points)} points, '
                f'{self._plan.duration_s:.3f} s, {len(samples.t_s)} samples at '
                f'{self._rate_hz:g} Hz')

    def _sample(self, params):
        """Return the samples of one cycle for `params`, reusing the last ones computed."""
        sampled_params, samples = self._sampled
        if params != sampled_params:
            samples = sample_trajectory(self._plan, params, self._rate_hz)
            self._sampled = (params, samples)
        return samples

    # --- the stream ------------------------------------------------------------------------

    def _stream(self):
        period_s = 1.0 / self._rate_hz
        with self._condition:
            while not self._closing:
                delay_s = self._deadline_s - time.monotonic()
                if not self._running or delay_s > 0.0:
                    self._condition.wait(delay_s if self._running else None)
                    continue
                if not self._publish_next():
                    return
                self._deadline_s = next_tick_s(self._deadline_s, period_s, time.monotonic())

    def _publish_next(self):
        """Publish the next sample; return False once the context has shut down."""
        if self._index == 0 and self._next is not None:
            self._streamed, self._next = self._next, None
            self.get_logger().info(f'switched to {describe(*self._streamed)}')
            self._visualisation.show(*self._streamed)
        samples, index = self._streamed[1], self._index
        stamp = self.get_clock().now().to_msg()
        try:
            self._joint_states.publish(conversions.joint_state(samples, index, stamp))
            self._end_effector.publish(conversions.end_effector_point(samples, index, stamp))
        except RuntimeError:
            # Ctrl-C shuts the context down before the node is destroyed.
            if self.context.ok():
                raise
            return False
        self._index = (index + 1) % len(samples.t_s)
        if self._index == 0 and not self._loop:
            self._running = False
            self.get_logger().info(
                f'one-shot trajectory done after {len(samples.t_s)} samples; call '
                'restart_trajectory to stream it again')
        return True

    def _restart(self, request, response):
        with self._condition:
            self._index = 0
            self._running = True
            self._deadline_s = time.monotonic()
            self._condition.notify_all()
            text = self._cycle_text()
        response.success = True
        response.message = f'restarted the {text} from its first sample'
        self.get_logger().info(response.message)
        return response

    # --- design changes ----------------------------------------------------------------------

    def _check_model_change(self, parameters):
        """Refuse a design or inertia change whose design cannot follow the path."""
        changes = {p.name: p.value for p in parameters if p.name in self._model_names}
        if not changes:
            return SetParametersResult(successful=True)
        values = {name: self.get_parameter(name).value for name in self._model_names}
        values.update(changes)
        try:
            self._sample(model_params_from_values(self._base, values))
        except ManipDesignError as error:
            current = self._target()[0].design.xi.tolist()
            self.get_logger().warning(f'refused {changes}, keeping design {current}: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _target(self):
        """Return the (params, samples) streamed from the next cycle on."""
        return self._next or self._streamed

    def _set_params(self, params):
        # A set that names the model's parameters without changing them changes nothing.
        with self._condition:
            if params == self._target()[0]:
                return
            samples = self._sample(params)
            # Back to the design streamed now: nothing to switch to.
            self._next = None if params == self._streamed[0] else (params, samples)
        self.get_logger().info(f'from the next cycle on: {describe(params, samples)}')

    def _set_options(self, values):
        self._loop = values['loop']
        self._follow = values['follow_optimiser']

    def _on_optimised_design(self, result):
        if not self._follow:
            self.get_logger().info('optimised_design: a result arrived; not followed '
                                   '(follow_optimiser is false)')
            return
        if result.code != ResultCode.SUCCESS:
            self.get_logger().info(f'optimised_design: not followed, code {result.code}: '
                                   f'{result.message}')
            return
        try:
            design = conversions.design_from_msg(result.design)
        except ManipDesignError as error:
            self.get_logger().warning(f'optimised_design: refused: {error}')
            return
        # A refusal has been logged by _check_model_change.
        self.set_parameters_atomically(design_parameters(design))


def main(args=None):
    """Run the trajectory node."""
    return run_nodes([TrajectoryNode], args, [NODE_NAME])
