"""What a 3-D view of the arm shows: its links at one pose, the criterion grid, the demo path.

`arm_scene` gathers the numbers that the ROS markers draw (manip_design.ros.conversions
turns an ArmScene into a visualization_msgs/MarkerArray): the joint points of both chains at
one sample of a trajectory, the workspace grid points coloured by the design criterion, the
workspace rectangle and the end-effector path with its stops. Every point is in the base
frame F0 (m); colours are RGBA in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..criteria.criterion import DesignEvaluation
from ..model.chains import chain_coordinates, loop_geometry
from ..model.criterion_settings import Workspace
from ..model.kinematics import passive_joints
from ..model.params import Design, ModelParams
from ..motion.trajectory import TrajectorySamples
from ..validation import as_vectors

# A colour ramp for the torque bound J_obj, low (good) to high: a few stops of viridis.
RAMP = np.array([
    [0.267, 0.005, 0.329],
    [0.229, 0.322, 0.546],
    [0.128, 0.567, 0.551],
    [0.369, 0.789, 0.383],
    [0.993, 0.906, 0.144],
])
# Grid points out of reach, and points where an angle limit is violated (J_pen > 0).
UNREACHABLE_RGBA = (0.5, 0.5, 0.5, 0.6)
PENALISED_RGBA = (0.9, 0.1, 0.1, 1.0)
OPAQUE = 1.0


@dataclass(frozen=True)
class ArmPose:
    """The joint points of both D-H chains at one configuration, each shape (2,) (m, F0).

    Chain 1: the base joint O0, the elbow O1, the wrist O2, the end point O3 (links 1, 4,
    6). Chain 2: the base offset p0, then P, Q and R, the joints of links 2, 3 and 5 (R on
    link 6).
    """

    O0: np.ndarray
    O1: np.ndarray
    O2: np.ndarray
    O3: np.ndarray
    p0: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray


@dataclass(frozen=True)
class ArmGeometry:
    """Joint points of both chains at K configurations, each of shape (K, 2) (m, F0).

    Chain 1: the base joint O0, the elbow O1, the wrist O2, the end point O3 (links 1, 4
    and 6). Chain 2: the base offset p0, then P, Q and R, the joints of links 2, 3 and 5,
    and `cut_end`, where the massless cut link from R ends: on O3 when the loop closes.
    """

    O0: np.ndarray
    O1: np.ndarray
    O2: np.ndarray
    O3: np.ndarray
    p0: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    cut_end: np.ndarray


def arm_geometry(q_active: npt.ArrayLike, design: Design) -> ArmGeometry:
    """Return the joint points of both D-H chains at configurations q_active.

    The chains are walked from the base by chains.loop_geometry with the passive joints of
    kinematics.passive_joints, so the closure of Chain 2 on O3 checks both.

    Parameters
    ----------
    q_active : array-like, shape (K, 2)
        Active joints (rad).
    design : params.Design

    Returns
    -------
    ArmGeometry
        Each point of shape (K, 2) (m, F0).
    """
    q_active = np.atleast_2d(as_vectors('q_active', q_active, 2))
    q_chains = chain_coordinates(q_active, passive_joints(q_active, design))
    geometry = loop_geometry(q_chains, design)
    chain_1_points = geometry.frames_1[..., :2, 3]
    chain_2_points = geometry.frames_2[..., :2, 3]
    return ArmGeometry(
        O0=chain_1_points[:, 0], O1=chain_1_points[:, 1], O2=chain_1_points[:, 2],
        O3=chain_1_points[:, 3], p0=chain_2_points[:, 0], P=chain_2_points[:, 1],
        Q=chain_2_points[:, 2], R=chain_2_points[:, 3], cut_end=chain_2_points[:, 4])


@dataclass(frozen=True)
class ArmScene:
    """Everything the markers draw.

    Attributes
    ----------
    pose : ArmPose
        The arm at the sample shown.
    rod_radius_m, parallel_radius_m : float
        Radii r1 (links 1, 4 and plate 6) and r2 (links 2, 5 and plate 3) (m).
    grid_points : ndarray, shape (M, 2)
        Workspace grid (m).
    grid_rgba : ndarray, shape (M, 4)
        Colour of each grid point: the torque bound on the ramp, red where an angle limit
        is violated, grey where out of reach.
    grid_step_m : tuple of float
        The grid's steps (m).
    rectangle : ndarray, shape (5, 2)
        The workspace rectangle, closed (m).
    path_points : ndarray, shape (K, 2)
        The end-effector path (m).
    stops : ndarray, shape (N, 2)
        The path's points (m).
    label : str
        One line on the design and its criterion.
    """

    pose: ArmPose
    rod_radius_m: float
    parallel_radius_m: float
    grid_points: np.ndarray
    grid_rgba: np.ndarray
    grid_step_m: tuple[float, float]
    rectangle: np.ndarray
    path_points: np.ndarray
    stops: np.ndarray
    label: str


def arm_pose(q_active: npt.ArrayLike, design: Design) -> ArmPose:
    """Return the ArmPose at q_active of shape (2,) (rad), walked along both D-H chains."""
    geometry = arm_geometry(as_vectors('q_active', q_active, 2)[None, :], design)
    return ArmPose(**{name: getattr(geometry, name)[0] for name in ArmPose.__dataclass_fields__})


def criterion_colours(evaluation: DesignEvaluation) -> np.ndarray:
    """Return the RGBA of each workspace point of a DesignEvaluation, shape (M, 4).

    The torque bound J_obj on the ramp (see `point_colours`).
    """
    values = evaluation.values
    return point_colours(values.J_obj, values.J_pen, values.reachable)


def point_colours(bound: npt.ArrayLike, penalty: npt.ArrayLike,
                  reachable: npt.ArrayLike) -> np.ndarray:
    """Return the RGBA of points from their torque measure, penalty and reach, shape (M, 4).

    The measure goes on the ramp from its smallest value over the reachable, unpenalised
    points (the ramp's first colour) to its largest (the last); penalised points are red,
    points out of reach grey.
    """
    bound = np.asarray(bound, dtype=float)
    penalised = np.asarray(penalty) > 0.0
    reachable = np.asarray(reachable, dtype=bool)
    usable = reachable & ~penalised & np.isfinite(bound)
    colours = np.tile(np.array(UNREACHABLE_RGBA), (len(bound), 1))
    if np.any(usable):
        low, high = bound[usable].min(), bound[usable].max()
        fraction = (bound[usable] - low) / (high - low) if high > low else 0.0 * bound[usable]
        position = fraction * (len(RAMP) - 1)
        rgb = np.column_stack([np.interp(position, np.arange(len(RAMP)), RAMP[:, channel])
                               for channel in range(3)])
        colours[usable] = np.column_stack([rgb, np.full(len(rgb), OPAQUE)])
    colours[reachable & penalised] = PENALISED_RGBA
    return colours


def workspace_rectangle(workspace: Workspace) -> np.ndarray:
    """Return the corners of the workspace rectangle, closed, shape (5, 2) (m, F0)."""
    lower, upper = workspace.lower_left, workspace.upper_right
    return np.array([lower, (upper[0], lower[1]), upper, (lower[0], upper[1]), lower])


def arm_scene(params: ModelParams, samples: TrajectorySamples, index: int,
              evaluation: DesignEvaluation, stops: npt.ArrayLike) -> ArmScene:
    """Return the ArmScene of a design at sample `index` of its trajectory.

    Parameters
    ----------
    params : ModelParams
        The design, the mass model (for the radii) and the workspace.
    samples : trajectory.TrajectorySamples
        The design's trajectory; the path drawn, and the pose at `index`.
    index : int
        The sample shown.
    evaluation : criterion.DesignEvaluation
        The design's criterion over the workspace grid.
    stops : array-like, shape (N, 2)
        The path's points (m).
    """
    workspace = params.criterion.workspace
    tau_max = evaluation.tau_max
    label = (f'[L1 L2 L3 l alpha] = [{" ".join(f"{v:.4g}" for v in params.design.xi)}], '
             f'worst-case torque bound {tau_max:.1f} N m')
    return ArmScene(
        pose=arm_pose(samples.q_active[index], params.design),
        rod_radius_m=params.mass.r1, parallel_radius_m=params.mass.r2,
        grid_points=evaluation.points, grid_rgba=criterion_colours(evaluation),
        grid_step_m=workspace.step, rectangle=workspace_rectangle(workspace),
        path_points=samples.x_ee, stops=as_vectors('stops', stops, 2), label=label)
