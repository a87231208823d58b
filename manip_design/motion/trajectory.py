"""Point-to-point end-effector paths and the joint motion and torques along them (section 6).

The end effector X = O3 moves along straight segments through N points in the base frame
F0, stopping at each one. Along a segment the path parameter s (m) follows a trapezoidal
speed profile: accelerate at a_max, cruise at v_max, decelerate at a_max; a segment too
short to reach v_max gets a triangular profile with peak speed sqrt(a_max * length). The
joint motion then follows from the IGM (the report's branch) and the IIK, and the actuator
torques from the full inverse dynamics, velocity terms included, with the force F the end
effector exerts (eq. 44): one constant F for the whole path, or one per segment (at the
point where two segments meet, the next segment's F applies). Forces in N in F0.

Times in s, positions in m, speeds in m/s, accelerations in m/s^2, joints in rad, torques
in N m.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os

import numpy as np
import numpy.typing as npt

from ..config_files import load_layered, packaged_defaults
from ..errors import InputError, ParameterError, UnreachableError
from ..model import dynamics
from ..model.domain import bounded_vectors, POSITION_M
from ..model.kinematics import Branch, end_effector_forces, igm, iik, passive_joints
from ..model.margins import angle_margins
from ..model.params import Design, ModelParams
from ..validation import as_vectors, positive_number

CONFIG_FILE_NAME = 'trajectory.yaml'
CONFIG_KEYS = ('points', 'v_max', 'a_max', 'rate', 'force')
MIN_POINTS = 2
# Consecutive points closer than this are one point: the segment between them has no
# direction.
SAME_POINT_TOLERANCE_M = 1e-9
# A uniform sampling grid whose last instant falls short of the end by more than this
# gets the end appended, so that the samples always finish at rest on the last point.
END_TIME_TOLERANCE_S = 1e-9
# Limits far beyond any pallet loader, so that nonsense values get a clear error instead of
# an overflow or a sampled trajectory that does not fit in memory.
MAX_SPEED_MPS = 10.0
MAX_ACCELERATION_MPS2 = 100.0
MAX_RATE_HZ = 100_000.0
MAX_SAMPLES = 2_000_000
_DEFAULTS = packaged_defaults(CONFIG_FILE_NAME)


@dataclass(frozen=True)
class SegmentProfile:
    """One straight segment of the path, at rest at both ends.

    Attributes
    ----------
    start, end : ndarray, shape (2,)
        End points (m, F0).
    length_m : float
        Segment length (m).
    t_start_s : float
        Time at which the segment starts (s).
    t_accel_s : float
        Duration of the acceleration phase, equal to that of the deceleration phase (s).
    t_cruise_s : float
        Duration of the constant-speed phase; 0 for a triangular profile (s).
    v_peak_mps : float
        Highest speed along the segment (m/s).
    a_mps2 : float
        Magnitude of the acceleration in the acceleration and deceleration phases (m/s^2).
    """

    start: np.ndarray
    end: np.ndarray
    length_m: float
    t_start_s: float
    t_accel_s: float
    t_cruise_s: float
    v_peak_mps: float
    a_mps2: float

    @property
    def duration_s(self) -> float:
        """Time from rest at `start` to rest at `end` (s)."""
        return 2.0 * self.t_accel_s + self.t_cruise_s

    @property
    def t_end_s(self) -> float:
        """Time at which the segment ends (s)."""
        return self.t_start_s + self.duration_s

    @property
    def triangular(self) -> bool:
        """Whether the segment is too short to reach v_max."""
        return self.t_cruise_s == 0.0

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from `start` to `end`, shape (2,)."""
        return (self.end - self.start) / self.length_m


@dataclass(frozen=True)
class TrajectoryPlan:
    """A path through N points with its analytic timing.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
        The points, in order (m, F0).
    v_max_mps : float
        Speed limit (m/s).
    a_max_mps2 : float
        Acceleration limit (m/s^2).
    segments : tuple of SegmentProfile
        The N - 1 segments.
    forces_n : ndarray, shape (N - 1, 2)
        The force F = [Fx Fy] the end effector exerts along each segment (N, F0).
    """

    points: np.ndarray
    v_max_mps: float
    a_max_mps2: float
    segments: tuple[SegmentProfile, ...]
    forces_n: np.ndarray

    @property
    def duration_s(self) -> float:
        """Total time from rest at the first point to rest at the last (s)."""
        return self.segments[-1].t_end_s

    @property
    def segment_durations_s(self) -> np.ndarray:
        """Durations of the segments, shape (N - 1,) (s)."""
        return np.array([segment.duration_s for segment in self.segments])

    @property
    def stop_times_s(self) -> np.ndarray:
        """Times at which the end effector is at rest on each point, shape (N,) (s)."""
        return np.array([0.0] + [segment.t_end_s for segment in self.segments])


@dataclass(frozen=True)
class TrajectorySamples:
    """The path and the arm's motion at sample times t, K samples.

    Attributes
    ----------
    t_s : ndarray, shape (K,)
        Sample times (s).
    segment_index : ndarray of int, shape (K,)
        The segment each sample lies on.
    x_ee, xd_ee, xdd_ee : ndarray, shape (K, 2)
        End-effector position (m), velocity (m/s) and acceleration (m/s^2) in F0.
    q_active, qd_active, qdd_active : ndarray, shape (K, 2)
        Active joints [q1 q2]: positions (rad), rates (rad/s), accelerations (rad/s^2).
    q_passive : ndarray, shape (K, 5)
        Passive joints [q3 q1b q2b q3b q4b] (rad).
    f_ee_n : ndarray, shape (K, 2)
        The force F the end effector exerts at each sample (N, F0).
    tau_nm : ndarray, shape (K, 2)
        Actuator torques [tau1 tau2] (N m), J_man^T F included.
    angle_margin : ndarray, shape (K,)
        The criterion's parallelogram angle margin; negative where a limit is violated.
    """

    t_s: np.ndarray
    segment_index: np.ndarray
    x_ee: np.ndarray
    xd_ee: np.ndarray
    xdd_ee: np.ndarray
    q_active: np.ndarray
    qd_active: np.ndarray
    qdd_active: np.ndarray
    q_passive: np.ndarray
    f_ee_n: np.ndarray
    tau_nm: np.ndarray
    angle_margin: np.ndarray

    @property
    def peak_tau_nm(self) -> np.ndarray:
        """Return [max |tau1|, max |tau2|] over the samples, shape (2,) (N m)."""
        return np.max(np.abs(self.tau_nm), axis=0)

    @property
    def peak_tau_norm_nm(self) -> float:
        """Return the largest Euclidean norm of [tau1 tau2] over the samples (N m)."""
        return float(np.max(np.linalg.norm(self.tau_nm, axis=1)))


@dataclass(frozen=True)
class TrajectoryConfig:
    """The demo trajectory's settings, as in config/trajectory.yaml.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
        The points (m, F0).
    v_max_mps, a_max_mps2 : float
        Speed (m/s) and acceleration (m/s^2) limits.
    rate_hz : float
        Sampling rate (Hz).
    force_n : ndarray, shape (2,) or (N - 1, 2)
        The force F the end effector exerts (N, F0): one for the whole path, or one per
        segment.
    """

    points: np.ndarray
    v_max_mps: float = _DEFAULTS['v_max']
    a_max_mps2: float = _DEFAULTS['a_max']
    rate_hz: float = _DEFAULTS['rate']
    force_n: npt.ArrayLike = tuple(_DEFAULTS['force'])

    def __post_init__(self):
        object.__setattr__(self, 'rate_hz', positive_number('rate', self.rate_hz))
        # Building the plan checks the points, the limits and the forces.
        plan = self.plan()
        object.__setattr__(self, 'points', plan.points)
        object.__setattr__(self, 'v_max_mps', plan.v_max_mps)
        object.__setattr__(self, 'a_max_mps2', plan.a_max_mps2)
        object.__setattr__(self, 'force_n', end_effector_forces('force', self.force_n))

    def plan(self) -> TrajectoryPlan:
        """Return the TrajectoryPlan of these settings."""
        return plan_trajectory(self.points, self.v_max_mps, self.a_max_mps2, self.force_n)


def motion_limits(v_max_mps: float, a_max_mps2: float) -> tuple[float, float]:
    """Return (v_max, a_max) checked: positive, finite and within the sensible limits."""
    return (at_most('v_max', positive_number('v_max', v_max_mps), MAX_SPEED_MPS, 'm/s'),
            at_most('a_max', positive_number('a_max', a_max_mps2), MAX_ACCELERATION_MPS2,
                    'm/s^2'))


def at_most(name: str, value: float, upper: float, unit: str) -> float:
    """Return `value`; raise ParameterError naming it if it exceeds `upper`."""
    if value > upper:
        raise ParameterError(f'{name} = {value:g} {unit} exceeds the limit of {upper:g} {unit}')
    return value


def segment_profile(start: npt.ArrayLike, end: npt.ArrayLike, v_max_mps: float,
                    a_max_mps2: float, t_start_s: float = 0.0) -> SegmentProfile:
    """Return the fastest rest-to-rest profile along the segment from `start` to `end`.

    Parameters
    ----------
    start, end : array-like, shape (2,)
        End points (m, F0); they must differ.
    v_max_mps, a_max_mps2 : float
        Positive speed (m/s) and acceleration (m/s^2) limits.
    t_start_s : float
        Start time (s).

    Returns
    -------
    SegmentProfile
        Trapezoidal if the segment is at least v_max^2 / a_max long, triangular otherwise.
    """
    start = as_vectors('start', start, 2)
    end = as_vectors('end', end, 2)
    v_max, a_max = motion_limits(v_max_mps, a_max_mps2)
    length = float(np.linalg.norm(end - start))
    if length <= SAME_POINT_TOLERANCE_M:
        raise InputError(f'the segment from {start.tolist()} to {end.tolist()} has no length')
    if length >= v_max ** 2 / a_max:
        v_peak, t_cruise = v_max, length / v_max - v_max / a_max
    else:
        v_peak, t_cruise = math.sqrt(a_max * length), 0.0
    return SegmentProfile(
        start=start, end=end, length_m=length, t_start_s=float(t_start_s),
        t_accel_s=v_peak / a_max, t_cruise_s=t_cruise, v_peak_mps=v_peak, a_mps2=a_max)


def plan_trajectory(points: npt.ArrayLike, v_max_mps: float, a_max_mps2: float,
                    force_n: npt.ArrayLike | None = None) -> TrajectoryPlan:
    """Plan straight segments through `points`, stopping at each one.

    Parameters
    ----------
    points : array-like, shape (N, 2)
        N >= 2 points (m, F0), no two consecutive ones equal.
    v_max_mps, a_max_mps2 : float
        Positive speed (m/s) and acceleration (m/s^2) limits.
    force_n : array-like, shape (2,) or (N - 1, 2), optional
        The force F = [Fx Fy] the end effector exerts (N, F0): one for every segment, or
        one per segment. Default: none (F = 0).

    Returns
    -------
    TrajectoryPlan

    Raises
    ------
    InputError
        If `points` is not of shape (N, 2) with N >= 2, two consecutive points coincide, or
        `force_n` is not one or N - 1 forces within domain.FORCE_N.
    ParameterError
        If a limit is not a positive finite number.
    """
    points = bounded_vectors('points', points, 2, POSITION_M)
    if points.ndim != 2:
        raise InputError(f'points must have shape (N, 2), got shape {points.shape}')
    if points.shape[0] < MIN_POINTS:
        raise InputError(f'a path needs at least {MIN_POINTS} points, got {points.shape[0]}')
    v_max, a_max = motion_limits(v_max_mps, a_max_mps2)
    gaps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    repeated = np.flatnonzero(gaps <= SAME_POINT_TOLERANCE_M)
    if repeated.size:
        index = repeated[0]
        raise InputError(
            f'points {index + 1} and {index + 2} are the same point '
            f'{points[index].tolist()}: a path must move between consecutive points')
    segments, t_start = [], 0.0
    for start, end in zip(points[:-1], points[1:]):
        segment = segment_profile(start, end, v_max, a_max, t_start)
        segments.append(segment)
        t_start = segment.t_end_s
    return TrajectoryPlan(points=points, v_max_mps=v_max, a_max_mps2=a_max,
                          segments=tuple(segments),
                          forces_n=segment_forces(force_n, len(segments)))


def segment_forces(force_n: npt.ArrayLike | None, segment_count: int) -> np.ndarray:
    """Return one end-effector force per segment, shape (segment_count, 2) (N, F0).

    Parameters
    ----------
    force_n : None or array-like, shape (2,) or (segment_count, 2)
        None: no force; one force for every segment; or one per segment.
    segment_count : int

    Raises
    ------
    InputError
        If `force_n` has another shape or a force is not finite within domain.FORCE_N.
    """
    if force_n is None:
        return np.zeros((segment_count, 2))
    forces = end_effector_forces('force', force_n)
    if forces.ndim == 1:
        return np.tile(forces, (segment_count, 1))
    if forces.shape != (segment_count, 2):
        raise InputError(f'force must be one [Fx, Fy] or one per segment ({segment_count}), '
                         f'got shape {forces.shape}')
    return forces.copy()


def sample_times(plan: TrajectoryPlan, rate_hz: float) -> np.ndarray:
    """Return the times k / rate_hz within the plan, ending exactly at its end, shape (K,) (s).

    Raises
    ------
    ParameterError
        If `rate_hz` is not a positive finite number.
    """
    rate = at_most('rate', positive_number('rate', rate_hz), MAX_RATE_HZ, 'Hz')
    duration = plan.duration_s
    if duration * rate > MAX_SAMPLES:
        raise ParameterError(f'{duration:.4g} s at {rate:g} Hz makes more than {MAX_SAMPLES} '
                             'samples: lower the rate or raise v_max and a_max')
    times = np.arange(int(math.floor(duration * rate)) + 1) / rate
    times = times[times <= duration]
    if duration - times[-1] > END_TIME_TOLERANCE_S:
        times = np.append(times, duration)
    return times


def path_state(plan: TrajectoryPlan,
               t_s: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the end effector's position, velocity and acceleration at times `t_s`.

    Each segment's phases are closed on the left: at the instant one segment ends and the
    next starts, the sample is at rest with the next segment's acceleration.

    Parameters
    ----------
    plan : TrajectoryPlan
    t_s : array-like, shape (K,)
        Times within [0, plan.duration_s] (s).

    Returns
    -------
    segment_index : ndarray of int, shape (K,)
    x_ee, xd_ee, xdd_ee : ndarray, shape (K, 2)
        Position (m), velocity (m/s) and acceleration (m/s^2) in F0.

    Raises
    ------
    InputError
        If a time is not finite or lies outside the plan.
    """
    t_s = as_times(t_s)
    outside = (t_s < 0.0) | (t_s > plan.duration_s)
    if np.any(outside):
        raise InputError(f'time {t_s[outside][0]} s lies outside the plan '
                         f'[0, {plan.duration_s}] s')
    starts = np.array([segment.t_start_s for segment in plan.segments])
    index = np.clip(np.searchsorted(starts, t_s, side='right') - 1, 0, len(starts) - 1)
    s_m, v_mps, a_mps2 = _profile_at(plan.segments, index, t_s - starts[index])
    origin = np.array([segment.start for segment in plan.segments])[index]
    direction = np.array([segment.direction for segment in plan.segments])[index]
    return (index, origin + s_m[:, None] * direction, v_mps[:, None] * direction,
            a_mps2[:, None] * direction)


def as_times(t_s: npt.ArrayLike) -> np.ndarray:
    """Return `t_s` (a number or shape (K,)) as a finite float array of shape (K,) (s)."""
    times = as_vectors('t_s', np.atleast_1d(t_s), np.size(t_s))
    if times.ndim != 1:
        raise InputError(f't_s must have shape (K,), got shape {times.shape}')
    return times


def _profile_at(segments, index, tau_s):
    """Return the path parameter s (m), its rate (m/s) and acceleration (m/s^2)."""
    t_accel, t_cruise, v_peak, accel, length, duration = (
        np.array([getattr(segment, name) for segment in segments])[index]
        for name in ('t_accel_s', 't_cruise_s', 'v_peak_mps', 'a_mps2', 'length_m',
                     'duration_s'))
    to_go = np.maximum(duration - tau_s, 0.0)
    accelerating = tau_s < t_accel
    cruising = ~accelerating & (tau_s < t_accel + t_cruise)
    s_m = np.where(accelerating, 0.5 * accel * tau_s ** 2,
                   np.where(cruising, 0.5 * v_peak * t_accel + v_peak * (tau_s - t_accel),
                            length - 0.5 * accel * to_go ** 2))
    v_mps = np.where(accelerating, accel * tau_s, np.where(cruising, v_peak, accel * to_go))
    a_mps2 = np.where(accelerating, accel, np.where(cruising, 0.0, -accel))
    return s_m, v_mps, a_mps2


def require_reachable_points(points: np.ndarray, design: Design) -> None:
    """Raise UnreachableError naming the first of `points` (shape (N, 2)) out of reach."""
    unreachable = np.flatnonzero(~igm(points, design, Branch.REPORT).reachable)
    if unreachable.size:
        index = unreachable[0]
        raise UnreachableError(
            f'point {index + 1} of the path, {points[index].tolist()} m, lies outside the '
            f'reach of the design {design.xi.tolist()}')


def trajectory_at(plan: TrajectoryPlan, t_s: npt.ArrayLike,
                  params: ModelParams) -> TrajectorySamples:
    """Return the path and the arm's motion and torques at times `t_s`.

    Parameters
    ----------
    plan : TrajectoryPlan
    t_s : array-like, shape (K,)
        Times within [0, plan.duration_s] (s).
    params : ModelParams
        Design, mass model, and the criterion settings that define the angle limits.

    Returns
    -------
    TrajectorySamples

    Raises
    ------
    UnreachableError
        If a point of the plan, or a position between two points, is out of reach.
    SingularityError
        If the path passes through a singular configuration.
    """
    design = params.design
    require_reachable_points(plan.points, design)
    segment_index, x_ee, xd_ee, xdd_ee = path_state(plan, t_s)
    solution = igm(x_ee, design, Branch.REPORT)
    if not np.all(solution.reachable):
        first = int(np.flatnonzero(~solution.reachable)[0])
        raise UnreachableError(
            f'segment {segment_index[first] + 1} of the path leaves the reach of the design '
            f'{design.xi.tolist()} at {x_ee[first].tolist()} m')
    q_active = solution.q_active
    qd_active, qdd_active = iik(q_active, xd_ee, xdd_ee, design)
    f_ee_n = plan.forces_n[segment_index]
    return TrajectorySamples(
        t_s=as_times(t_s),
        segment_index=segment_index,
        x_ee=x_ee, xd_ee=xd_ee, xdd_ee=xdd_ee,
        q_active=q_active, qd_active=qd_active, qdd_active=qdd_active,
        q_passive=passive_joints(q_active, design),
        f_ee_n=f_ee_n,
        tau_nm=_torques(params, q_active, qd_active, qdd_active, f_ee_n),
        angle_margin=np.minimum(*angle_margins(q_active, design.xi,
                                               params.criterion.gamma_min)),
    )


def _torques(params, q_active, qd_active, qdd_active, f_ee_n):
    model = dynamics.build_model(params.design, params.mass)
    # Without a force, exactly the torques of the report's figures.
    return dynamics.inverse_dynamics(model, dynamics.create_data(model), q_active, qd_active,
                                     qdd_active, f_ee_n if np.any(f_ee_n) else None)


def sample_trajectory(plan: TrajectoryPlan, params: ModelParams,
                      rate_hz: float) -> TrajectorySamples:
    """Return the trajectory sampled at `rate_hz` from 0 to the plan's end (TrajectorySamples)."""
    return trajectory_at(plan, sample_times(plan, rate_hz), params)


def load_trajectory_config(path: str | os.PathLike[str] | None = None) -> TrajectoryConfig:
    """Load the trajectory settings from a YAML file.

    Parameters
    ----------
    path : str or Path, optional
        YAML file with the keys `points` (a list of [x, y], m), `v_max` (m/s), `a_max`
        (m/s^2), `rate` (Hz) and `force` ([Fx, Fy] or one per segment, N), each optional;
        anything it leaves out keeps the packaged default. Default: the packaged
        config/trajectory.yaml.

    Returns
    -------
    TrajectoryConfig

    Raises
    ------
    ParameterError
        If a file cannot be read, holds an unknown key, or a limit or the rate is invalid.
    InputError
        If the points are not a list of at least two distinct consecutive [x, y], or the
        force is not one [Fx, Fy] or one per segment.
    """
    data = load_layered(CONFIG_FILE_NAME, path)
    unknown = set(data) - set(CONFIG_KEYS)
    if unknown:
        raise ParameterError(f'unknown key(s) in the trajectory settings: '
                             f'{", ".join(sorted(unknown))}')
    return TrajectoryConfig(points=data['points'], v_max_mps=data['v_max'],
                            a_max_mps2=data['a_max'], rate_hz=data['rate'],
                            force_n=data['force'])
