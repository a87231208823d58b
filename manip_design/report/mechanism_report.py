"""The design report of a declared mechanism: its bodies drawn, its optimum, its torques.

What the pallet loader's report (report.document) does that any mechanism file supports:
the nominal design and the culling optimum over the file's default grid (generic
criterion), the demo trajectory's torques of both (motion.mechanism_trajectory), and a
figure of the declared bodies at the path's points: each chain from its base through its
joints, each body as the polygon of its joint's pivot, its end and the file's `points` on
it. Lengths in m, torques in N m, times in s, positions in F0.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
from typing import Any, Sequence

from matplotlib.patches import Polygon
import numpy as np
import numpy.typing as npt

from .figures import (
    ARM_PANEL_SIZE_IN, ARM_VIEW_MARGIN, design_label, draw_workspace_scene, LABEL_SIZE,
    new_figure, POSE_COLOURS, save_figure, TITLE_SIZE, torque_figure)
from .mechanism_scene import body_outlines
from ..criteria.criterion import summary_of
from ..errors import ParameterError
from ..mechanisms import criterion as generic
from ..mechanisms.solver import Mechanism
from ..motion.mechanism_trajectory import mechanism_trajectory_at
from ..motion.trajectory import sample_times, TrajectoryConfig, TrajectorySamples

ARM_FILE = 'mechanism.png'
TORQUE_FILE = 'torques.png'
MARKDOWN_FILE = 'report.md'


@dataclass(frozen=True)
class MechanismArmData:
    """What `mechanism_figure` plotted.

    Attributes
    ----------
    labels : tuple of str
        One per panel (design).
    bodies : tuple of list of ndarray
        Per panel, every drawn body's outline (k, 2) (m), poses one after the other.
    chains : tuple of list of ndarray
        Per panel, every chain's polyline base -> joints' ends (m), poses in order.
    path : str
        The PNG written.
    """

    labels: tuple[str, ...]
    bodies: tuple[list[np.ndarray], ...]
    chains: tuple[list[np.ndarray], ...]
    path: str


def mechanism_figure(mechanism: Mechanism, designs: Sequence[tuple[str, npt.ArrayLike]],
                     pose_points: npt.ArrayLike, path_points: npt.ArrayLike,
                     stops: npt.ArrayLike, path: str | os.PathLike[str],
                     title: str) -> MechanismArmData:
    """Draw the declared bodies at a few poses in the workspace, one panel per design."""
    pose_points = np.atleast_2d(np.asarray(pose_points, dtype=float))
    path_points, stops = np.asarray(path_points, dtype=float), np.asarray(stops, dtype=float)
    width, height = ARM_PANEL_SIZE_IN
    figure = new_figure((width * len(designs), height))
    axes = np.atleast_1d(figure.subplots(1, len(designs), sharex=True, sharey=True))
    drawn_bodies, drawn_chains, every = [], [], [path_points]
    for ax, (label, xi) in zip(axes, designs):
        chains, outlines = body_outlines(mechanism, xi, pose_points)
        draw_workspace_scene(ax, mechanism.spec.workspace, path_points, stops)
        per_pose = len(chains) // len(pose_points)
        for index, line in enumerate(chains):
            pose = index // per_pose
            ax.plot(line[:, 0], line[:, 1], '-o', color=POSE_COLOURS[pose % len(POSE_COLOURS)],
                    linewidth=2.5, markersize=4,
                    label=f'pose at point {pose + 1}' if index % per_pose == 0 else None)
        bodies_per_pose = len(outlines) // len(pose_points)
        for index, outline in enumerate(outlines):
            colour = POSE_COLOURS[(index // max(bodies_per_pose, 1)) % len(POSE_COLOURS)]
            ax.add_patch(Polygon(outline, closed=True, facecolor=colour, alpha=0.3,
                                 edgecolor=colour))
        ax.set_title(f'{label}\n{design_label(xi, mechanism.spec.parameter_names)}',
                     fontsize=TITLE_SIZE - 1)
        ax.set_aspect('equal')
        ax.grid(True, alpha=0.25)
        ax.set_xlabel('$x_0$ (m)', fontsize=LABEL_SIZE)
        ax.set_ylabel('$y_0$ (m)', fontsize=LABEL_SIZE)
        drawn_bodies.append(outlines)
        drawn_chains.append(chains)
        every += chains
    stacked = np.vstack(every)
    low, high = stacked.min(axis=0), stacked.max(axis=0)
    margin = ARM_VIEW_MARGIN * (high - low)
    axes[0].set_xlim(low[0] - margin[0], high[0] + margin[0])
    axes[0].set_ylim(low[1] - margin[1], high[1] + margin[1])
    axes[0].legend(loc='best', fontsize=LABEL_SIZE - 2)
    figure.suptitle(title, fontsize=TITLE_SIZE + 1)
    save_figure(figure, path)
    return MechanismArmData(labels=tuple(label for label, _ in designs),
                            bodies=tuple(drawn_bodies), chains=tuple(drawn_chains),
                            path=str(path))


@dataclass(frozen=True)
class MechanismReport:
    """What `write_mechanism_report` wrote: the files and one row per design."""

    markdown: Path
    figures: dict[str, Path]
    rows: tuple[dict[str, Any], ...]


def write_mechanism_report(out_dir: str | os.PathLike[str], mechanism: Mechanism,
                           xi: npt.ArrayLike, criterion: generic.MechanismCriterion,
                           trajectory: TrajectoryConfig) -> MechanismReport:
    """Optimise (culling on the default grid), run the demo path and write the report.

    Raises
    ------
    ParameterError
        If `out_dir` cannot be created (its parent must exist).
    UnreachableError
        If a design cannot reach the path's points.
    """
    out = Path(out_dir)
    try:
        out.mkdir(exist_ok=True)
    except OSError as error:
        raise ParameterError(f'cannot create {out}: {error.strerror}') from None
    nominal = np.asarray(xi, dtype=float)
    grid = generic.default_grid(mechanism, nominal)
    result = generic.optimise_mechanism(mechanism, grid, criterion, 'culling')
    plan = trajectory.plan()
    times = sample_times(plan, trajectory.rate_hz)
    labels = ('nominal', 'culling optimum')
    designs = (nominal, np.asarray(result.xi_full, dtype=float))
    runs = [mechanism_trajectory_at(mechanism, design, plan, times) for design in designs]
    figures = {
        'mechanism': Path(mechanism_figure(
            mechanism, list(zip(labels, designs)), plan.points, runs[0].samples.x_ee,
            plan.points, out / ARM_FILE,
            f'{mechanism.spec.name}: the declared bodies at the path points').path),
        'torques': Path(torque_figure(
            runs[0].samples, runs[1].samples, labels, plan.stop_times_s, out / TORQUE_FILE,
            f'{mechanism.spec.name}: actuator torques along the demo path').path)}
    rows = tuple(_row(label, mechanism, design, criterion, run.samples, evaluations, seconds)
                 for label, design, run, evaluations, seconds in zip(
                     labels, designs, runs, (None, result.evaluations),
                     (None, result.seconds)))
    markdown = out / MARKDOWN_FILE
    markdown.write_text(_markdown(mechanism, rows, figures), encoding='utf-8')
    return MechanismReport(markdown=markdown, figures=figures, rows=rows)


def _row(label: str, mechanism: Mechanism, design: np.ndarray,
         criterion: generic.MechanismCriterion, samples: TrajectorySamples,
         evaluations: int | None, seconds: float | None) -> dict[str, Any]:
    summary = summary_of(generic.evaluate(mechanism, design, criterion))
    return {'design': label, 'xi_full': design, 'min_J': summary.min_J,
            'tau_max': summary.tau_max, 'feasible': summary.feasible,
            'evaluations': evaluations, 'seconds': seconds,
            'peak_tau': samples.peak_tau_nm, 'peak_tau_norm': samples.peak_tau_norm_nm}


def _markdown(mechanism: Mechanism, rows: Sequence[dict[str, Any]],
              figures: dict[str, Path]) -> str:
    spec = mechanism.spec
    names = ' '.join(spec.parameter_names)
    lines = [f'# Design report: {spec.name}', '', spec.description or '', '',
             f'| design | xi [{names}] | tau_max (N m) | feasible | evaluations | '
             'peak abs(tau) on the path (N m) |', '|---|---|---|---|---|---|']
    for row in rows:
        xi = ' '.join(f'{value:.4f}' for value in row['xi_full'])
        lines.append(f'| {row["design"]} | [{xi}] | {row["tau_max"]:.2f} | '
                     f'{"yes" if row["feasible"] else "no"} | {row["evaluations"] or "-"} | '
                     f'{row["peak_tau_norm"]:.2f} |')
    lines += [''] + [f'![{name}]({path.name})' for name, path in figures.items()] + ['']
    return '\n'.join(lines)
