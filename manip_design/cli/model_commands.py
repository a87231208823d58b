"""Commands over the model: dgm, igm, idm, criterion, summary.

With --json each command prints one JSON object; without it, aligned tables with units.
Angles in rad, lengths in m, torques in N m, everything in the base frame F0.
"""

from __future__ import annotations

import enum
import importlib
from typing import Any

import numpy as np

from . import mechanism_commands, mechanism_summary
from .common import (
    add_criterion_options, add_design_options, criterion_title, emit, finite_float,
    format_table, NO_VALUE, params_from_args, uses_generic_path, vector_text, yes_no)
from ..criteria.criterion import evaluate_design
from ..errors import InputError, SingularityError
from ..model.criterion_settings import CriterionName
from ..model.kinematics import (
    ACTIVE_JOINT_NAMES, Branch, dgm, igm, iik, PASSIVE_JOINT_NAMES, passive_joints)
from ..model.mass_properties import link_inertias, LINK_NAMES
from ..model.params import DESIGN_NAMES, InertiaReading, MASS_NAMES, ModelParams

DESIGN_UNITS = ('m', 'm', 'm', 'm', 'rad')
DESIGN_MEANINGS = (
    'link 1, base joint to elbow',
    'link 4, elbow to wrist',
    'link 6, wrist to end point O3',
    'parallelogram offset',
    'orientation of the offset at the base',
)
MASS_UNITS = ('m', 'm', 'kg/m^3', 'kg', 'kg')
MASS_MEANINGS = (
    'rod radius of links 1, 4',
    'rod radius of links 2, 5',
    'density',
    'payload on link 6',
    'actuator of q2, on link 1',
)
# Links 3 and 6 only translate: their rotational inertia never acts.
TRANSLATING_LINKS = ('link3', 'link6')
# The summary's sample motion: the end effector, at rest, lifts at a_nom along +y0.
SAMPLE_DIRECTION = np.array([0.0, 1.0])
# The criteria whose J_obj is at least |tau| of every acceleration of norm a_nom at rest,
# with the criterion's force.
BOUNDING_CRITERIA = (CriterionName.TORQUE_BOUND, CriterionName.WORST_CASE)
INERTIA_READING_NOTES = {
    InertiaReading.REPORT: 'eq. (12) as printed (reproduces the published table)',
    InertiaReading.PHYSICAL: 'solid cylinders about their CoM, motor as a point mass',
}


class IdmMethod(str, enum.Enum):
    """How the idm command computes the inverse dynamics."""

    CLOSED_FORM = 'closed-form'
    PINOCCHIO = 'pinocchio'


class BranchChoice(str, enum.Enum):
    """Which IGM solutions the igm command reports."""

    REPORT = 'report'
    OTHER = 'other'
    BOTH = 'both'

    @property
    def branches(self) -> tuple[Branch, ...]:
        """Return the kinematics.Branch values this choice asks for."""
        if self is BranchChoice.BOTH:
            return (Branch.REPORT, Branch.OTHER)
        return (Branch(self.value),)


def register(subparsers: Any) -> None:
    """Add this module's commands to the manip-design parser."""
    parser = _add_command(subparsers, 'dgm', _run_dgm,
                          'direct geometric model: end-effector point and passive joints',
                          'x, y (m); passive = [q3 q1b q2b q3b q4b] (rad)')
    parser.add_argument('q1', type=finite_float, metavar='Q1', help='active joint q1 (rad)')
    parser.add_argument('q2', type=finite_float, metavar='Q2', help='active joint q2 (rad)')

    parser = _add_command(subparsers, 'igm', _run_igm,
                          'inverse geometric model: active and passive joints of a point',
                          'reachable; branches; q = one [q1 q2] per branch (rad); passive = '
                          'one [q3 q1b q2b q3b q4b] per branch; q and passive are empty '
                          'lists where the point is unreachable (still exit code 0)')
    parser.add_argument('x', type=finite_float, metavar='X', help='end-effector x (m)')
    parser.add_argument('y', type=finite_float, metavar='Y', help='end-effector y (m)')
    parser.add_argument('--branch', choices=[choice.value for choice in BranchChoice],
                        default=BranchChoice.REPORT.value,
                        help='report: s2 = +sqrt (the one within the angle limits, default); '
                             'other: the mirror solution; both')

    parser = _add_command(subparsers, 'idm', _run_idm,
                          'inverse dynamic model: actuator torques, B, C qd, G and J_man^T F',
                          'method; q, qd, qdd (rad, rad/s, rad/s^2); force (N); tau, C_qd, G, '
                          'J_T_F (N m); B (kg m^2)')
    parser.add_argument('--q', nargs=2, type=finite_float, required=True,
                        metavar=('Q1', 'Q2'), help='active joints (rad)')
    parser.add_argument('--method', choices=[method.value for method in IdmMethod],
                        default=IdmMethod.CLOSED_FORM.value,
                        help='closed-form: the lumped equations of motion (default); '
                             'pinocchio: the method of the report, the cut chains through '
                             'recursive Newton-Euler')
    parser.add_argument('--force', nargs=2, type=finite_float, metavar=('FX', 'FY'),
                        help='the force F the end effector exerts on its surroundings (N, '
                             'F0); adds J_man^T F to tau (default: 0 0)')
    motion = parser.add_argument_group(
        'motion', 'joint rates or end-effector motion, not both; what is left out is zero')
    motion.add_argument('--qd', nargs=2, type=finite_float, metavar=('QD1', 'QD2'),
                        help='joint rates (rad/s)')
    motion.add_argument('--qdd', nargs=2, type=finite_float, metavar=('QDD1', 'QDD2'),
                        help='joint accelerations (rad/s^2)')
    motion.add_argument('--xd', nargs=2, type=finite_float, metavar=('XD', 'YD'),
                        help='end-effector velocity (m/s), mapped by the IIK')
    motion.add_argument('--xdd', nargs=2, type=finite_float, metavar=('XDD', 'YDD'),
                        help='end-effector acceleration (m/s^2), mapped by the IIK')

    parser = _add_command(
        subparsers, 'criterion', _run_criterion,
        'design criterion J over the workspace grid (or a task path), its value and worst point',
        "min_J (the design's J, 1/(N m)); tau_max = 1/min_J (N m, N^2 m^2 for effort; null "
        'if a point fails); worst_point (m); feasible; min_margin; grid_shape (null on a '
        'path); points = [{x, y, J, J_obj, J_pen}] (with t on a path); criterion = {name, '
        'aggregate, unit, force, payloads, joint_range}')
    add_criterion_options(parser)
    parser = _add_command(
        subparsers, 'summary', _run_summary,
        'the model of one design: parameters, masses, criterion, a sample IGM/IDM',
        'design; mass; links = {name: {mass, Izz}}; criterion (with its settings under '
        'settings); sample (at the worst point)')
    add_criterion_options(parser)


def _add_command(subparsers, name, handler, description, json_keys):
    parser = subparsers.add_parser(name, help=description, description=description,
                                   epilog=f'--json keys: {json_keys}')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    add_design_options(parser)
    parser.set_defaults(handler=handler)
    return parser


def _numbers(values, decimals=4):
    return [f'{value:.{decimals}f}' for value in np.ravel(values)]


def _run_dgm(args):
    if uses_generic_path(args):
        return mechanism_commands.run_dgm(args)
    params = params_from_args(args)
    q_active = np.array([args.q1, args.q2])
    x_ee = dgm(q_active, params.design)
    passive = passive_joints(q_active, params.design)
    rows = [('x', f'{x_ee[0]:.4f}', 'm'), ('y', f'{x_ee[1]:.4f}', 'm')]
    rows += [(name, f'{value:.4f}', 'rad') for name, value in zip(PASSIVE_JOINT_NAMES, passive)]
    text = (f'DGM at q = {vector_text(q_active)} rad\n'
            + format_table(('', 'value', 'unit'), rows, align='lrl'))
    emit(args, {'x': x_ee[0], 'y': x_ee[1], 'passive': passive}, text)


def _run_igm(args):
    if uses_generic_path(args):
        return mechanism_commands.run_igm(args)
    params = params_from_args(args)
    x_ee = np.array([args.x, args.y])
    branches = BranchChoice(args.branch).branches
    solutions = [igm(x_ee, params.design, branch) for branch in branches]
    # Both branches share one reach test (|cos q2| <= 1).
    reachable = bool(solutions[0].reachable)
    q_active = [solution.q_active for solution in solutions] if reachable else []
    passive = [passive_joints(q, params.design) for q in q_active]
    payload = {'reachable': reachable, 'branches': [branch.value for branch in branches],
               'q': q_active, 'passive': passive}
    emit(args, payload, _igm_text(x_ee, branches, q_active, passive))


def _igm_text(x_ee, branches, q_active, passive):
    title = f'IGM of X = {vector_text(x_ee)} m'
    if not q_active:
        return title + ': unreachable (the wrist lies beyond the reach of links 1 and 4)'
    header = ('branch',) + ACTIVE_JOINT_NAMES + PASSIVE_JOINT_NAMES
    rows = [(branch.value, *_numbers(q), *_numbers(p))
            for branch, q, p in zip(branches, q_active, passive)]
    return title + ', joints in rad\n' + format_table(header, rows)


def _run_idm(args):
    if uses_generic_path(args):
        return mechanism_commands.run_idm(args)
    params = params_from_args(args)
    q_active = np.array(args.q)
    qd_active, qdd_active = _joint_motion(args, q_active, params.design)
    # Without --force the torques are exactly those of the model without a force.
    f_ee_n = None if args.force is None else np.array(args.force)
    terms = idm_terms(IdmMethod(args.method), params, q_active, qd_active, qdd_active, f_ee_n)
    payload = {'method': args.method, 'q': q_active, 'qd': qd_active, 'qdd': qdd_active,
               'force': _or_zero(args.force), **terms}
    emit(args, payload, _idm_text(args.method, q_active, qd_active, qdd_active,
                                  payload['force'], terms))


def _joint_motion(args, q_active, design):
    """Return (qd, qdd) from --qd/--qdd or, through the IIK, from --xd/--xdd."""
    joint_space = args.qd is not None or args.qdd is not None
    task_space = args.xd is not None or args.xdd is not None
    if joint_space and task_space:
        raise InputError('give either --qd/--qdd or --xd/--xdd, not both')
    if task_space:
        return iik(q_active, _or_zero(args.xd), _or_zero(args.xdd), design)
    return _or_zero(args.qd), _or_zero(args.qdd)


def _or_zero(values):
    return np.zeros(2) if values is None else np.array(values)


def idm_terms(method: IdmMethod, params: ModelParams, q_active: np.ndarray,
              qd_active: np.ndarray, qdd_active: np.ndarray,
              f_ee_n: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Return tau, B, C_qd, G and J_T_F at one state by `method`, as a mapping of arrays.

    Both dynamics modules follow one calling convention (a model built once, a data
    workspace, algorithms f(model, data, q, ...)), so either serves.

    Parameters
    ----------
    method : IdmMethod
    params : ModelParams
    q_active, qd_active, qdd_active : ndarray, shape (2,)
        Active joints (rad), rates (rad/s) and accelerations (rad/s^2).
    f_ee_n : ndarray, shape (2,), optional
        The force F the end effector exerts (N, F0). Default: none.
    """
    # Pinocchio doubles the start-up time of the command line; only its method needs it.
    module = importlib.import_module(IDM_MODULES[method], __package__)
    model = module.build_model(params.design, params.mass)
    data = module.create_data(model)
    force = np.zeros(2) if f_ee_n is None else f_ee_n
    return {
        'tau': module.inverse_dynamics(model, data, q_active, qd_active, qdd_active, f_ee_n),
        'B': module.mass_matrix(model, data, q_active),
        'C_qd': module.velocity_torques(model, data, q_active, qd_active),
        'G': module.gravity_torques(model, data, q_active),
        'J_T_F': module.force_torques(model, data, q_active, force),
    }


IDM_MODULES = {IdmMethod.CLOSED_FORM: '..model.dynamics',
               IdmMethod.PINOCCHIO: '..model.chain_dynamics'}


def _idm_text(method, q_active, qd_active, qdd_active, f_ee_n, terms):
    header = ('joint', 'q (rad)', 'qd (rad/s)', 'qdd (rad/s^2)', 'tau (N m)', 'C qd (N m)',
              'G (N m)', 'J^T F (N m)', 'B (kg m^2)')
    columns = (_numbers(q_active), _numbers(qd_active), _numbers(qdd_active),
               _numbers(terms['tau'], 2), _numbers(terms['C_qd'], 2), _numbers(terms['G'], 2),
               _numbers(terms['J_T_F'], 2))
    rows = [(name, *(column[joint] for column in columns), vector_text(terms['B'][joint]))
            for joint, name in enumerate(ACTIVE_JOINT_NAMES)]
    return (f'IDM ({method}): tau = B qdd + C qd + G + J_man^T F, '
            f'F = {vector_text(f_ee_n, 2)} N exerted by the end effector\n'
            + format_table(header, rows))


def _run_criterion(args):
    if uses_generic_path(args):
        return mechanism_commands.run_criterion(args)
    params = params_from_args(args)
    settings = params.criterion
    evaluation = evaluate_design(params.design, params.mass, settings)
    payload = _criterion_payload(evaluation)
    on_path = settings.name.on_path
    payload['grid_shape'] = None if on_path else settings.workspace.shape
    payload['points'] = [
        {'x': point[0], 'y': point[1], 'J': j, 'J_obj': j_obj, 'J_pen': j_pen}
        for point, j, j_obj, j_pen in zip(
            evaluation.points, evaluation.values.J, evaluation.values.J_obj,
            evaluation.values.J_pen)]
    times = None if evaluation.sites is None else evaluation.sites.times_s
    if times is not None:
        for point, t in zip(payload['points'], times):
            point['t'] = t
    payload['criterion'] = settings.describe()
    table = (_criterion_path(evaluation, settings) if on_path
             else _criterion_grid(evaluation, settings))
    emit(args, payload, '\n'.join([table, _criterion_line(evaluation, settings)]))


def _criterion_payload(evaluation):
    # The JSON order predates the summary record: worst_point sits inside it.
    summary = evaluation.summary.as_dict()
    return {'min_J': summary.pop('min_J'), 'tau_max': summary.pop('tau_max'),
            'worst_point': evaluation.worst_point, **summary}


def _criterion_grid(evaluation, settings):
    """Return the grid of J_obj per point, y upwards, x across."""
    shape = settings.workspace.shape
    values = evaluation.values
    x_values = evaluation.points[::shape[1], 0]
    y_values = evaluation.points[:shape[1], 1]
    cells = np.array([_grid_cell(index, values, evaluation.worst_index)
                      for index in range(len(evaluation.points))], dtype=object).reshape(shape)
    header = ('y \\ x (m)',) + tuple(f'{x:.3f}' for x in x_values)
    rows = [(f'{y_values[row]:.3f}', *cells[:, row]) for row in reversed(range(shape[1]))]
    title = ('Criterion J = 1 / (J_obj + J_pen) on the workspace grid; cells: J_obj '
             f'({settings.name.unit})')
    if not settings.is_report_criterion:
        title += f'\n  {criterion_title(settings)}'
    return (title + '\n'
            '  [ ] worst point, * angle limit violated (J_pen > 0), - unreachable\n'
            + format_table(header, rows, align='r' * len(header)))


def _criterion_path(evaluation, settings):
    """Return the criterion along a task path: its samples' extremes."""
    values, times = evaluation.values, evaluation.sites.times_s
    worst = evaluation.worst_index
    reachable = values.reachable
    lines = [f'Criterion J = 1 / (J_obj + J_pen) along the task path: {len(times)} samples at '
             f'{settings.path.rate:g} Hz over {times[-1]:.3f} s, J_obj = |tau| '
             f'({settings.name.unit})',
             f'  {criterion_title(settings)}']
    if np.all(reachable):
        lines.append(f'  |tau| along the path: peak {np.max(values.J_obj):.2f}, RMS '
                     f'{np.sqrt(np.mean(values.J_obj ** 2)):.2f} {settings.name.unit}')
    else:
        lines.append(f'  {int(np.sum(~reachable))} samples out of reach, the first at '
                     f't = {times[np.argmin(reachable)]:.3f} s')
    lines.append(f'  worst sample: t = {times[worst]:.3f} s at X = '
                 f'{vector_text(evaluation.points[worst], 3)} m')
    return '\n'.join(lines)


def _grid_cell(index, values, worst_index):
    if not values.reachable[index]:
        cell = NO_VALUE
    else:
        cell = f'{values.J_obj[index]:.1f}' + ('*' if values.J_pen[index] > 0.0 else '')
    return f'[{cell}]' if index == worst_index else cell


def _criterion_line(evaluation, settings):
    unit = settings.name.unit
    return (f'min_J = {evaluation.min_J:.4e} 1/({unit})   '
            f'tau_max = 1/min_J = {evaluation.tau_max:.2f} {unit}   '
            f'worst point = {vector_text(evaluation.worst_point, 3)} m\n'
            f'feasible: {yes_no(evaluation.feasible)}   '
            f'smallest angle margin: {_margin_text(evaluation.min_margin)}')


def _margin_text(margin):
    # The margin is a difference of sines, so it has no unit; NaN means a point is missing.
    return 'n/a (unreachable points)' if np.isnan(margin) else f'{margin:.4f}'


def _run_summary(args):
    if uses_generic_path(args):
        return mechanism_summary.run_summary(args, BOUNDING_CRITERIA)
    params = params_from_args(args)
    evaluation = evaluate_design(params.design, params.mass, params.criterion)
    links = link_inertias(params.design.xi, params.mass)
    sample = _sample(evaluation, params)
    payload = {
        'design': dict(zip(DESIGN_NAMES, params.design.xi)),
        'mass': {**dict(zip(MASS_NAMES, params.mass.mu)), 'gravity': params.mass.gravity,
                 'inertia': params.mass.inertia},
        'links': {name: {'mass': links[name].mass, 'Izz': links[name].inertia_diag[2]}
                  for name in LINK_NAMES},
        'criterion': {**_criterion_payload(evaluation),
                      'settings': params.criterion.describe()},
        'sample': sample,
    }
    title = (f'manip_design model summary: xi = {vector_text(params.design.xi)}, '
             f'inertia reading {params.mass.inertia.value}')
    sections = (title, _parameters_text(params), _links_text(links),
                _summary_criterion_text(evaluation, params.criterion),
                _sample_text(sample))
    emit(args, payload, '\n\n'.join(sections))


def _sample(evaluation, params):
    """Return the IGM and a lifting IDM at the criterion's worst point, as a mapping."""
    x_ee = evaluation.worst_point
    solution = igm(x_ee, params.design, Branch.REPORT)
    sample = {'x': x_ee, 'reachable': bool(solution.reachable)}
    if not sample['reachable']:
        return sample
    q_active = solution.q_active
    xdd_ee = params.criterion.a_nom * SAMPLE_DIRECTION
    sample.update(q=q_active, passive=passive_joints(q_active, params.design),
                  xd=np.zeros(2), xdd=xdd_ee, singular=False)
    try:
        qd_active, qdd_active = iik(q_active, np.zeros(2), xdd_ee, params.design)
    except SingularityError:
        sample['singular'] = True
        return sample
    # The end effector exerts the criterion's force F, as the criterion assumes.
    force = np.array(params.criterion.force) if params.criterion.has_force else None
    terms = idm_terms(IdmMethod.CLOSED_FORM, params, q_active, qd_active, qdd_active, force)
    sample.update(qd=qd_active, qdd=qdd_active, tau=terms['tau'], G=terms['G'],
                  tau_norm=np.linalg.norm(terms['tau']),
                  J_obj=evaluation.values.J_obj[evaluation.worst_index])
    # Only these criteria bound the torque of every direction at rest (with a payload set
    # J_obj is the largest over it, the sample's payload included).
    sample['bounds_sample'] = params.criterion.name in BOUNDING_CRITERIA
    return sample


def _parameters_text(params):
    design_rows = [(name, f'{value:.4f}', unit, meaning) for name, value, unit, meaning
                   in zip(DESIGN_NAMES, params.design.xi, DESIGN_UNITS, DESIGN_MEANINGS)]
    mass_rows = [(name, f'{value:g}', unit, meaning) for name, value, unit, meaning
                 in zip(MASS_NAMES, params.mass.mu, MASS_UNITS, MASS_MEANINGS)]
    mass_rows.append(('g', f'{params.mass.gravity:g}', 'm/s^2', 'gravity, along -y0'))
    reading = params.mass.inertia
    return '\n'.join([
        'Design xi (kinematic parameters)',
        format_table(('', 'value', 'unit', ''), design_rows, align='lrll'),
        '',
        f'Mass model mu (dynamic parameters); inertia reading: {reading.value}, '
        f'{INERTIA_READING_NOTES[reading]}',
        format_table(('', 'value', 'unit', ''), mass_rows, align='lrll'),
    ])


def _links_text(links):
    rows = []
    for name in LINK_NAMES:
        izz = (NO_VALUE + ' (translates)' if name in TRANSLATING_LINKS
               else f'{links[name].inertia_diag[2]:.4f}')
        rows.append((name, f'{links[name].mass:.3f}', izz))
    total = sum(float(links[name].mass) for name in LINK_NAMES)
    rows.append(('total', f'{total:.3f}', ''))
    return 'Links (mass includes the motor on link 1 and the payload on link 6)\n' + (
        format_table(('link', 'mass (kg)', 'Izz about CoM (kg m^2)'), rows))


def _summary_criterion_text(evaluation, settings):
    workspace = settings.workspace
    columns, rows_count = workspace.shape
    unit = settings.name.unit
    rows = [
        ('min_J', f'{evaluation.min_J:.4e}', f'1/({unit})'),
        ('tau_max = 1/min_J', f'{evaluation.tau_max:.2f}', unit),
        ('worst point', vector_text(evaluation.worst_point, 3), 'm'),
        ('feasible', yes_no(evaluation.feasible), ''),
        ('smallest angle margin', _margin_text(evaluation.min_margin), ''),
    ]
    where = (f'along the task path ({len(evaluation.points)} samples)' if settings.name.on_path
             else f'over the {columns} x {rows_count} workspace grid from '
                  f'{vector_text(workspace.lower_left, 3)} to '
                  f'{vector_text(workspace.upper_right, 3)} m')
    title = (f'Design criterion {where} (gamma_min = {np.degrees(settings.gamma_min):g} deg, '
             f'a_nom = {settings.a_nom:g} m/s^2)')
    if not settings.is_report_criterion:
        title += f'\n  {criterion_title(settings)}'
    return title + '\n' + format_table(('', 'value', 'unit'), rows, align='lrl')


def _sample_text(sample):
    title = f'Sample at the worst point X = {vector_text(sample["x"], 3)} m'
    if not sample['reachable']:
        return title + ': unreachable'
    lines = [title,
             f'  IGM (report branch)  q = {vector_text(sample["q"])} rad',
             f'  passive joints       {" ".join(PASSIVE_JOINT_NAMES)} = '
             f'{vector_text(sample["passive"])} rad']
    return '\n'.join(lines + mechanism_summary.sample_idm_lines(sample, ACTIVE_JOINT_NAMES))
