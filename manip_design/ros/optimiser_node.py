"""The optimiser node: the design optimisation of section 5.2 as an action.

In the node's namespace (/manip_design in the launch file and the bring-up):
  optimise_design   action manip_design/action/OptimiseDesign   grid search, local refinement
                                                                 or both, with feedback
  optimised_design  topic  manip_design/msg/OptimisationResult   the latest outcome worth
                                                                 keeping (transient local,
                                                                 depth 1)
  /diagnostics      topic  diagnostic_msgs/DiagnosticArray       idle or running, the last
                                                                 result, the last error (1 Hz)

One goal at a time: a goal sent while another is accepted or runs is rejected at goal time
(the goal response says accepted false; the node logs which goal runs). No goal holds the
node longer than the cell allows: a goal ends after goal_deadline_s, after
max_goal_evaluations criterion evaluations (a brute force that would need more is refused
at once, code INVALID_GRID), or once no client of the action is left in the ROS graph (its
client was killed): aborted with code LIMIT_REACHED (deadline, evaluations) or CANCELED
(client gone), the outcome holding the best design so far. With dask_workers or dask_scheduler
set, brute-force goals run their tasks on a Dask cluster (started or connected at the first
such goal, kept for the node's life); a cluster that cannot be had aborts the goal with
code CLUSTER_UNAVAILABLE. The optimisation runs in a reentrant
callback group, so under a MultiThreadedExecutor the cancel requests, the feedback timer
and the other nodes' callbacks keep being served meanwhile.

Its parameter `mechanism` (loaded at configure) chooses what is optimised: the pallet
loader by its grid kernel and local methods (the default), or any declared mechanism by the
generic path (mechanisms.criterion: brute, culling, nelder-mead, pipeline over its file's
grid; optimise.mechanism_front for the trade-offs), its designs as xi in the messages.

The latched outcome is replaced only by one at least as meaningful (conversions.latch_rank):
a complete run's by the next complete run's, never by a cancelled run's; a cancelled run's
only if it had fully evaluated a design in reach of the whole workspace. The default goal
(an empty one) must be servable: a configuration whose default grid is malformed, beyond the
physical domain or larger than max_grid_designs refuses the node's start-up, and a live
change that would make it so is refused.
"""

from dataclasses import replace
import threading
import time
from typing import Callable, Optional, Tuple

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup

from manip_design.action import OptimiseDesign
from manip_design.msg import OptimisationResult
from . import conversions
from .codes import answer, RequestError, ResultCode, settle_goal
from .conversions import (
    DEFAULT_MAX_GOAL_DESIGNS, latch_rank, MAX_GOAL_DESIGNS_LIMIT, OptimiserDefaults)
from .health import Health, OK, Report
from .lifecycle import ManagedNode
from .names import OPTIMISE_ACTION, RESULT_QOS, RESULT_TOPIC, SERVICE_QOS
from .parameters import declare, declare_mechanism, declare_model, Interval, ParameterSpec
from .pareto_server import ParetoServer
from .runtime import run_nodes
from ..criteria.criterion import criterion_sites
from ..errors import ClusterError, ParameterError
from ..mechanisms.criterion import optimise_mechanism
from ..model.params import Design, ModelParams
from ..optimise import load_optimise_config, Method, optimise, OptimiseConfig
from ..optimise.distributed import (ClusterSpec, DEFAULT_CONNECT_TIMEOUT_S, MAX_CONNECT_TIMEOUT_S,
                                    MAX_LOCAL_WORKERS, SweepCluster)
from ..optimise.results import LOCAL_METHODS

NODE_NAME = 'optimiser'
DEFAULT_FEEDBACK_RATE_HZ = 10.0
# Slower feedback leaves a client guessing; faster only costs the idle node its CPU.
FEEDBACK_RATE_INTERVAL = Interval(0.1, 100.0, 'Hz')
MAX_GOAL_DESIGNS_INTERVAL = Interval(1, MAX_GOAL_DESIGNS_LIMIT, 'designs')
# A goal sees a shutdown within one chunk of evaluations; this bounds the wait for it.
GOAL_STOP_WAIT_S = 10.0
# A goal's wall-clock budget: an hour by default (the report's brute force took 55 min in
# Matlab; here about a minute), at most a day.
DEFAULT_GOAL_DEADLINE_S = 3600.0
GOAL_DEADLINE_INTERVAL = Interval(1.0, 86400.0, 's')
# A goal's budget of criterion evaluations: 4e8 is the report's brute force (658845) six
# hundred times over, a few minutes of this machine.
DEFAULT_MAX_GOAL_EVALUATIONS = 400_000_000
MAX_GOAL_EVALUATIONS_INTERVAL = Interval(1, 10**12, 'evaluations')
# How often a running goal looks whether a client of the action is still in the graph (s),
# and how long none must be seen before the goal ends: a client's discovery can lag its goal.
CLIENT_CHECK_S = 1.0
CLIENT_GONE_S = 2.0
DEACTIVATED = 'the node was deactivated'

OPTIMISE_FILE = ParameterSpec(
    'optimise_file', '', 'YAML file overriding the packaged config/optimise.yaml (grid, '
    'searches, local methods); empty: the packaged defaults', read_only=True)


def option_specs(config: OptimiseConfig) -> list:
    """Return the specs of the node's optimiser options, defaults from `config`."""
    local_names = tuple(method.value for method in LOCAL_METHODS)
    return [
        ParameterSpec(
            'local_method', config.pipeline_local.value,
            "the pipeline's local method after culling: 'epigraph' (SLSQP on the epigraph "
            "form) or 'nelder-mead' (the report's Algorithm 3)", choices=local_names),
        ParameterSpec(
            'feedback_rate_hz', DEFAULT_FEEDBACK_RATE_HZ,
            'rate of the action feedback while a goal runs (Hz)', read_only=True,
            interval=FEEDBACK_RATE_INTERVAL),
        ParameterSpec(
            'goal_deadline_s', DEFAULT_GOAL_DEADLINE_S,
            "a goal's wall-clock budget (s): it then ends, aborted with code LIMIT_REACHED "
            'and the best design so far', interval=GOAL_DEADLINE_INTERVAL),
        ParameterSpec(
            'max_goal_evaluations', DEFAULT_MAX_GOAL_EVALUATIONS,
            "a goal's budget of criterion evaluations (one design at one point): a brute "
            'force that needs more is refused, any other goal ends on reaching it (code '
            'LIMIT_REACHED)', interval=MAX_GOAL_EVALUATIONS_INTERVAL),
        ParameterSpec(
            'max_grid_designs', DEFAULT_MAX_GOAL_DESIGNS,
            'the largest grid a goal may search (designs): a culling run keeps a few bytes '
            'per design in this process', interval=MAX_GOAL_DESIGNS_INTERVAL),
    ] + CLUSTER_SPECS


CLUSTER_SPECS = [
    ParameterSpec(
        'dask_workers', 0,
        'brute force: start a local Dask cluster of this many worker processes on this '
        'machine (loopback only) at the first brute-force goal, kept while the node runs; '
        '0: run in the process of the node', read_only=True,
        interval=Interval(0, MAX_LOCAL_WORKERS, 'workers')),
    ParameterSpec(
        'dask_scheduler', '',
        'brute force: run the tasks on the running Dask cluster of this scheduler, '
        'tcp://HOST:PORT; empty for none', read_only=True),
    ParameterSpec(
        'dask_timeout_s', DEFAULT_CONNECT_TIMEOUT_S,
        'how long a goal waits for the Dask scheduler and its first worker (s)',
        read_only=True, interval=Interval(0.1, MAX_CONNECT_TIMEOUT_S, 's')),
]


def cluster_spec(values: dict) -> Optional[ClusterSpec]:
    """Return the ClusterSpec of the dask_* parameter values, or None (no cluster).

    Raises
    ------
    ParameterError
        If both dask_workers and dask_scheduler are set, or the address is not one.
    """
    if not values['dask_workers'] and not values['dask_scheduler']:
        return None
    return ClusterSpec(workers=values['dask_workers'], scheduler=values['dask_scheduler'],
                       connect_timeout_s=values['dask_timeout_s'])


def with_local_method(config: OptimiseConfig, name: str) -> OptimiseConfig:
    """Return `config` with the pipeline's local method `name`."""
    return replace(config, pipeline_local=Method(name))


def with_bounds(config: OptimiseConfig, bounds) -> OptimiseConfig:
    """Return `config` with `bounds` for both local methods; None leaves it unchanged."""
    if bounds is None:
        return config
    return replace(config, nelder_mead=replace(config.nelder_mead, bounds=bounds),
                   epigraph=replace(config.epigraph, bounds=bounds))


def require_default_goal(params: ModelParams, config: OptimiseConfig,
                         max_designs: int) -> None:
    """Raise ParameterError unless an empty goal could run with these settings."""
    defaults = OptimiserDefaults(design=params.design, mass=params.mass, grid=config.grid,
                                 max_designs=max_designs, criterion=params.criterion)
    try:
        conversions.optimise_request(OptimiseDesign.Goal(), defaults)
    except RequestError as error:
        raise ParameterError(f'the default goal could not run: {error}') from None


def with_top(config: OptimiseConfig, top: int) -> OptimiseConfig:
    """Return `config` whose grid searches return the `top` best designs."""
    return replace(config, search=replace(config.search, top=top))


class _Run:
    """The goal being optimised, as the feedback timer reads it, and its budget."""

    def __init__(self, goal_handle, deadline_s: float, max_evaluations: int):
        self.goal_handle = goal_handle
        self.name = conversions.goal_name(goal_handle.goal_id)
        self.started = time.monotonic()
        self.deadline_s = deadline_s
        self.max_evaluations = max_evaluations
        self.grid = None
        # The declared mechanism of a goal on the generic path; None: the pallet loader's.
        self.served = None
        self.progress = None
        # Why the goal ends before its end, other than a cancel: (code, reason).
        self.limit: Optional[Tuple[ResultCode, str]] = None
        self._client_checked = self.started
        self._client_seen = self.started

    def store(self, progress):
        """Keep the latest Progress (the optimiser's on_progress)."""
        # One assignment: the timer sees the previous report or this one, whole.
        self.progress = progress

    def over_budget(self, clients: Callable[[], int]) -> bool:
        """Return True once the goal is past its deadline or evaluations, or its client left.

        `clients` counts the action's clients in the graph; it is asked every CLIENT_CHECK_S.
        """
        if self.limit is not None:
            return True
        now = time.monotonic()
        evaluations = self.progress.evaluations if self.progress is not None else 0
        if now - self.started > self.deadline_s:
            self.limit = (ResultCode.LIMIT_REACHED,
                          f'the goal ran past its deadline of {self.deadline_s:g} s '
                          '(goal_deadline_s)')
        elif evaluations >= self.max_evaluations:
            self.limit = (ResultCode.LIMIT_REACHED,
                          f'the goal reached {self.max_evaluations} criterion evaluations '
                          '(max_goal_evaluations)')
        elif now - self._client_checked >= CLIENT_CHECK_S:
            self._client_checked = now
            if clients() > 0:
                self._client_seen = now
            elif now - self._client_seen >= CLIENT_GONE_S:
                self.limit = (ResultCode.CANCELED,
                              "no client of the action is left: the goal's client is gone")
        return self.limit is not None


class OptimiserNode(ManagedNode):
    """Runs the design optimisation as the OptimiseDesign action, one goal at a time."""

    # An optimisation runs in its goal's callback: the executor needs more threads.
    parallel_callbacks = True

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._params: Optional[ModelParams] = None
        self._config = load_optimise_config(declare(self, [OPTIMISE_FILE])[OPTIMISE_FILE.name]
                                            or None)
        options = declare(self, option_specs(self._config), check_values=self._check_options,
                          on_change=self._set_options)
        self._config = with_local_method(self._config, options['local_method'])
        self._max_designs = options['max_grid_designs']
        self._budget = (options['goal_deadline_s'], options['max_goal_evaluations'])
        self._cluster_spec = cluster_spec(options)
        self._cluster: Optional[SweepCluster] = None
        self._params = declare_model(
            self, on_change=self._set_params,
            check_params=lambda params: require_default_goal(params, self._config,
                                                             self._max_designs))
        self._choice = declare_mechanism(self)
        self._served: Optional[conversions.Served] = None
        self._lock = threading.Lock()
        self._running: Optional[_Run] = None
        # Set from a goal's acceptance to its end: the next goal is rejected meanwhile.
        self._reserved_at: Optional[float] = None
        # (goal, code, message) of the last goal that ended, and the latched result's rank.
        self._last: Optional[Tuple[str, ResultCode, str]] = None
        self._latched_rank = 0
        # Set while no goal runs: destroy_node waits for it, so that a goal's thread never
        # outlives the action server it answers through.
        self._idle = threading.Event()
        self._idle.set()
        # Why the process stops (runtime.run_nodes), once it does: goals end with it.
        self._stop_reason: Optional[str] = None
        group = ReentrantCallbackGroup()
        self._results = self.create_publisher(OptimisationResult, RESULT_TOPIC, RESULT_QOS)
        self._server = ActionServer(
            self, OptimiseDesign, OPTIMISE_ACTION, self._execute, callback_group=group,
            goal_callback=self._on_goal, cancel_callback=_accept_cancel,
            goal_service_qos_profile=SERVICE_QOS, result_service_qos_profile=SERVICE_QOS,
            cancel_service_qos_profile=SERVICE_QOS)
        self.create_timer(1.0 / options['feedback_rate_hz'], self._publish_feedback,
                          callback_group=group)
        # The design trade-offs: the action optimise_pareto and the topic pareto_front.
        self._pareto = ParetoServer(self, lambda: (self._params, self._config, self._max_designs),
                                    lambda: self._stop_reason is not None, group,
                                    lambda: self._served)
        self._health = Health(self, 'optimiser', self._report)
        if self._choice.is_default:
            self.get_logger().info(
                f'optimising designs around {self._params.design.xi.tolist()} '
                f'({self._params.mass.inertia.value} inertias), pipeline local method '
                f'{self._config.pipeline_local.value}, feedback at '
                f'{options["feedback_rate_hz"]:g} Hz')
        self.start()

    def configure_work(self) -> None:
        """Load the mechanism optimised (raises MechanismFileError naming a bad file's field)."""
        served = conversions.load_served(self._choice.name, self._choice.solver,
                                         self._choice.xi)
        if not self._choice.is_default:
            self.get_logger().info(
                f'optimising designs of {served.name} around {served.xi.tolist()} '
                f'[{" ".join(served.parameter_names)}] by the '
                f'{"generic" if served.generic else "closed-form"} solver')
        if not served.generic and self._choice.xi:
            # The closed forms' design: design.xi in place of design.l1 .. design.alpha.
            self._params = replace(self._params, design=Design.from_xi(served.xi))
        self._served = served

    def destroy_node(self):
        """Let a running goal stop (it sees the shutdown), then destroy the server and node."""
        if not self._idle.wait(timeout=GOAL_STOP_WAIT_S):
            self.get_logger().warning('a goal did not stop in time; destroying its server')
        self._close_cluster()
        self._pareto.destroy()
        self._server.destroy()
        super().destroy_node()

    def deactivate_work(self) -> None:
        """Abort a running goal (its client told why) and wait for its end."""
        with self._lock:
            if self._running is not None:
                self._running.limit = (ResultCode.CANCELED, DEACTIVATED)
        if not self._idle.wait(timeout=GOAL_STOP_WAIT_S):
            self.get_logger().warning('a goal did not stop in time at deactivate')

    def cleanup_work(self) -> None:
        """Close the Dask cluster of brute-force goals, if one was started."""
        self._close_cluster()

    def stop_work(self, reason: str) -> bool:
        """End a running goal soon, aborted with `reason`; return True if one was running."""
        self._stop_reason = reason
        return not self.work_done()

    def work_done(self) -> bool:
        """Return True once no goal runs."""
        return self._idle.is_set() and self._pareto.idle()

    def _check_options(self, values) -> None:
        cluster_spec(values)
        # At start-up the model is not declared yet; declare_model checks the default goal.
        if self._params is not None:
            require_default_goal(self._params, with_local_method(
                self._config, values['local_method']), values['max_grid_designs'])

    def _sweep_cluster(self, method: Method) -> Optional[SweepCluster]:
        """Return the SweepCluster for a goal of `method`, or None to run in this process."""
        if method is not Method.BRUTE or self._cluster_spec is None:
            return None
        if self._cluster is None:
            # Goals run one at a time: no other goal starts a cluster meanwhile.
            self._cluster = SweepCluster(self._cluster_spec)
            self.get_logger().info(f'brute force runs on {self._cluster.description}')
        return self._cluster

    def _close_cluster(self) -> None:
        cluster, self._cluster = self._cluster, None
        if cluster is not None:
            cluster.close()

    def _set_params(self, params: ModelParams) -> None:
        # A set that names the model's parameters without changing them changes nothing.
        if params == self._params:
            return
        # One assignment: a goal starting meanwhile sees the old or the new model whole.
        self._params = params
        self.get_logger().info(f'design now {params.design.xi.tolist()}, '
                               f'{params.mass.inertia.value} inertias')

    def _set_options(self, values) -> None:
        self._max_designs = values['max_grid_designs']
        self._budget = (values['goal_deadline_s'], values['max_goal_evaluations'])
        config = with_local_method(self._config, values['local_method'])
        if config == self._config:
            return
        # A running goal keeps the settings it started with.
        self._config = config
        self.get_logger().info(f'pipeline local method now {config.pipeline_local.value}')

    def _on_goal(self, goal_request) -> GoalResponse:
        """Accept a goal if none is accepted or running; reserve the node for it."""
        with self._lock:
            running, reserved_at = self._running, self._reserved_at
            if reserved_at is None and self._stop_reason is None and self.is_active:
                self._reserved_at = time.monotonic()
                self._idle.clear()
                return GoalResponse.ACCEPT
        if running is not None:
            error = conversions.busy(running.name, time.monotonic() - running.started)
        elif reserved_at is not None:
            error = RequestError(ResultCode.BUSY, 'another goal was just accepted')
        elif not self.is_active:
            error = RequestError(ResultCode.NOT_ACTIVE, f'the node is {self.lifecycle_state}')
        else:
            error = RequestError(ResultCode.BUSY, self._stop_reason or 'stopping')
        self.get_logger().warning(f'rejected a goal: {error}')
        self._health.record(f'rejected a goal: {error}')
        return GoalResponse.REJECT

    def _execute(self, goal_handle):
        run = _Run(goal_handle, *self._budget)
        with self._lock:
            self._running = run
            if not self.is_active:
                # Deactivated between the goal's acceptance and its start.
                run.limit = (ResultCode.CANCELED, DEACTIVATED)
        try:
            result = answer(OptimiseDesign.Result(), lambda: self._optimise(run),
                            self.get_logger(), f'goal {run.name}', self._health.record_error)
        finally:
            # Under the lock: no feedback of this goal is published after its result.
            with self._lock:
                self._running = None
        try:
            return self._finish(run, result)
        finally:
            with self._lock:
                self._reserved_at = None
            self._idle.set()

    def _optimise(self, run: _Run) -> OptimiseDesign.Result:
        """Run the goal of `run`; return its result message (raises RequestError)."""
        params, config, served = self._params, self._config, self._served
        if served is not None and served.generic:
            return self._optimise_mechanism(run, params, served)
        request = conversions.optimise_request(
            run.goal_handle.request,
            OptimiserDefaults(design=params.design, mass=params.mass, grid=config.grid,
                              max_designs=self._max_designs, criterion=params.criterion))
        run.grid = request.grid
        require_evaluation_budget(request, run.max_evaluations)
        self.get_logger().info(
            f'goal {run.name}: {request.method.value} over {" ".join(request.grid.names)}, '
            f'a grid of {request.grid.size} designs, criterion {request.criterion.name.value}')
        try:
            result = optimise(
                request.method, request.grid,
                replace(params, design=request.base_design, mass=request.mass,
                        criterion=request.criterion),
                with_top(with_bounds(config, request.bounds), request.top), run.store,
                lambda: self._should_stop(run),
                cluster=self._sweep_cluster(request.method))
        except ClusterError:
            # CLUSTER_UNAVAILABLE; the next brute-force goal starts or connects anew.
            self._close_cluster()
            raise
        return conversions.fill_optimise_result(OptimiseDesign.Result(), result)

    def _optimise_mechanism(self, run: _Run, params: ModelParams,
                            served: conversions.Served) -> OptimiseDesign.Result:
        """Run the goal of `run` for a declared mechanism (mechanisms.criterion)."""
        request = conversions.mechanism_goal(run.goal_handle.request, served, params.criterion,
                                             self._max_designs)
        run.grid = request.grid
        run.served = served
        points = len(served.mechanism.spec.workspace.points())
        needed = request.grid.size * points
        if request.method == 'brute' and needed > run.max_evaluations:
            raise RequestError(
                ResultCode.INVALID_GRID,
                f'a brute force over {request.grid.size} designs at {points} points needs '
                f'{needed} criterion evaluations, more than the {run.max_evaluations} of a '
                'goal (max_goal_evaluations)')
        self.get_logger().info(
            f'goal {run.name}: {request.method} of {served.name} over '
            f'{" ".join(request.grid.names)}, a grid of {request.grid.size} designs, criterion '
            f'{request.criterion.name.value}')
        result = optimise_mechanism(served.mechanism, request.grid, request.criterion,
                                    request.method, run.store, lambda: self._should_stop(run),
                                    request.top)
        return conversions.fill_mechanism_result(OptimiseDesign.Result(), result, served,
                                                 request.criterion)

    def _should_stop(self, run: _Run) -> bool:
        # A shutdown (Ctrl-C) stops the run too, so that the executor can end.
        return (self._stop_reason is not None or not self.context.ok()
                or run.goal_handle.is_cancel_requested or run.over_budget(self._action_clients))

    def _action_clients(self) -> int:
        return self.count_clients(f'{OPTIMISE_ACTION}/_action/get_result')

    def _finish(self, run: _Run, result_msg: OptimiseDesign.Result) -> OptimiseDesign.Result:
        """Set the goal's terminal state, latch a result worth keeping; return it."""
        if not self.context.ok():
            # Shutting down: no one is left to tell.
            return result_msg
        code = ResultCode(result_msg.code)
        goal_handle = run.goal_handle
        outcome = result_msg.outcome
        # Cut short by the process's stop, not by its client: aborted, saying why.
        cut_short = code is ResultCode.CANCELED and not goal_handle.is_cancel_requested
        stopped = cut_short and self._stop_reason is not None
        reason = self._stop_reason if stopped else (run.limit[1] if run.limit else None)
        if cut_short and reason is not None:
            if not stopped and run.limit is not None:
                code = run.limit[0]
                result_msg.code = int(code)
            result_msg.message = (f'aborted: {reason}; the outcome holds the best '
                                  f'design after {outcome.evaluations} evaluations')
            self.get_logger().warning(f'goal {run.name}: {result_msg.message}')
        settle_goal(goal_handle, code)
        if code in (ResultCode.SUCCESS, ResultCode.CANCELED) and reason is None:
            self.get_logger().info(
                f'goal {run.name}: {code.name.lower()}, tau_max {outcome.tau_max:.2f} N m '
                f'after {outcome.evaluations} evaluations in {outcome.seconds:.2f} s')
        # A run cut short by the shutdown has no one left to switch.
        rank = 0 if stopped else latch_rank(result_msg)
        with self._lock:
            self._last = (run.name, code, result_msg.message)
            latch = rank > 0 and rank >= self._latched_rank
            if latch:
                self._latched_rank = rank
        if latch:
            self._results.publish(outcome)
        return result_msg

    def _publish_feedback(self):
        with self._lock:
            run = self._running
            if run is None or run.progress is None:
                return
            elapsed_s = time.monotonic() - run.started
            if run.served is not None:
                feedback = conversions.mechanism_feedback(run.progress, run.grid, run.served,
                                                          elapsed_s)
            else:
                feedback = conversions.optimise_feedback(run.progress, run.grid, elapsed_s)
            run.goal_handle.publish_feedback(feedback)

    def _report(self) -> Report:
        with self._lock:
            run, last, latched_rank = self._running, self._last, self._latched_rank
        if run is None:
            state = 'idle'
            values = [('state', state)]
        else:
            progress = run.progress
            elapsed_s = time.monotonic() - run.started
            state = f'running goal {run.name} for {elapsed_s:.1f} s'
            values = [('state', 'running'), ('goal', run.name),
                      ('seconds', f'{elapsed_s:.1f}')]
            if progress is not None:
                values += [('phase', progress.phase.value),
                           ('evaluations', str(progress.evaluations)),
                           ('best tau_max (N m)', f'{progress.tau_max:.6g}')]
        if last is None:
            values += [('last goal', 'none'), ('last result code', 'none'),
                       ('last result message', 'none')]
            message = f'{state}; no goal yet'
        else:
            name, code, text = last
            values += [('last goal', name), ('last result code', f'{code.name} ({int(code)})'),
                       ('last result message', text)]
            message = f'{state}; last goal {code.name}'
        values += [('latched result', {0: 'none', 1: 'a cancelled run', 2: 'a complete run'}[
                       latched_rank]),
                   ('local method', self._config.pipeline_local.value),
                   ('max grid designs', str(self._max_designs))]
        return Report(OK, message, values)


def require_evaluation_budget(request: conversions.OptimiseRequest, budget: int) -> None:
    """Refuse a brute force that needs more than `budget` evaluations (INVALID_GRID)."""
    if request.method is not Method.BRUTE:
        return
    needed = request.grid.size * len(criterion_sites(request.criterion))
    if needed > budget:
        raise RequestError(
            ResultCode.INVALID_GRID,
            f'a brute force over {request.grid.size} designs at '
            f'{needed // request.grid.size} points needs {needed} criterion evaluations, more '
            f'than the {budget} of a goal (max_goal_evaluations)')


def _accept_cancel(cancel_request):
    return CancelResponse.ACCEPT


def main(args=None):
    """Run the optimiser node."""
    return run_nodes([OptimiserNode], args, [NODE_NAME])
