"""Every conversion between ROS messages and the core's types, and the result codes.

Requests become core inputs (raising RequestError with the code to answer), core results
fill responses. Nothing here needs rclpy.init(): the functions only build and read
messages, so they are tested without a ROS context.
"""

from dataclasses import dataclass, replace
import enum
import math
import uuid

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PointStamped
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from manip_design.action import OptimiseDesign
from manip_design.msg import CriterionPoint, Design as DesignMsg
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM
from ..errors import AngleLimitError, ManipDesignError, PathSegmentError, UnreachableError
from ..model.domain import bounded_floats, FORCE_N
from ..model.kinematics import Branch, PASSIVE_JACOBIAN, PASSIVE_JOINT_NAMES
from ..model.params import Design, DESIGN_NAMES, MassModel, parse_inertia_reading
from ..model.urdf import base_link_points
from ..motion.trajectory import plan_trajectory
from ..optimise import Bounds, GridSpec, make_grid, Method
from ..validation import parse_choice

ACTIVE_JOINT_NAMES = ('q1', 'q2')
JOINT_NAMES = ACTIVE_JOINT_NAMES + PASSIVE_JOINT_NAMES
BASE_FRAME_ID = 'base'
# 41^4 designs: a culling run over it needs well under 1 GiB.
MAX_GRID_DESIGNS = 3_000_000


class ResultCode(enum.IntEnum):
    """Result codes: the same values as the constants of every interface file."""

    SUCCESS = 0
    INVALID_INPUT = 1
    UNREACHABLE = 2
    INVALID_DESIGN = 3
    INVALID_GRID = 4
    CANCELED = 5
    BUSY = 6
    OUTSIDE_LIMITS = 7
    INTERNAL_ERROR = 255


class RequestError(Exception):
    """A request the core cannot serve, with the code and message to answer it with."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = ResultCode(code)


def _guard(code, convert, *args):
    """Return convert(*args); a core error becomes RequestError(code, its message)."""
    try:
        return convert(*args)
    except ManipDesignError as error:
        raise RequestError(code, str(error)) from None


def fail(response, error):
    """Fill `response` (any response or result) with the code and message of `error`."""
    response.code = int(error.code)
    response.message = str(error)
    return response


# --- designs, mass models, joint vectors -------------------------------------------------


def design_from_msg(msg):
    """Return the Design of a manip_design/Design message (raises ParameterError)."""
    return Design(L1=msg.l1, L2=msg.l2, L3=msg.l3, l=msg.l, alpha=msg.alpha)


def design_to_msg(design):
    """Return the manip_design/Design message of a Design or of xi, shape (5,)."""
    xi = design.xi if isinstance(design, Design) else np.asarray(design, dtype=float)
    return DesignMsg(**dict(zip(('l1', 'l2', 'l3', 'l', 'alpha'), map(float, xi))))


def requested_design(request, default):
    """Return the request's design override if it asks for one, else `default`."""
    if not request.use_design:
        return default
    return _guard(ResultCode.INVALID_DESIGN, design_from_msg, request.design)


def requested_mass(inertia, default):
    """Return `default` with the inertia reading `inertia` ('' keeps the default's)."""
    if not inertia:
        return default
    reading = _guard(ResultCode.INVALID_INPUT, parse_inertia_reading, inertia)
    return replace(default, inertia=reading)


def joint_vector(name, values, empty_means_zero=False):
    """Return a float64[] field as a tuple of 2 finite floats (raises RequestError)."""
    values = tuple(float(v) for v in values)
    if empty_means_zero and not values:
        return (0.0, 0.0)
    if len(values) != 2:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} must hold 2 values, got {len(values)}')
    if not all(math.isfinite(v) for v in values):
        raise RequestError(ResultCode.INVALID_INPUT, f'{name} must be finite, got {list(values)}')
    return values


def _require_finite_point(x, y):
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


def igm_request(request, default_design):
    """Convert a SolveIGM request (raises RequestError)."""
    _require_finite_point(request.x, request.y)
    branch = request.branch or Branch.REPORT.value
    if branch not in {b.value for b in Branch}:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f"branch must be 'report' or 'other', got {request.branch!r}")
    return IgmRequest(request.x, request.y, requested_design(request, default_design),
                      Branch(branch))


def fill_igm_response(response, q_active, q_passive, margin):
    """Fill a SolveIGM response with a solution and its angle margin."""
    response.code = int(ResultCode.SUCCESS)
    response.reachable = True
    response.within_limits = bool(margin >= 0.0)
    response.q = [float(v) for v in q_active]
    response.q_passive = [float(v) for v in q_passive]
    response.message = ('within the angle limits' if response.within_limits
                        else f'outside the angle limits by {-margin:.3g}')
    return response


def unreachable(x, y):
    """Return the RequestError answering a point X = (x, y) out of reach."""
    return RequestError(ResultCode.UNREACHABLE,
                        f'X = [{x:g}, {y:g}] m is out of reach: no IGM solution')


def dgm_request(request, default_design):
    """Convert a SolveDGM request to (q_active (2,), design)."""
    return joint_vector('q', request.q), requested_design(request, default_design)


def fill_dgm_response(response, x_ee, jacobian, q_passive):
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

    q_active: tuple
    qd_active: tuple
    qdd_active: tuple
    design: Design
    mass: MassModel
    f_ee_n: tuple = None


def idm_request(request, default_design, default_mass):
    """Convert a SolveIDM request (raises RequestError)."""
    return IdmRequest(
        q_active=joint_vector('q', request.q),
        qd_active=joint_vector('qd', request.qd, empty_means_zero=True),
        qdd_active=joint_vector('qdd', request.qdd, empty_means_zero=True),
        design=requested_design(request, default_design),
        mass=requested_mass(request.inertia, default_mass),
        f_ee_n=end_effector_force(request.force),
    )


def end_effector_force(values):
    """Return a force field [Fx, Fy] (N) as 2 floats in the domain, None if empty."""
    if len(values) == 0:
        return None
    return _guard(ResultCode.INVALID_INPUT, bounded_floats, 'force', values, 2, FORCE_N)


def fill_idm_response(response, tau_nm, terms):
    """Fill a SolveIDM response with the torques and the dynamics.ArmData they came from."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.tau = [float(v) for v in tau_nm]
    response.mass_matrix = [float(v) for row in terms.mass_matrix for v in row]
    response.gravity = [float(v) for v in terms.gravity_torques]
    response.velocity_torques = [float(v) for v in terms.velocity_torques]
    response.force_torques = [float(v) for v in terms.force_torques]
    return response


def evaluate_request(request, default_design, default_mass):
    """Convert an EvaluateDesign request to (design, mass model)."""
    return (requested_design(request, default_design),
            requested_mass(request.inertia, default_mass))


def criterion_point(evaluation, index):
    """Return the CriterionPoint message of point `index` of a DesignEvaluation."""
    values = evaluation.values
    reachable = bool(values.reachable[index])
    q_active = values.q_active[index] if reachable else (0.0, 0.0)
    return CriterionPoint(
        x=float(evaluation.points[index, 0]), y=float(evaluation.points[index, 1]),
        reachable=reachable, q1=float(q_active[0]), q2=float(q_active[1]),
        penalty=float(values.J_pen[index]), torque=float(values.J_obj[index]),
        criterion=float(values.J[index]))


def fill_evaluate_response(response, evaluation):
    """Fill an EvaluateDesign response with a DesignEvaluation."""
    response.code = int(ResultCode.SUCCESS)
    response.message = ('feasible' if evaluation.feasible
                        else 'infeasible: a point is out of reach or outside the angle limits')
    response.min_j = evaluation.min_J
    response.tau_max = evaluation.tau_max
    response.feasible = evaluation.feasible
    response.min_margin = evaluation.min_margin
    response.worst = criterion_point(evaluation, evaluation.worst_index)
    response.points = [criterion_point(evaluation, k) for k in range(len(evaluation.points))]
    return response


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
    """

    design: Design
    mass: MassModel
    grid: GridSpec
    bounds: Bounds = None
    max_designs: int = MAX_GRID_DESIGNS


@dataclass(frozen=True)
class OptimiseRequest:
    """An OptimiseDesign goal in core terms (`bounds` None: the configured ones)."""

    method: Method
    grid: object
    base_design: Design
    mass: MassModel
    bounds: Bounds


_NAME_OF = {name.lower(): name for name in DESIGN_NAMES}


def optimise_request(goal, defaults):
    """Convert an OptimiseDesign goal (raises RequestError).

    Parameters
    ----------
    goal : OptimiseDesign.Goal
    defaults : OptimiserDefaults
        The node's design, mass model and grid settings that empty fields fall back to.
    """
    method = _choice('method', goal.method or Method.PIPELINE.value, Method)
    bounds = _choice('bounds', goal.bounds, Bounds) if goal.bounds else defaults.bounds
    names = tuple(_parameter_name(name) for name in goal.optimise) or defaults.grid.optimise
    base = (_guard(ResultCode.INVALID_DESIGN, design_from_msg, goal.centre)
            if goal.use_centre else defaults.design)
    spec = defaults.grid
    center = None if goal.use_centre else [spec.center.get(name, base.xi[
        DESIGN_NAMES.index(name)]) for name in _in_design_order(names)]
    grid = _guard(
        ResultCode.INVALID_GRID, make_grid, names, base.xi, center,
        _per_parameter('step', goal.step, names, spec.step),
        _per_parameter('n_min', goal.n_min, names, spec.n_min),
        _per_parameter('n_max', goal.n_max, names, spec.n_max))
    if grid.size > defaults.max_designs:
        raise RequestError(ResultCode.INVALID_GRID,
                           f'the grid holds {grid.size} designs, more than the '
                           f'{defaults.max_designs} this node accepts')
    return OptimiseRequest(method=method, grid=grid, base_design=base,
                           mass=requested_mass(goal.inertia, defaults.mass), bounds=bounds)


def _choice(name, value, enum_type):
    return _guard(ResultCode.INVALID_INPUT, parse_choice, name, value, enum_type)


def _parameter_name(name):
    try:
        return _NAME_OF[name.lower()]
    except KeyError:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'unknown design parameter {name!r}: use L1 L2 L3 l alpha') from None


def _in_design_order(names):
    return sorted(names, key=DESIGN_NAMES.index)


def _per_parameter(label, values, names, defaults_by_name):
    values = list(values)
    if not values:
        ordered = _in_design_order(names)
        missing = [name for name in ordered if name not in defaults_by_name]
        if missing:
            raise RequestError(ResultCode.INVALID_GRID,
                               f'no {label} configured for {" ".join(missing)}: give it')
        return [defaults_by_name[name] for name in ordered]
    if len(values) in (1, len(names)):
        return values[0] if len(values) == 1 else values
    raise RequestError(ResultCode.INVALID_GRID,
                       f'give one value or {len(names)} (one per parameter), got {len(values)}')


def fill_optimise_result(result_msg, result, cancelled):
    """Fill an OptimiseDesign result with an OptimisationResult."""
    result_msg.code = int(ResultCode.CANCELED if cancelled else ResultCode.SUCCESS)
    result_msg.message = result.message or ('cancelled' if cancelled else 'done')
    result_msg.method = result.method.value
    result_msg.optimised = list(result.names)
    result_msg.design = design_to_msg(result.xi_full)
    result_msg.min_j = float(result.min_J)
    result_msg.tau_max = float(result.tau_max)
    result_msg.feasible = bool(result.feasible)
    result_msg.min_margin = float(result.min_margin)
    result_msg.evaluations = int(result.evaluations)
    result_msg.seconds = float(result.seconds)
    return result_msg


def optimise_feedback(progress, grid, seconds):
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


def goal_name(goal_id):
    """Return the text form of a goal's unique_identifier_msgs/UUID ('1b4e28ba-2fa1-...')."""
    return str(uuid.UUID(bytes=bytes(goal_id.uuid)))


def busy(running_goal, seconds):
    """Return the RequestError refusing a goal while goal `running_goal` runs."""
    return RequestError(ResultCode.BUSY,
                        f'busy: goal {running_goal} has been running for {seconds:.1f} s; '
                        f'one goal at a time, send this one again when it ends')


# --- the trajectory stream ------------------------------------------------------------------


def joint_state(samples, index, stamp):
    """Return the JointState of sample `index` of TrajectorySamples.

    Positions and velocities of all seven joints; effort holds the actuator torques of q1
    and q2 (N m) and 0 for the passive joints, which no actuator drives.
    """
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    msg.name = list(JOINT_NAMES)
    # The passive joints' rates follow from eq. (37), a constant map.
    q_passive_rate = PASSIVE_JACOBIAN @ samples.qd_active[index]
    msg.position = [float(v) for v in (*samples.q_active[index], *samples.q_passive[index])]
    msg.velocity = [float(v) for v in (*samples.qd_active[index], *q_passive_rate)]
    msg.effort = [float(v) for v in samples.tau_nm[index]] + [0.0] * len(PASSIVE_JOINT_NAMES)
    return msg


def end_effector_point(samples, index, stamp):
    """Return the end-effector point X of sample `index` as a PointStamped (m, F0)."""
    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    msg.point.x, msg.point.y = (float(v) for v in samples.x_ee[index])
    return msg


RESPONSE_TYPES = (SolveIGM.Response, SolveDGM.Response, SolveIDM.Response,
                  EvaluateDesign.Response, OptimiseDesign.Result, PlanTrajectory.Response)


# --- the robot description, the joint trajectory and the markers ----------------------------

NANOSECONDS_PER_SECOND = 1_000_000_000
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


def robot_description_msg(text):
    """Return the std_msgs/String of a URDF text, as robot_state_publisher publishes it."""
    return String(data=text)


def duration_msg(t_s):
    """Return a builtin_interfaces/Duration of `t_s` >= 0 seconds, to the nanosecond."""
    nanoseconds = int(round(float(t_s) * NANOSECONDS_PER_SECOND))
    seconds, remainder = divmod(nanoseconds, NANOSECONDS_PER_SECOND)
    return Duration(sec=seconds, nanosec=remainder)


def joint_trajectory(samples, stamp=None):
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


def joint_trajectory_arrays(msg):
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

    plan: object
    rate_hz: float
    params: object


def plan_request(request, params, config):
    """Convert a PlanTrajectory request (raises RequestError).

    Parameters
    ----------
    request : PlanTrajectory.Request
    params : ModelParams
        The node's model: the design and inertia reading that empty fields fall back to.
    config : trajectory.TrajectoryConfig
        The node's demo path, limits and rate, for the fields left at 0 or empty.
    """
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
    plan = _guard(ResultCode.INVALID_INPUT, plan_trajectory, np.array(points, dtype=float),
                  v_max, a_max)
    return PlanRequest(plan=plan, rate_hz=float(rate_hz),
                       params=replace(params, design=design, mass=mass))


def plan_error(error):
    """Return the RequestError answering a core error of a plan, with its segment.

    A segment out of reach is UNREACHABLE, one outside the angle limits OUTSIDE_LIMITS;
    any other core error (a rate out of range) is INVALID_INPUT.
    """
    if isinstance(error, AngleLimitError):
        code = ResultCode.OUTSIDE_LIMITS
    elif isinstance(error, UnreachableError):
        code = ResultCode.UNREACHABLE
    else:
        code = ResultCode.INVALID_INPUT
    answer = RequestError(code, str(error))
    answer.segment = error.segment if isinstance(error, PathSegmentError) else 0
    return answer


def fill_plan_response(response, plan, samples):
    """Fill a PlanTrajectory response with a checked trajectory's samples."""
    response.code = int(ResultCode.SUCCESS)
    response.message = (f'{len(samples.t_s)} points over {plan.duration_s:.3f} s through '
                        f'{len(plan.points)} path points')
    response.segment = 0
    response.duration = float(plan.duration_s)
    response.peak_tau = [float(v) for v in samples.peak_tau_nm]
    response.trajectory = joint_trajectory(samples)
    return response


def fail_plan(response, error):
    """Fill a PlanTrajectory response with a RequestError and the segment it names."""
    fail(response, error)
    response.segment = int(getattr(error, 'segment', 0))
    return response


def _colour(rgba):
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _points(points_f0):
    return [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in
            base_link_points(np.asarray(points_f0, dtype=float).reshape(-1, 2))]


def _marker(namespace, marker_id, kind, stamp, width, rgba, points=()):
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


def marker_array(scene, stamp):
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
