"""The design report: Table 3 recomputed, the demo trajectory's torques, and the figures.

`write_report` runs the report's procedure from the nominal design: the culling search of
the design grid, then the local refinements from the grid optimum (Nelder-Mead, the
report's Algorithm 3, and the epigraph method), samples the demo trajectory for every
design, draws the figures as PNG and writes report.md that shows them. Every number in it
is computed by this run. Lengths in m, angles in rad, torques in N m, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import enum
import os
from pathlib import Path
import time
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt

from . import animation, figures, tradeoffs
from .animation import AnimationData
from ..criteria.criterion import criterion_sites, DesignSummary, evaluate_design, Summarised
from ..errors import ParameterError
from ..model.criterion_settings import CriterionName, CriterionSettings
from ..model.params import Design, DESIGN_NAMES, InertiaReading, MASS_NAMES, ModelParams
from ..motion.trajectory import sample_trajectory, TrajectoryConfig, TrajectorySamples
from ..optimise.grid import DesignGrid
from ..optimise.pipeline import optimise
from ..optimise.results import (ignore_progress, Method, never_stop, Progress, ProgressCallback,
                                StopRequest)
from ..optimise.settings import OptimiseConfig
from ..optimise.table import REPORTED

REPORT_FILE_NAME = 'report.md'
ANIMATION_FILE_NAME = 'arm_animation.gif'
ANGLE_NAMES = ('alpha',)
# Poses of the arm figure: the path's points, skipping any closer than this to one already
# drawn, so that no two drawings of the arm lie on top of each other.
MIN_POSE_SEPARATION_M = 0.15


class ReportFigure(str, enum.Enum):
    """The figures of the report; each value is the stem of its PNG file."""

    ARM = 'arm_in_workspace'
    CRITERION_GLOBAL = 'criterion_nominal_vs_grid_optimum'
    TORQUES_GLOBAL = 'torques_nominal_vs_grid_optimum'
    PARAMETERS_GLOBAL = 'parameters_nominal_to_grid_optimum'
    CRITERION_LOCAL = 'criterion_grid_optimum_vs_local_optimum'
    TORQUES_LOCAL = 'torques_grid_optimum_vs_local_optimum'
    PARAMETERS_LOCAL = 'parameters_grid_optimum_to_local_optimum'
    # The report's own local step, Nelder-Mead (--compare report or both).
    CRITERION_NELDER_MEAD = 'criterion_grid_optimum_vs_nelder_mead_optimum'
    TORQUES_NELDER_MEAD = 'torques_grid_optimum_vs_nelder_mead_optimum'
    PARAMETERS_NELDER_MEAD = 'parameters_grid_optimum_to_nelder_mead_optimum'
    PARETO_FRONT = tradeoffs.PARETO_FIGURE_STEM
    PARETO_PARALLEL = tradeoffs.PARALLEL_FIGURE_STEM

    @property
    def file_name(self) -> str:
        """Return the PNG's file name."""
        return self.value + '.png'


class ReportStep(str, enum.Enum):
    """What `write_report` is doing when it reports progress."""

    GRID_SEARCH = 'grid search (culling)'
    NELDER_MEAD = 'local refinement (nelder-mead)'
    EPIGRAPH = 'local refinement (epigraph)'
    FIGURES = 'figures'
    TRADEOFFS = 'design trade-offs (exact grid fronts)'
    ANIMATION = 'animation'
    MARKDOWN = 'report.md'


# The optimisation steps, in order, and the method each runs.
STEP_METHODS = {
    ReportStep.GRID_SEARCH: Method.CULLING,
    ReportStep.NELDER_MEAD: Method.NELDER_MEAD,
    ReportStep.EPIGRAPH: Method.EPIGRAPH,
}
STEP_LABELS = {
    ReportStep.GRID_SEARCH: 'grid optimum',
    ReportStep.NELDER_MEAD: 'Nelder-Mead optimum',
    ReportStep.EPIGRAPH: 'epigraph optimum',
}
LOCAL_STEPS = {Method.NELDER_MEAD: ReportStep.NELDER_MEAD, Method.EPIGRAPH: ReportStep.EPIGRAPH}


class Compare(str, enum.Enum):
    """Which local optimum the local comparison figures show beside the grid optimum.

    BEST: the pipeline's local step (config/optimise.yaml, by default the epigraph method,
    the project's best), in the *_LOCAL figures; REPORT: Nelder-Mead, the report's
    Algorithm 3 (its Figures 18-20), in the *_NELDER_MEAD figures; BOTH: both sets.
    """

    BEST = 'best'
    REPORT = 'report'
    BOTH = 'both'


# The figure set of each compared local step: the kind's suffix in ReportFigure.
COMPARED_KINDS = {Compare.BEST: ('LOCAL',), Compare.REPORT: ('NELDER_MEAD',),
                  Compare.BOTH: ('LOCAL', 'NELDER_MEAD')}


def compared_local_steps(compare: Compare,
                         pipeline_local: Method) -> list[tuple[str, ReportStep]]:
    """Return (figure kind, optimisation step) of each local optimum the figures compare."""
    steps = {'LOCAL': LOCAL_STEPS[pipeline_local], 'NELDER_MEAD': ReportStep.NELDER_MEAD}
    return [(kind, steps[kind]) for kind in COMPARED_KINDS[Compare(compare)]]


@dataclass(frozen=True)
class ReportProgress:
    """One progress report of `write_report`.

    Attributes
    ----------
    step : ReportStep
    optimiser : optimise.results.Progress or None
        The optimiser's own report, during the optimisation steps; None when a step starts.
    """

    step: ReportStep
    optimiser: Progress | None = None


@dataclass(frozen=True)
class DesignRow(Summarised):
    """One design of the report: a row of Table 3 and its run of the demo trajectory.

    Attributes
    ----------
    label : str
        Its name in the report.
    method : str
        How it was found ('nominal' for the starting design).
    xi_full : ndarray, shape (5,)
        [L1 L2 L3 l alpha] (m, rad).
    summary : DesignSummary
        min_J, tau_max, feasible, min_margin (also read as attributes).
    evaluations : int
        Criterion evaluations the method made (the workspace grid, for the nominal design).
    seconds : float
        Wall-clock time of the method (s).
    samples : TrajectorySamples
        The design's run of the demo trajectory.
    """

    label: str
    method: str
    xi_full: np.ndarray
    summary: DesignSummary
    evaluations: int
    seconds: float
    samples: TrajectorySamples

    @property
    def peak_tau_nm(self) -> np.ndarray:
        """[max |tau1|, max |tau2|] along the demo trajectory, shape (2,) (N m)."""
        return self.samples.peak_tau_nm

    @property
    def peak_tau_norm_nm(self) -> float:
        """Largest |tau| along the demo trajectory (N m)."""
        return self.samples.peak_tau_norm_nm


@dataclass(frozen=True)
class ReportResult:
    """What `write_report` wrote.

    Attributes
    ----------
    markdown : Path or None
        report.md; None if the run was cancelled.
    figures : dict of ReportFigure to Path
        The PNG files written.
    figure_data : dict of ReportFigure to object
        What each figure plotted (the dataclasses of manip_design.report.figures).
    rows : tuple of DesignRow
        Nominal, grid optimum, Nelder-Mead, epigraph (as far as the run got).
    cancelled : bool
        `should_stop` ended the run before the report was complete.
    animation : manip_design.report.animation.AnimationData or None
        The GIF of the arm along the demo path, nominal beside the local optimum.
    """

    markdown: Path | None
    figures: dict[ReportFigure, Path]
    figure_data: dict[ReportFigure, Any]
    rows: tuple[DesignRow, ...]
    cancelled: bool
    animation: AnimationData | None = None


def write_report(out_dir: str | os.PathLike[str], params: ModelParams,
                 optimise_config: OptimiseConfig, trajectory_config: TrajectoryConfig,
                 on_progress: Callable[[ReportProgress], Any] | None = None,
                 should_stop: StopRequest | None = None,
                 compare: Compare = Compare.BEST) -> ReportResult:
    """Run the optimisation and the demo trajectory; write the figures and report.md.

    Parameters
    ----------
    out_dir : str or Path
        Directory to write into; created if missing, but only if its parent exists.
    params : ModelParams
        The model; its design is the nominal one, where the procedure starts.
    optimise_config : optimise.settings.OptimiseConfig
        The design grid and the optimisers' settings.
    trajectory_config : trajectory.TrajectoryConfig
        The demo trajectory.
    on_progress : callable(ReportProgress), optional
    should_stop : callable() -> bool, optional
        Asked by the optimisers and between steps; a stop ends the run early, with
        `cancelled` set and no report.md.
    compare : Compare
        The local optimum (or both) the local comparison figures and the animation show;
        default the pipeline's (the project's best).

    Returns
    -------
    ReportResult
    """
    report_progress: Callable[[ReportProgress], Any] = on_progress or ignore_progress
    stop_requested: StopRequest = should_stop or never_stop
    folder = _output_directory(out_dir)
    grid = optimise_config.grid.grid(params.design.xi)
    plan = trajectory_config.plan()
    rows: dict[ReportStep | None, DesignRow] = {
        None: _nominal_row(params, plan, trajectory_config.rate_hz)}
    # Culling searches the grid built around the nominal design; the local methods start
    # from the design in their params, the grid optimum.
    start = params
    for step, method in STEP_METHODS.items():
        report_progress(ReportProgress(step))
        result = optimise(method, grid, start, optimise_config,
                          _step_progress(report_progress, step), stop_requested)
        if result.cancelled or stop_requested():
            return ReportResult(None, {}, {}, tuple(rows.values()), cancelled=True)
        rows[step] = _optimised_row(step, result, params, plan, trajectory_config.rate_hz)
        if step is ReportStep.GRID_SEARCH:
            start = params.with_design(Design.from_xi(result.xi_full))
    report_progress(ReportProgress(ReportStep.FIGURES))
    local_rows = [(kind, rows[step]) for kind, step
                  in compared_local_steps(compare, optimise_config.pipeline_local)]
    compared = (rows[None], rows[ReportStep.GRID_SEARCH], local_rows[0][1])
    figure_data = _draw_figures(folder, params, grid, plan, *compared[:2], local_rows)
    report_progress(ReportProgress(ReportStep.TRADEOFFS))
    section = tradeoffs.tradeoff_section(grid, params, folder)
    figure_data.update({ReportFigure(stem): data for stem, data in section.figure_data.items()})
    report_progress(ReportProgress(ReportStep.ANIMATION))
    moving = animation.arm_animation(
        [(row.label, Design.from_xi(row.xi_full), row.samples)
         for row in (compared[0], compared[-1])],
        params.criterion.workspace, plan.points, folder / ANIMATION_FILE_NAME,
        f'The arm along the demo path: {compared[0].label} and {compared[-1].label}')
    report_progress(ReportProgress(ReportStep.MARKDOWN))
    markdown = folder / REPORT_FILE_NAME
    markdown.write_text(
        report_markdown(params, grid, trajectory_config, tuple(rows.values()), compared[-1],
                        section.markdown, local_rows),
        encoding='utf-8')
    return ReportResult(markdown=markdown,
                        figures={key: Path(data.path) for key, data in figure_data.items()},
                        figure_data=figure_data, rows=tuple(rows.values()), cancelled=False,
                        animation=moving)


def _step_progress(on_progress: Callable[[ReportProgress], Any],
                   step: ReportStep) -> ProgressCallback:
    def report(progress: Progress) -> None:
        on_progress(ReportProgress(step, progress))
    return report


def _output_directory(out_dir: str | os.PathLike[str]) -> Path:
    # Create at most the last level: a mistyped parent must not grow a tree of folders.
    path = Path(out_dir)
    if not path.is_dir() and not path.parent.is_dir():
        raise ParameterError(f'cannot create the output directory {path}: its parent '
                             f'{path.parent} is not an existing directory')
    try:
        path.mkdir(exist_ok=True)
    except OSError as error:
        raise ParameterError(f'cannot create the output directory {path}: '
                             f'{error.strerror}') from None
    return path


def _nominal_row(params, plan, rate_hz):
    started = time.perf_counter()
    evaluation = evaluate_design(params.design, params.mass, params.criterion)
    seconds = time.perf_counter() - started
    samples = sample_trajectory(plan, params, rate_hz)
    return DesignRow(
        label='nominal', method='nominal', xi_full=params.design.xi,
        summary=evaluation.summary, evaluations=len(evaluation.points), seconds=seconds,
        samples=samples)


def _optimised_row(step, result, params, plan, rate_hz):
    design = Design.from_xi(result.xi_full)
    samples = sample_trajectory(plan, params.with_design(design), rate_hz)
    return DesignRow(
        label=STEP_LABELS[step], method=result.method.value, xi_full=design.xi,
        summary=result.summary, evaluations=result.evaluations, seconds=result.seconds,
        samples=samples)


def distinct_poses(points: npt.ArrayLike,
                   min_separation_m: float = MIN_POSE_SEPARATION_M) -> list[int]:
    """Return the indices of `points` (shape (N, 2)) far enough from every earlier one kept."""
    kept: list[int] = []
    points = np.asarray(points, dtype=float)
    for index, point in enumerate(points):
        if all(np.linalg.norm(point - points[other]) >= min_separation_m for other in kept):
            kept.append(index)
    return kept


def map_settings(settings: CriterionSettings) -> tuple[CriterionSettings, str]:
    """Return the criterion settings the workspace maps show, and what they call J_obj.

    A workspace criterion is shown itself; a path criterion, which has no workspace grid,
    by the report's torque bound (with its force and payloads).
    """
    if settings.name.on_path:
        return replace(settings, name=CriterionName.TORQUE_BOUND,
                       aggregate=None), 'torque bound J_obj'
    if settings.name is CriterionName.TORQUE_BOUND:
        return settings, 'torque bound J_obj'
    return settings, f'{settings.name.value} J_obj'


def _draw_figures(out_dir, params, grid, plan, nominal, grid_row, local_rows):
    """Draw the ReportFigures of the compared local optima (kind, row); return their data."""
    runs, evaluations = {}, {}
    settings, measure = map_settings(params.criterion)
    shown = [nominal, grid_row] + [row for _, row in local_rows]
    for row in shown:
        runs[row.label] = row.samples
        evaluations[row.label] = evaluate_design(Design.from_xi(row.xi_full), params.mass,
                                                 settings)
    shape = params.criterion.workspace.shape
    units = tuple('rad' if name in ANGLE_NAMES else 'm' for name in grid.names)
    data: dict[ReportFigure, Any] = {}
    pairs = [(nominal, grid_row, 'GLOBAL')] + [(grid_row, row, kind) for kind, row in local_rows]
    for before, after, kind in pairs:
        labels = (before.label, after.label)
        data[ReportFigure[f'CRITERION_{kind}']] = figures.criterion_map_figure(
            [evaluations[label] for label in labels], labels, shape,
            out_dir / ReportFigure[f'CRITERION_{kind}'].file_name,
            f'{measure[0].upper() + measure[1:]} over the workspace grid: {labels[0]} and '
            f'{labels[1]}', measure, settings.name.unit)
        data[ReportFigure[f'TORQUES_{kind}']] = figures.torque_figure(
            runs[labels[0]], runs[labels[1]], labels, plan.stop_times_s,
            out_dir / ReportFigure[f'TORQUES_{kind}'].file_name,
            f'Actuator torques along the demo trajectory: {labels[0]} (dashed) and '
            f'{labels[1]} (solid)')
        data[ReportFigure[f'PARAMETERS_{kind}']] = figures.parameter_change_figure(
            grid.names, units, grid.optimised_part(before.xi_full),
            grid.optimised_part(after.xi_full), grid.lower, grid.upper, labels,
            out_dir / ReportFigure[f'PARAMETERS_{kind}'].file_name,
            f'Design change from {labels[0]} to {labels[1]}, and the box of the design grid')
    poses = distinct_poses(plan.points)
    data[ReportFigure.ARM] = figures.arm_figure(
        [(row.label, Design.from_xi(row.xi_full)) for row in shown],
        plan.points[poses], [f'pose at point {index + 1}' for index in poses],
        params.criterion.workspace, runs[nominal.label].x_ee, plan.points,
        out_dir / ReportFigure.ARM.file_name,
        'The arm in the workspace rectangle, with the demo path and the criterion grid')
    return data


def report_markdown(params: ModelParams, grid: DesignGrid, trajectory_config: TrajectoryConfig,
                    rows: Sequence[DesignRow], local: DesignRow, tradeoff_text: str = '',
                    local_rows: Sequence[tuple[str, DesignRow]] | None = None) -> str:
    """Return the text of report.md for the computed rows (and the trade-offs' section).

    `local` is the local optimum the animation shows; `local_rows` the (figure kind, row)
    of each local figure set drawn (COMPARED_KINDS; default: `local`'s *_LOCAL set).
    """
    plan = trajectory_config.plan()
    sections = [
        '# Design report: the planar parallelogram arm (pallet loader)',
        'Every number and figure here was computed by `manip-design report` from the '
        'model, the design grid and the demo trajectory listed under Parameters.',
        '## Table 3, recomputed',
        _table3(grid, rows, params.mass.inertia, params.criterion),
        _criterion_note(params.criterion),
        '## Peak torques along the demo trajectory',
        _peak_table(rows, plan),
        '## Figures',
        _figure_block(ReportFigure.ARM, 'The arm at a few poses in the workspace rectangle '
                      '(links 1, 4, 6 thick; the parallelogram links 2, 3, 5 thin; the '
                      'triangular links 3 and 6 shaded), the demo path and its points.'),
        _animation_block(local.label),
        _figure_block(ReportFigure.CRITERION_GLOBAL, 'The torque bound J_obj at each '
                      'workspace point: nominal design and grid optimum, and the change '
                      "(like the report's Figures 13 and 15)."),
        _figure_block(ReportFigure.TORQUES_GLOBAL, 'Actuator torques along the demo '
                      'trajectory, nominal dashed, grid optimum solid (Figures 14, 16).'),
        _figure_block(ReportFigure.PARAMETERS_GLOBAL, 'The parameters of the nominal '
                      'design and of the grid optimum inside the grid box (Figure 17).'),
        *(block for kind, row in (local_rows or [('LOCAL', local)])
          for block in _local_blocks(kind, row.label)),
        *([tradeoff_text] if tradeoff_text else []),
        '## Parameters',
        _parameter_text(params, grid, trajectory_config),
    ]
    return '\n\n'.join(sections) + '\n'


def _local_blocks(kind, label):
    # The report's Figures 18-20 show its Nelder-Mead optimum; the project's best may differ.
    # The project's best keeps its captions of before --compare existed.
    whose = " (the report's procedure)" if kind == 'NELDER_MEAD' else ''
    return [
        _figure_block(ReportFigure[f'CRITERION_{kind}'], f'The torque bound: grid optimum and '
                      f'{label}{whose} (Figure 18).'),
        _figure_block(ReportFigure[f'TORQUES_{kind}'], f'Actuator torques: grid optimum '
                      f'dashed, {label}{whose} solid (Figure 19).'),
        _figure_block(ReportFigure[f'PARAMETERS_{kind}'], f'The parameters of the grid '
                      f'optimum and of the {label}{whose}; a local method may leave the grid '
                      f'box (Figure 20).'),
    ]


def _markdown_table(header, rows):
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return '\n'.join(lines)


def _criterion_note(settings):
    if settings.is_report_criterion:
        return ('min_J is the smallest criterion value J = 1 / (J_pen + J_obj) over the '
                f'{len(settings.workspace.points())} workspace points; tau_max = 1 / min_J '
                'is the worst-case torque bound (N m). Evaluations count criterion values '
                'J(X, xi), one per (design, point) pair.')
    where = (f'{len(criterion_sites(settings))} samples of the task path'
             if settings.name.on_path else f'{len(settings.workspace.points())} workspace points')
    payloads = (f'the payload set {_vector(settings.payloads)} kg' if settings.payloads
                else "the mass model's payload")
    return (f'The criterion: {settings.name.value}, aggregate '
            f'{settings.criterion_aggregate.value}, force {_vector(settings.force)} N, '
            f'{payloads}. min_J is the criterion J(xi) of the design over the '
            f'{where}; tau_max = 1 / min_J ({settings.name.unit}). Evaluations count '
            'criterion values J(X, xi), one per (design, point) pair.')


def _table3(grid, rows, inertia, settings):
    unit = settings.name.unit
    header = ('design', 'method', f'[{" ".join(grid.names)}]', f'min_J (1/({unit}))',
              f'tau_max ({unit})', 'feasible (min margin)', 'evaluations', 'time (s)',
              "report's printed tau_max (N m)")
    return _markdown_table(header, [
        (row.label, row.method, _vector(grid.optimised_part(row.xi_full)),
         f'{row.min_J:.4e}', f'{row.tau_max:.1f}',
         f'{"yes" if row.feasible else "no"} ({row.min_margin:.4f})', str(row.evaluations),
         f'{row.seconds:.3f}', _printed_tau_max(row.method, inertia, settings))
        for row in rows])


def _printed_tau_max(method, inertia, settings):
    # The report's numbers were computed with its own reading of the inertias and its own
    # criterion only; they are shown for comparison, never used.
    reported = REPORTED.get(method)
    if (reported is None or inertia is not InertiaReading.REPORT
            or not settings.is_report_criterion):
        return '-'
    return f'{reported.tau_max:.1f}'


def _peak_table(rows, plan):
    header = ('design', 'max abs tau1 (N m)', 'max abs tau2 (N m)', 'max norm tau (N m)',
              'tau_max bound (N m)')
    table = _markdown_table(header, [
        (row.label, f'{row.peak_tau_nm[0]:.1f}', f'{row.peak_tau_nm[1]:.1f}',
         f'{row.peak_tau_norm_nm:.1f}', f'{row.tau_max:.1f}') for row in rows])
    times = ', '.join(f'{duration:.3f}' for duration in plan.segment_durations_s)
    return (table + '\n\n' + f'The path takes {plan.duration_s:.3f} s (segments: {times} s). '
            'The bound tau_max holds for an end effector at rest accelerating at a_nom; '
            'along the path the end effector also moves, and the velocity terms add to the '
            'torques.')


def _figure_block(figure, caption):
    return f'![{caption}]({figure.file_name})\n\n*{caption}*'


def _animation_block(label):
    caption = (f'The arm following the demo path, nominal design (left) and {label} '
               "(right), with the actuator torques traced in step (like the report's "
               'Figure 8).')
    return f'![{caption}]({ANIMATION_FILE_NAME})\n\n*{caption}*'


def _parameter_text(params, grid, trajectory_config):
    workspace = params.criterion.workspace
    mass = params.mass
    return '\n'.join([
        f'- Nominal design [{" ".join(DESIGN_NAMES)}] = {_vector(params.design.xi)} (m, rad).',
        f'- Mass model [{" ".join(MASS_NAMES)}] = {_vector(mass.mu, 6)} (m, m, kg/m^3, kg, kg);'
        f' gravity {mass.gravity:g} m/s^2; inertia reading: {mass.inertia.value}.',
        f'- Workspace: the rectangle {_vector(workspace.lower_left)} to '
        f'{_vector(workspace.upper_right)} m, steps {_vector(workspace.step)} m, '
        f'{workspace.shape[0]} x {workspace.shape[1]} points.',
        f'- Criterion: gamma_min = {np.degrees(params.criterion.gamma_min):g} deg, '
        f'K2 = {params.criterion.K2:g}, K3 = {params.criterion.K3:g}, '
        f'a_nom = {params.criterion.a_nom:g} m/s^2.',
        f'- Design grid over [{" ".join(grid.names)}]: centre {_vector(grid.center)}, '
        f'steps {_vector(grid.step)}, {" x ".join(map(str, grid.shape))} = {grid.size} '
        f'designs; the other parameters as in the nominal design.',
        f'- Demo trajectory: points {_points(trajectory_config.points)} m, v_max = '
        f'{trajectory_config.v_max_mps:g} m/s, a_max = {trajectory_config.a_max_mps2:g} '
        f'm/s^2, sampled at {trajectory_config.rate_hz:g} Hz.',
    ])


def _vector(values, digits=4):
    return '[' + ' '.join(f'{value:.{digits}g}' for value in np.ravel(values)) + ']'


def _points(points):
    return ', '.join(_vector(point) for point in points)
