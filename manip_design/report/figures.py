"""The report's figures, drawn headless from the core's own numbers.

Each `*_figure` function draws one PNG with matplotlib's Agg renderer (no display, no
pyplot state) and returns a frozen dataclass holding exactly the arrays it plotted, so a
caller can check the picture's numbers against the core. Lengths in m, angles in rad,
torques in N m, times in s; every position in the base frame F0.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from typing import Sequence

from matplotlib.axes import Axes
from matplotlib.colors import Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle
import numpy as np
import numpy.typing as npt

from .scene import arm_geometry, ArmGeometry
from ..criteria.criterion import DesignEvaluation
from ..errors import InputError, UnreachableError
from ..model.criterion_settings import Workspace
from ..model.kinematics import Branch, igm
from ..model.params import Design, DESIGN_NAMES
from ..motion.trajectory import TrajectorySamples
from ..validation import as_vectors

DPI = 100
CRITERION_FIGURE_SIZE_IN = (13.0, 4.0)
TORQUE_FIGURE_SIZE_IN = (10.0, 8.0)
PARAMETER_FIGURE_SIZE_IN = (11.0, 4.6)
ARM_PANEL_SIZE_IN = (7.0, 4.4)
ARM_COLUMNS = 2
# Offset of a point's number from the point, away from its segments (points).
STOP_LABEL_OFFSET_PT = 12.0
TITLE_SIZE = 12
LABEL_SIZE = 11
CELL_TEXT_SIZE = 8
# Colours of the report's comparison figures: the starting design green, the result blue.
BEFORE_COLOUR = 'tab:green'
AFTER_COLOUR = 'tab:blue'
LIMIT_COLOUR = 'black'
CRITERION_COLOURMAP = 'viridis'
CHANGE_COLOURMAP = 'RdBu_r'
POSE_COLOURS = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown')
# A cell's value is printed in white on the darker half of the colour map.
DARK_CELL_FRACTION = 0.5
# Extra room above and below a parameter's values, as a fraction of their spread.
PARAMETER_VIEW_MARGIN = 0.08
# Extra room around the drawn arm, as a fraction of its extent.
ARM_VIEW_MARGIN = 0.06


def design_label(xi: npt.ArrayLike, names: Sequence[str] = DESIGN_NAMES) -> str:
    """Return 'L1=0.600 L2=0.500 ...' for a design xi of shape (5,)."""
    return ' '.join(f'{name}={value:.3f}' for name, value in zip(names, np.ravel(xi)))


def new_figure(size_in: tuple[float, float]) -> Figure:
    """Return an empty figure of `size_in` (width, height) inches at the report's DPI."""
    return Figure(figsize=size_in, dpi=DPI, layout='constrained')


def save_figure(figure: Figure, path: str | os.PathLike[str]) -> None:
    """Write the figure as a PNG of exactly figsize * DPI pixels."""
    # A fixed canvas (no tight bounding box) keeps the pixel size.
    figure.savefig(path, dpi=DPI, format='png')


def pixel_size(size_in: Sequence[float]) -> tuple[int, ...]:
    """Return the (width, height) in pixels of a figure of `size_in` inches."""
    return tuple(int(round(side * DPI)) for side in size_in)


# --- the criterion over the workspace grid (the report's Figures 13, 15, 18) --------------

@dataclass(frozen=True)
class CriterionMapData:
    """What `criterion_map_figure` plotted.

    Attributes
    ----------
    labels : tuple of str
        One per design.
    points : ndarray, shape (M, 2)
        Workspace grid points (m).
    torque_bound_nm : ndarray, shape (D, M)
        J_obj at each point for each design (N m); NaN where unreachable.
    penalised : ndarray of bool, shape (D, M)
        Where an angle limit is violated (J_pen > 0).
    worst_index : ndarray of int, shape (D,)
        The point of smallest J for each design.
    change_nm : ndarray, shape (M,) or None
        J_obj of the second design minus that of the first, when there are two.
    path : str
        The PNG written.
    """

    labels: tuple[str, ...]
    points: np.ndarray
    torque_bound_nm: np.ndarray
    penalised: np.ndarray
    worst_index: np.ndarray
    change_nm: np.ndarray | None
    path: str


def criterion_map_figure(evaluations: Sequence[DesignEvaluation], labels: Sequence[str],
                         grid_shape: tuple[int, int], path: str | os.PathLike[str],
                         title: str, measure: str = 'torque bound J_obj',
                         unit: str = 'N m') -> CriterionMapData:
    """Draw J_obj over the workspace grid, one panel per design, and their difference.

    Parameters
    ----------
    evaluations : sequence of criterion.DesignEvaluation
        One or two designs evaluated on the same grid.
    labels : sequence of str
        A name per design.
    grid_shape : tuple of int
        (M1, M2): grid points along x and y; the points are x-major.
    path : str or Path
        PNG to write.
    title : str
        Figure title.
    measure, unit : str
        What J_obj is (the criterion's name) and its unit, for the colour bars.

    Returns
    -------
    CriterionMapData
    """
    points = evaluations[0].points
    bound = np.array([evaluation.values.J_obj for evaluation in evaluations])
    penalised = np.array([evaluation.values.J_pen > 0.0 for evaluation in evaluations])
    worst = np.array([evaluation.worst_index for evaluation in evaluations])
    change = bound[1] - bound[0] if len(evaluations) == 2 else None
    xs, ys = points[::grid_shape[1], 0], points[:grid_shape[1], 1]
    cell_size = (_cell_edges(xs)[1] - _cell_edges(xs)[0], _cell_edges(ys)[1] - _cell_edges(ys)[0])

    figure = new_figure(CRITERION_FIGURE_SIZE_IN)
    axes = figure.subplots(1, len(evaluations) + (change is not None), sharey=True)
    norm = Normalize(np.nanmin(bound), np.nanmax(bound))
    for ax, label, values, flags, worst_index in zip(axes, labels, bound, penalised, worst):
        mesh = _grid_panel(ax, xs, ys, values.reshape(grid_shape), CRITERION_COLOURMAP, norm,
                           '{:.0f}')
        _mark_cells(ax, points, cell_size, flags, worst_index)
        ax.set_title(f'{label}\nworst (red frame): {values[worst_index]:.1f} {unit}',
                     fontsize=TITLE_SIZE)
    figure.colorbar(mesh, ax=axes[:len(evaluations)], label=f'{measure} ({unit})',
                    shrink=0.9)
    if change is not None:
        limit = max(float(np.nanmax(np.abs(change))), np.finfo(float).tiny)
        change_norm = TwoSlopeNorm(0.0, -limit, limit)
        mesh = _grid_panel(axes[-1], xs, ys, change.reshape(grid_shape), CHANGE_COLOURMAP,
                           change_norm, '{:+.0f}')
        axes[-1].set_title(f'change: {labels[1]}\nminus {labels[0]}', fontsize=TITLE_SIZE)
        figure.colorbar(mesh, ax=axes[-1], label=f'change of J_obj ({unit})', shrink=0.9)
    axes[0].set_ylabel('y (m)', fontsize=LABEL_SIZE)
    figure.suptitle(title, fontsize=TITLE_SIZE + 1)
    save_figure(figure, path)
    return CriterionMapData(labels=tuple(labels), points=points, torque_bound_nm=bound,
                            penalised=penalised, worst_index=worst, change_nm=change,
                            path=str(path))


def _cell_edges(centres):
    """Return the cell edges around equally spaced centres, shape (len(centres) + 1,)."""
    step = centres[1] - centres[0] if len(centres) > 1 else 1.0
    return np.append(centres - 0.5 * step, centres[-1] + 0.5 * step)


def _grid_panel(ax, xs, ys, values, colourmap, norm, cell_format):
    """Draw values of shape (len(xs), len(ys)) as coloured cells with their numbers."""
    mesh = ax.pcolormesh(_cell_edges(xs), _cell_edges(ys), values.T, cmap=colourmap, norm=norm)
    cmap = mesh.get_cmap()
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            if not np.isfinite(values[i, j]):
                continue
            shade = np.mean(cmap(norm(values[i, j]))[:3])
            # Inside the axes, the numbers take no part in the layout: it runs faster.
            ax.text(x, y, cell_format.format(values[i, j]), ha='center', va='center',
                    fontsize=CELL_TEXT_SIZE, color='white' if shade < DARK_CELL_FRACTION
                    else 'black', in_layout=False)
    ax.set_xlabel('x (m)', fontsize=LABEL_SIZE)
    ax.set_aspect('equal')
    ax.set_xticks(xs[::2], [f'{x:.2f}' for x in xs[::2]])
    ax.set_yticks(ys, [f'{y:.3f}' for y in ys])
    ax.tick_params(labelsize=CELL_TEXT_SIZE + 1)
    return mesh


def _mark_cells(ax, points, cell_size, penalised, worst_index):
    """Outline the worst point's cell; hatch the cells where an angle limit is violated."""
    half = 0.5 * np.asarray(cell_size)
    for index in np.flatnonzero(penalised):
        ax.add_patch(Rectangle(points[index] - half, *cell_size, fill=False, hatch='xx',
                               edgecolor='red', linewidth=0.0))
    ax.add_patch(Rectangle(points[worst_index] - half, *cell_size, fill=False,
                           edgecolor='red', linewidth=2.0))


# --- actuator torques along the trajectory (the report's Figures 14, 16, 19) --------------

@dataclass(frozen=True)
class TorqueFigureData:
    """What `torque_figure` plotted.

    Attributes
    ----------
    labels : tuple of str
        (baseline, result).
    t_s : tuple of ndarray, shape (K,)
        Sample times of each run (s).
    tau_nm : tuple of ndarray, shape (K, 2)
        Actuator torques of each run (N m).
    tau_norm_nm : tuple of ndarray, shape (K,)
        Their Euclidean norms (N m).
    stop_times_s : ndarray, shape (N,)
        When the end effector rests on each point (s).
    path : str
        The PNG written.
    """

    labels: tuple[str, ...]
    t_s: tuple[np.ndarray, ...]
    tau_nm: tuple[np.ndarray, ...]
    tau_norm_nm: tuple[np.ndarray, ...]
    stop_times_s: np.ndarray
    path: str


def torque_figure(baseline: TrajectorySamples, result: TrajectorySamples, labels: Sequence[str],
                  stop_times_s: npt.ArrayLike, path: str | os.PathLike[str],
                  title: str) -> TorqueFigureData:
    """Draw tau1, tau2 and |tau| along the trajectory: baseline dashed, result solid.

    Parameters
    ----------
    baseline, result : trajectory.TrajectorySamples
        The same plan run by two designs.
    labels : sequence of str
        Names of the two designs.
    stop_times_s : array-like, shape (N,)
        When the end effector rests on each point (s).
    path : str or Path
        PNG to write.
    title : str
        Figure title.

    Returns
    -------
    TorqueFigureData
    """
    runs = (baseline, result)
    norms = tuple(np.linalg.norm(run.tau_nm, axis=1) for run in runs)
    stop_times_s = np.asarray(stop_times_s, dtype=float)
    figure = new_figure(TORQUE_FIGURE_SIZE_IN)
    axes = figure.subplots(3, 1, sharex=True)
    rows = ((r'$\tau_1$ at joint $q_1$ (N m)', [run.tau_nm[:, 0] for run in runs]),
            (r'$\tau_2$ at joint $q_2$ (N m)', [run.tau_nm[:, 1] for run in runs]),
            (r'$\|\tau\|$ (N m)', norms))
    for ax, (ylabel, series) in zip(axes, rows):
        for run, values, label, style, colour in zip(
                runs, series, labels, ('--', '-'), (BEFORE_COLOUR, AFTER_COLOUR)):
            ax.plot(run.t_s, values, linestyle=style, color=colour, linewidth=1.6,
                    label=f'{label} (peak {np.max(np.abs(values)):.0f} N m)')
        for stop in stop_times_s:
            ax.axvline(stop, color='0.6', linewidth=0.8, linestyle=':')
        ax.set_ylabel(ylabel, fontsize=LABEL_SIZE)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=CELL_TEXT_SIZE + 1)
    top = axes[0].secondary_xaxis('top')
    top.set_xticks(stop_times_s, [f'point {i + 1}' for i in range(len(stop_times_s))])
    top.tick_params(labelsize=CELL_TEXT_SIZE + 1)
    axes[-1].set_xlabel('time $t$ (s)', fontsize=LABEL_SIZE)
    axes[-1].set_xlim(stop_times_s[0], stop_times_s[-1])
    figure.suptitle(title, fontsize=TITLE_SIZE + 1)
    save_figure(figure, path)
    return TorqueFigureData(labels=tuple(labels), t_s=tuple(run.t_s for run in runs),
                            tau_nm=tuple(run.tau_nm for run in runs), tau_norm_nm=norms,
                            stop_times_s=stop_times_s, path=str(path))


# --- the design change inside the grid box (the report's Figures 17, 20) ------------------

@dataclass(frozen=True)
class ParameterChangeData:
    """What `parameter_change_figure` plotted.

    Attributes
    ----------
    names, units : tuple of str
        The parameters and their units.
    before, after : ndarray, shape (P,)
        Their values in the starting design and in the result.
    lower, upper : ndarray, shape (P,)
        The grid box.
    path : str
        The PNG written.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    before: np.ndarray
    after: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    path: str


def parameter_change_figure(names: Sequence[str], units: Sequence[str], before: npt.ArrayLike,
                            after: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike,
                            labels: Sequence[str], path: str | os.PathLike[str],
                            title: str) -> ParameterChangeData:
    """Draw each parameter's start and result inside the grid box, one panel each.

    Parameters
    ----------
    names, units : sequence of str
        The P parameters and their units.
    before, after : array-like, shape (P,)
        Starting design and result.
    lower, upper : array-like, shape (P,)
        The grid box's limits.
    labels : sequence of str
        Names of the starting design and of the result.
    path : str or Path
        PNG to write.
    title : str
        Figure title.

    Returns
    -------
    ParameterChangeData
    """
    count = len(names)
    before, after, lower, upper = (as_vectors(name, value, count) for name, value in (
        ('before', before), ('after', after), ('lower', lower), ('upper', upper)))
    figure = new_figure(PARAMETER_FIGURE_SIZE_IN)
    axes = figure.subplots(1, count)
    for ax, name, unit, start, end, low, high in zip(
            np.atleast_1d(axes), names, units, before, after, lower, upper):
        ax.hlines([low, high], -0.3, 0.3, color=LIMIT_COLOUR, linewidth=2.0,
                  label='grid box')
        ax.vlines(0.0, low, high, color=LIMIT_COLOUR, linewidth=0.8)
        ax.annotate('', xy=(0.0, end), xytext=(0.0, start),
                    arrowprops={'arrowstyle': '->', 'color': '0.4', 'linewidth': 1.2})
        ax.plot(0.0, start, 'o', color=BEFORE_COLOUR, markersize=10, label=labels[0])
        ax.plot(0.0, end, 's', color=AFTER_COLOUR, markersize=9, label=labels[1])
        low_view, high_view = min(low, start, end), max(high, start, end)
        margin = PARAMETER_VIEW_MARGIN * (high_view - low_view)
        ax.set_ylim(low_view - margin, high_view + margin)
        ax.set_xlim(-1.0, 1.0)
        ax.set_xticks([])
        ax.set_title(f'{name}\n{start:.4f} \u2192 {end:.4f} {unit}', fontsize=TITLE_SIZE - 1)
        ax.set_ylabel(f'{name} ({unit})', fontsize=LABEL_SIZE)
        ax.grid(True, axis='y', alpha=0.3)
    handles, legend_labels = np.atleast_1d(axes)[0].get_legend_handles_labels()
    figure.legend(handles, legend_labels, loc='outside lower center', ncol=3,
                  fontsize=LABEL_SIZE)
    figure.suptitle(title, fontsize=TITLE_SIZE + 1)
    save_figure(figure, path)
    return ParameterChangeData(names=tuple(names), units=tuple(units), before=before,
                               after=after, lower=lower, upper=upper, path=str(path))


# --- the arm in the workspace (like the report's Figures 2 and 9) -------------------------

@dataclass(frozen=True)
class ArmFigureData:
    """What `arm_figure` plotted.

    Attributes
    ----------
    labels : tuple of str
        One per panel (design).
    q_active : tuple of ndarray, shape (P, 2)
        The IGM solutions of the poses drawn in each panel (rad).
    geometry : tuple of ArmGeometry
        The joint points of those poses, each array of shape (P, 2) (m).
    path_points : ndarray, shape (K, 2)
        The end-effector path (m).
    stops : ndarray, shape (N, 2)
        The path's points (m).
    path : str
        The PNG written.
    """

    labels: tuple[str, ...]
    q_active: tuple[np.ndarray, ...]
    geometry: tuple[ArmGeometry, ...]
    path_points: np.ndarray
    stops: np.ndarray
    path: str


def arm_figure(designs: Sequence[tuple[str, Design]], pose_points: npt.ArrayLike,
               pose_labels: Sequence[str], workspace: Workspace, path_points: npt.ArrayLike,
               stops: npt.ArrayLike, path: str | os.PathLike[str], title: str) -> ArmFigureData:
    """Draw the arm at a few poses in the workspace, one panel per design.

    Parameters
    ----------
    designs : sequence of (str, params.Design)
        Label and design of each panel.
    pose_points : array-like, shape (P, 2)
        End-effector points of the poses to draw (m); each design reaches them by its IGM
        (the report's branch).
    pose_labels : sequence of str
        A legend entry per pose.
    workspace : criterion_settings.Workspace
        The rectangle and its grid.
    path_points : array-like, shape (K, 2)
        The end-effector path (m).
    stops : array-like, shape (N, 2)
        The path's points, numbered in the figure (m).
    path : str or Path
        PNG to write.
    title : str
        Figure title.

    Returns
    -------
    ArmFigureData

    Raises
    ------
    UnreachableError
        If a design cannot reach a pose.
    """
    if not designs:
        raise InputError('arm_figure needs at least one design to draw')
    pose_points = np.atleast_2d(as_vectors('pose_points', pose_points, 2))
    path_points = as_vectors('path_points', path_points, 2)
    stops = as_vectors('stops', stops, 2)
    q_active = tuple(_pose_joints(pose_points, design) for _, design in designs)
    geometries = tuple(arm_geometry(q, design) for q, (_, design) in zip(q_active, designs))
    columns = min(len(designs), ARM_COLUMNS)
    rows = -(-len(designs) // columns)
    width, height = ARM_PANEL_SIZE_IN
    figure = new_figure((width * columns, height * rows))
    axes = np.atleast_1d(figure.subplots(rows, columns, sharex=True, sharey=True)).ravel()
    for ax, (label, design), geometry in zip(axes, designs, geometries):
        draw_workspace_scene(ax, workspace, path_points, stops)
        for pose, pose_label in enumerate(pose_labels):
            _draw_pose(ax, geometry, pose, POSE_COLOURS[pose % len(POSE_COLOURS)], pose_label)
        ax.set_title(f'{label}\n{design_label(design.xi)} (m, rad)', fontsize=TITLE_SIZE - 1)
        ax.set_aspect('equal')
        ax.grid(True, alpha=0.25)
        ax.tick_params(labelbottom=True, labelleft=True)
        ax.set_xlabel('$x_0$ (m)', fontsize=LABEL_SIZE)
        ax.set_ylabel('$y_0$ (m)', fontsize=LABEL_SIZE)
    _fit_view(axes[0], geometries, workspace, path_points)
    handles, legend_labels = axes[0].get_legend_handles_labels()
    spare = axes[len(designs):]
    if spare.size:
        # A grid cell left empty holds the legend.
        for ax in spare:
            ax.set_axis_off()
        spare[0].legend(handles, legend_labels, loc='center', fontsize=LABEL_SIZE)
    else:
        figure.legend(handles, legend_labels, loc='outside lower center', ncol=4,
                      fontsize=CELL_TEXT_SIZE + 1)
    figure.suptitle(title, fontsize=TITLE_SIZE + 1)
    save_figure(figure, path)
    return ArmFigureData(labels=tuple(label for label, _ in designs), q_active=q_active,
                         geometry=geometries, path_points=path_points, stops=stops,
                         path=str(path))


def _pose_joints(pose_points, design):
    solution = igm(pose_points, design, Branch.REPORT)
    if not np.all(solution.reachable):
        index = int(np.flatnonzero(~solution.reachable)[0])
        raise UnreachableError(f'the design {design.xi.tolist()} cannot reach the pose at '
                               f'{pose_points[index].tolist()} m')
    return solution.q_active


def draw_workspace_scene(ax: Axes, workspace: Workspace, path_points: np.ndarray,
                         stops: np.ndarray) -> None:
    """Draw the workspace rectangle, its criterion grid, the path (n, 2) m and its stops (k, 2).

    The base joint (F0's origin) is marked too.
    """
    lower, upper = workspace.lower_left, workspace.upper_right
    ax.add_patch(Rectangle(lower, upper[0] - lower[0], upper[1] - lower[1], fill=False,
                           edgecolor='0.3', linestyle='--', linewidth=1.2,
                           label='workspace rectangle'))
    grid = workspace.points()
    ax.plot(grid[:, 0], grid[:, 1], '.', color='0.6', markersize=3, label='criterion grid')
    ax.plot(path_points[:, 0], path_points[:, 1], '-', color='black', linewidth=2.0,
            label='end-effector path')
    for number, (stop, offset) in enumerate(zip(stops, _label_offsets(stops)), start=1):
        ax.annotate(str(number), stop, xytext=offset, textcoords='offset points',
                    ha='center', va='center', fontsize=LABEL_SIZE, fontweight='bold')
    ax.plot(stops[:, 0], stops[:, 1], 'ko', markersize=5)
    ax.plot(0.0, 0.0, marker='^', color='black', markersize=12, linestyle='none')


def _label_offsets(stops):
    """Return an offset (points) per stop, pointing away from the segments that meet there."""
    offsets = []
    for index, stop in enumerate(stops):
        toward = np.zeros(2)
        for neighbour in (index - 1, index + 1):
            if 0 <= neighbour < len(stops):
                chord = stops[neighbour] - stop
                toward += chord / np.linalg.norm(chord)
        norm = np.linalg.norm(toward)
        away = -toward / norm if norm > 1e-9 else np.array([0.0, 1.0])
        offsets.append(tuple(STOP_LABEL_OFFSET_PT * away))
    return offsets


def _draw_pose(ax, geometry, pose, colour, label):
    def point(name):
        return getattr(geometry, name)[pose]

    # Chain 1, links 1, 4, 6: thick; the parallelogram's links 2, 3, 5: thin.
    main = np.array([point('O0'), point('O1'), point('O2'), point('O3')])
    ax.plot(main[:, 0], main[:, 1], '-o', color=colour, linewidth=3.0, markersize=4,
            label=label)
    ax.plot(*np.array([point('p0'), point('P')]).T, '-', color=colour, linewidth=1.2)
    ax.plot(*np.array([point('Q'), point('R')]).T, '-', color=colour, linewidth=1.2)
    ax.add_patch(Polygon([point('O1'), point('P'), point('Q')], closed=True, facecolor=colour,
                         alpha=0.35, edgecolor=colour))
    ax.add_patch(Polygon([point('O2'), point('O3'), point('R')], closed=True,
                         facecolor=colour, alpha=0.35, edgecolor=colour))
    ax.plot(*np.array([point('O0'), point('p0')]).T, '-', color='black', linewidth=2.0)


def _fit_view(ax, geometries, workspace, path_points):
    parts = [path_points, np.array([workspace.lower_left, workspace.upper_right])]
    for geometry in geometries:
        parts += [geometry.O0, geometry.O1, geometry.O2, geometry.O3, geometry.p0,
                  geometry.P, geometry.Q, geometry.R]
    every = np.vstack(parts)
    low, high = every.min(axis=0), every.max(axis=0)
    margin = ARM_VIEW_MARGIN * (high - low)
    ax.set_xlim(low[0] - margin[0], high[0] + margin[0])
    ax.set_ylim(low[1] - margin[1], high[1] + margin[1])


# --- the design trade-offs: a Pareto front and its designs ---------------------------------

PARETO_FIGURE_SIZE_IN = (14.0, 9.0)
PARALLEL_FIGURE_SIZE_IN = (9.0, 5.0)
MARK_STYLES = (('*', 'tab:red'), ('D', 'tab:green'), ('s', 'tab:purple'), ('P', 'tab:orange'))


@dataclass(frozen=True)
class ParetoFigureData:
    """What `pareto_front_figure` plotted.

    Attributes
    ----------
    tau_max, moving_mass : ndarray, shape (F,)
        The front's members (N m, kg), in front order.
    marks : tuple of (str, float, float)
        The named designs: label, tau_max, moving_mass.
    arm_labels : tuple of str
        The designs drawn as arms, one panel each.
    geometry : tuple of ArmGeometry
        Their joint points at the poses drawn, each array of shape (P, 2) (m).
    path : str
        The PNG written.
    """

    tau_max: np.ndarray
    moving_mass: np.ndarray
    marks: tuple[tuple[str, float, float], ...]
    arm_labels: tuple[str, ...]
    geometry: tuple[ArmGeometry, ...]
    path: str


def pareto_front_figure(tau_max: npt.ArrayLike, moving_mass: npt.ArrayLike,
                        marks: Sequence[tuple[str, float, float]],
                        arms: Sequence[tuple[str, Design]], pose_points: npt.ArrayLike,
                        workspace: Workspace, path: str | os.PathLike[str], title: str,
                        unit: str = 'N m') -> ParetoFigureData:
    """Draw a front, torque against moving mass, its named designs, and some as arms.

    Parameters
    ----------
    tau_max, moving_mass : array-like, shape (F,)
        The members (unit, kg).
    marks : sequence of (str, float, float)
        Named designs (label, tau_max, moving_mass), marked on the plane (four at most).
    arms : sequence of (str, params.Design)
        Designs drawn below the front, one panel each, at `pose_points`.
    pose_points : array-like, shape (P, 2)
        End-effector points of the poses drawn (m).
    workspace : criterion_settings.Workspace
    path : str or Path
        PNG to write.
    title : str
    unit : str
        The unit of tau_max.

    Returns
    -------
    ParetoFigureData

    Raises
    ------
    UnreachableError
        If a design drawn cannot reach a pose.
    """
    tau_max = np.asarray(tau_max, dtype=float).reshape(-1)
    moving_mass = np.asarray(moving_mass, dtype=float).reshape(-1)
    if tau_max.shape != moving_mass.shape:
        raise InputError('tau_max and moving_mass must have the same length')
    pose_points = np.atleast_2d(as_vectors('pose_points', pose_points, 2))
    figure = new_figure(PARETO_FIGURE_SIZE_IN)
    layout = figure.add_gridspec(2, max(1, len(arms)), height_ratios=(1.2, 1.0))
    ax = figure.add_subplot(layout[0, :])
    order = np.argsort(moving_mass, kind='stable')
    ax.plot(moving_mass[order], tau_max[order], '-o', color='0.4', markersize=4,
            linewidth=1.0, label=f'front ({len(tau_max)} designs)')
    for (label, tau, mass), (marker, colour) in zip(marks, MARK_STYLES):
        ax.plot(mass, tau, marker, color=colour, markersize=13, linestyle='none',
                markeredgecolor='black', label=f'{label}: {tau:.1f} {unit}, {mass:.2f} kg')
    ax.set_xlabel('moving mass without the payload (kg)', fontsize=LABEL_SIZE)
    ax.set_ylabel(f'tau_max ({unit})', fontsize=LABEL_SIZE)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=CELL_TEXT_SIZE + 1, loc='upper right')
    geometries = []
    for column, (label, design) in enumerate(arms):
        panel = figure.add_subplot(layout[1, column])
        geometry = arm_geometry(_pose_joints(pose_points, design), design)
        geometries.append(geometry)
        draw_workspace_scene(panel, workspace, pose_points[:0], pose_points[:0])
        for pose in range(len(pose_points)):
            _draw_pose(panel, geometry, pose, POSE_COLOURS[pose % len(POSE_COLOURS)],
                       f'pose {pose + 1}')
        _fit_view(panel, [geometry], workspace, pose_points)
        panel.set_aspect('equal')
        panel.grid(True, alpha=0.25)
        panel.set_title(f'{label}\n{design_label(design.xi)}', fontsize=TITLE_SIZE - 2)
    figure.suptitle(title, fontsize=TITLE_SIZE + 1)
    save_figure(figure, path)
    return ParetoFigureData(tau_max=tau_max, moving_mass=moving_mass,
                            marks=tuple((label, float(tau), float(mass))
                                        for label, tau, mass in marks),
                            arm_labels=tuple(label for label, _ in arms),
                            geometry=tuple(geometries), path=str(path))


@dataclass(frozen=True)
class ParallelCoordinatesData:
    """What `parallel_coordinates_figure` plotted.

    Attributes
    ----------
    names : tuple of str
        The axes, left to right.
    values : ndarray, shape (F, n)
        The members' values in their own units.
    scaled : ndarray, shape (F, n)
        The same scaled to [0, 1] per axis (the lines drawn).
    highlight : int
        The member drawn in colour (-1 for none).
    path : str
    """

    names: tuple[str, ...]
    values: np.ndarray
    scaled: np.ndarray
    highlight: int
    path: str


def parallel_coordinates_figure(values: npt.ArrayLike, names: Sequence[str],
                                units: Sequence[str], highlight: int,
                                path: str | os.PathLike[str],
                                title: str) -> ParallelCoordinatesData:
    """Draw a front in parallel coordinates, one axis per objective.

    Parameters
    ----------
    values : array-like, shape (F, n)
        The members' objectives in their own units and sense.
    names, units : sequence of str
        One per objective.
    highlight : int
        A member drawn in colour (the knee); -1 for none.
    path : str or Path
    title : str

    Returns
    -------
    ParallelCoordinatesData
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    if values.shape[1] != len(names) or len(units) != len(names):
        raise InputError('one name and one unit per objective (column of values)')
    low, high = values.min(axis=0), values.max(axis=0)
    scaled = (values - low) / np.where(high > low, high - low, 1.0)
    figure = new_figure(PARALLEL_FIGURE_SIZE_IN)
    ax = figure.subplots()
    axes = np.arange(len(names))
    for line in scaled:
        ax.plot(axes, line, '-', color='0.6', linewidth=0.8, alpha=0.6)
    if 0 <= highlight < len(values):
        ax.plot(axes, scaled[highlight], '-o', color='tab:red', linewidth=2.5,
                label='knee')
        # Outside the axes: inside, it would hide an axis' end values.
        ax.legend(fontsize=LABEL_SIZE, loc='upper left', bbox_to_anchor=(1.02, 1.0))
    ax.set_xticks(axes, [f'{name}\n({unit})' for name, unit in zip(names, units)],
                  fontsize=LABEL_SIZE)
    for axis, (bottom, top) in enumerate(zip(low, high)):
        ax.axvline(axis, color='black', linewidth=1.0)
        ax.annotate(f'{top:.4g}', (axis, 1.0), xytext=(4, 4), textcoords='offset points',
                    fontsize=CELL_TEXT_SIZE + 1)
        ax.annotate(f'{bottom:.4g}', (axis, 0.0), xytext=(4, -12), textcoords='offset points',
                    fontsize=CELL_TEXT_SIZE + 1)
    ax.set_ylim(-0.08, 1.08)
    ax.set_yticks([])
    ax.set_title(title, fontsize=TITLE_SIZE)
    save_figure(figure, path)
    return ParallelCoordinatesData(names=tuple(names), values=values, scaled=scaled,
                                   highlight=int(highlight), path=str(path))
