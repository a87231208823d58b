"""The optimiser node: the design optimisation of section 5.2 as an action.

In the node's namespace (/manip_design in the launch file and the bring-up):
  optimise_design   action manip_design/action/OptimiseDesign   grid search, local refinement
                                                                 or both, with feedback
  optimised_design  topic  manip_design/action/OptimiseDesign_Result   the latest result that
                                                                 succeeded, or was cancelled
                                                                 after some evaluations
                                                                 (transient local, depth 1)

One goal at a time: a goal sent while another runs is accepted and ends at once, aborted
with code BUSY and a message naming the running goal. The optimisation runs in a reentrant
callback group, so under a MultiThreadedExecutor the cancel requests, the feedback timer
and the other nodes' callbacks keep being served meanwhile.
"""

from dataclasses import replace
import threading
import time

from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from manip_design.action import OptimiseDesign
from . import conversions
from .conversions import OptimiserDefaults, RequestError, ResultCode
from .parameters import declare, declare_model, one_of, ParameterSpec, positive
from .runtime import run_nodes
from ..errors import ManipDesignError
from ..optimise import load_optimise_config, Method, optimise
from ..optimise.results import LOCAL_METHODS

NODE_NAME = 'optimiser'
ACTION_NAME = 'optimise_design'
RESULT_TOPIC = 'optimised_design'
# Latched: a subscriber that comes later (the trajectory node) still gets the latest result.
RESULT_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)
DEFAULT_FEEDBACK_RATE_HZ = 10.0
# A goal sees a shutdown within one chunk of evaluations; this bounds the wait for it.
GOAL_STOP_WAIT_S = 10.0

OPTIMISE_FILE = ParameterSpec(
    'optimise_file', '', 'YAML file overriding the packaged config/optimise.yaml (grid, '
    'searches, local methods); empty: the packaged defaults', read_only=True)


def option_specs(config):
    """Return the specs of the node's optimiser options, defaults from `config`."""
    local_names = tuple(method.value for method in LOCAL_METHODS)
    return [
        ParameterSpec(
            'local_method', config.pipeline_local.value,
            "the pipeline's local method after culling: 'epigraph' (SLSQP on the epigraph "
            "form) or 'nelder-mead' (the report's Algorithm 3)",
            validate=one_of(*local_names)),
        ParameterSpec(
            'feedback_rate_hz', DEFAULT_FEEDBACK_RATE_HZ,
            'rate of the action feedback while a goal runs (Hz)', read_only=True,
            validate=positive),
    ]


def with_local_method(config, name):
    """Return `config` with the pipeline's local method `name`."""
    return replace(config, pipeline_local=Method(name))


def with_bounds(config, bounds):
    """Return `config` with `bounds` for both local methods; None leaves it unchanged."""
    if bounds is None:
        return config
    return replace(config, nelder_mead=replace(config.nelder_mead, bounds=bounds),
                   epigraph=replace(config.epigraph, bounds=bounds))


class _Run:
    """The goal being optimised, as the feedback timer reads it."""

    def __init__(self, goal_handle):
        self.goal_handle = goal_handle
        self.name = conversions.goal_name(goal_handle.goal_id)
        self.started = time.monotonic()
        self.grid = None
        self.progress = None

    def store(self, progress):
        """Keep the latest Progress (the optimiser's on_progress)."""
        # One assignment: the timer sees the previous report or this one, whole.
        self.progress = progress


class OptimiserNode(Node):
    """Runs the design optimisation as the OptimiseDesign action, one goal at a time."""

    # An optimisation runs in its goal's callback: the executor needs more threads.
    parallel_callbacks = True

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._params = declare_model(self, on_change=self._set_params)
        self._config = load_optimise_config(declare(self, [OPTIMISE_FILE])[OPTIMISE_FILE.name]
                                            or None)
        options = declare(self, option_specs(self._config), on_change=self._set_options)
        self._config = with_local_method(self._config, options['local_method'])
        self._lock = threading.Lock()
        self._running = None
        # Set while no goal runs: destroy_node waits for it, so that a goal's thread never
        # outlives the action server it answers through.
        self._idle = threading.Event()
        self._idle.set()
        # Why the process stops (runtime.run_nodes), once it does: goals end with it.
        self._stop_reason = None
        group = ReentrantCallbackGroup()
        self._results = self.create_publisher(OptimiseDesign.Result, RESULT_TOPIC, RESULT_QOS)
        self._server = ActionServer(self, OptimiseDesign, ACTION_NAME, self._execute,
                                    callback_group=group, cancel_callback=_accept_cancel)
        self.create_timer(1.0 / options['feedback_rate_hz'], self._publish_feedback,
                          callback_group=group)
        self.get_logger().info(
            f'optimising designs around {self._params.design.xi.tolist()} '
            f'({self._params.mass.inertia.value} inertias), pipeline local method '
            f'{self._config.pipeline_local.value}, feedback at '
            f'{options["feedback_rate_hz"]:g} Hz')

    def destroy_node(self):
        """Let a running goal stop (it sees the shutdown), then destroy the server and node."""
        if not self._idle.wait(timeout=GOAL_STOP_WAIT_S):
            self.get_logger().warning('a goal did not stop in time; destroying its server')
        self._server.destroy()
        super().destroy_node()

    def stop_work(self, reason):
        """End a running goal soon, aborted with `reason`; return True if one was running."""
        self._stop_reason = reason
        return not self._idle.is_set()

    def work_done(self):
        """Return True once no goal runs."""
        return self._idle.is_set()

    def _set_params(self, params):
        # A set that names the model's parameters without changing them changes nothing.
        if params == self._params:
            return
        # One assignment: a goal starting meanwhile sees the old or the new model whole.
        self._params = params
        self.get_logger().info(f'design now {params.design.xi.tolist()}, '
                               f'{params.mass.inertia.value} inertias')

    def _set_options(self, values):
        config = with_local_method(self._config, values['local_method'])
        if config == self._config:
            return
        # A running goal keeps the settings it started with.
        self._config = config
        self.get_logger().info(f'pipeline local method now {config.pipeline_local.value}')

    def _execute(self, goal_handle):
        run = _Run(goal_handle)
        with self._lock:
            running = self._running
            if running is None:
                self._running = run
                self._idle.clear()
        if running is not None:
            error = conversions.busy(running.name, time.monotonic() - running.started)
            self.get_logger().warning(f'goal {run.name}: {error}')
            return self._finish(run, conversions.fail(OptimiseDesign.Result(), error))
        try:
            result = self._optimise(run)
        finally:
            # Under the lock: no feedback of this goal is published after its result.
            with self._lock:
                self._running = None
        try:
            return self._finish(run, result)
        finally:
            self._idle.set()

    def _optimise(self, run):
        """Run the goal of `run`; return its result message, whatever happens."""
        params, config = self._params, self._config
        result_msg = OptimiseDesign.Result()
        try:
            request = conversions.optimise_request(
                run.goal_handle.request,
                OptimiserDefaults(design=params.design, mass=params.mass, grid=config.grid))
            run.grid = request.grid
            self.get_logger().info(
                f'goal {run.name}: {request.method.value} over {" ".join(request.grid.names)}, '
                f'a grid of {request.grid.size} designs')
            result = optimise(
                request.method, request.grid,
                replace(params, design=request.base_design, mass=request.mass),
                with_bounds(config, request.bounds), run.store,
                lambda: self._should_stop(run.goal_handle))
            return conversions.fill_optimise_result(result_msg, result, result.cancelled)
        except RequestError as error:
            self.get_logger().warning(f'goal {run.name}: {error}')
            return conversions.fail(result_msg, error)
        except ManipDesignError as error:
            self.get_logger().warning(f'goal {run.name}: {error}')
            return conversions.fail(result_msg, RequestError(ResultCode.INVALID_INPUT,
                                                             str(error)))
        except Exception as error:  # noqa: B902 (a bug must not take the node down)
            self.get_logger().error(f'goal {run.name}: internal error: {error!r}')
            return conversions.fail(
                result_msg, RequestError(ResultCode.INTERNAL_ERROR, f'internal error: {error!r}'))

    def _should_stop(self, goal_handle):
        # A shutdown (Ctrl-C) stops the run too, so that the executor can end.
        return (self._stop_reason is not None or not self.context.ok()
                or goal_handle.is_cancel_requested)

    def _finish(self, run, result_msg):
        """Set the goal's terminal state, publish a result worth keeping; return it."""
        if not self.context.ok():
            # Shutting down: no one is left to tell.
            return result_msg
        code = ResultCode(result_msg.code)
        goal_handle = run.goal_handle
        # Cut short by the process's stop, not by its client: aborted, saying why.
        stopped = (code is ResultCode.CANCELED and self._stop_reason is not None
                   and not goal_handle.is_cancel_requested)
        if stopped:
            result_msg.message = (f'aborted: {self._stop_reason}; the fields hold the best '
                                  f'design after {result_msg.evaluations} evaluations')
            self.get_logger().warning(f'goal {run.name}: {result_msg.message}')
        if code is ResultCode.SUCCESS:
            goal_handle.succeed()
        elif code is ResultCode.CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        if code in (ResultCode.SUCCESS, ResultCode.CANCELED) and not stopped:
            self.get_logger().info(
                f'goal {run.name}: {code.name.lower()}, tau_max {result_msg.tau_max:.2f} N m '
                f'after {result_msg.evaluations} evaluations in {result_msg.seconds:.2f} s')
        # A run cancelled before its first evaluation has found nothing worth switching to;
        # a run cut short by the shutdown has no one left to switch.
        if code is ResultCode.SUCCESS or (code is ResultCode.CANCELED and not stopped
                                          and result_msg.evaluations > 0):
            self._results.publish(result_msg)
        return result_msg

    def _publish_feedback(self):
        with self._lock:
            run = self._running
            if run is None or run.progress is None:
                return
            run.goal_handle.publish_feedback(conversions.optimise_feedback(
                run.progress, run.grid, time.monotonic() - run.started))


def _accept_cancel(cancel_request):
    return CancelResponse.ACCEPT


def main(args=None):
    """Run the optimiser node."""
    return run_nodes([OptimiserNode], args, [NODE_NAME])
