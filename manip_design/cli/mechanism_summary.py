"""The summary command on a declared mechanism (or --solver generic): the generic path.

The same sections and --json keys as the pallet loader's summary: the design, the mass
model (the file's constants and gravity), each mass element's mass and Izz, the criterion
over the workspace grid, and a sample IGM/IDM at the worst point (at rest, lifting at a_nom
along +y0), with the keys `mechanism` and `solver` beside them.
"""

from __future__ import annotations

import argparse
from typing import Any, Collection, Sequence

import numpy as np

from .common import emit, format_table, vector_text
from .mechanism_commands import select, Selection
from ..criteria.criterion import summary_of
from ..errors import SingularityError
from ..mechanisms import criterion as generic
from ..mechanisms.dynamics import bodies, idm
from ..mechanisms.solver import iik
from ..model.criterion_settings import CriterionName

# The summary's sample motion: the end effector, at rest, lifts at a_nom along +y0.
SAMPLE_DIRECTION = np.array([0.0, 1.0])


def run_summary(args: argparse.Namespace, bounding: Collection[CriterionName]) -> None:
    """Print the model of one design of a declared mechanism.

    `bounding`: the criteria whose J_obj bounds the sample's |tau| (the text says so).
    """
    selection = select(args)
    mechanism, spec = selection.mechanism, selection.mechanism.spec
    values = generic.evaluate(mechanism, selection.xi, selection.criterion)
    summary = summary_of(values)
    points = spec.workspace.points()
    worst = int(np.argmin(values.J[0]))
    elements = bodies(mechanism, selection.values, 1)
    links = {_element_name(spec, index): {'mass': float(mass[0]), 'Izz': float(izz[0])}
             for index, (mass, izz) in enumerate(zip(elements.mass, elements.izz))}
    criterion = {'min_J': summary.min_J, 'tau_max': summary.tau_max,
                 'worst_point': points[worst], 'feasible': summary.feasible,
                 'min_margin': summary.min_margin, 'settings': selection.criterion.describe()}
    sample = _sample(selection, points[worst], float(values.J_obj[0, worst]))
    if 'tau' in sample:
        sample['bounds_sample'] = selection.criterion.name in bounding
    payload = {**selection.header(), 'mass': {**spec.constants, 'gravity': spec.gravity},
               'links': links, 'criterion': criterion, 'sample': sample}
    emit(args, payload, '\n\n'.join((
        f'manip_design model summary: {spec.name} (generic solver), xi = '
        f'{vector_text(selection.xi)} [{" ".join(spec.parameter_names)}]',
        _parameters_text(selection), _links_text(links),
        _criterion_text(selection, criterion, len(points)), _sample_text(selection, sample))))


def _element_name(spec: Any, index: int) -> str:
    element = spec.masses[index]
    return element.name or f'{spec.joint_names[element.joint]} {index}'


def _sample(selection: Selection, x_ee: np.ndarray, j_obj: float) -> dict[str, Any]:
    """Return the IGM and a lifting IDM at the criterion's worst point, as a mapping."""
    mechanism = selection.mechanism
    configuration = mechanism.solve_inverse(selection.xi[None], x_ee[:, None])
    sample: dict[str, Any] = {'x': x_ee, 'reachable': bool(configuration.ok[0])}
    if not sample['reachable']:
        return sample
    xdd_ee = mechanism.spec.a_nom * SAMPLE_DIRECTION
    sample.update(q=configuration.q[mechanism.active, 0],
                  passive=configuration.q[mechanism.passive, 0], xd=np.zeros(2), xdd=xdd_ee,
                  singular=False)
    values = selection.values
    try:
        qd, qdd = iik(mechanism, values, configuration, np.zeros((2, 1)), xdd_ee[:, None])
    except SingularityError:
        sample['singular'] = True
        return sample
    force = selection.criterion.force
    tau, terms = idm(mechanism, values, configuration.q, configuration.H,
                     configuration.jacobian, qd, qdd,
                     np.array(force)[:, None] if any(force) else None)
    sample.update(qd=qd[:, 0], qdd=qdd[:, 0], tau=tau[:, 0], G=terms.G[:, 0],
                  tau_norm=float(np.linalg.norm(tau[:, 0])), J_obj=j_obj)
    return sample


def _parameters_text(selection: Selection) -> str:
    spec = selection.mechanism.spec
    design_rows = [(item.name, f'{value:.4f}', item.unit, item.meaning)
                   for item, value in zip(spec.parameters, selection.xi)]
    constant_rows = [(name, f'{value:g}', '', '') for name, value in spec.constants.items()]
    constant_rows.append(('g', f'{spec.gravity:g}', 'm/s^2', 'gravity, along -y0'))
    return '\n'.join([
        f'Design xi (the parameters of {spec.name})',
        format_table(('', 'value', 'unit', ''), design_rows, align='lrll'), '',
        'Constants of the file (units as it declares them)',
        format_table(('', 'value', 'unit', ''), constant_rows, align='lrll')])


def _links_text(links: dict[str, dict[str, float]]) -> str:
    rows = [(name, f'{item["mass"]:.3f}', f'{item["Izz"]:.4f}') for name, item in links.items()]
    rows.append(('total', f'{sum(item["mass"] for item in links.values()):.3f}', ''))
    return 'Mass elements of the file\n' + format_table(
        ('element', 'mass (kg)', 'Izz about CoM (kg m^2)'), rows)


def _criterion_text(selection: Selection, criterion: dict[str, Any], count: int) -> str:
    spec = selection.mechanism.spec
    unit = selection.criterion.name.unit
    margin = criterion['min_margin']
    rows = [('min_J', f'{criterion["min_J"]:.4e}', f'1/({unit})'),
            ('tau_max = 1/min_J', f'{criterion["tau_max"]:.2f}', unit),
            ('worst point', vector_text(criterion['worst_point'], 3), 'm'),
            ('feasible', 'yes' if criterion['feasible'] else 'no', ''),
            ('smallest declared margin',
             'n/a (unreachable points)' if np.isnan(margin) else f'{margin:.4f}', '')]
    title = (f'Design criterion {selection.criterion.name.value} over the {count} workspace '
             f'points (gamma_min = {np.degrees(spec.gamma_min):g} deg, a_nom = '
             f'{spec.a_nom:g} m/s^2)')
    return title + '\n' + format_table(('', 'value', 'unit'), rows, align='lrl')


def _sample_text(selection: Selection, sample: dict[str, Any]) -> str:
    spec = selection.mechanism.spec
    title = f'Sample at the worst point X = {vector_text(sample["x"], 3)} m'
    if not sample['reachable']:
        return title + ': unreachable in the declared modes'
    active = [spec.joint_names[i] for i in spec.active]
    passive = [spec.joint_names[i] for i in spec.passive]
    lines = [title, f'  IGM (declared modes)  {" ".join(active)} = '
                    f'{vector_text(sample["q"])} rad',
             f'  passive joints        {" ".join(passive)} = {vector_text(sample["passive"])} rad']
    return '\n'.join(lines + sample_idm_lines(sample, active))


def sample_idm_lines(sample: dict[str, Any], active: Sequence[str]) -> list[str]:
    """Return the summary's lines of the sample IDM (any mechanism's, the pallet loader's)."""
    if sample['singular']:
        return ['  IDM: J_man is singular here, no end-effector motion maps']
    rows = [(name, f'{qdd:.4f}', f'{g:.2f}', f'{tau:.2f}') for name, qdd, g, tau in zip(
        active, sample['qdd'], sample['G'], sample['tau'])]
    lines = [f'  IDM: at rest, lifting at xdd = {vector_text(sample["xdd"], 2)} m/s^2',
             format_table(('joint', 'qdd (rad/s^2)', 'G (N m)', 'tau (N m)'), rows,
                          indent='    '),
             f'  |tau| = {sample["tau_norm"]:.2f} N m']
    if sample['bounds_sample']:
        lines[-1] += (f' <= J_obj = {sample["J_obj"]:.2f} N m (the worst over every direction '
                      'of xdd)')
    return lines
