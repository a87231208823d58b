"""The command of the design trade-offs: pareto.

`manip-design pareto` computes the exact Pareto front of the design grid (--method grid) or
NSGA-II's front over the grid's continuous box (--method nsga2), and measures each by its
hypervolume from one reference point. Torques in N m, masses in kg, lengths in m, angles
in rad.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from . import mechanism_commands
from .common import (criterion_title, emit, finite_float, format_table, uses_generic_path,
                     vector_text, yes_no)
from .optimise_commands import (add_common_options, grid_payload, interrupt_requests,
                                INTERRUPTED_EXIT_CODE, optimisation_setup, worker_count)
from ..errors import ParameterError
from ..model.params import DESIGN_NAMES
from ..optimise import mechanism_front
from ..optimise.distributed import ClusterSpec, DEFAULT_CONNECT_TIMEOUT_S, SweepCluster
from ..optimise.nsga2 import measured_beside_grid, nsga2_front, Nsga2Settings
from ..optimise.objectives import parse_objectives
from ..optimise.pareto import FrontMethod, grid_front, named_members, ParetoFront
from ..optimise.settings import load_optimise_config

# The longest front the text output lists in full; longer ones are shown evenly thinned.
TEXT_ROWS = 24


def register(subparsers: Any) -> None:
    """Add the pareto command to the manip-design parser."""
    parser = subparsers.add_parser(
        'pareto', help='design trade-offs: the Pareto front of torque, mass and margin',
        description='The Pareto front of the feasible designs: exact over the design grid '
                    '(brute force keeping the non-dominated designs) or NSGA-II over the '
                    "grid's continuous box, with its hypervolume and its knee.",
        epilog='Objectives: tau_max (the criterion, N m, minimised), moving_mass (links 1-6 '
               'and the motor Mmot without the payload, kg, minimised), min_margin (the '
               'smallest angle margin over the workspace, maximised). Reference point: '
               "the exact grid front's nadir pushed out by 0.1 of the front's range per "
               'objective, unless --reference. Knee: the member nearest the ideal point '
               'with each objective scaled to [0, 1] over the front. --json keys: method; '
               'objectives; names; front = [{index, xi, xi_full, tau_max, moving_mass, '
               'min_margin, feasible}]; hypervolume; reference_point (per objective); knee '
               '(a member); knee_rank; named {least_tau_max, lightest, knee}; evaluations '
               '((design, point) pairs); designs; seconds; cancelled; message; grid; '
               'criterion; for nsga2 also nsga2 {population, generations, seed}, '
               'grid_hypervolume, hypervolume_ratio. --mechanism NAME|FILE: a declared '
               "mechanism on the generic path, over its file's default grid (--step, "
               '--count, --center) and workspace: tau_max its criterion, moving_mass its '
               "mass elements without the payload M, min_margin its file's smallest margin; "
               'xi_full in its parameter order; also the keys mechanism, solver, design')
    parser.add_argument('--objectives', nargs='+', metavar='NAME',
                        help='two or more of tau_max moving_mass min_margin '
                             '(default: tau_max moving_mass)')
    parser.add_argument('--method', choices=[method.value for method in FrontMethod],
                        default=FrontMethod.GRID.value,
                        help='grid: the exact front of the design grid (default); nsga2: '
                             "NSGA-II over the grid's box, measured beside the grid front")
    parser.add_argument('--reference', nargs='+', type=finite_float, metavar='V',
                        help='the reference point of the hypervolume, one value per '
                             'objective in its own sense and unit (default: from the '
                             'exact grid front)')
    parser.add_argument('--plot', metavar='FILE.png',
                        help='draw the front (torque against mass) with the named designs')
    parser.add_argument('--progress', action='store_true',
                        help='print progress lines on stderr')
    evolution = parser.add_argument_group('NSGA-II (--method nsga2)')
    defaults = Nsga2Settings()
    evolution.add_argument('--population', type=int, default=defaults.population,
                           metavar='N', help=f'designs per generation (default '
                                             f'{defaults.population})')
    evolution.add_argument('--generations', type=int, default=defaults.generations,
                           metavar='N', help=f'generations (default {defaults.generations})')
    evolution.add_argument('--seed', type=int, default=defaults.seed,
                           help=f'seed of its random draws (default {defaults.seed})')
    cluster = parser.add_argument_group(
        'Dask cluster', 'the grid front runs its ranges of designs as tasks on a Dask '
                        'cluster, with the same front')
    where = cluster.add_mutually_exclusive_group()
    where.add_argument('--workers', type=worker_count, metavar='N',
                       help='start a local cluster of N worker processes (loopback only)')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='use the running cluster of this scheduler')
    add_common_options(parser)
    parser.set_defaults(handler=_run_pareto)


def _run_pareto(args: argparse.Namespace) -> int:
    objectives = parse_objectives(args.objectives)
    if uses_generic_path(args):
        _require_reference(args, objectives)
        return _run_mechanism_pareto(args, objectives)
    params, config, grid = optimisation_setup(args)
    _require_reference(args, objectives)
    method = FrontMethod(args.method)
    settings = Nsga2Settings(args.population, args.generations, args.seed)
    on_progress = _front_progress_printer() if args.progress else None
    chunk = config.search.chunk_evaluations
    with interrupt_requests() as interrupted:
        if method is FrontMethod.GRID:
            front = _grid_front(args, grid, params, objectives, chunk, on_progress,
                                interrupted.is_set)
            if args.reference is not None:
                front = front.measured(args.reference)
        else:
            front = nsga2_front(grid, params, objectives, settings, on_progress,
                                interrupted.is_set)
            front = measured_beside_grid(front, grid, params, chunk, args.reference,
                                         interrupted.is_set)
    if args.plot:
        _plot(args.plot, front, params)
    payload = front.as_dict()
    payload['grid'] = grid_payload(grid)
    payload['criterion'] = params.criterion.describe()
    emit(args, payload, _front_text(front, grid, params.criterion.name.unit, DESIGN_NAMES,
                                    _criterion_line(params.criterion)))
    return INTERRUPTED_EXIT_CODE if front.cancelled else 0


def _require_reference(args, objectives):
    if args.reference is not None and len(args.reference) != len(objectives):
        raise ParameterError(f'--reference needs {len(objectives)} values, one per '
                             f'objective ({" ".join(o.value for o in objectives)}), got '
                             f'{len(args.reference)}')


def _criterion_line(criterion):
    return None if criterion.is_report_criterion else criterion_title(criterion)


def _run_mechanism_pareto(args, objectives):
    """Run pareto for a declared mechanism (the generic path) over its grid and box."""
    for option, given in (('--workers', args.workers is not None),
                          ('--scheduler', bool(args.scheduler)), ('--plot', bool(args.plot))):
        if given:
            raise ParameterError(f"{option} is the pallet loader's; a declared mechanism's "
                                 'front runs in this process and prints its table')
    selection = mechanism_commands.select(args)
    grid = mechanism_commands.mechanism_grid(args, selection)
    chunk = load_optimise_config(args.config).search.chunk_evaluations
    on_progress = _front_progress_printer() if args.progress else None
    runs = (selection.mechanism, grid, selection.criterion, objectives)
    with interrupt_requests() as interrupted:
        if FrontMethod(args.method) is FrontMethod.GRID:
            front = mechanism_front.mechanism_grid_front(*runs, chunk, on_progress,
                                                         interrupted.is_set)
            if args.reference is not None:
                front = front.measured(args.reference)
        else:
            settings = Nsga2Settings(args.population, args.generations, args.seed)
            front = mechanism_front.mechanism_nsga2_front(*runs, settings, on_progress,
                                                          interrupted.is_set)
            front = mechanism_front.mechanism_measured_beside_grid(
                front, *runs[:3], chunk, args.reference, interrupted.is_set)
    payload = {**front.as_dict(), **selection.header(),
               'grid': {'names': grid.names, 'center': grid.center, 'step': grid.step,
                        'count': grid.count, 'shape': grid.shape, 'size': grid.size},
               'criterion': selection.criterion.describe()}
    spec = selection.mechanism.spec
    emit(args, payload, f'{spec.name} (generic path)\n' + _front_text(
        front, grid, selection.criterion.name.unit, spec.parameter_names, None))
    return INTERRUPTED_EXIT_CODE if front.cancelled else 0


def _grid_front(args, grid, params, objectives, chunk, on_progress, should_stop):
    if args.workers is None and args.scheduler is None:
        return grid_front(grid, params, objectives, chunk, on_progress, should_stop)
    spec = ClusterSpec(workers=args.workers or 0, scheduler=args.scheduler or '',
                       connect_timeout_s=DEFAULT_CONNECT_TIMEOUT_S)
    with SweepCluster(spec) as cluster:
        return grid_front(grid, params, objectives, chunk, on_progress, should_stop,
                          cluster=cluster)


def _front_progress_printer():
    def on_progress(progress):
        print(f'[{progress.method.value}] {progress.designs} of {progress.total_designs} '
              f'designs, front of {progress.front_size}', file=sys.stderr)
    return on_progress


def _plot(path, front, params):
    # matplotlib only when a figure is asked for.
    from ..report.tradeoffs import front_figure
    front_figure(front, params, path)


def _front_text(front: ParetoFront, grid: Any, unit: str, parameter_names: Any,
                criterion_line: str | None) -> str:
    objectives = ' '.join(o.value for o in front.objectives)
    header = ('', f'xi [{" ".join(grid.names)}]', f'tau_max ({unit})', 'moving_mass (kg)',
              'min_margin', 'grid index')
    step = max(1, -(-len(front.members) // TEXT_ROWS))
    shown = list(range(0, len(front.members), step))
    rows = [('knee' if position == front.knee else '', vector_text(member.xi),
             f'{member.tau_max:.2f}', f'{member.moving_mass:.3f}', f'{member.min_margin:.4f}',
             str(member.index) if member.index >= 0 else '-')
            for position, member in ((p, front.members[p]) for p in shown)]
    lines = [f'pareto ({front.method.value}) of {objectives} over {" ".join(grid.names)}: '
             f'{len(front.members)} designs on the front; {front.designs} designs, '
             f'{front.evaluations} evaluations in {front.seconds:.3f} s'
             + (' (cancelled)' if front.cancelled else ''),
             f'  {front.message}']
    if criterion_line is not None:
        lines.append(f'  {criterion_line}')
    if rows:
        if step > 1:
            lines.append(f'  every {step}th member, in front order')
        lines.append(format_table(header, rows))
    lines.append(f'hypervolume {front.hypervolume:.6g} from the reference point '
                 f'{vector_text(front.reference_point)} [{objectives}]')
    if front.extra.get('hypervolume_ratio') is not None:
        lines.append(f"  the exact grid front's: {front.extra['grid_hypervolume']:.6g} "
                     f"({front.extra['grid_front_size']} designs); ratio "
                     f"{front.extra['hypervolume_ratio']:.4f}")
    for name, member in named_members(front).items():
        lines.append(f'{name}: xi = {vector_text(member.xi_full)} '
                     f'[{" ".join(parameter_names)}], '
                     f'tau_max {member.tau_max:.2f} {unit}, moving_mass '
                     f'{member.moving_mass:.3f} kg, min_margin {member.min_margin:.4f}, '
                     f'feasible: {yes_no(member.feasible)}')
    return '\n'.join(lines)
