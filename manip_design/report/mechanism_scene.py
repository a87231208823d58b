"""What a 3-D view of a declared mechanism shows: its chains and bodies at one pose, the grid.

The counterpart of `scene` for any mechanism file: `mechanism_scene` gathers the numbers the
ROS markers draw (manip_design.ros.conversions turns a MechanismScene into a
visualization_msgs/MarkerArray), the chains as polylines from their base through their
joints, the bodies' outlines, the workspace grid coloured by the mechanism's criterion, the
workspace rectangle and the end-effector path with its stops. Every point is in the base
frame F0 (m); colours are RGBA in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .scene import point_colours, workspace_rectangle
from ..criteria.criterion import summary_of
from ..errors import UnreachableError
from ..mechanisms import criterion as generic
from ..mechanisms.solver import Mechanism
from ..validation import as_vectors


def body_outlines(mechanism: Mechanism, xi: npt.ArrayLike, points: npt.ArrayLike
                  ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Return the chains' polylines and the bodies' outlines at end-effector points (P, 2).

    Raises
    ------
    UnreachableError
        If the design cannot reach a point in its declared modes.
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    design = np.asarray(xi, dtype=float)
    designs = np.repeat(design[None], len(points), axis=0)
    configuration = mechanism.solve_inverse(designs, points.T)
    if not np.all(configuration.ok):
        index = int(np.flatnonzero(~configuration.ok)[0])
        raise UnreachableError(f'{mechanism.spec.name} at {design.tolist()} cannot reach the '
                               f'pose at {points[index].tolist()} m in its declared modes')
    values = mechanism.values(designs)
    frames = configuration.frames
    spec = mechanism.spec
    chains, outlines = [], []
    for pose in range(len(points)):
        for chain in spec.chains:
            first = chain.joints[0]
            xs = [frames.px[first, pose]] + [frames.ox[j, pose] for j in chain.joints]
            ys = [frames.py[first, pose]] + [frames.oy[j, pose] for j in chain.joints]
            chains.append(np.column_stack([xs, ys]))
        for joint in range(mechanism.n):
            corners = [(frames.px[joint, pose], frames.py[joint, pose]),
                       (frames.ox[joint, pose], frames.oy[joint, pose])]
            for attachment in spec.points.values():
                if attachment.joint == joint:
                    _, u, v, _ = mechanism.attachment(attachment, values, len(points))
                    x, y = mechanism.point(frames, joint, u, v)
                    corners.append((x[pose], y[pose]))
            if len(corners) > 2:
                outlines.append(np.array(corners))
    return chains, outlines


@dataclass(frozen=True)
class MechanismScene:
    """Everything the markers of a declared mechanism draw.

    Attributes
    ----------
    chains : tuple of ndarray
        Each chain's polyline at the pose, base -> its joints' ends, shape (k, 2) (m).
    outlines : tuple of ndarray
        Each body's outline at the pose (its pivot, its end, its declared points), (k, 2).
    grid_points : ndarray, shape (M, 2)
        Workspace grid (m).
    grid_rgba : ndarray, shape (M, 4)
        Colour of each grid point: the criterion's torque measure on the ramp, red where a
        margin is violated, grey where out of reach.
    grid_step_m : tuple of float
        The grid's steps (m).
    rectangle : ndarray, shape (5, 2)
        The workspace rectangle, closed (m).
    path_points : ndarray, shape (K, 2)
        The end-effector path (m).
    stops : ndarray, shape (N, 2)
        The path's points (m).
    label : str
        One line on the mechanism, its design and its criterion.
    """

    chains: tuple[np.ndarray, ...]
    outlines: tuple[np.ndarray, ...]
    grid_points: np.ndarray
    grid_rgba: np.ndarray
    grid_step_m: tuple[float, float]
    rectangle: np.ndarray
    path_points: np.ndarray
    stops: np.ndarray
    label: str


def mechanism_scene(mechanism: Mechanism, xi: npt.ArrayLike, pose_xy: npt.ArrayLike,
                    path_points: npt.ArrayLike, stops: npt.ArrayLike,
                    criterion: generic.MechanismCriterion | None = None) -> MechanismScene:
    """Return the MechanismScene of design `xi` with its end effector at `pose_xy` (2,) (m).

    Raises
    ------
    UnreachableError
        If the design cannot reach `pose_xy` in its declared modes.
    """
    criterion = criterion if criterion is not None else generic.MechanismCriterion()
    chains, outlines = body_outlines(mechanism, xi, as_vectors('pose_xy', pose_xy, 2)[None])
    workspace = mechanism.spec.workspace
    values = generic.evaluate(mechanism, xi, criterion)
    tau_max = summary_of(values).tau_max
    design = ' '.join(f'{value:.4g}' for value in np.ravel(xi))
    label = (f'{mechanism.spec.name} [{" ".join(mechanism.spec.parameter_names)}] = '
             f'[{design}], worst-case {criterion.name.value} {tau_max:.1f} '
             f'{criterion.name.unit}')
    return MechanismScene(
        chains=tuple(chains), outlines=tuple(outlines), grid_points=workspace.points(),
        grid_rgba=point_colours(values.J_obj[0], values.J_pen[0], values.reachable[0]),
        grid_step_m=workspace.step, rectangle=workspace_rectangle(workspace),
        path_points=as_vectors('path_points', path_points, 2),
        stops=as_vectors('stops', stops, 2), label=label)
