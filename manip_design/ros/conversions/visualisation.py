"""The robot description, the joint trajectory, the markers, and PlanTrajectory."""

from dataclasses import dataclass, replace
import math
from typing import Any, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from manip_design.srv import PlanTrajectory
from .designs import (
    BASE_FRAME_ID, NANOSECONDS_PER_SECOND, requested_design, requested_mass)
from ..codes import guard, RequestError, ResultCode
from ..parameters import DOMAIN, require_in_domain
from ...errors import AngleLimitError, PathSegmentError, SingularityError, UnreachableError
from ...mechanisms.urdf import RADIUS_M as MECHANISM_ROD_RADIUS_M
from ...model.kinematics import ACTIVE_JOINT_NAMES
from ...model.params import ModelParams
from ...model.urdf import base_link_points, MATERIALS
from ...motion.trajectory import (
    plan_trajectory, TrajectoryConfig, TrajectoryPlan, TrajectorySamples)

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
# The arm's links in the robot description's colours; the plates a little translucent, so
# that the grid behind them stays visible.
ARM_RGBA = MATERIALS['rod']
PARALLEL_RGBA = MATERIALS['parallel']
PLATE_RGBA = (*MATERIALS['plate'][:3], 0.8)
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


def joint_trajectory(samples: TrajectorySamples, stamp: Optional[Time] = None,
                     joint_names: Sequence[str] = ACTIVE_JOINT_NAMES) -> JointTrajectory:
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
    msg.joint_names = list(joint_names)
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
    path = plan_path_fields(request, config)
    design = requested_design(request, params.design)
    mass = requested_mass(request.inertia, params.mass)
    plan, rate_hz = plan_of(*path)
    return PlanRequest(plan=plan, rate_hz=rate_hz,
                       params=replace(params, design=design, mass=mass))


def plan_path_fields(request: PlanTrajectory.Request, config: TrajectoryConfig
                     ) -> Tuple[Any, float, float, float]:
    """Return a PlanTrajectory request's (points, v_max, a_max, rate_hz), checked."""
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
    return points, v_max, a_max, rate_hz


def plan_of(points: Any, v_max: float, a_max: float, rate_hz: float
            ) -> Tuple[TrajectoryPlan, float]:
    """Return the plan through `points` and its rate (raises RequestError)."""
    plan = guard(ResultCode.INVALID_INPUT, plan_trajectory, np.array(points, dtype=float),
                 v_max, a_max)
    if rate_hz > 0.0 and plan.duration_s * rate_hz > MAX_PLAN_SAMPLES:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'the trajectory would hold {plan.duration_s * rate_hz:.0f} points '
                           f'({plan.duration_s:.4g} s at {rate_hz:g} Hz), more than '
                           f'{MAX_PLAN_SAMPLES}: lower rate_hz or raise v_max and a_max')
    return plan, float(rate_hz)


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
                       samples: TrajectorySamples,
                       joint_names: Sequence[str] = ACTIVE_JOINT_NAMES
                       ) -> PlanTrajectory.Response:
    """Fill a PlanTrajectory response with a checked trajectory's samples (the actuators)."""
    response.code = int(ResultCode.SUCCESS)
    response.message = (f'{len(samples.t_s)} points over {plan.duration_s:.3f} s through '
                        f'{len(plan.points)} path points')
    response.segment = 0
    response.duration = float(plan.duration_s)
    response.peak_tau = [float(v) for v in samples.peak_tau_nm]
    response.trajectory = joint_trajectory(samples, joint_names=joint_names)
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
    ]
    return MarkerArray(markers=markers + _surroundings(scene, stamp, parallel))


def mechanism_marker_array(scene: Any, stamp: Time) -> MarkerArray:
    """Return the MarkerArray of a declared mechanism's MechanismScene, in base_link.

    Namespaces as `marker_array`'s: 'arm' (every chain as lines as thick as the rods
    mechanisms.urdf draws, every body's outline as thin lines), 'workspace', 'path' and
    'label'.
    """
    rod = 2.0 * MECHANISM_ROD_RADIUS_M
    chains = [point for chain in scene.chains for point in _segments(chain)]
    outlines = [point for outline in scene.outlines
                for point in _segments(np.vstack([outline, outline[:1]]))]
    markers = [
        _marker('arm', 0, Marker.LINE_LIST, stamp, rod, ARM_RGBA, chains),
        _marker('arm', 1, Marker.LINE_LIST, stamp, 0.25 * rod, OUTLINE_RGBA, outlines),
    ]
    return MarkerArray(markers=markers + _surroundings(scene, stamp, rod))


def _segments(polyline: np.ndarray) -> List[np.ndarray]:
    """Return a polyline's (k, 2) points as a LINE_LIST's pairs: each segment's two ends."""
    return [end for start, stop in zip(polyline[:-1], polyline[1:]) for end in (start, stop)]


def _surroundings(scene: Any, stamp: Time, width: float) -> List[Marker]:
    """Return the markers of the workspace, the path and the label, lines scaled on `width`."""
    grid_size = GRID_POINT_FRACTION * min(scene.grid_step_m)
    markers = [
        _marker('workspace', 0, Marker.SPHERE_LIST, stamp, grid_size, (1.0, 1.0, 1.0, 1.0),
                scene.grid_points),
        _marker('workspace', 1, Marker.LINE_STRIP, stamp, 0.25 * width, OUTLINE_RGBA,
                scene.rectangle),
        _marker('path', 0, Marker.LINE_STRIP, stamp, PATH_WIDTH_FRACTION * width,
                PATH_RGBA, scene.path_points),
        _marker('path', 1, Marker.SPHERE_LIST, stamp, STOP_SIZE_FRACTION * width,
                PATH_RGBA, scene.stops),
    ]
    markers[0].colors = [_colour(rgba) for rgba in scene.grid_rgba]
    label = _marker('label', 0, Marker.TEXT_VIEW_FACING, stamp, LABEL_HEIGHT_M, LABEL_RGBA)
    corner = np.array([scene.rectangle[:, 0].min(), scene.rectangle[:, 1].max()])
    label.pose.position = _points(corner + np.array(LABEL_OFFSET_M))[0]
    label.text = scene.label
    return markers + [label]
