"""The design trade-offs in figures: a front with its named designs, and the report's section.

The named designs of a front (pareto.named_members) are marked on it beside the model's
own (nominal) design: the least tau_max (on a grid front of the report's criterion, the
grid optimum of Table 3), the lightest feasible design and the knee; those three are drawn
as arms at the workspace rectangle's lower left and upper right corners.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
from typing import Any

import numpy as np

from . import figures
from ..model.params import Design, ModelParams
from ..optimise.grid import DesignGrid
from ..optimise.objectives import evaluate_designs, Objective
from ..optimise.pareto import grid_front, named_members, ParetoFront

PARETO_FIGURE_STEM = 'pareto_front_torque_vs_mass'
PARALLEL_FIGURE_STEM = 'pareto_parallel_coordinates'
# The three objectives of the parallel coordinates.
PARALLEL_OBJECTIVES = (Objective.TAU_MAX, Objective.MOVING_MASS, Objective.MIN_MARGIN)
MARK_LABELS = {'least_tau_max': 'grid optimum (least tau_max)',
               'lightest': 'lightest feasible', 'knee': 'knee'}


Marks = list[tuple[str, float, float]]


def front_marks(front: ParetoFront,
                params: ModelParams) -> tuple[Marks, list[tuple[str, Design]]]:
    """Return the marks (label, tau_max, moving_mass) and the arms (label, Design) of a front.

    The nominal design (the model's) is marked where its objectives put it; the front's
    least tau_max, lightest and knee are marked and drawn.
    """
    nominal = evaluate_designs(params.design.xi[None, :], params)
    marks = [('nominal', float(nominal.tau_max[0]), float(nominal.moving_mass[0]))]
    arms = []
    labels = dict(MARK_LABELS)
    if front.method.value != 'grid':
        labels['least_tau_max'] = 'least tau_max'
    for name, member in named_members(front).items():
        marks.append((labels[name], member.tau_max, member.moving_mass))
        arms.append((labels[name], Design.from_xi(member.xi_full)))
    return marks, arms


def pose_points(params: ModelParams) -> np.ndarray:
    """Return the poses the arms are drawn at: two corners of the workspace, shape (2, 2)."""
    workspace = params.criterion.workspace
    return np.array([workspace.lower_left, workspace.upper_right], dtype=float)


def front_figure(front: ParetoFront, params: ModelParams,
                 path: str | os.PathLike[str]) -> figures.ParetoFigureData:
    """Draw `front` (torque against mass), its named designs and three arms into `path`."""
    marks, arms = front_marks(front, params)
    return figures.pareto_front_figure(
        front.values(Objective.TAU_MAX), front.values(Objective.MOVING_MASS), marks, arms,
        pose_points(params), params.criterion.workspace, path,
        f'Pareto front ({front.method.value}) of tau_max and moving mass, '
        f'{len(front.members)} designs; hypervolume {front.hypervolume:.4g}',
        params.criterion.name.unit)


@dataclass(frozen=True)
class TradeoffSection:
    """The report's section on the design trade-offs.

    Attributes
    ----------
    pair : ParetoFront
        The exact grid front of tau_max and moving_mass.
    triple : ParetoFront
        The exact grid front of all three objectives.
    figure_data : dict of str to object
        What each figure plotted, by its file stem.
    markdown : str
    """

    pair: ParetoFront
    triple: ParetoFront
    figure_data: dict[str, Any]
    markdown: str


def tradeoff_section(grid: DesignGrid, params: ModelParams,
                     out_dir: str | os.PathLike[str]) -> TradeoffSection:
    """Compute the grid fronts, draw their figures into `out_dir`, return the section."""
    folder = Path(out_dir)
    pair = grid_front(grid, params)
    triple = grid_front(grid, params, PARALLEL_OBJECTIVES)
    data: dict[str, Any] = {PARETO_FIGURE_STEM: front_figure(
        pair, params, folder / f'{PARETO_FIGURE_STEM}.png')}
    if triple.members:
        data[PARALLEL_FIGURE_STEM] = figures.parallel_coordinates_figure(
            np.column_stack([triple.values(o) for o in PARALLEL_OBJECTIVES]),
            [o.value for o in PARALLEL_OBJECTIVES],
            [o.unit(params) for o in PARALLEL_OBJECTIVES], triple.knee,
            folder / f'{PARALLEL_FIGURE_STEM}.png',
            f'Exact grid front of three objectives, {len(triple.members)} designs '
            '(axes: least to largest value)')
    return TradeoffSection(pair, triple, data, _markdown(pair, triple, params))


def _markdown(pair: ParetoFront, triple: ParetoFront, params: ModelParams) -> str:
    unit = params.criterion.name.unit
    rows = [f'| {MARK_LABELS[name]} | {_vector(member.xi_full)} | {member.tau_max:.2f} | '
            f'{member.moving_mass:.3f} | {member.min_margin:.4f} |'
            for name, member in named_members(pair).items()]
    table = '\n'.join([f'| design | xi [L1 L2 L3 l alpha] | tau_max ({unit}) | '
                       'moving mass (kg) | min margin |', '|---|---|---|---|---|'] + rows)
    blocks = [
        '## Design trade-offs',
        f'The exact Pareto front of the feasible designs of the grid ({pair.designs} '
        f'designs): {len(pair.members)} designs trade tau_max against the moving mass '
        f'(links 1-6 and the motor, without the payload), {len(triple.members)} when the '
        'smallest angle margin over the workspace is a third objective. Hypervolume '
        f'{pair.hypervolume:.4g} {unit} kg from the reference point '
        f'{_vector(pair.reference_point, 5)} (the nadir of the front pushed out by a tenth '
        'of its range); the knee is the member nearest the ideal point once each objective '
        'is scaled to [0, 1] over the front.',
        table,
        f'![The front]({PARETO_FIGURE_STEM}.png)\n\n*The front, torque against mass, with '
        'the nominal design, the grid optimum, the lightest feasible design and the knee; '
        'below, the last three at two corners of the workspace.*',
    ]
    if triple.members:
        blocks.append(f'![Parallel coordinates]({PARALLEL_FIGURE_STEM}.png)\n\n*The front '
                      'of three objectives in parallel coordinates, the knee in colour.*')
    return '\n\n'.join(blocks)


def _vector(values: Any, digits: int = 4) -> str:
    return '[' + ' '.join(f'{value:.{digits}g}' for value in values) + ']'
