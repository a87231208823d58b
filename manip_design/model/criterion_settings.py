"""The design criterion's settings: the workspace, the criterion's name, aggregate and terms.

Separate from the model's parameters (`params`): they say what the design is judged by, not
what the mechanism is. Every set is a frozen dataclass validated on construction, with the
defaults of the packaged config/model.yaml (section `criterion`) and, for the task path,
config/trajectory.yaml. Lengths in m, angles in rad, masses in kg, forces in N.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math
from typing import Any, TYPE_CHECKING

import numpy as np

from .domain import (
    ACCELERATION_M_S2, FORCE_N, Interval, JOINT_POSITION_RAD, MASS_KG, POSITION_M)
from ..config_files import packaged_defaults
from ..errors import ParameterError
from ..validation import non_negative_number, only_fields, parse_choice, positive_number

if TYPE_CHECKING:
    from .params import MassModel

CONFIG_FILE_NAME = 'model.yaml'
# Every criterion evaluation covers the whole workspace grid: keep it of a sensible size.
MAX_WORKSPACE_POINTS = 10_000
# Grid points within this fraction of a step of the far corner still count (rounding).
GRID_ROUNDING = 1e-9
# a_nom is an end-effector acceleration of the domain, and a magnitude.
A_NOM_M_S2 = Interval(0.0, ACCELERATION_M_S2.upper, ACCELERATION_M_S2.unit)
# The criterion's default task path is the demo trajectory's.
TRAJECTORY_FILE_NAME = 'trajectory.yaml'
# A payload set holds at most this many masses: each one is a full evaluation.
MAX_PAYLOADS = 16
# Joint-range penalty weight when a range is given without one (as K2, K3).
DEFAULT_RANGE_WEIGHT = 1e8
_CRITERION_DEFAULTS = packaged_defaults(CONFIG_FILE_NAME)['criterion']
_WORKSPACE_DEFAULTS = _CRITERION_DEFAULTS['workspace']
_PATH_DEFAULTS = packaged_defaults(TRAJECTORY_FILE_NAME)


@dataclass(frozen=True)
class Workspace:
    """The rectangle of required end-effector positions and its grid (eq. 54).

    Attributes
    ----------
    lower_left, upper_right : tuple of float
        Opposite corners LB and RU in the base frame F0 (m).
    step : tuple of float
        Grid steps (dx, dy) (m).
    """

    lower_left: tuple[float, float] = tuple(_WORKSPACE_DEFAULTS['lower_left'])
    upper_right: tuple[float, float] = tuple(_WORKSPACE_DEFAULTS['upper_right'])
    step: tuple[float, float] = tuple(_WORKSPACE_DEFAULTS['step'])

    def __post_init__(self) -> None:
        lower = _pair('lower_left', self.lower_left)
        upper = _pair('upper_right', self.upper_right)
        step = tuple(positive_number(f'step[{i}]', value) for i, value in enumerate(
            _pair('step', self.step)))
        for axis in range(2):
            if upper[axis] < lower[axis]:
                raise ParameterError(
                    f'upper_right[{axis}] = {upper[axis]} lies below '
                    f'lower_left[{axis}] = {lower[axis]}')
        object.__setattr__(self, 'lower_left', lower)
        object.__setattr__(self, 'upper_right', upper)
        object.__setattr__(self, 'step', step)
        count = self.shape[0] * self.shape[1]
        if count > MAX_WORKSPACE_POINTS:
            raise ParameterError(f'the workspace grid holds {count} points, more than '
                                 f'{MAX_WORKSPACE_POINTS}: choose larger steps')

    @property
    def shape(self) -> tuple[int, int]:
        """Grid size (M1, M2) along x and y."""
        return tuple(  # type: ignore[return-value]
            int(math.floor((self.upper_right[i] - self.lower_left[i]) / self.step[i]
                           + GRID_ROUNDING)) + 1
            for i in range(2))

    def require_inside(self, what: str, points: np.ndarray) -> None:
        """Raise ParameterError naming the first of `points` (shape (N, 2)) outside the rectangle.

        Points within GRID_ROUNDING of a step outside the edges count as inside.
        """
        pad = GRID_ROUNDING * np.array(self.step)
        outside = np.flatnonzero(np.any((points < np.array(self.lower_left) - pad)
                                        | (points > np.array(self.upper_right) + pad), axis=1))
        if outside.size:
            index = outside[0]
            raise ParameterError(
                f'{what} leaves the workspace: point {index + 1}, {points[index].tolist()} m, '
                f'lies outside the rectangle {list(self.lower_left)} .. '
                f'{list(self.upper_right)} m')

    def points(self) -> np.ndarray:
        """Return the grid points, x-major, as an array of shape (M1 * M2, 2) (m, frame F0)."""
        xs, ys = (self.lower_left[i] + self.step[i] * np.arange(self.shape[i])
                  for i in range(2))
        grid_x, grid_y = np.meshgrid(xs, ys, indexing='ij')
        return np.column_stack([grid_x.ravel(), grid_y.ravel()])


def _pair(name: str, value: Any) -> tuple[float, float]:
    values = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else (value,)
    if len(values) != 2:
        raise ParameterError(f'{name} must hold 2 numbers, got {len(values)}')
    first, second = (POSITION_M.check(f'{name}[{i}]', v, ParameterError)
                     for i, v in enumerate(values))
    return first, second


class CriterionName(str, enum.Enum):
    """The criterion family: what J_obj measures at each point (see criteria.criterion).

    TORQUE_BOUND is eq. (65), the report's; WORST_CASE the exact worst torque norm that
    (65) bounds; STATIC eq. (57); EFFORT Example 2 (eq. 53) in the worst direction;
    PATH_PEAK and PATH_RMS the torque norm along a task path, its peak and its RMS.
    """

    TORQUE_BOUND = 'torque-bound'
    WORST_CASE = 'worst-case'
    STATIC = 'static'
    EFFORT = 'effort'
    PATH_PEAK = 'path-peak'
    PATH_RMS = 'path-rms'

    @property
    def on_path(self) -> bool:
        """Whether the criterion is evaluated at the samples of a task path."""
        return self in (CriterionName.PATH_PEAK, CriterionName.PATH_RMS)

    @property
    def unit(self) -> str:
        """The unit of its J_obj (and of 1/J)."""
        return 'N^2 m^2' if self is CriterionName.EFFORT else 'N m'


class Aggregate(str, enum.Enum):
    """How a design's criterion J(xi) follows from its points' J_pen + J_obj.

    MIN is the report's max-min (eq. 67): J(xi) = min_j J(X_j) = 1 / max_j (J_pen + J_obj);
    MEAN uses the mean cost, J(xi) = 1 / mean_j (J_pen + J_obj); RMS the root mean square,
    J(xi) = 1 / sqrt(mean_j (J_pen + J_obj)^2). A point out of reach makes J(xi) = 0 in
    each.
    """

    MIN = 'min'
    MEAN = 'mean'
    RMS = 'rms'


def parse_criterion_name(value: Any) -> CriterionName:
    """Return the CriterionName named by `value` ('torque-bound', 'worst-case', ...)."""
    return parse_choice('criterion', value, CriterionName)


def parse_aggregate(value: Any) -> Aggregate:
    """Return the Aggregate named by `value` ('min', 'mean' or 'rms')."""
    return parse_choice('aggregate', value, Aggregate)


def force_vector(value: Any) -> tuple[float, float]:
    """Return the end-effector force F = [Fx, Fy] (N, F0) as 2 floats inside FORCE_N.

    Raises
    ------
    ParameterError
        If `value` does not hold 2 finite numbers within the domain.
    """
    values = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else (value,)
    if len(values) != 2:
        raise ParameterError(f'force must hold 2 numbers [Fx, Fy] (N), got {len(values)}')
    first, second = (FORCE_N.check(f'force[{i}]', v, ParameterError)
                     for i, v in enumerate(values))
    return first, second


def payload_set(value: Any) -> tuple[float, ...]:
    """Return a payload set (kg) as a tuple of floats inside MASS_KG.

    Raises
    ------
    ParameterError
        If `value` is empty, longer than MAX_PAYLOADS, or holds a negative, non-finite or
        absurd mass.
    """
    values = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else (value,)
    if not values:
        raise ParameterError('the payload set M is empty: give at least one mass (kg)')
    if len(values) > MAX_PAYLOADS:
        raise ParameterError(f'the payload set M holds {len(values)} masses, more than '
                             f'{MAX_PAYLOADS}')
    return tuple(MASS_KG.check(f'M[{i}]', v) for i, v in enumerate(values))


@dataclass(frozen=True)
class JointRange:
    """Example 1 of the report for rotary actuators: a penalty on the joint ranges.

    At every point, J_pen gains K_q * sum_i max(0, |q_i - center_i| - range_i), with q
    the IGM solution (q1 from atan2, in (-pi, pi]; q2 in (0, pi)), no wrapping.

    Attributes
    ----------
    center : tuple of 2 floats
        The middle of each actuator's range [q10, q20] (rad).
    range : tuple of 2 floats
        The half-width each actuator may move either side of its centre (rad), positive.
    K_q : float
        The penalty weight (per rad), not negative.
    """

    center: tuple[float, float] = (0.0, 0.0)
    range: tuple[float, float] = (math.pi, math.pi)
    K_q: float = DEFAULT_RANGE_WEIGHT

    def __post_init__(self) -> None:
        center = _pair_of('joint_range.center', self.center,
                          lambda name, v: JOINT_POSITION_RAD.check(name, v, ParameterError))
        half = _pair_of('joint_range.range', self.range, positive_number)
        object.__setattr__(self, 'center', center)
        object.__setattr__(self, 'range', half)
        object.__setattr__(self, 'K_q', non_negative_number('joint_range.K_q', self.K_q))


@dataclass(frozen=True)
class PathSpec:
    """A task path for the path criteria: points joined by straight segments (section 6).

    The end effector stops at every point and follows a trapezoidal speed profile (see
    motion.trajectory); the criterion is evaluated at the samples t = k / rate.

    Attributes
    ----------
    points : tuple of (x, y)
        N >= 2 points (m, F0).
    v_max : float
        Speed limit along the path (m/s).
    a_max : float
        Acceleration limit along the path (m/s^2).
    rate : float
        Sampling rate (Hz).
    """

    points: tuple[tuple[float, float], ...] = tuple(map(tuple, _PATH_DEFAULTS['points']))
    v_max: float = _PATH_DEFAULTS['v_max']
    a_max: float = _PATH_DEFAULTS['a_max']
    rate: float = _PATH_DEFAULTS['rate']

    def __post_init__(self) -> None:
        if not isinstance(self.points, (list, tuple, np.ndarray)):
            raise ParameterError('path.points must be a list of [x, y] (m)')
        points = tuple(_pair_of(f'path.points[{k}]', point,
                                lambda name, v: POSITION_M.check(name, v, ParameterError))
                       for k, point in enumerate(self.points))
        object.__setattr__(self, 'points', points)
        for name in ('v_max', 'a_max', 'rate'):
            object.__setattr__(self, name, positive_number(f'path.{name}', getattr(self, name)))
        # The trajectory module plans it (it imports the criteria, hence here); planning
        # checks the count, repeated points and the limits.
        from ..motion.trajectory import plan_trajectory, sample_times
        sample_times(plan_trajectory(np.array(points), self.v_max, self.a_max), self.rate)


def _pair_of(name: str, value: Any, check: Any) -> tuple[float, float]:
    values = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else (value,)
    if len(values) != 2:
        raise ParameterError(f'{name} must hold 2 numbers, got {len(values)}')
    first, second = (check(f'{name}[{i}]', v) for i, v in enumerate(values))
    return first, second


@dataclass(frozen=True)
class CriterionSettings:
    """Settings of the design criterion J(X, xi) of section 5.1.

    Attributes
    ----------
    workspace : Workspace
        The required positions X_opt.
    gamma_min : float
        Smallest allowed angle in the parallelograms (rad).
    K2, K3 : float
        Penalty weights of the two parallelogram angle limits.
    a_nom : float
        Norm of the end-effector acceleration of eq. (65) (m/s^2).
    name : CriterionName
        What J_obj measures (default: the report's torque bound).
    aggregate : Aggregate or None
        How the points' values make the design's J(xi); None: the criterion's own (RMS for
        path-rms, MIN for every other).
    force : tuple of 2 floats
        F = [Fx, Fy] (N, F0), the force the end effector must exert at every point; it
        adds J_man^T F to the static torques (eqs. 44, 57).
    payloads : tuple of float
        A payload set (kg): the criterion is the worst case over it. Empty: the mass
        model's own M.
    joint_range : JointRange or None
        The joint-range penalty of Example 1; None: off.
    path : PathSpec
        The task path of the path criteria (unused by the others).
    """

    workspace: Workspace = field(default_factory=Workspace)
    gamma_min: float = _CRITERION_DEFAULTS['gamma_min']
    K2: float = _CRITERION_DEFAULTS['K2']
    K3: float = _CRITERION_DEFAULTS['K3']
    a_nom: float = _CRITERION_DEFAULTS['a_nom']
    name: CriterionName = CriterionName(_CRITERION_DEFAULTS['name'])
    aggregate: Aggregate | None = _CRITERION_DEFAULTS['aggregate']
    force: tuple[float, float] = tuple(_CRITERION_DEFAULTS['force'])
    payloads: tuple[float, ...] = ()
    joint_range: JointRange | None = _CRITERION_DEFAULTS['joint_range']
    path: PathSpec = field(default_factory=PathSpec)

    def __post_init__(self) -> None:
        gamma_min = non_negative_number('gamma_min', self.gamma_min)
        if gamma_min >= math.pi / 2:
            raise ParameterError(f'gamma_min must lie in [0, pi/2), got {gamma_min}')
        object.__setattr__(self, 'gamma_min', gamma_min)
        for name in ('K2', 'K3'):
            object.__setattr__(self, name, non_negative_number(name, getattr(self, name)))
        object.__setattr__(self, 'a_nom', A_NOM_M_S2.check('a_nom', self.a_nom))
        name = parse_criterion_name(self.name)
        object.__setattr__(self, 'name', name)
        if self.aggregate is not None:
            aggregate = parse_aggregate(self.aggregate)
            if name is CriterionName.PATH_RMS and aggregate is not Aggregate.RMS:
                raise ParameterError(
                    f'path-rms is the RMS along the path: it takes no aggregate '
                    f'{aggregate.value} (use path-peak with aggregate {aggregate.value})')
            object.__setattr__(self, 'aggregate', aggregate)
        object.__setattr__(self, 'force', force_vector(self.force))
        if self.payloads is None or (isinstance(self.payloads, (tuple, list))
                                     and not self.payloads):
            object.__setattr__(self, 'payloads', ())
        else:
            object.__setattr__(self, 'payloads', payload_set(self.payloads))
        object.__setattr__(self, 'joint_range', _joint_range(self.joint_range))
        object.__setattr__(self, 'path', _path(self.path))
        if name.on_path:
            self.workspace.require_inside('the path', np.array(self.path.points))

    @property
    def criterion_aggregate(self) -> Aggregate:
        """The aggregate in force: `aggregate`, or the criterion's own."""
        if self.aggregate is not None:
            return self.aggregate
        return Aggregate.RMS if self.name is CriterionName.PATH_RMS else Aggregate.MIN

    @property
    def is_report_criterion(self) -> bool:
        """Whether this is the report's criterion: eq. (65) max-min, F = 0, one payload."""
        return (self.name is CriterionName.TORQUE_BOUND
                and self.criterion_aggregate is Aggregate.MIN and not self.has_force
                and not self.payloads and self.joint_range is None)

    @property
    def has_force(self) -> bool:
        """Whether F is not zero."""
        return self.force != (0.0, 0.0)

    def payload_masses(self, mass_model: MassModel) -> tuple[float, ...]:
        """Return the payloads the criterion covers (kg): the set, or the model's M."""
        return self.payloads or (mass_model.M,)

    def describe(self) -> dict[str, Any]:
        """Return the criterion's choice as plain values (the JSON outputs' `criterion`)."""
        return {'name': self.name.value, 'aggregate': self.criterion_aggregate.value,
                'unit': self.name.unit, 'force': list(self.force),
                'payloads': list(self.payloads) or None,
                'joint_range': None if self.joint_range is None else {
                    'center': list(self.joint_range.center),
                    'range': list(self.joint_range.range), 'K_q': self.joint_range.K_q}}


def _joint_range(value: Any) -> JointRange | None:
    if value is None or isinstance(value, JointRange):
        return value
    if not isinstance(value, dict):
        raise ParameterError('joint_range must be a mapping {center, range, K_q} or null')
    return JointRange(**only_fields(JointRange, value, 'joint_range'))


def _path(value: Any) -> PathSpec:
    if isinstance(value, PathSpec):
        return value
    if value is None:
        return PathSpec()
    if not isinstance(value, dict):
        raise ParameterError('path must be a mapping {points, v_max, a_max, rate} or null')
    return PathSpec(**only_fields(PathSpec, value, 'path'))
