"""Every conversion between ROS messages and the core's types.

Requests become core inputs (raising RequestError with the code to answer), core results
fill responses. Every array field's length and every string field's size is checked before
its values are converted, and every number against the physical domain
(parameters.DOMAIN), so that nothing a client sends can make the core overflow or the node
copy a huge input. Nothing here needs rclpy.init(): the functions only build and read
messages, so they are tested without a ROS context.
"""

from dataclasses import dataclass, replace
import math
from typing import Any, List, Optional, Sequence, Tuple, Type, Union
import uuid

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PointStamped
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from manip_design.action import OptimiseDesign
from manip_design.msg import (
    CriterionPoint, Design as DesignMsg, OptimisationResult, RankedDesign as RankedDesignMsg)
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM
from .codes import fail, guard, RequestError, ResultCode
from .parameters import core_design_names, DOMAIN, require_in_domain, ros_design_name
from ..criteria.criterion import DesignEvaluation
from ..errors import (
    AngleLimitError, ParameterError, PathSegmentError, SingularityError, UnreachableError)
from ..model.domain import bounded_floats, FORCE_N
from ..model.kinematics import Branch, PASSIVE_JACOBIAN, PASSIVE_JOINT_NAMES
from ..model.params import (
    CriterionSettings, Design, DESIGN_NAMES, MassModel, MAX_PAYLOADS, ModelParams,
    parse_inertia_reading, payload_set)
from ..model.urdf import base_link_points
from ..motion.trajectory import (
    plan_trajectory, TrajectoryConfig, TrajectoryPlan, TrajectorySamples)
from ..optimise import Bounds, DesignGrid, GridSpec, Method, OptimisationResult as CoreResult
from ..optimise.grid import MAX_SEARCH_GRID_DESIGNS
from ..optimise.results import Progress, RankedDesign, shortlist_size
from ..validation import parse_choice

__all__ = ['fail', 'RequestError', 'ResultCode']

ACTIVE_JOINT_NAMES = ('q1', 'q2')
JOINT_NAMES = ACTIVE_JOINT_NAMES + PASSIVE_JOINT_NAMES
BASE_FRAME_ID = 'base'
# The node's own limit on a goal's grid, below the core's MAX_SEARCH_GRID_DESIGNS: 41^4,
# for which a culling run needs well under 1 GiB in a process that keeps serving.
DEFAULT_MAX_GOAL_DESIGNS = 3_000_000
MAX_GOAL_DESIGNS_LIMIT = MAX_SEARCH_GRID_DESIGNS
NANOSECONDS_PER_SECOND = 1_000_000_000
# The longest text a choice field (method, branch, inertia, bounds) can sensibly hold.
MAX_CHOICE_CHARS = 32

Number = Union[int, float]
Pair = Tuple[float, float]


# --- designs, mass models, joint vectors -------------------------------------------------


def design_from_msg(msg: DesignMsg, field: str = 'design') -> Design:
    """Return the Design of a manip_design/Design message.

    Raises
    ------
    ParameterError
        Naming the field (`field`.l1, ...) outside the physical domain, or the rule of
        assembly the design breaks.
    """
    for name in DESIGN_NAMES:
        ros_name = ros_design_name(name)
        require_in_domain(f'{field}.{ros_name}', getattr(msg, ros_name), DOMAIN[name])
    return Design(**{name: getattr(msg, ros_design_name(name)) for name in DESIGN_NAMES})


def design_to_msg(design: Union[Design, Sequence[float], np.ndarray]) -> DesignMsg:
    """Return the manip_design/Design message of a Design or of xi, shape (5,)."""
    xi = design.xi if isinstance(design, Design) else np.asarray(design, dtype=float)
    return DesignMsg(**{ros_design_name(name): float(value)
                        for name, value in zip(DESIGN_NAMES, xi)})


def requested_design(request: Any, default: Design) -> Design:
    """Return the request's design override if it asks for one, else `default`."""
    if not request.use_design:
        return default
    return guard(ResultCode.INVALID_DESIGN, design_from_msg, request.design)


def choice_text(name: str, value: str) -> str:
    """Return a choice field's text; refuse one far longer than any choice."""
    if len(value) > MAX_CHOICE_CHARS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} holds {len(value)} characters: it takes a short name')
    return value


def requested_mass(inertia: str, default: MassModel) -> MassModel:
    """Return `default` with the inertia reading `inertia` ('' keeps the default's)."""
    if not choice_text('inertia', inertia):
        return default
    reading = guard(ResultCode.INVALID_INPUT, parse_inertia_reading, inertia)
    return replace(default, inertia=reading)


def joint_vector(name: str, values: Sequence[float], domain_name: Optional[str] = None,
                 empty_means_zero: bool = False) -> Pair:
    """Return a float64[] field as 2 floats, finite and in the domain (raises RequestError).

    The length is checked first: a huge array is refused without being copied.
    """
    if empty_means_zero and len(values) == 0:
        return (0.0, 0.0)
    if len(values) != 2:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} must hold 2 values, got {len(values)}')
    first, second = float(values[0]), float(values[1])
    if not (math.isfinite(first) and math.isfinite(second)):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} must be finite, got [{first}, {second}]')
    interval = DOMAIN[domain_name or name]
    if not (interval.contains(first) and interval.contains(second)):
        for index, value in enumerate((first, second)):
            guard(ResultCode.INVALID_INPUT, require_in_domain, f'{name}[{index}]', value,
                  interval)
    return first, second


def _require_finite_point(x: float, y: float) -> None:
    if not (math.isfinite(x) and math.isfinite(y)):
        raise RequestError(ResultCode.INVALID_INPUT, f'x and y must be finite, got {x}, {y}')


# --- services ------------------------------------------------------------------------------


@dataclass(frozen=True)
class IgmRequest:
    """A SolveIGM request in core terms: the point X = (x, y) (m, F0), finite."""

    x: float
    y: float
    design: Design
    branch: Branch


def igm_request(request: SolveIGM.Request, default_design: Design) -> IgmRequest:
    """Convert a SolveIGM request (raises RequestError)."""
    _require_finite_point(request.x, request.y)
    branch = choice_text('branch', request.branch) or Branch.REPORT.value
    if branch not in {b.value for b in Branch}:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f"branch must be 'report' or 'other', got {request.branch!r}")
    return IgmRequest(request.x, request.y, requested_design(request, default_design),
                      Branch(branch))


def fill_igm_response(response: SolveIGM.Response, q_active: Pair, q_passive: Sequence[float],
                      margin: float) -> SolveIGM.Response:
    """Fill a SolveIGM response with a solution and its angle margin."""
    response.code = int(ResultCode.SUCCESS)
    response.reachable = True
    response.within_limits = bool(margin >= 0.0)
    response.q = [float(v) for v in q_active]
    response.q_passive = [float(v) for v in q_passive]
    response.message = ('within the angle limits' if response.within_limits
                        else f'outside the angle limits by {-margin:.3g}')
    return response


def unreachable(x: float, y: float) -> RequestError:
    """Return the RequestError answering a point X = (x, y) out of reach."""
    return RequestError(ResultCode.UNREACHABLE,
                        f'X = [{x:g}, {y:g}] m is out of reach: no IGM solution')


def dgm_request(request: SolveDGM.Request, default_design: Design) -> Tuple[Pair, Design]:
    """Convert a SolveDGM request to (q_active (2,), design)."""
    return joint_vector('q', request.q), requested_design(request, default_design)


def fill_dgm_response(response: SolveDGM.Response, x_ee: Sequence[float], jacobian: Any,
                      q_passive: Sequence[float]) -> SolveDGM.Response:
    """Fill a SolveDGM response."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.x, response.y = float(x_ee[0]), float(x_ee[1])
    response.jacobian = [float(v) for v in np.ravel(jacobian)]
    response.q_passive = [float(v) for v in q_passive]
    return response


@dataclass(frozen=True)
class IdmRequest:
    """A SolveIDM request in core terms."""

    q_active: Pair
    qd_active: Pair
    qdd_active: Pair
    design: Design
    mass: MassModel
    f_ee_n: Optional[Tuple[float, ...]] = None


def idm_request(request: SolveIDM.Request, default_design: Design,
                default_mass: MassModel) -> IdmRequest:
    """Convert a SolveIDM request (raises RequestError)."""
    return IdmRequest(
        q_active=joint_vector('q', request.q),
        qd_active=joint_vector('qd', request.qd, empty_means_zero=True),
        qdd_active=joint_vector('qdd', request.qdd, empty_means_zero=True),
        design=requested_design(request, default_design),
        mass=requested_mass(request.inertia, default_mass),
        f_ee_n=end_effector_force(request.force),
    )


def end_effector_force(values: Sequence[float]) -> Optional[Tuple[float, ...]]:
    """Return a force field [Fx, Fy] (N) as 2 floats in the domain, None if empty."""
    if len(values) == 0:
        return None
    return guard(ResultCode.INVALID_INPUT, bounded_floats, 'force', values, 2, FORCE_N)


def fill_idm_response(response: SolveIDM.Response, tau_nm: Sequence[float],
                      terms: Any) -> SolveIDM.Response:
    """Fill a SolveIDM response with the torques and the dynamics.ArmData they came from."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.tau = [float(v) for v in tau_nm]
    response.mass_matrix = [float(v) for row in terms.mass_matrix for v in row]
    response.gravity = [float(v) for v in terms.gravity_torques]
    response.velocity_torques = [float(v) for v in terms.velocity_torques]
    response.force_torques = [float(v) for v in terms.force_torques]
    return response


def evaluate_request(request: EvaluateDesign.Request, default_design: Design,
                     default_mass: MassModel) -> Tuple[Design, MassModel]:
    """Convert an EvaluateDesign request to (design, mass model)."""
    return (requested_design(request, default_design),
            requested_mass(request.inertia, default_mass))


def requested_criterion(request: Any, default: CriterionSettings) -> CriterionSettings:
    """Return the criterion settings a request or goal asks for (raises RequestError).

    Its fields criterion, aggregate, force, payloads and path override those of `default`
    (the node's CriterionSettings) where they are not empty; anything invalid is
    INVALID_INPUT. Array lengths are checked before their values are converted.
    """
    changes: dict = {}
    if choice_text('criterion', request.criterion):
        changes['name'] = request.criterion
    if choice_text('aggregate', request.aggregate):
        changes['aggregate'] = request.aggregate
    force = end_effector_force(request.force)
    if force is not None:
        changes['force'] = force
    if len(request.payloads) > MAX_PAYLOADS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'payloads holds {len(request.payloads)} masses, more than '
                           f'{MAX_PAYLOADS}')
    if len(request.payloads):
        changes['payloads'] = guard(ResultCode.INVALID_INPUT, payload_set,
                                    [float(v) for v in request.payloads])
    if len(request.path):
        changes['path'] = _criterion_path(request.path, default)
    if not changes:
        return default
    return guard(ResultCode.INVALID_INPUT, lambda: replace(default, **changes))


def _criterion_path(values: Sequence[float], default: CriterionSettings) -> Any:
    if len(values) > 2 * MAX_PLAN_POINTS or len(values) % 2:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'path must hold pairs x y, at most {MAX_PLAN_POINTS}, got '
                           f'{len(values)} values')
    numbers = [float(v) for v in values]
    path = guard(ResultCode.INVALID_INPUT, lambda: replace(
        default.path, points=tuple(zip(numbers[::2], numbers[1::2]))))
    plan = plan_trajectory(np.array(path.points), path.v_max, path.a_max)
    if plan.duration_s * path.rate > MAX_PLAN_SAMPLES:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'the path would make {plan.duration_s * path.rate:.0f} samples at '
                           f'{path.rate:g} Hz, more than {MAX_PLAN_SAMPLES}')
    return path


def criterion_point(evaluation: DesignEvaluation, index: int) -> CriterionPoint:
    """Return the CriterionPoint message of point `index` of a DesignEvaluation."""
    values = evaluation.values
    reachable = bool(values.reachable[index])
    q_active = values.q_active[index] if reachable else (0.0, 0.0)
    return CriterionPoint(
        x=float(evaluation.points[index, 0]), y=float(evaluation.points[index, 1]),
        reachable=reachable, q1=float(q_active[0]), q2=float(q_active[1]),
        penalty=float(values.J_pen[index]), torque=float(values.J_obj[index]),
        criterion=float(values.J[index]))


def fill_evaluate_response(response: EvaluateDesign.Response, evaluation: DesignEvaluation,
                           settings: Optional[CriterionSettings] = None
                           ) -> EvaluateDesign.Response:
    """Fill an EvaluateDesign response with a DesignEvaluation (of the criterion `settings`).

    A design that fails a workspace point (out of reach, or singular there) has no finite
    torque bound: its answer is UNREACHABLE or SINGULAR, naming the first such point, with
    every point's values as computed.
    """
    settings = settings or CriterionSettings()
    response.criterion = settings.name.value
    response.unit = settings.name.unit
    values = evaluation.values
    response.min_j = evaluation.min_J
    response.tau_max = evaluation.tau_max
    response.feasible = evaluation.feasible
    response.min_margin = evaluation.min_margin
    response.worst = criterion_point(evaluation, evaluation.worst_index)
    response.points = [criterion_point(evaluation, k) for k in range(len(evaluation.points))]
    unreachable_points = np.flatnonzero(~values.reachable)
    singular_points = np.flatnonzero(values.reachable & ~np.isfinite(values.J_obj))
    if unreachable_points.size:
        code, index, what = ResultCode.UNREACHABLE, unreachable_points[0], 'is out of reach'
    elif singular_points.size:
        code, index, what = ResultCode.SINGULAR, singular_points[0], 'is a singular configuration'
    else:
        response.code = int(ResultCode.SUCCESS)
        response.message = ('feasible' if evaluation.feasible
                            else 'infeasible: a point is outside the angle limits')
        return response
    x, y = evaluation.points[index]
    count = max(unreachable_points.size, singular_points.size)
    return fail(response, RequestError(
        code, f'workspace point {index} X = [{x:g}, {y:g}] m {what} of the design '
              f'({count} of {len(evaluation.points)} points fail): min_j 0, tau_max inf'))


# --- the optimisation action ----------------------------------------------------------------


@dataclass(frozen=True)
class OptimiserDefaults:
    """What the empty fields of an OptimiseDesign goal fall back to: the node's settings.

    Attributes
    ----------
    design : Design
        The base design: it supplies the parameters not optimised, and the local methods
        start from it.
    mass : MassModel
    grid : GridSpec
        The configured grid (config/optimise.yaml).
    bounds : Bounds or None
        Bounds of the local method; None keeps those of its configured settings.
    max_designs : int
        The largest grid a goal may ask for: a node must not run out of memory.
    criterion : CriterionSettings or None
        The node's criterion; None: the packaged default.
    """

    design: Design
    mass: MassModel
    grid: GridSpec
    bounds: Optional[Bounds] = None
    max_designs: int = DEFAULT_MAX_GOAL_DESIGNS
    criterion: Optional[CriterionSettings] = None


@dataclass(frozen=True)
class OptimiseRequest:
    """An OptimiseDesign goal in core terms (`bounds` None: the configured ones)."""

    method: Method
    grid: DesignGrid
    base_design: Design
    mass: MassModel
    bounds: Optional[Bounds]
    criterion: CriterionSettings = CriterionSettings()
    top: int = 1


def optimise_request(goal: OptimiseDesign.Goal,
                     defaults: OptimiserDefaults) -> OptimiseRequest:
    """Convert an OptimiseDesign goal (raises RequestError).

    Parameters
    ----------
    goal : OptimiseDesign.Goal
    defaults : OptimiserDefaults
        The node's design, mass model and grid settings that empty fields fall back to.
    """
    method = _choice('method', goal.method or Method.PIPELINE.value, Method)
    bounds = _choice('bounds', goal.bounds, Bounds) if goal.bounds else defaults.bounds
    if len(goal.optimise) > len(DESIGN_NAMES):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'optimise names {len(goal.optimise)} parameters; there are '
                           f'{len(DESIGN_NAMES)}')
    names = (guard(ResultCode.INVALID_INPUT, core_design_names, goal.optimise)
             or defaults.grid.optimise)
    base = (guard(ResultCode.INVALID_DESIGN, design_from_msg, goal.centre, 'centre')
            if goal.use_centre else defaults.design)
    # The goal's centre replaces the configured one; the parameters not optimised keep it.
    center = ([base.xi[DESIGN_NAMES.index(name)] for name in DESIGN_NAMES if name in names]
              if goal.use_centre else None)
    grid = guard(ResultCode.INVALID_GRID, lambda: defaults.grid.grid(
        base.xi, optimise=names, center=center,
        step=_per_parameter('step', goal.step, names),
        n_min=_per_parameter('n_min', goal.n_min, names),
        n_max=_per_parameter('n_max', goal.n_max, names)))
    require_grid_size(grid, defaults.max_designs)
    guard(ResultCode.INVALID_GRID, require_grid_in_domain, grid)
    return OptimiseRequest(
        method=method, grid=grid, base_design=base,
        mass=requested_mass(goal.inertia, defaults.mass), bounds=bounds,
        criterion=requested_criterion(goal, defaults.criterion or CriterionSettings()),
        top=guard(ResultCode.INVALID_INPUT, shortlist_size, goal.top))


def require_grid_size(grid: DesignGrid, max_designs: int) -> None:
    """Raise RequestError (INVALID_GRID) if `grid` holds more than `max_designs` designs."""
    if grid.size > max_designs:
        raise RequestError(ResultCode.INVALID_GRID,
                           f'the grid holds {grid.size} designs, more than the '
                           f'{max_designs} this node accepts (max_grid_designs)')


def require_grid_in_domain(grid: DesignGrid) -> None:
    """Raise ParameterError if the box of `grid` leaves the physical domain."""
    for name, low, high in zip(grid.names, grid.lower, grid.upper):
        if not (DOMAIN[name].contains(low) and DOMAIN[name].contains(high)):
            raise ParameterError(f'the grid of {ros_design_name(name)} spans [{low:g}, '
                                 f'{high:g}], beyond its domain {DOMAIN[name]}')


def _choice(name: str, value: str, enum_type: Type[Any]) -> Any:
    return guard(ResultCode.INVALID_INPUT, parse_choice, name, choice_text(name, value),
                 enum_type)


def _per_parameter(label: str, values: Sequence[Number], names: Sequence[str]
                   ) -> Union[None, Number, list]:
    """Return a goal's per-parameter field for GridSpec.grid: None, one value or a list."""
    if len(values) == 0:
        return None
    if len(values) == 1:
        return values[0]
    if len(values) == len(names):
        return list(values)
    raise RequestError(ResultCode.INVALID_GRID,
                       f'{label}: give one value or {len(names)} (one per parameter), '
                       f'got {len(values)}')


def optimisation_outcome(result: CoreResult) -> OptimisationResult:
    """Return the OptimisationResult message of the core's OptimisationResult."""
    return OptimisationResult(
        complete=not result.cancelled,
        method=result.method.value,
        optimised=[ros_design_name(name) for name in result.names],
        design=design_to_msg(result.xi_full),
        min_j=float(result.min_J),
        tau_max=float(result.tau_max),
        feasible=bool(result.feasible),
        min_margin=float(result.min_margin),
        evaluations=int(result.evaluations),
        seconds=float(result.seconds))


def fill_optimise_result(result_msg: OptimiseDesign.Result,
                         result: CoreResult) -> OptimiseDesign.Result:
    """Fill an OptimiseDesign result with the core's OptimisationResult.

    A complete run whose best design fails a workspace point (every design of the search
    did) has no finite torque bound: it ends UNREACHABLE or SINGULAR, not SUCCESS.
    """
    result_msg.outcome = optimisation_outcome(result)
    result_msg.designs = [ranked_design_msg(entry) for entry in result.designs]
    result_msg.criterion = str(result.criterion.get('name', ''))
    result_msg.message = result.message or ('cancelled' if result.cancelled else 'done')
    if result.cancelled:
        result_msg.code = int(ResultCode.CANCELED)
    elif result.min_J > 0.0:
        result_msg.code = int(ResultCode.SUCCESS)
    else:
        unreachable_point = math.isnan(result.min_margin)
        code = ResultCode.UNREACHABLE if unreachable_point else ResultCode.SINGULAR
        what = 'out of reach of' if unreachable_point else 'singular for'
        fail(result_msg, RequestError(
            code, f'no design found keeps every workspace point regular and in reach: a '
                  f'point is {what} the best one, {list(result.xi_full)}'))
    return result_msg


def ranked_design_msg(entry: RankedDesign) -> RankedDesignMsg:
    """Return the manip_design/RankedDesign message of a shortlist's RankedDesign."""
    return RankedDesignMsg(
        rank=int(entry.rank), grid_index=int(entry.index), design=design_to_msg(entry.xi_full),
        min_j=float(entry.min_J), tau_max=float(entry.tau_max), feasible=bool(entry.feasible),
        min_margin=float(entry.min_margin))


def latch_rank(result_msg: OptimiseDesign.Result) -> int:
    """Return how meaningful a result is to latch: 2 complete, 1 cancelled with a design, 0.

    A complete run (SUCCESS) answers the question asked; a cancelled one is worth keeping
    (or cut short by a limit of the node) only if it had evaluated designs and the best is in
    reach of the whole workspace (min_j > 0);
    anything else (a refusal, a run stopped before its first design) holds nothing.
    """
    if result_msg.code == ResultCode.SUCCESS:
        return 2
    # A run stopped before its first chunk reports its grid's centre, summarised but never
    # evaluated by the run (0 evaluations): nothing to keep.
    if (result_msg.code in (ResultCode.CANCELED, ResultCode.LIMIT_REACHED)
            and result_msg.outcome.min_j > 0.0 and result_msg.outcome.evaluations > 0):
        return 1
    return 0


def optimise_feedback(progress: Progress, grid: DesignGrid,
                      seconds: float) -> OptimiseDesign.Feedback:
    """Return the OptimiseDesign feedback of a Progress report."""
    feedback = OptimiseDesign.Feedback()
    feedback.phase = progress.phase.value
    feedback.evaluations = int(progress.evaluations)
    if len(progress.best_xi) == len(grid.names):
        feedback.best_design = design_to_msg(grid.full_xi(progress.best_xi))
    feedback.best_min_j = max(float(progress.best_value), 0.0)
    feedback.best_tau_max = float(progress.tau_max)
    feedback.seconds = float(seconds)
    return feedback


def goal_name(goal_id: Any) -> str:
    """Return the text form of a goal's unique_identifier_msgs/UUID ('1b4e28ba-2fa1-...')."""
    return str(uuid.UUID(bytes=bytes(goal_id.uuid)))


def busy(running_goal: str, seconds: float) -> RequestError:
    """Return the RequestError refusing a goal while goal `running_goal` runs."""
    return RequestError(ResultCode.BUSY,
                        f'busy: goal {running_goal} has been running for {seconds:.1f} s; '
                        f'one goal at a time, send this one again when it ends')


# --- the trajectory stream ------------------------------------------------------------------


@dataclass(frozen=True)
class StreamFrames:
    """One cycle's samples as the plain values the stream publishes, computed once.

    Attributes
    ----------
    t_ns : list of int
        Sample times from the cycle's start (ns).
    position, velocity, effort : list of list of float
        Per sample, the JointState fields over JOINT_NAMES (rad, rad/s, N m).
    x_ee : list of list of float
        Per sample, the end-effector point X (m, F0).
    """

    t_ns: List[int]
    position: List[List[float]]
    velocity: List[List[float]]
    effort: List[List[float]]
    x_ee: List[List[float]]

    def __len__(self) -> int:
        return len(self.t_ns)


def stream_frames(samples: TrajectorySamples) -> StreamFrames:
    """Return the StreamFrames of TrajectorySamples.

    Positions and velocities of all seven joints; effort holds the actuator torques of q1
    and q2 (N m) and 0 for the passive joints, which no actuator drives.
    """
    count = len(samples.t_s)
    return StreamFrames(
        t_ns=[int(round(t_s * NANOSECONDS_PER_SECOND)) for t_s in samples.t_s.tolist()],
        position=np.hstack([samples.q_active, samples.q_passive]).tolist(),
        # The passive joints' rates follow from eq. (37), a constant map.
        velocity=np.hstack([samples.qd_active, samples.qd_active @ PASSIVE_JACOBIAN.T]).tolist(),
        effort=np.hstack([samples.tau_nm,
                          np.zeros((count, len(PASSIVE_JOINT_NAMES)))]).tolist(),
        x_ee=samples.x_ee.tolist())


def stamp_of(nanoseconds: int) -> Time:
    """Return the builtin_interfaces/Time of a clock reading in ns."""
    seconds, nanosec = divmod(nanoseconds, NANOSECONDS_PER_SECOND)
    return Time(sec=seconds, nanosec=nanosec)


def joint_state(frames: StreamFrames, index: int, stamp: Time) -> JointState:
    """Return the JointState of sample `index` (the seven joints, in JOINT_NAMES order)."""
    msg = JointState(name=list(JOINT_NAMES), position=frames.position[index],
                     velocity=frames.velocity[index], effort=frames.effort[index])
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    return msg


def end_effector_point(frames: StreamFrames, index: int, stamp: Time) -> PointStamped:
    """Return the end-effector point X of sample `index` as a PointStamped (m, F0)."""
    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    msg.point.x, msg.point.y = frames.x_ee[index]
    return msg


RESPONSE_TYPES = (SolveIGM.Response, SolveDGM.Response, SolveIDM.Response,
                  EvaluateDesign.Response, OptimiseDesign.Result, PlanTrajectory.Response)


# --- the robot description, the joint trajectory and the markers ----------------------------

# The frame of the markers: REP-103's z-up base of the robot description.
MARKER_FRAME_ID = 'base_link'
# Marker sizes, as multiples of what they show: a grid point's sphere against the grid's
# smaller step, the path's line against the thinner rod, the stops' spheres against it.
GRID_POINT_FRACTION = 0.3
PATH_WIDTH_FRACTION = 0.3
STOP_SIZE_FRACTION = 1.5
LABEL_HEIGHT_M = 0.04
# Where the label floats: above the workspace rectangle's upper left corner (m, F0).
LABEL_OFFSET_M = (0.0, 0.1)
ARM_RGBA = (0.20, 0.35, 0.75, 1.0)
PARALLEL_RGBA = (0.85, 0.55, 0.15, 1.0)
PLATE_RGBA = (0.55, 0.55, 0.60, 0.8)
OUTLINE_RGBA = (0.3, 0.3, 0.3, 1.0)
PATH_RGBA = (0.05, 0.05, 0.05, 1.0)
LABEL_RGBA = (1.0, 1.0, 1.0, 1.0)


def robot_description_msg(text: str) -> String:
    """Return the std_msgs/String of a URDF text, as robot_state_publisher publishes it."""
    return String(data=text)


def duration_msg(t_s: float) -> Duration:
    """Return a builtin_interfaces/Duration of `t_s` >= 0 seconds, to the nanosecond."""
    nanoseconds = int(round(float(t_s) * NANOSECONDS_PER_SECOND))
    seconds, remainder = divmod(nanoseconds, NANOSECONDS_PER_SECOND)
    return Duration(sec=seconds, nanosec=remainder)


def joint_trajectory(samples: TrajectorySamples, stamp: Optional[Time] = None
                     ) -> JointTrajectory:
    """Return the trajectory_msgs/JointTrajectory of the actuators along TrajectorySamples.

    One point per sample, for the joints q1 and q2: positions (rad), velocities (rad/s),
    accelerations (rad/s^2) and, as effort, the inverse dynamics' torques (N m), a
    controller's feed-forward. time_from_start is the sample time; a zero stamp (the
    default) means: start when received.
    """
    msg = JointTrajectory()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    msg.joint_names = list(ACTIVE_JOINT_NAMES)
    msg.points = [
        JointTrajectoryPoint(
            positions=[float(v) for v in q], velocities=[float(v) for v in qd],
            accelerations=[float(v) for v in qdd], effort=[float(v) for v in tau],
            time_from_start=duration_msg(t))
        for t, q, qd, qdd, tau in zip(samples.t_s, samples.q_active, samples.qd_active,
                                      samples.qdd_active, samples.tau_nm)]
    return msg


@dataclass(frozen=True)
class JointTrajectoryArrays:
    """A JointTrajectory of q1 and q2 read back into arrays, K points.

    Attributes
    ----------
    t_s : ndarray, shape (K,)
        time_from_start (s).
    q_active, qd_active, qdd_active, tau_nm : ndarray, shape (K, 2)
        Positions (rad), velocities (rad/s), accelerations (rad/s^2), efforts (N m) of
        [q1 q2].
    """

    t_s: np.ndarray
    q_active: np.ndarray
    qd_active: np.ndarray
    qdd_active: np.ndarray
    tau_nm: np.ndarray


def joint_trajectory_arrays(msg: JointTrajectory) -> JointTrajectoryArrays:
    """Read a JointTrajectory of the joints q1 and q2 (in any order) into arrays.

    Raises
    ------
    RequestError
        INVALID_INPUT if the joints are not q1 and q2, or a point lacks a field.
    """
    if sorted(msg.joint_names) != sorted(ACTIVE_JOINT_NAMES):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'the trajectory must hold the joints q1 and q2, got '
                           f'{list(msg.joint_names)}')
    order = [list(msg.joint_names).index(name) for name in ACTIVE_JOINT_NAMES]

    def column(field):
        values = [list(getattr(point, field)) for point in msg.points]
        if any(len(value) != len(order) for value in values):
            raise RequestError(ResultCode.INVALID_INPUT,
                               f'every point of the trajectory needs 2 {field}')
        return np.array(values, dtype=float).reshape(-1, len(order))[:, order]

    times = [point.time_from_start.sec + point.time_from_start.nanosec / NANOSECONDS_PER_SECOND
             for point in msg.points]
    return JointTrajectoryArrays(
        t_s=np.array(times, dtype=float), q_active=column('positions'),
        qd_active=column('velocities'), qdd_active=column('accelerations'),
        tau_nm=column('effort'))


# A planned path's points, and its trajectory's points: a JointTrajectory of 100000 points
# is about 10 MB, as much as one answer should carry.
MAX_PLAN_POINTS = 1000
MAX_PLAN_SAMPLES = 100_000


@dataclass(frozen=True)
class PlanRequest:
    """A PlanTrajectory request in core terms.

    Attributes
    ----------
    plan : trajectory.TrajectoryPlan
    rate_hz : float
        Sampling rate of the trajectory's points (Hz).
    params : ModelParams
        The node's model with the request's design and inertia reading.
    """

    plan: TrajectoryPlan
    rate_hz: float
    params: ModelParams


def plan_request(request: PlanTrajectory.Request, params: ModelParams,
                 config: TrajectoryConfig) -> PlanRequest:
    """Convert a PlanTrajectory request (raises RequestError).

    Parameters
    ----------
    request : PlanTrajectory.Request
    params : ModelParams
        The node's model: the design and inertia reading that empty fields fall back to.
    config : trajectory.TrajectoryConfig
        The node's demo path, limits and rate, for the fields left at 0 or empty.
    """
    if len(request.points) > MAX_PLAN_POINTS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'points holds {len(request.points)} points, more than the '
                           f'{MAX_PLAN_POINTS} a plan takes')
    for index, point in enumerate(request.points):
        for axis in ('x', 'y'):
            guard(ResultCode.INVALID_INPUT, require_in_domain, f'points[{index}].{axis}',
                  getattr(point, axis), DOMAIN['workspace'])
    points = ([(point.x, point.y) for point in request.points] if request.points
              else config.points)
    v_max = request.v_max or config.v_max_mps
    a_max = request.a_max or config.a_max_mps2
    rate_hz = request.rate_hz or config.rate_hz
    if not all(math.isfinite(value) for value in (v_max, a_max, rate_hz)):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'v_max, a_max and rate_hz must be finite, got {v_max}, {a_max}, '
                           f'{rate_hz}')
    design = requested_design(request, params.design)
    mass = requested_mass(request.inertia, params.mass)
    plan = guard(ResultCode.INVALID_INPUT, plan_trajectory, np.array(points, dtype=float),
                 v_max, a_max)
    if rate_hz > 0.0 and plan.duration_s * rate_hz > MAX_PLAN_SAMPLES:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'the trajectory would hold {plan.duration_s * rate_hz:.0f} points '
                           f'({plan.duration_s:.4g} s at {rate_hz:g} Hz), more than '
                           f'{MAX_PLAN_SAMPLES}: lower rate_hz or raise v_max and a_max')
    return PlanRequest(plan=plan, rate_hz=float(rate_hz),
                       params=replace(params, design=design, mass=mass))


def plan_error(error: Exception) -> RequestError:
    """Return the RequestError answering a core error of a plan, with its segment.

    A segment out of reach (or at the singular boundary) is UNREACHABLE, one outside the
    angle limits OUTSIDE_LIMITS; any other core error (a rate out of range) is
    INVALID_INPUT.
    """
    if isinstance(error, AngleLimitError):
        code = ResultCode.OUTSIDE_LIMITS
    elif isinstance(error, (UnreachableError, SingularityError)):
        code = ResultCode.UNREACHABLE
    else:
        code = ResultCode.INVALID_INPUT
    return RequestError(code, str(error),
                        error.segment if isinstance(error, PathSegmentError) else 0)


def fill_plan_response(response: PlanTrajectory.Response, plan: TrajectoryPlan,
                       samples: TrajectorySamples) -> PlanTrajectory.Response:
    """Fill a PlanTrajectory response with a checked trajectory's samples."""
    response.code = int(ResultCode.SUCCESS)
    response.message = (f'{len(samples.t_s)} points over {plan.duration_s:.3f} s through '
                        f'{len(plan.points)} path points')
    response.segment = 0
    response.duration = float(plan.duration_s)
    response.peak_tau = [float(v) for v in samples.peak_tau_nm]
    response.trajectory = joint_trajectory(samples)
    return response


def _colour(rgba: Sequence[float]) -> ColorRGBA:
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _points(points_f0: Any) -> List[Point]:
    return [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in
            base_link_points(np.asarray(points_f0, dtype=float).reshape(-1, 2))]


def _marker(namespace: str, marker_id: int, kind: int, stamp: Time, width: float,
            rgba: Sequence[float], points: Any = ()) -> Marker:
    marker = Marker()
    marker.header.frame_id = MARKER_FRAME_ID
    marker.header.stamp = stamp
    marker.ns = namespace
    marker.id = marker_id
    marker.type = kind
    marker.action = Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = float(width)
    marker.color = _colour(rgba)
    marker.points = _points(points) if len(points) else []
    return marker


def marker_array(scene: Any, stamp: Time) -> MarkerArray:
    """Return the visualization_msgs/MarkerArray of an ArmScene, in the frame base_link.

    Namespaces: 'arm' (links 1 and 4 as one line as thick as the rods, links 2, 5 and the
    base offset as thinner lines, the plates 3 and 6 as triangles, the outlines of both
    parallelograms), 'workspace' (the grid points coloured by the criterion, the
    rectangle), 'path' (the end-effector path and its stops) and 'label'. Each marker
    keeps its namespace and id, so a new scene replaces the old one.
    """
    pose = scene.pose
    rod, parallel = 2.0 * scene.rod_radius_m, 2.0 * scene.parallel_radius_m
    grid_size = GRID_POINT_FRACTION * min(scene.grid_step_m)
    markers = [
        _marker('arm', 0, Marker.LINE_STRIP, stamp, rod, ARM_RGBA, [pose.O0, pose.O1, pose.O2]),
        _marker('arm', 1, Marker.LINE_LIST, stamp, parallel, PARALLEL_RGBA,
                [pose.O0, pose.p0, pose.p0, pose.P, pose.Q, pose.R]),
        _marker('arm', 2, Marker.TRIANGLE_LIST, stamp, 1.0, PLATE_RGBA,
                [pose.O1, pose.P, pose.Q, pose.O2, pose.O3, pose.R]),
        # Parallelogram 1: O0, p0, P, O1 (links 1, 2); parallelogram 2: O1, Q, R, O2
        # (links 4, 5).
        _marker('arm', 3, Marker.LINE_LIST, stamp, 0.25 * parallel, OUTLINE_RGBA,
                [pose.O1, pose.P, pose.O1, pose.Q, pose.O2, pose.R]),
        _marker('workspace', 0, Marker.SPHERE_LIST, stamp, grid_size, (1.0, 1.0, 1.0, 1.0),
                scene.grid_points),
        _marker('workspace', 1, Marker.LINE_STRIP, stamp, 0.25 * parallel, OUTLINE_RGBA,
                scene.rectangle),
        _marker('path', 0, Marker.LINE_STRIP, stamp, PATH_WIDTH_FRACTION * parallel,
                PATH_RGBA, scene.path_points),
        _marker('path', 1, Marker.SPHERE_LIST, stamp, STOP_SIZE_FRACTION * parallel,
                PATH_RGBA, scene.stops),
    ]
    markers[4].colors = [_colour(rgba) for rgba in scene.grid_rgba]
    label = _marker('label', 0, Marker.TEXT_VIEW_FACING, stamp, LABEL_HEIGHT_M, LABEL_RGBA)
    corner = np.array([scene.rectangle[:, 0].min(), scene.rectangle[:, 1].max()])
    position = _points(corner + np.array(LABEL_OFFSET_M))[0]
    label.pose.position = position
    label.text = scene.label
    markers.append(label)
    return MarkerArray(markers=markers)
