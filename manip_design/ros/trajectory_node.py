"""The trajectory node: the demo trajectory of section 6 streamed as joint states.

Topics and services (in the node's namespace, /manip_design in the launch file and the
bring-up):
  joint_states        sensor_msgs/JointState                  published at rate_hz (reliable,
                                                              depth 10: ROS's default)
  end_effector        geometry_msgs/PointStamped              X of each joint state (frame base)
  optimised_design    manip_design/msg/OptimisationResult     subscribed (transient local)
  restart_trajectory  std_srvs/Trigger                        the cycle again from its start
  /diagnostics        diagnostic_msgs/DiagnosticArray         the stream's health, 1 Hz
  robot_description, markers, joint_trajectory, plan_trajectory: the streamed design made
  visible and drivable (visualisation.ArmVisualisation)

One cycle is the path of the trajectory file (its limits v_max and a_max) sampled at
rate_hz by the core, computed before it is streamed. The stream plays the motion in real
time: a loop on the steady clock wakes every 1 / rate_hz s and publishes the sample of the
time elapsed since the cycle started, stamped with that time. A tick that comes late (the
process stalled) publishes the sample of its real time: the ticks it missed are counted as
skipped, never played later, so the motion never slows and every message's positions,
rates and efforts are those of its stamp. A JointState names the seven joints [q1 q2 q3
q1b q2b q3b q4b] and holds their positions (rad) and rates (rad/s); its efforts are the
actuator torques of q1 and q2 (N m) and 0 for the five passive joints, which no actuator
drives. Every cycle starts at rest on the first point and ends at rest on the last (its
first and last samples are always published): a looping stream jumps back to the first
point between cycles unless the path ends where it starts. With loop false the stream
stops after one cycle; restart_trajectory starts it again. A managed node
(lifecycle.ManagedNode): the stream starts from its first sample at each activation and
stops at deactivation; until the node is active nothing but /diagnostics is published,
restart_trajectory answers success false and plan_trajectory NOT_ACTIVE. The stream's
state (rate achieved against rate_hz, ticks skipped, the design and its feasibility, the
last refusal) is on /diagnostics once a second.

A new model (a complete optimiser result, when follow_optimiser is set, or a change of
the design.*, mass.* or inertia parameters) is sampled at once and streamed from the start
of the next cycle, so the stream never jumps mid-path. An optimiser result is applied
through the design.* parameters, so they always name the design streamed or about to be.
Only a design whose path is feasible (every sample reachable, regular and within the
parallelogram angle limits) is taken: any other is refused with its reason, in the log and
on /diagnostics, and the current one kept.
"""

from dataclasses import dataclass, replace
import math
import sys
import threading
import time
from typing import Optional, Tuple

from geometry_msgs.msg import PointStamped
import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from manip_design.msg import OptimisationResult
from . import conversions
from .health import Health, OK, Report, WARN
from .lifecycle import ManagedNode
from .names import (
    END_EFFECTOR_TOPIC, JOINT_STATES_TOPIC, RESTART_SERVICE, RESULT_QOS,
    RESULT_TOPIC, SERVICE_QOS, STREAM_QUEUE_DEPTH)
from .parameters import (
    declare, declare_mechanism, declare_model, design_parameter_values, DOMAIN, Interval,
    ParameterSpec)
from .runtime import run_nodes
from .visualisation import ArmVisualisation
from ..errors import ManipDesignError, ParameterError
from ..model.params import Design, ModelParams
from ..motion.mechanism_trajectory import checked_mechanism_trajectory
from ..motion.planning import checked_trajectory
from ..motion.trajectory import load_trajectory_config, TrajectorySamples

NODE_NAME = 'trajectory'
# What one Python publisher holds (1 kHz without loss across processes, SPEC); a slower
# stream is a choice, a faster one would skip ticks.
RATE_INTERVAL = Interval(1.0, 1000.0, 'Hz')
# A window in which the stream published fewer than this share of its ticks is reported.
RATE_WARN_FRACTION = 0.9
# Python's switch interval, in stream periods.
GIL_SWITCH_PERIODS = 0.2
# A tick this close after its due time is on time (float rounding of the tick grid).
TICK_ROUNDING = 1e-9

TRAJECTORY_FILE = ParameterSpec(
    'trajectory_file', '', 'YAML file overriding the packaged config/trajectory.yaml (points, '
    'v_max, a_max, rate); empty: the packaged defaults', read_only=True)


@dataclass(frozen=True)
class Cycle:
    """One cycle of the stream: the model, its samples, and the messages' values.

    A declared mechanism's cycle (the generic path) names it in `mechanism`, its design in
    `xi`; its `params` are the node's pallet-loader model, unused.
    """

    params: ModelParams
    samples: TrajectorySamples
    frames: conversions.StreamFrames
    mechanism: Optional[conversions.Served] = None
    xi: Optional[Tuple[float, ...]] = None

    def design(self) -> list:
        """Return the design streamed, in its mechanism's parameter order."""
        return list(self.xi) if self.mechanism is not None else self.params.design.xi.tolist()

    def inertia(self) -> str:
        """Return the inertia reading (a declared mechanism's: its file's masses)."""
        return 'declared' if self.mechanism is not None else self.params.mass.inertia.value

    def describe(self) -> str:
        """Return a one-line account of the design and its peak torques along the path."""
        peak = self.samples.peak_tau_nm
        if self.mechanism is None:
            return (f'design {self.design()} ({self.inertia()} inertias), peak |tau1| '
                    f'{peak[0]:.1f} N m, |tau2| {peak[1]:.1f} N m')
        first, second = self.mechanism.active_names
        return (f'{self.mechanism.name} design {self.design()}, peak |tau| at {first} '
                f'{peak[0]:.1f} N m, at {second} {peak[1]:.1f} N m')


def stream_specs(config) -> list:
    """Return the specs of the stream's parameters, defaults from the TrajectoryConfig."""
    return [
        ParameterSpec('rate_hz', float(config.rate_hz),
                      'rate of the samples and of the joint-state stream (Hz); default: the '
                      "trajectory file's rate", read_only=True, interval=RATE_INTERVAL),
        ParameterSpec('v_max', float(config.v_max_mps),
                      "speed limit along the path (m/s); default: the trajectory file's",
                      read_only=True, interval=DOMAIN['v_max']),
        ParameterSpec('a_max', float(config.a_max_mps2),
                      "tangential acceleration limit (m/s^2); default: the trajectory file's",
                      read_only=True, interval=DOMAIN['a_max']),
        ParameterSpec('loop', True, 'true: repeat the cycle; false: stream it once, then stop '
                      'until restart_trajectory is called'),
        ParameterSpec('follow_optimiser', True,
                      'switch to the design of each complete result on optimised_design, '
                      'if its path is feasible'),
    ]


def design_parameters(design) -> list:
    """Return the design.* parameters of a Design."""
    return [Parameter(name, value=value)
            for name, value in design_parameter_values(design).items()]


def tick_due(epoch_s: float, period_s: float, now_s: float) -> int:
    """Return the number of the latest tick epoch_s + k period_s at or before now_s, k >= 0."""
    return max(int(math.floor((now_s - epoch_s) / period_s + TICK_ROUNDING)), 0)


class TrajectoryNode(ManagedNode):
    """Streams the demo trajectory's joint states, torques and end-effector point."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        trajectory_file = declare(self, [TRAJECTORY_FILE])[TRAJECTORY_FILE.name]
        config = load_trajectory_config(trajectory_file or None)
        options = declare(self, stream_specs(config), on_change=self._set_options)
        self._rate_hz = options['rate_hz']
        self._period_s = 1.0 / self._rate_hz
        # A thread that wants Python's lock (the GIL) waits up to the switch interval (5 ms
        # by default) for a busy thread, an optimisation in the same process, to let go:
        # the stream's thread must get it within a fraction of its period.
        self._switch_interval_s = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval_s, GIL_SWITCH_PERIODS * self._period_s))
        self._loop = options['loop']
        self._follow = options['follow_optimiser']
        config = replace(config, v_max_mps=options['v_max'], a_max_mps2=options['a_max'],
                         rate_hz=self._rate_hz)
        self._plan = config.plan()
        self._sampled: Optional[Cycle] = None
        # Guards the stream's state; the stream thread waits on it for its next tick.
        self._condition = threading.Condition()
        self._refusal: Optional[str] = None
        # Made once the node streams: a start-up refusal is the node's exit, not a report.
        self._health: Optional[Health] = None
        # Declared last: declaring a parameter runs the change callbacks of those before it.
        # A design whose path is not feasible refuses the node's start-up.
        params = declare_model(self, on_change=self._set_params,
                               check_params=self._check_params)
        self._choice = declare_mechanism(self)
        # The declared mechanism streamed on the generic path, once configured; None: the
        # pallet loader's closed forms.
        self._mechanism: Optional[conversions.Served] = None
        self._streamed: Cycle = self._sample(params)
        self._next: Optional[Cycle] = None
        self._running = False
        self._closing = False
        self._published = 0
        self._skipped = 0
        # The sample published last, in its cycle.
        self._index = 0
        self._start_timeline(time.monotonic())
        self._joint_states = self.create_publisher(JointState, JOINT_STATES_TOPIC,
                                                   STREAM_QUEUE_DEPTH)
        self._end_effector = self.create_publisher(PointStamped, END_EFFECTOR_TOPIC,
                                                   STREAM_QUEUE_DEPTH)
        self.create_subscription(OptimisationResult, RESULT_TOPIC, self._on_optimised_design,
                                 RESULT_QOS)
        self.create_service(Trigger, RESTART_SERVICE, self._restart, qos_profile=SERVICE_QOS)
        self._health = Health(self, 'stream', self._report)
        # robot_description, markers, joint_trajectory and plan_trajectory, of the streamed
        # design.
        self._visualisation = ArmVisualisation(self, config, self._rate_hz, lambda: self._index,
                                               lambda: self._mechanism)
        # A thread of its own rather than an executor timer: rclpy's MultiThreadedExecutor
        # starves timers while subscriptions in the same executor are busy (rclpy issue
        # 1223), which would stall the stream in a process that also receives messages.
        self._stream_thread = threading.Thread(target=self._stream, name='trajectory_stream',
                                               daemon=True)
        self._stream_thread.start()
        if self._choice.is_default:
            self.get_logger().info(f'{self._cycle_text()} of {self._streamed.describe()}')
        self.start()

    def configure_work(self) -> None:
        """Load the mechanism streamed and sample its path (raises ManipDesignError).

        A declared mechanism's path is sampled here: a bad file, or a design whose path is
        not feasible, fails configure with the reason.
        """
        served = conversions.load_served(self._choice.name, self._choice.solver,
                                         self._choice.xi)
        if not served.generic:
            self._mechanism = None
            if self._choice.xi:
                # The closed forms' design: design.xi sets design.l1 .. design.alpha.
                outcome = self.set_parameters_atomically(
                    design_parameters(Design.from_xi(served.xi)))
                if not outcome.successful:
                    raise ParameterError(f'design.xi: {outcome.reason}')
            return
        cycle = self._sample_mechanism(served, tuple(served.xi.tolist()))
        with self._condition:
            self._mechanism = served
            self._streamed, self._next = cycle, None
        self.get_logger().info(f'streaming {cycle.describe()}, joints '
                               f'{" ".join(cycle.frames.names)}')

    def _sample_mechanism(self, served: conversions.Served, xi: Tuple[float, ...]) -> Cycle:
        """Return the Cycle of a declared mechanism's design (raises ManipDesignError)."""
        if (self._sampled is not None and self._sampled.mechanism is served
                and self._sampled.xi == xi):
            return self._sampled
        motion = checked_mechanism_trajectory(served.mechanism, xi, self._plan, self._rate_hz)
        self._sampled = Cycle(self._streamed_params(), motion.samples,
                              conversions.mechanism_stream_frames(motion, served.mechanism),
                              served, xi)
        return self._sampled

    def _streamed_params(self) -> ModelParams:
        streamed = getattr(self, '_streamed', None)
        return streamed.params if streamed is not None else self._sampled.params

    def _show(self, cycle: Cycle) -> None:
        if cycle.mechanism is None:
            self._visualisation.show(cycle.params, cycle.samples)
        else:
            self._visualisation.show_mechanism(cycle.mechanism, cycle.xi, cycle.samples)

    def activate_work(self) -> None:
        """Show the streamed design and stream its cycle from the first sample."""
        with self._condition:
            self._show(self._streamed)
            self._start_timeline(time.monotonic())
            self._running = True
            self._condition.notify_all()

    def deactivate_work(self) -> None:
        """Stop the stream (it starts again from the first sample at the next activation)."""
        with self._condition:
            self._running = False
            self._condition.notify_all()

    def destroy_node(self):
        """Stop the stream, then destroy the node."""
        with self._condition:
            self._closing = True
            self._condition.notify_all()
        self._stream_thread.join()
        sys.setswitchinterval(self._switch_interval_s)
        return super().destroy_node()

    def _cycle_text(self) -> str:
        mode = 'looping' if self._loop else 'one-shot'
        return (f'{mode} trajectory through {len(self._plan.points)} points, '
                f'{self._plan.duration_s:.3f} s, {len(self._streamed.frames)} samples at '
                f'{self._rate_hz:g} Hz')

    def _sample(self, params: ModelParams) -> Cycle:
        """Return the Cycle of `params`, reusing the last one computed.

        Raises
        ------
        ManipDesignError
            If the path is not feasible for the design (out of reach, singular, beyond
            the angle limits).
        """
        if (self._sampled is not None and self._sampled.mechanism is None
                and self._sampled.params == params):
            return self._sampled
        samples = checked_trajectory(self._plan, params, self._rate_hz)
        self._sampled = Cycle(params, samples, conversions.stream_frames(samples))
        return self._sampled

    # --- the stream ------------------------------------------------------------------------

    def _start_timeline(self, now_s: float) -> None:
        """Start the tick grid at `now_s`: cycle 0 begins with tick 0 (under the condition)."""
        self._epoch_s = now_s
        # The health report's window of counts starts with the stream.
        self._window = (now_s, self._published, self._skipped)
        self._last_tick = -1
        self._cycle_tick = 0
        self._stamp_origin_ns: Optional[int] = None

    def _stream(self):
        with self._condition:
            while not self._closing:
                if not self._running:
                    self._condition.wait()
                    continue
                due_s = self._epoch_s + (self._last_tick + 1) * self._period_s
                delay_s = due_s - time.monotonic()
                if delay_s > 0.0:
                    self._condition.wait(delay_s)
                    continue
                if not self._publish_due(time.monotonic()):
                    return

    def _publish_due(self, now_s: float) -> bool:
        """Publish the sample of the time `now_s`; return False once the context is down."""
        tick = tick_due(self._epoch_s, self._period_s, now_s)
        if self._stamp_origin_ns is None:
            # A cycle starts with its first sample, even late: the arm rests there meanwhile.
            self._cycle_tick = max(self._cycle_tick, tick)
            self._begin_cycle(now_s)
        frames = self._streamed.frames
        last = len(frames) - 1
        index = min(tick - self._cycle_tick, last)
        stamp = conversions.stamp_of(self._stamp_origin_ns + frames.t_ns[index])
        try:
            self._joint_states.publish(conversions.joint_state(frames, index, stamp))
            self._end_effector.publish(conversions.end_effector_point(frames, index, stamp))
        except RuntimeError:
            # Ctrl-C shuts the context down before the node is destroyed.
            if self.context.ok():
                raise
            return False
        self._skipped += tick - self._last_tick - 1
        self._published += 1
        self._last_tick = tick
        self._index = index
        if index == last:
            self._end_cycle(len(frames))
        return True

    def _begin_cycle(self, now_s: float) -> None:
        """Take the pending model, and tie the cycle's stamps to the node clock."""
        if self._next is not None:
            self._streamed, self._next = self._next, None
            self._refusal = None
            self.get_logger().info(f'switched to {self._streamed.describe()}')
            self._show(self._streamed)
        cycle_start_s = self._epoch_s + self._cycle_tick * self._period_s
        # The clock's now, less the time since the cycle's start: a cycle's stamps follow
        # the node clock even if the system clock was adjusted meanwhile.
        since_start_ns = int(round((now_s - cycle_start_s) * conversions.NANOSECONDS_PER_SECOND))
        self._stamp_origin_ns = self.get_clock().now().nanoseconds - since_start_ns

    def _end_cycle(self, cycle_ticks: int) -> None:
        """After a cycle's last sample: the next cycle starts on the tick grid, or none."""
        self._cycle_tick += cycle_ticks
        self._stamp_origin_ns = None
        if self._loop:
            return
        self._running = False
        self.get_logger().info(
            f'one-shot trajectory done after {cycle_ticks} samples; call '
            'restart_trajectory to stream it again')

    def _restart(self, request, response):
        if not self.is_active:
            response.success = False
            response.message = f'not restarted: the node is {self.lifecycle_state}, not active'
            return response
        with self._condition:
            self._start_timeline(time.monotonic())
            self._running = True
            self._condition.notify_all()
            text = self._cycle_text()
        response.success = True
        response.message = f'restarted the {text} from its first sample'
        self.get_logger().info(response.message)
        return response

    # --- health ----------------------------------------------------------------------------

    def _report(self) -> Report:
        now_s = time.monotonic()
        with self._condition:
            published, skipped, running = self._published, self._skipped, self._running
            streamed, pending = self._streamed, self._next
            refusal = self._refusal
            window_start_s, window_published, window_skipped = self._window
            self._window = (now_s, published, skipped)
        achieved_hz = (published - window_published) / max(now_s - window_start_s, 1e-9)
        recent_skips = skipped - window_skipped
        state = 'streaming' if running else 'stopped: waiting for restart_trajectory'
        level = OK
        message = f'{state}, {achieved_hz:.1f} of {self._rate_hz:g} Hz'
        if running and achieved_hz < RATE_WARN_FRACTION * self._rate_hz:
            level = WARN
            message += f', {recent_skips} ticks skipped in the last window'
        if refusal is not None:
            level = WARN
            message += f'; kept the design: {refusal}'
        values = [
            ('state', state),
            ('rate requested (Hz)', f'{self._rate_hz:g}'),
            ('rate achieved (Hz)', f'{achieved_hz:.2f}'),
            ('ticks skipped in the window', str(recent_skips)),
            ('ticks skipped in all', str(skipped)),
            ('samples published', str(published)),
            ('design', str(streamed.design())),
            ('inertia', streamed.inertia()),
            ('design feasible', 'true'),
            ('min angle margin on the path',
             f'{float(np.min(streamed.samples.angle_margin)):.4g}'),
            ('peak torques (N m)', str(np.round(streamed.samples.peak_tau_nm, 3).tolist())),
            ('next design', str(pending.design()) if pending else 'none'),
            ('last refused design', refusal or 'none'),
        ]
        return Report(level, message, values)

    # --- model changes ----------------------------------------------------------------------

    def _check_params(self, params: ModelParams) -> None:
        """Refuse a model whose design cannot follow the path feasibly (with its reason)."""
        if getattr(self, '_mechanism', None) is not None:
            # The pallet loader's parameters: a declared mechanism's stream ignores them.
            return
        try:
            self._sample(params)
        except ManipDesignError as error:
            if self._health is None:
                raise
            refusal = f'refused design {params.design.xi.tolist()}: {error}'
            with self._condition:
                self._refusal = refusal
                current = self._target().design()
            self._health.record(refusal)
            self.get_logger().warning(f'{refusal}; keeping design {current}')
            raise

    def _target(self) -> Cycle:
        """Return the Cycle streamed from the next cycle on."""
        return self._next or self._streamed

    def _set_params(self, params: ModelParams) -> None:
        if self._mechanism is not None:
            self.get_logger().info(
                "the pallet loader's model parameters changed; the stream is "
                f"{self._mechanism.name}'s and keeps its design")
            return
        # A set that names the model's parameters without changing them changes nothing.
        with self._condition:
            if params == self._target().params:
                return
            cycle = self._sample(params)
            # Back to the model streamed now: nothing to switch to.
            self._next = None if params == self._streamed.params else cycle
        self.get_logger().info(f'from the next cycle on: {cycle.describe()}')

    def _set_options(self, values) -> None:
        self._loop = values['loop']
        self._follow = values['follow_optimiser']

    def _on_optimised_design(self, result: OptimisationResult) -> None:
        if not self._follow:
            self.get_logger().info('optimised_design: a result arrived; not followed '
                                   '(follow_optimiser is false)')
            return
        if not result.complete:
            self.get_logger().info('optimised_design: not followed: the run was cancelled '
                                   'before its end')
            return
        if self._mechanism is not None:
            self._follow_mechanism(result, self._mechanism)
            return
        try:
            design = conversions.design_from_msg(result.design)
        except ManipDesignError as error:
            text = f'optimised_design: refused: {error}'
            self._health.record(text)
            self.get_logger().warning(text)
            return
        # A refusal has been logged and reported by _check_params.
        self.set_parameters_atomically(design_parameters(design))

    def _follow_mechanism(self, result: OptimisationResult, served: conversions.Served) -> None:
        """Stream a declared mechanism's optimised design from the next cycle, if feasible."""
        try:
            xi = tuple(conversions.generic_xi_from_msg(result.design, served.mechanism)
                       .tolist())
            cycle = self._sample_mechanism(served, xi)
        except ManipDesignError as error:
            refusal = f'optimised_design: refused: {error}'
            with self._condition:
                self._refusal = refusal
            self._health.record(refusal)
            self.get_logger().warning(refusal)
            return
        with self._condition:
            if xi == self._target().xi:
                return
            self._next = None if xi == self._streamed.xi else cycle
        self.get_logger().info(f'from the next cycle on: {cycle.describe()}')


def main(args=None):
    """Run the trajectory node."""
    return run_nodes([TrajectoryNode], args, [NODE_NAME])
