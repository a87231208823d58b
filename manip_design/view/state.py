"""What the browser view shows, computed without a server: bodies, torques, numbers, clock.

A `DesignView` is one design along the demo path: the joint points of both chains at every
sample (report.scene.arm_geometry), the actuator torques, the criterion over the workspace
grid, and why the design is infeasible if it is. A design whose path leaves the parallelogram
angle limits is still drawn (the samples outside them are flagged); one that cannot reach a
part of the path is drawn where it can, with no torques. `body_edges` turns one sample into
the straight edges that draw every body: the active links 1 and 4, the parallelogram's
links 2 and 5, the triangular plates 3 and 6, and the base offset. `Playback` is the
demo's clock (play, pause, speed). `design_from_description` reads the design back from the
robot description the trajectory node publishes.

Points in m in the base frame F0 (x along the washing chambers, y up), times in s, torques
in N m, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from xml.etree import ElementTree

import numpy as np

from ..criteria.criterion import DesignEvaluation, evaluate_design
from ..errors import AngleLimitError, InputError, ManipDesignError
from ..model import domain
from ..model.kinematics import Branch, igm
from ..model.params import Design, ModelParams
from ..model.urdf import MATERIALS, TOOL_FRAME
from ..motion.planning import checked_trajectory
from ..motion.trajectory import path_state, sample_times, trajectory_at, TrajectoryConfig
from ..optimise.culling import optimise_culling
from ..optimise.settings import OptimiseConfig
from ..report.scene import arm_geometry, ArmGeometry, criterion_colours, workspace_rectangle


@dataclass(frozen=True)
class Body:
    """One rigid body drawn as rods along its outline.

    Attributes
    ----------
    name : str
        The link's name in the URDF (model.urdf), 'ground' for the base offset.
    corners : tuple of str
        Names of the ArmGeometry points it joins; a plate's outline is closed.
    radius : str
        'r1' or 'r2': the mass model's radius of its rods (m).
    material : str
        A key of model.urdf.MATERIALS, the colour the URDF gives it.
    """

    name: str
    corners: tuple[str, ...]
    radius: str
    material: str

    @property
    def edges(self) -> tuple[tuple[str, str], ...]:
        """The pairs of corners its rods join: consecutive corners, a plate's closed."""
        corners = self.corners
        if len(corners) == 2:
            return ((corners[0], corners[1]),)
        return tuple(zip(corners, corners[1:] + corners[:1]))


# Every body of the mechanism. Plate 3 is the triangle P, Q and the elbow O1 (where the
# URDF's loop 2 closes); plate 6 the triangle O2, O3 and R.
BODIES = (
    Body('ground', ('O0', 'p0'), 'r2', 'ground'),
    Body('link1', ('O0', 'O1'), 'r1', 'rod'),
    Body('link4', ('O1', 'O2'), 'r1', 'rod'),
    Body('link6', ('O2', 'O3', 'R'), 'r1', 'plate'),
    Body('link2', ('p0', 'P'), 'r2', 'parallel'),
    Body('link3', ('P', 'Q', 'O1'), 'r2', 'plate'),
    Body('link5', ('Q', 'R'), 'r2', 'parallel'),
)
EDGES = tuple((body, edge) for body in BODIES for edge in body.edges)
BODY_RGBA = {body.name: MATERIALS[body.material] for body in BODIES}


@dataclass(frozen=True)
class DesignView:
    """One design along the demo path, K samples.

    Attributes
    ----------
    params : ModelParams
    t_s : ndarray, shape (K,)
        Sample times (s).
    path : ndarray, shape (K, 2)
        Where the end effector should be at each sample (m, F0).
    stops : ndarray, shape (N, 2)
        The path's points (m, F0).
    geometry : ArmGeometry
        Joint points at each sample, shape (K, 2) each; NaN where the arm cannot reach.
    drawable : ndarray of bool, shape (K,)
        The arm reaches the sample, away from the singular boundary.
    within_limits : ndarray of bool, shape (K,)
        The sample is within the parallelogram angle limits (False where not drawable).
    tau_nm : ndarray, shape (K, 2)
        Actuator torques [tau1 tau2] (N m); NaN where the path leaves the reach.
    evaluation : DesignEvaluation
        The design criterion over the workspace grid.
    problem : str
        Why the design cannot follow the path ('' if it can).
    """

    params: ModelParams
    t_s: np.ndarray
    path: np.ndarray
    stops: np.ndarray
    geometry: ArmGeometry
    drawable: np.ndarray
    within_limits: np.ndarray
    tau_nm: np.ndarray
    evaluation: DesignEvaluation
    problem: str

    @property
    def duration_s(self) -> float:
        """One cycle of the path (s)."""
        return float(self.t_s[-1])

    @property
    def feasible(self) -> bool:
        """The path is followed within every limit and every grid point is feasible."""
        return not self.problem and self.evaluation.feasible

    @property
    def rectangle(self) -> np.ndarray:
        """The workspace rectangle, closed, shape (5, 2) (m, F0)."""
        return workspace_rectangle(self.params.criterion.workspace)

    @property
    def grid_rgba(self) -> np.ndarray:
        """The workspace grid's colours (report.scene.criterion_colours), shape (M, 4)."""
        return criterion_colours(self.evaluation)

    def index_at(self, t_s: float) -> int:
        """Return the index of the last sample at or before cycle time t_s (s)."""
        return int(np.clip(np.searchsorted(self.t_s, t_s, side='right') - 1, 0,
                           len(self.t_s) - 1))

    def peak_tau_nm(self) -> np.ndarray:
        """Return [max |tau1|, max |tau2|] over the samples with torques, shape (2,) (N m)."""
        known = np.all(np.isfinite(self.tau_nm), axis=1)
        if not np.any(known):
            return np.full(2, np.nan)
        return np.max(np.abs(self.tau_nm[known]), axis=0)


def design_view(params: ModelParams, config: TrajectoryConfig) -> DesignView:
    """Return the DesignView of a design along the path of `config`.

    Parameters
    ----------
    params : ModelParams
        The design, mass model and criterion settings.
    config : trajectory.TrajectoryConfig
        The demo path, its limits and sampling rate.

    Raises
    ------
    ManipDesignError
        If the criterion cannot be evaluated (a design that cannot be assembled).
    """
    plan = config.plan()
    evaluation = evaluate_design(params.design, params.mass, params.criterion)
    problem = ''
    try:
        samples = checked_trajectory(plan, params, config.rate_hz)
    except AngleLimitError as error:
        # Reachable and regular everywhere: the motion and torques exist, outside a limit.
        problem = str(error)
        samples = trajectory_at(plan, sample_times(plan, config.rate_hz), params)
    except ManipDesignError as error:
        return _unreachable_view(params, config, evaluation, str(error))
    return DesignView(
        params=params, t_s=samples.t_s, path=samples.x_ee, stops=plan.points,
        geometry=arm_geometry(samples.q_active, params.design),
        drawable=np.ones(len(samples.t_s), dtype=bool),
        within_limits=samples.angle_margin >= 0.0, tau_nm=samples.tau_nm,
        evaluation=evaluation, problem=problem)


def _unreachable_view(params, config, evaluation, problem):
    # The arm is drawn where the IGM reaches, away from singularity; there are no torques.
    plan = config.plan()
    times = sample_times(plan, config.rate_hz)
    _, x_ee, _, _ = path_state(plan, times)
    solution = igm(x_ee, params.design, Branch.REPORT)
    with np.errstate(invalid='ignore'):
        drawable = solution.reachable & ~domain.singular(solution.q_active[:, 1])
    return DesignView(
        params=params, t_s=times, path=x_ee, stops=plan.points,
        geometry=_geometry_where(solution.q_active, drawable, params.design),
        drawable=drawable, within_limits=np.zeros(len(times), dtype=bool),
        tau_nm=np.full((len(times), 2), np.nan), evaluation=evaluation, problem=problem)


def _geometry_where(q_active, drawable, design):
    points = {name: np.full((len(q_active), 2), np.nan)
              for name in ArmGeometry.__dataclass_fields__}
    if np.any(drawable):
        known = arm_geometry(q_active[drawable], design)
        for name in points:
            points[name][drawable] = getattr(known, name)
    return ArmGeometry(**points)


def body_edges(geometry: ArmGeometry, index: int) -> np.ndarray:
    """Return the rods of every body at sample `index`, in the order of EDGES.

    Returns
    -------
    ndarray, shape (len(EDGES), 2, 2)
        Start and end of each rod (m, F0); NaN where the arm cannot reach.
    """
    return np.array([[getattr(geometry, start)[index], getattr(geometry, end)[index]]
                     for _, (start, end) in EDGES])


def end_effector(geometry: ArmGeometry, index: int) -> np.ndarray:
    """Return the end point O3 drawn at sample `index`, shape (2,) (m, F0)."""
    return np.asarray(geometry.O3[index], dtype=float)


def numbers_markdown(views: dict[str, DesignView]) -> str:
    """Return a Markdown table of the designs' numbers, one column per labelled view.

    Rows: xi = [L1 L2 L3 l alpha], the worst-case torque bound 1/min J over the workspace
    grid (N m), min J, the smallest angle margin, the peak torques along the path and the
    cycle's duration, and whether the design is feasible.
    """
    def cell(value, digits):
        return '-' if not np.isfinite(value) else f'{value:.{digits}f}'

    rows = {
        'L1 L2 L3 (m)': lambda v: ' '.join(f'{x:.3f}' for x in v.params.design.xi[:3]),
        'l (m), alpha (rad)': lambda v: (f'{v.params.design.l:.3f}, '
                                         f'{v.params.design.alpha:.3f}'),
        'worst-case bound (N m)': lambda v: cell(v.evaluation.tau_max, 2),
        'min J (1/(N m))': lambda v: f'{v.evaluation.min_J:.4e}',
        'min angle margin': lambda v: cell(v.evaluation.min_margin, 3),
        'path peak tau1 (N m)': lambda v: cell(v.peak_tau_nm()[0], 1),
        'path peak tau2 (N m)': lambda v: cell(v.peak_tau_nm()[1], 1),
        'cycle (s)': lambda v: f'{v.duration_s:.2f}',
        'feasible': lambda v: 'yes' if v.feasible else '**NO**',
    }
    lines = ['| | ' + ' | '.join(views) + ' |', '|---' * (len(views) + 1) + '|']
    lines += [f'| {label} | ' + ' | '.join(value(view) for view in views.values()) + ' |'
              for label, value in rows.items()]
    return '\n'.join(lines)


def grid_optimum(params: ModelParams, optimise_config: OptimiseConfig) -> Design:
    """Return the grid optimum of the culling search around params' design (eq. 67)."""
    grid = optimise_config.grid.grid(params.design.xi)
    return Design.from_xi(optimise_culling(grid, params).xi_full)


@dataclass(frozen=True)
class FollowedState:
    """What a source reports of a running suite (see view.follow).

    Attributes
    ----------
    design : Design or None
        The design of the latest robot description; None before one arrived.
    q_active : ndarray, shape (2,)
        The latest joint state's [q1 q2] (rad).
    tau_nm : ndarray, shape (2,)
        Its efforts of q1 and q2 (N m).
    stamp_s : float
        Its stamp (s).
    """

    design: Design | None
    q_active: np.ndarray
    tau_nm: np.ndarray
    stamp_s: float


class Playback:
    """The demo's clock: cycle time advancing with wall time at `speed`, looping.

    Parameters
    ----------
    duration_s : float
        One cycle (s).
    now_s : float
        The wall time of the start (s, any monotonic clock).
    """

    def __init__(self, duration_s: float, now_s: float) -> None:
        self.duration_s = duration_s
        self.speed = 1.0
        self.playing = True
        self._t_s = 0.0
        self._last_s = now_s

    def time_at(self, now_s: float) -> float:
        """Return the cycle time at wall time now_s (s), in [0, duration_s]."""
        if self.playing:
            self._t_s += (now_s - self._last_s) * self.speed
        self._last_s = now_s
        # A cycle ends at rest on the last point: the next one starts again from the first.
        if self._t_s > self.duration_s:
            self._t_s = math.fmod(self._t_s, self.duration_s) if self.duration_s > 0 else 0.0
        return self._t_s


def design_from_description(text: str) -> Design:
    """Read the design xi = [L1 L2 L3 l alpha] back from a robot description (model.urdf).

    L1 and L2 are the origins of joints q2 and q3 along their parent's x axis, L3 that of
    the tool frame on link 6; the base offset of Chain 2, the origin of q1b in F0, is
    [l cos(alpha), l sin(alpha)].

    Raises
    ------
    InputError
        If `text` is not XML or lacks one of those joints.
    """
    try:
        robot = ElementTree.fromstring(text.encode('utf-8') if isinstance(text, str) else text)
    except ElementTree.ParseError as error:
        raise InputError(f'the robot description is not XML: {error}') from None
    origins = {}
    for joint in robot.iter('joint'):
        origin = joint.find('origin')
        if origin is not None:
            origins[joint.get('name')] = [float(v) for v in origin.get('xyz', '0 0 0').split()]
    wanted = ('q2', 'q3', f'link6_to_{TOOL_FRAME}', 'q1b')
    missing = [name for name in wanted if name not in origins]
    if missing:
        raise InputError(f'the robot description has no joint {", ".join(missing)}: '
                         'not one of manip_design')
    offset = origins['q1b']
    return Design(origins['q2'][0], origins['q3'][0], origins[wanted[2]][0],
                  math.hypot(offset[0], offset[1]), math.atan2(offset[1], offset[0]))
