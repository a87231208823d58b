"""The design trade-offs as an action of the optimiser node: OptimisePareto.

In the node's namespace (/manip_design in the launch file and the bring-up):
  optimise_pareto  action manip_design/action/OptimisePareto  the exact grid front or
                                                               NSGA-II's, with feedback
  pareto_front     topic  manip_design/msg/ParetoFront         the latest non-empty front
                                                               (transient local, depth 1)

The optimiser node mounts a ParetoServer on itself; the server reads the node's model,
grid settings and max_grid_designs at each goal. One trade-off goal at a time (a second
one ends at once with BUSY); it runs beside an OptimiseDesign goal, in the node's reentrant
callback group. Feedback is published as each chunk of the grid (each Dask task) or each
NSGA-II generation completes; a cancel ends the search within a chunk or a generation, and
the result holds the front of the designs evaluated so far (code CANCELED). The goal's grid
fields mean what they mean in OptimiseDesign, and are checked by the same conversion.
"""

from dataclasses import replace
import threading
import time
from typing import Any, Callable, Optional, Sequence

from rclpy.action import ActionServer, CancelResponse, GoalResponse

from manip_design.action import OptimiseDesign, OptimisePareto
from manip_design.msg import ParetoFront as ParetoFrontMsg
from . import conversions
from .codes import answer, guard, RequestError, ResultCode, settle_goal
from .conversions import OptimiserDefaults
from .names import PARETO_ACTION, PARETO_TOPIC, RESULT_QOS, SERVICE_QOS
from ..model.params import ModelParams
from ..optimise import mechanism_front
from ..optimise.nsga2 import measured_beside_grid, nsga2_front, Nsga2Settings
from ..optimise.objectives import parse_objectives
from ..optimise.pareto import FrontMethod, FrontProgress, grid_front
from ..optimise.settings import OptimiseConfig
from ..validation import parse_choice

# How long destroy() waits for a running goal to see the shutdown (s).
GOAL_STOP_WAIT_S = 10.0
# The goal fields that mean what they mean in an OptimiseDesign goal.
GRID_FIELDS = ('optimise', 'use_centre', 'centre', 'step', 'n_min', 'n_max', 'inertia',
               'criterion', 'aggregate', 'force', 'payloads', 'path')

# What the node gives the server at each goal: its model, its optimiser settings and the
# largest grid it accepts.
NodeSettings = Callable[[], 'tuple[ModelParams, OptimiseConfig, int]']


class ParetoServer:
    """Serves OptimisePareto on `node` and latches its fronts on pareto_front.

    Parameters
    ----------
    node : rclpy.node.Node
    settings : callable() -> (ModelParams, OptimiseConfig, int)
        The node's model, optimiser settings and max_grid_designs, read at each goal.
    stopping : callable() -> bool
        True once the node stops (a shutdown): a running goal ends.
    callback_group : rclpy callback group
        Reentrant: cancel requests are served while a goal runs.
    """

    def __init__(self, node: Any, settings: NodeSettings, stopping: Callable[[], bool],
                 callback_group: Any,
                 served: Callable[[], Optional[conversions.Served]] = lambda: None) -> None:
        self._node = node
        self._served = served
        self._settings = settings
        self._stopping = stopping
        self._lock = threading.Lock()
        self._running: Optional[tuple] = None
        # Set from a goal's acceptance to its end: the next goal is rejected meanwhile.
        self._reserved = False
        self._idle = threading.Event()
        self._idle.set()
        self._publisher = node.create_publisher(ParetoFrontMsg, PARETO_TOPIC, RESULT_QOS)
        self._server = ActionServer(
            node, OptimisePareto, PARETO_ACTION, self._execute, callback_group=callback_group,
            goal_callback=self._on_goal, cancel_callback=lambda request: CancelResponse.ACCEPT,
            goal_service_qos_profile=SERVICE_QOS, result_service_qos_profile=SERVICE_QOS,
            cancel_service_qos_profile=SERVICE_QOS)

    def idle(self) -> bool:
        """Return True while no trade-off goal runs."""
        return self._idle.is_set()

    def destroy(self) -> None:
        """Let a running goal see the shutdown, then destroy the action server."""
        if not self._idle.wait(timeout=GOAL_STOP_WAIT_S):
            self._node.get_logger().warning('a trade-off goal did not stop in time')
        self._server.destroy()

    def _on_goal(self, goal_request: Any) -> GoalResponse:
        """Accept a goal if no trade-off goal is accepted or running and the node is active."""
        with self._lock:
            running, reserved = self._running, self._reserved
            if not reserved and not self._stopping() and self._node.is_active:
                self._reserved = True
                self._idle.clear()
                return GoalResponse.ACCEPT
        if running is not None:
            error = conversions.busy(running[0], time.monotonic() - running[1])
        elif reserved:
            error = RequestError(ResultCode.BUSY, 'another trade-off goal was just accepted')
        elif not self._node.is_active:
            error = RequestError(ResultCode.NOT_ACTIVE,
                                 f'the node is {self._node.lifecycle_state}')
        else:
            error = RequestError(ResultCode.BUSY, 'stopping')
        self._node.get_logger().warning(f'rejected a trade-off goal: {error}')
        return GoalResponse.REJECT

    def _execute(self, goal_handle: Any) -> OptimisePareto.Result:
        name = conversions.goal_name(goal_handle.goal_id)
        started = time.monotonic()
        with self._lock:
            self._running = (name, started)
        try:
            result = answer(OptimisePareto.Result(),
                            lambda: self._search(goal_handle, started),
                            self._node.get_logger(), f'trade-off goal {name}')
            return self._finish(goal_handle, name, result)
        finally:
            with self._lock:
                self._running = None
                self._reserved = False
            self._idle.set()

    def _finish(self, goal_handle: Any, name: str,
                result: OptimisePareto.Result) -> OptimisePareto.Result:
        code = ResultCode(result.code)
        if not self._node.context.ok():
            return result
        settle_goal(goal_handle, code)
        front = result.front
        if code in (ResultCode.SUCCESS, ResultCode.CANCELED):
            self._node.get_logger().info(
                f'trade-off goal {name}: {code.name.lower()}, {len(front.members)} designs on '
                f'the {front.method} front after {front.evaluations} evaluations in '
                f'{front.seconds:.2f} s')
            if front.members:
                self._publisher.publish(front)
        return result

    def _search(self, goal_handle: Any, started: float) -> OptimisePareto.Result:
        """Run the goal; return its result message (raises RequestError)."""
        goal = goal_handle.request
        params, config, max_designs = self._settings()
        served = self._served()
        if served is not None and served.generic:
            return self._search_mechanism(goal_handle, started, params, config, max_designs,
                                          served)
        request = conversions.optimise_request(
            _design_goal(goal), OptimiserDefaults(design=params.design, mass=params.mass,
                                                  grid=config.grid, max_designs=max_designs,
                                                  criterion=params.criterion))
        method, objectives, reference, settings = _choices(goal)
        params = replace(params, design=request.base_design, mass=request.mass,
                         criterion=request.criterion)

        def on_progress(progress: FrontProgress) -> None:
            goal_handle.publish_feedback(
                conversions.pareto_feedback(progress, time.monotonic() - started))

        def should_stop() -> bool:
            return (self._stopping() or not self._node.context.ok()
                    or goal_handle.is_cancel_requested)

        chunk = config.search.chunk_evaluations
        self._node.get_logger().info(
            f'trade-off goal: {method.value} front of {" ".join(o.value for o in objectives)} '
            f'over a grid of {request.grid.size} designs')
        if method is FrontMethod.GRID:
            front = grid_front(request.grid, params, objectives, chunk, on_progress,
                               should_stop)
            if reference is not None and front.members:
                front = guard(ResultCode.INVALID_INPUT, front.measured, reference)
        else:
            front = nsga2_front(request.grid, params, objectives, settings, on_progress,
                                should_stop)
            front = guard(ResultCode.INVALID_INPUT, measured_beside_grid, front,
                          request.grid, params, chunk, reference, should_stop)
        return conversions.fill_pareto_result(
            OptimisePareto.Result(), front,
            conversions.pareto_front_msg(front, request.criterion.name.value))

    def _search_mechanism(self, goal_handle: Any, started: float, params: ModelParams,
                          config: OptimiseConfig, max_designs: int,
                          served: conversions.Served) -> OptimisePareto.Result:
        """Run a trade-off goal for a declared mechanism (optimise.mechanism_front)."""
        goal = goal_handle.request
        request = conversions.mechanism_goal(_design_goal(goal), served, params.criterion,
                                             max_designs)
        method, objectives, reference, settings = _choices(goal)

        def on_progress(progress: FrontProgress) -> None:
            goal_handle.publish_feedback(
                conversions.pareto_feedback(progress, time.monotonic() - started))

        def should_stop() -> bool:
            return (self._stopping() or not self._node.context.ok()
                    or goal_handle.is_cancel_requested)

        chunk = config.search.chunk_evaluations
        runs = (served.mechanism, request.grid, request.criterion, objectives)
        self._node.get_logger().info(
            f'trade-off goal: {method.value} front of {" ".join(o.value for o in objectives)} '
            f'of {served.name} over a grid of {request.grid.size} designs')
        if method is FrontMethod.GRID:
            front = mechanism_front.mechanism_grid_front(*runs, chunk, on_progress,
                                                         should_stop)
            if reference is not None and front.members:
                front = guard(ResultCode.INVALID_INPUT, front.measured, reference)
        else:
            front = mechanism_front.mechanism_nsga2_front(*runs, settings, on_progress,
                                                          should_stop)
            front = guard(ResultCode.INVALID_INPUT,
                          mechanism_front.mechanism_measured_beside_grid, front, *runs[:3],
                          chunk, reference, should_stop)
        return conversions.fill_pareto_result(
            OptimisePareto.Result(), front,
            conversions.mechanism_front_msg(front, request.criterion.name.value, served))


def _choices(goal: Any) -> tuple:
    """Return a trade-off goal's (method, objectives, reference point, NSGA-II settings)."""
    method = guard(ResultCode.INVALID_INPUT, parse_choice, 'method',
                   conversions.choice_text('method', goal.method) or FrontMethod.GRID.value,
                   FrontMethod)
    objectives = guard(ResultCode.INVALID_INPUT, parse_objectives,
                       [conversions.choice_text('objective', name)
                        for name in goal.objectives] or None)
    reference = _reference(goal.reference_point, len(objectives))
    defaults = Nsga2Settings()
    settings = guard(ResultCode.INVALID_INPUT, Nsga2Settings,
                     goal.population or defaults.population,
                     goal.generations or defaults.generations, goal.seed)
    return method, objectives, reference, settings


def _design_goal(goal: Any) -> OptimiseDesign.Goal:
    """Return the OptimiseDesign goal of a trade-off goal's grid and criterion fields."""
    return OptimiseDesign.Goal(method=OptimiseDesign.Goal.METHOD_BRUTE,
                               **{name: getattr(goal, name) for name in GRID_FIELDS})


def _reference(values: Sequence[float], size: int) -> Optional[list]:
    if not len(values):
        return None
    if len(values) != size:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'reference_point needs {size} values, one per objective, got '
                           f'{len(values)}')
    return [float(value) for value in values]
