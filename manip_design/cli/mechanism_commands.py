"""Commands over a declared mechanism (--mechanism, --solver generic), and `structures`.

The model commands (dgm, igm, idm, criterion) and `optimise` hand their work here when the
mechanism is not the pallet loader or the generic solver is asked for: the same --json keys,
computed by the generic path (mechanisms.solver, .dynamics, .criterion), with the keys
`mechanism` and `solver` beside them. `structures` optimises every shipped mechanism over
the same workspace and criterion and prints the table.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

import numpy as np

from .common import (
    emit, finite_float, format_table, NO_VALUE, uses_generic_path, vector_text, yes_no)
from ..criteria.criterion import summary_of
from ..errors import InputError, ParameterError, UnreachableError
from ..mechanisms import criterion as generic
from ..mechanisms.dynamics import idm, pinocchio_idm
from ..mechanisms.registry import FAST_PATHS, load_mechanism, resolve_solver, SHIPPED, Solver
from ..mechanisms.solver import iik, Mechanism
from ..model.criterion_settings import CriterionName
from ..optimise.results import shortlist_size

# The options only the pallet loader's closed forms take.
CLOSED_FORM_OPTIONS = (('params', '--params'), ('criterion_payload', '--payload'),
                       ('criterion_path', '--path'), ('criterion_path_vmax', '--path-vmax'),
                       ('criterion_path_amax', '--path-amax'))


def require_closed_form(args: argparse.Namespace, command: str) -> None:
    """Raise ParameterError if a command without a generic path is asked for one."""
    if uses_generic_path(args):
        raise ParameterError(f"{command} takes the pallet loader's closed forms only: "
                             'leave out --mechanism and --solver')


@dataclass(frozen=True)
class Selection:
    """The mechanism, its design and the criterion a command's options select."""

    mechanism: Mechanism
    xi: np.ndarray
    criterion: generic.MechanismCriterion

    @property
    def values(self) -> dict[str, Any]:
        """The design's geometric names (arrays of shape (1,))."""
        return self.mechanism.values(self.xi[None])

    def header(self) -> dict[str, Any]:
        """Return the JSON keys every generic command adds."""
        spec = self.mechanism.spec
        return {'mechanism': spec.name, 'solver': Solver.GENERIC.value,
                'design': dict(zip(spec.parameter_names, self.xi))}


def select(args: argparse.Namespace) -> Selection:
    """Return the Selection of a command's options (--mechanism, --xi, --mu, criterion)."""
    for dest, option in CLOSED_FORM_OPTIONS:
        if getattr(args, dest, None) is not None:
            raise ParameterError(f"{option} belongs to the pallet loader's closed forms; a "
                                 'declared mechanism reads its model from its file')
    mechanism = load_mechanism(args.mechanism)
    spec = mechanism.spec
    xi = np.array(spec.nominal if args.xi is None else args.xi, dtype=float)
    if len(xi) != len(spec.parameters):
        raise InputError(f'--xi takes {len(spec.parameters)} numbers for {spec.name} '
                         f'[{" ".join(spec.parameter_names)}], got {len(xi)}')
    if not bool(mechanism.in_domain(xi[None])[0]):
        raise ParameterError(f'--xi {vector_text(xi)} lies outside the intervals of '
                             f"{spec.name}'s parameters")
    if args.mu is not None or args.inertia is not None:
        mechanism = _with_mass_model(mechanism, args)
    criterion = generic.MechanismCriterion(
        name=getattr(args, 'criterion_name', None) or CriterionName.TORQUE_BOUND,
        aggregate=getattr(args, 'criterion_aggregate', None),
        force=tuple(getattr(args, 'criterion_force', None) or (0.0, 0.0)))
    return Selection(mechanism, xi, criterion)


def _with_mass_model(mechanism: Mechanism, args: argparse.Namespace) -> Mechanism:
    from dataclasses import replace
    from ..model.params import MassModel, parse_inertia_reading
    fast = FAST_PATHS.get(mechanism.spec.fast_path or '')
    if fast is None:
        raise ParameterError(f"--mu and --inertia are the pallet loader's; {mechanism.spec.name} "
                             'declares its masses in its file')
    mass = MassModel()
    if args.mu is not None:
        mass = MassModel.from_mu(args.mu)
    if args.inertia is not None:
        mass = replace(mass, inertia=parse_inertia_reading(args.inertia))
    constants = {**mechanism.spec.constants, **fast.constants_of(mass)}
    return Mechanism(replace(mechanism.spec, constants=constants))


def _solved(selection: Selection, q_active: np.ndarray) -> Any:
    mechanism = selection.mechanism
    configuration = mechanism.solve_passive(selection.xi[None], q_active[:, None])
    if not configuration.ok[0]:
        raise UnreachableError(
            f'{mechanism.spec.name}: the loops do not close at q = {vector_text(q_active)} '
            'rad in the declared modes')
    return configuration


def _active_names(mechanism: Mechanism) -> list[str]:
    return [mechanism.spec.joint_names[i] for i in mechanism.active]


def _passive_names(mechanism: Mechanism) -> list[str]:
    return [mechanism.spec.joint_names[i] for i in mechanism.passive]


def run_dgm(args: argparse.Namespace) -> None:
    """Run the dgm command on the generic path."""
    selection = select(args)
    mechanism = selection.mechanism
    q_active = np.array([args.q1, args.q2])
    configuration = _solved(selection, q_active)
    _, x, y = mechanism.end_effector(selection.values, configuration.frames, 1)
    passive = configuration.q[mechanism.passive, 0]
    rows = [('x', f'{x[0]:.4f}', 'm'), ('y', f'{y[0]:.4f}', 'm')]
    rows += [(name, f'{value:.4f}', 'rad')
             for name, value in zip(_passive_names(mechanism), passive)]
    emit(args, {'x': x[0], 'y': y[0], 'passive': passive,
                'passive_names': _passive_names(mechanism), **selection.header()},
         f'DGM of {mechanism.spec.name} at {" ".join(_active_names(mechanism))} = '
         f'{vector_text(q_active)} rad\n' + format_table(('', 'value', 'unit'), rows,
                                                         align='lrl'))


def run_igm(args: argparse.Namespace) -> None:
    """Run the igm command on the generic path: the declared working and assembly modes."""
    selection = select(args)
    if getattr(args, 'branch', 'report') != 'report':
        raise ParameterError('a declared mechanism has the working mode its file declares: '
                             'leave out --branch')
    mechanism = selection.mechanism
    x_ee = np.array([args.x, args.y])
    configuration = mechanism.solve_inverse(selection.xi[None], x_ee[:, None])
    reachable = bool(configuration.ok[0])
    q_active = [configuration.q[mechanism.active, 0]] if reachable else []
    passive = [configuration.q[mechanism.passive, 0]] if reachable else []
    title = f'IGM of {mechanism.spec.name} at X = {vector_text(x_ee)} m'
    if reachable:
        header = ('mode',) + tuple(_active_names(mechanism)) + tuple(_passive_names(mechanism))
        text = title + ', joints in rad\n' + format_table(header, [(
            'declared', *(f'{v:.4f}' for v in q_active[0]), *(f'{v:.4f}' for v in passive[0]))])
    else:
        text = title + ': unreachable in the declared modes'
    emit(args, {'reachable': reachable, 'branches': ['declared'], 'q': q_active,
                'passive': passive, 'passive_names': _passive_names(mechanism),
                **selection.header()}, text)


def run_idm(args: argparse.Namespace) -> None:
    """Run the idm command on the generic path (numpy, or --method pinocchio)."""
    selection = select(args)
    mechanism = selection.mechanism
    q_active = np.array(args.q)
    configuration = _solved(selection, q_active)
    values = selection.values
    qd, qdd = _motion(args, mechanism, values, configuration)
    force = None if args.force is None else np.array(args.force)[:, None]
    tau, terms = idm(mechanism, values, configuration.q, configuration.H,
                     configuration.jacobian, qd, qdd, force)
    method = 'generic'
    if args.method == 'pinocchio':
        method = 'pinocchio'
        tau = pinocchio_idm(mechanism, values, configuration.q, configuration.H, qd[:, 0],
                            qdd[:, 0], None if force is None else force[:, 0])[:, None]
    f_ee = np.zeros(2) if args.force is None else np.array(args.force)
    j_t_f = configuration.jacobian[..., 0].T @ f_ee
    payload = {'method': method, 'q': q_active, 'qd': qd[:, 0], 'qdd': qdd[:, 0],
               'force': f_ee, 'tau': tau[:, 0], 'B': terms.B[..., 0], 'C_qd': terms.C_qd[:, 0],
               'G': terms.G[:, 0], 'J_T_F': j_t_f, **selection.header()}
    rows = [(name, f'{payload["tau"][i]:.2f}', f'{payload["C_qd"][i]:.2f}',
             f'{payload["G"][i]:.2f}', f'{j_t_f[i]:.2f}', vector_text(payload['B'][i]))
            for i, name in enumerate(_active_names(mechanism))]
    emit(args, payload, f'IDM of {mechanism.spec.name} ({method}): tau = B qdd + C qd + G + '
                        f'J_man^T F, F = {vector_text(f_ee, 2)} N\n' + format_table(
                            ('joint', 'tau (N m)', 'C qd (N m)', 'G (N m)', 'J^T F (N m)',
                             'B (kg m^2)'), rows))


def _motion(args, mechanism, values, configuration):
    joint_space = args.qd is not None or args.qdd is not None
    task_space = args.xd is not None or args.xdd is not None
    if joint_space and task_space:
        raise InputError('give either --qd/--qdd or --xd/--xdd, not both')

    def column(value):
        return np.zeros((2, 1)) if value is None else np.array(value, dtype=float)[:, None]

    if task_space:
        return iik(mechanism, values, configuration, column(args.xd), column(args.xdd))
    return column(args.qd), column(args.qdd)


def run_criterion(args: argparse.Namespace) -> None:
    """Run the criterion command on the generic path."""
    selection = select(args)
    mechanism = selection.mechanism
    values = generic.evaluate(mechanism, selection.xi, selection.criterion)
    summary = summary_of(values)
    points = mechanism.spec.workspace.points()
    worst = int(np.argmin(values.J[0]))
    payload = {'min_J': summary.min_J, 'tau_max': summary.tau_max,
               'worst_point': points[worst], 'feasible': summary.feasible,
               'min_margin': summary.min_margin,
               'grid_shape': mechanism.spec.workspace.shape,
               'points': [{'x': p[0], 'y': p[1], 'J': j, 'J_obj': o, 'J_pen': pen}
                          for p, j, o, pen in zip(points, values.J[0], values.J_obj[0],
                                                  values.J_pen[0])],
               'criterion': selection.criterion.describe(), **selection.header()}
    unit = selection.criterion.name.unit
    text = (f'Criterion of {mechanism.spec.name} at xi = {vector_text(selection.xi)} '
            f'[{" ".join(mechanism.spec.parameter_names)}] over the workspace grid '
            f'({len(points)} points), {selection.criterion.name.value}\n'
            f'min_J = {summary.min_J:.4e} 1/({unit})   tau_max = {summary.tau_max:.2f} {unit}   '
            f'worst point = {vector_text(points[worst], 3)} m\n'
            f'feasible: {yes_no(summary.feasible)}   smallest margin: '
            f'{NO_VALUE if np.isnan(summary.min_margin) else f"{summary.min_margin:.4f}"}')
    emit(args, payload, text)


def mechanism_grid(args: argparse.Namespace, selection: Selection) -> generic.MechanismGrid:
    """Return the grid of a command's grid options over the mechanism's parameters."""
    grid = generic.default_grid(selection.mechanism, selection.xi,
                                getattr(args, 'optimise', None), getattr(args, 'step', None))
    size = len(grid.names)

    def per_name(option, current):
        given = getattr(args, option, None)
        if given is None:
            return current
        if len(given) not in (1, size):
            raise ParameterError(f'--{option.replace("_", "-")} needs 1 or {size} values')
        return tuple(given) * size if len(given) == 1 else tuple(given)

    if getattr(args, 'n_min', None) is not None or getattr(args, 'n_max', None) is not None:
        raise ParameterError("a declared mechanism's grid is centred: give --count")
    from dataclasses import replace
    return replace(grid, center=per_name('center', grid.center),
                   step=per_name('step', grid.step), count=per_name('count', grid.count))


def run_optimise(args: argparse.Namespace, on_progress: Any = None,
                 should_stop: Any = None) -> int:
    """Run optimise on the generic path: brute, culling, nelder-mead or pipeline.

    `on_progress` and `should_stop` are the grid searches' (optimise.results).
    """
    selection = select(args)
    if getattr(args, 'workers', None) is not None or getattr(args, 'scheduler', None):
        raise ParameterError('a declared mechanism optimises in this process: leave out '
                             '--workers and --scheduler')
    grid = mechanism_grid(args, selection)
    method = args.method if args.method != 'epigraph' else None
    if method is None:
        raise ParameterError("the epigraph method is the pallet loader's; use brute, "
                             'culling, nelder-mead or pipeline')
    result = generic.optimise_mechanism(selection.mechanism, grid, selection.criterion,
                                        method, on_progress, should_stop,
                                        shortlist_size(1 if args.top is None else args.top))
    payload = {**result.as_dict(), 'criterion': selection.criterion.describe(),
               'grid': {'names': grid.names, 'center': grid.center, 'step': grid.step,
                        'count': grid.count, 'shape': grid.shape, 'size': grid.size},
               'solver': Solver.GENERIC.value}
    emit(args, payload, _result_text(result, grid, selection))
    return 130 if result.cancelled else 0


def _result_text(result, grid, selection):
    unit = selection.criterion.name.unit
    stages = result.stages or (result,)
    rows = [(stage.method, vector_text(stage.xi), f'{stage.summary.tau_max:.2f}',
             yes_no(stage.summary.feasible), str(stage.evaluations), f'{stage.seconds:.3f}')
            for stage in stages]
    return '\n'.join([
        f'optimise {result.mechanism} ({result.method}) over {" ".join(grid.names)}: grid of '
        f'{grid.size} designs ({" x ".join(map(str, grid.shape))})',
        format_table(('method', f'xi [{" ".join(grid.names)}]', f'tau_max ({unit})',
                      'feasible', 'evaluations', 'time (s)'), rows),
        f'result: xi = {vector_text(result.xi_full)} '
        f'[{" ".join(selection.mechanism.spec.parameter_names)}], tau_max = '
        f'{result.summary.tau_max:.2f} {unit}'])


def run_table(args: argparse.Namespace) -> None:
    """Recompute Table 3's rows for a declared mechanism, over its grid and criterion.

    The rows of the report's method: the nominal design, the grid optimum by brute force and
    by culling, and Nelder-Mead from the culling's optimum. No printed values stand beside
    them: the report computed only the pallet loader.
    """
    selection = select(args)
    grid = mechanism_grid(args, selection)
    mechanism, criterion = selection.mechanism, selection.criterion
    brute = generic.grid_search(mechanism, grid, criterion, 'brute')
    culling = generic.grid_search(mechanism, grid, criterion, 'culling')
    local = generic.nelder_mead(mechanism, grid, criterion, culling.xi_full)
    nominal = generic.evaluate(mechanism, selection.xi, criterion)
    rows = [{'label': 'nominal', 'xi': tuple(selection.xi[list(grid.indices)].tolist()),
             'xi_full': tuple(selection.xi.tolist()), **summary_of(nominal).as_dict(),
             'evaluations': len(mechanism.spec.workspace.points()), 'seconds': 0.0,
             'cancelled': False, 'report': None}]
    for label, result in (('grid optimum (brute force)', brute),
                          ('grid optimum (culling)', culling),
                          ('Nelder-Mead from the grid optimum', local)):
        rows.append({'label': label, 'xi': result.xi, 'xi_full': result.xi_full,
                     **result.summary.as_dict(), 'evaluations': result.evaluations,
                     'seconds': result.seconds, 'cancelled': result.cancelled,
                     'report': None})
    unit = criterion.name.unit
    names = ' '.join(grid.names)
    table = format_table(
        ('', f'xi [{names}]', f'min_J (1/({unit}))', f'tau_max ({unit})', 'feasible',
         'evaluations', 'time (s)'),
        [(row['label'], vector_text(row['xi']), f'{row["min_J"]:.4e}',
          f'{row["tau_max"]:.2f}', yes_no(row['feasible']), str(row['evaluations']),
          f'{row["seconds"]:.3f}') for row in rows])
    emit(args, {**selection.header(), 'rows': rows, 'criterion': criterion.describe(),
                'note': 'the report computed the pallet loader only: no printed values'},
         f'Table 3 of {mechanism.spec.name} (grid of {grid.size} designs over {names})\n'
         + table)


def register(subparsers: Any) -> None:
    """Add the structures command."""
    parser = subparsers.add_parser(
        'structures', help='which structure? optimise every shipped mechanism and compare',
        description='Optimise every shipped mechanism over the same workspace and criterion '
                    "(each over its file's default grid) and print one row per mechanism.",
        epilog='--json keys: rows = [{mechanism, solver, names, nominal, tau_nominal, xi, '
               'xi_full, tau_max, min_J, feasible, min_margin, evaluations, seconds}]; '
               'criterion; method')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--method', choices=['brute', 'culling'], default='culling',
                        help='the grid search of every mechanism (default culling)')
    parser.add_argument('--criterion', dest='criterion_name',
                        choices=[c.value for c in generic.GENERIC_CRITERIA],
                        default=CriterionName.TORQUE_BOUND.value, help='the criterion')
    parser.add_argument('--force', dest='criterion_force', nargs=2, type=finite_float,
                        metavar=('FX', 'FY'), help='the force the end effector exerts (N, F0)')
    parser.add_argument('--mechanisms', nargs='+', metavar='NAME|FILE', default=list(SHIPPED),
                        help='the mechanisms compared (default: every shipped one)')
    parser.set_defaults(handler=run_structures)


def run_structures(args: argparse.Namespace) -> None:
    """Optimise each mechanism on its default grid and print the comparison."""
    criterion = generic.MechanismCriterion(name=args.criterion_name,
                                           force=tuple(args.criterion_force or (0.0, 0.0)))
    rows = [structure_row(name, criterion, args.method) for name in args.mechanisms]
    unit = criterion.name.unit
    table = format_table(
        ('mechanism', 'solver', f'nominal ({unit})', 'optimised over', 'optimum xi',
         f'tau_max ({unit})', 'feasible', 'evaluations', 'time (s)'),
        [(row['mechanism'], row['solver'], f'{row["tau_nominal"]:.2f}', ' '.join(row['names']),
          vector_text(row['xi'], 3), f'{row["tau_max"]:.2f}', yes_no(row['feasible']),
          str(row['evaluations']), f'{row["seconds"]:.2f}') for row in rows],
        align='llrllrlrr')
    emit(args, {'rows': rows, 'criterion': criterion.describe(), 'method': args.method},
         f'Which structure? {criterion.name.value} over the same 45-point workspace, '
         f"{args.method} on each file's default grid\n" + table)


def structure_row(name: str, criterion: generic.MechanismCriterion,
                  method: str) -> dict[str, Any]:
    """Return one mechanism's row: nominal and optimum (the fast path where registered)."""
    mechanism = load_mechanism(name)
    spec = mechanism.spec
    grid = generic.default_grid(mechanism)
    if resolve_solver(mechanism, None) is Solver.CLOSED_FORM and criterion.force == (0.0, 0.0) \
            and criterion.name is CriterionName.TORQUE_BOUND:
        row = _fast_row(mechanism, grid, method)
    else:
        result = generic.optimise_mechanism(mechanism, grid, criterion, method)
        row = {'solver': Solver.GENERIC.value, 'xi': result.xi, 'xi_full': result.xi_full,
               **result.summary.as_dict(), 'evaluations': result.evaluations,
               'seconds': result.seconds}
    nominal = generic.evaluate(mechanism, spec.nominal, criterion)
    return {'mechanism': spec.name, 'names': grid.names, 'nominal': spec.nominal,
            'tau_nominal': summary_of(nominal).tau_max, **row}


def _fast_row(mechanism, grid, method):
    """Return the pallet loader's optimum by its grid kernel (same grid and criterion)."""
    from ..model.params import ModelParams
    from ..optimise.brute import optimise_brute_force
    from ..optimise.culling import optimise_culling
    from ..optimise.grid import make_grid
    params = ModelParams()
    design_grid = make_grid(grid.names, grid.base_xi, center=grid.center, step=grid.step,
                            count=grid.count)
    run = optimise_brute_force if method == 'brute' else optimise_culling
    result = run(design_grid, params)
    return {'solver': Solver.CLOSED_FORM.value, 'xi': result.xi, 'xi_full': result.xi_full,
            **result.summary.as_dict(), 'evaluations': result.evaluations,
            'seconds': result.seconds}
