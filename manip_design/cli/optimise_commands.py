"""Commands of the design optimisation: optimise, table.

With --json each command prints one JSON object; without it, aligned tables with units.
Lengths in m, angles in rad, torques in N m.
"""

from __future__ import annotations

import argparse
import contextlib
from dataclasses import replace
import signal
import sys
import threading
import time
from typing import Any, Iterator

from . import mechanism_commands
from .common import (
    add_criterion_options, add_design_options, criterion_title, design_names, emit,
    finite_float, format_table, NO_VALUE, params_from_args, uses_generic_path, vector_text,
    yes_no)
from ..errors import ParameterError
from ..model.params import DESIGN_NAMES, ModelParams
from ..optimise import (
    Bounds, DesignGrid, load_optimise_config, Method, optimise, OptimiseConfig, table3)
from ..optimise.distributed import ClusterSpec, DEFAULT_CONNECT_TIMEOUT_S, SweepCluster
from ..optimise.results import LOCAL_METHODS

# Seconds between two progress lines of --progress.
PROGRESS_INTERVAL_S = 0.5
# The shell's code for a run ended by Ctrl-C; the best design so far is printed first.
INTERRUPTED_EXIT_CODE = 130


def register(subparsers: Any) -> None:
    """Add this module's commands to the manip-design parser."""
    parser = subparsers.add_parser(
        'optimise', help='optimise the design: grid search, local refinement or both',
        description='Optimise the design xi for the worst-case torque bound over the '
                    'workspace (max-min of J, section 5 of the report).',
        epilog='--json keys: method; names; xi (the optimised parameters, in the order '
               'L1 L2 L3 l alpha); xi_full; min_J (1/(N m)); tau_max (N m); feasible; '
               'min_margin; evaluations; seconds; cancelled; message; stages; designs (the '
               'shortlist of brute force and culling: [{rank, index, xi, xi_full, min_J, '
               'tau_max, feasible, min_margin}]); criterion; grid')
    parser.add_argument('--method', choices=[method.value for method in Method],
                        default=Method.PIPELINE.value,
                        help='brute: Algorithm 1; culling: Algorithm 2; nelder-mead: '
                             'Algorithm 3; epigraph: SLSQP on the epigraph form; the local '
                             'methods start from the design (--xi); pipeline: culling, then '
                             'the local method of --local from the grid optimum (default)')
    parser.add_argument('--local', choices=[method.value for method in LOCAL_METHODS],
                        help='local method of the pipeline (default: from the config)')
    parser.add_argument('--bounds', choices=[bounds.value for bounds in Bounds],
                        help='bounds of the local methods: grid (the grid box) or none '
                             '(default: from the config)')
    parser.add_argument('--top', type=int, metavar='K',
                        help='brute force and culling return the K best designs, ranked as '
                             'brute force ranks them (default: from the config, 1)')
    parser.add_argument('--progress', action='store_true',
                        help='print progress lines on stderr')
    _add_cluster_options(parser)
    add_common_options(parser)
    parser.set_defaults(handler=_run_optimise)

    parser = subparsers.add_parser(
        'table', help="the report's Table 3, recomputed",
        description="Recompute the report's Table 3 (nominal design, grid optimum, local "
                    "optima) and show the report's printed values beside it, for comparison.",
        epilog='--json keys: rows = [{label, xi, xi_full, min_J, tau_max, feasible, '
               'min_margin, evaluations, seconds, cancelled, report}], where report holds '
               "the report's printed {xi, min_J, tau_max, evaluations, seconds, note} or "
               'null; note. A declared mechanism (--mechanism): its rows nominal, brute '
               "force, culling and Nelder-Mead over its file's grid, report null")
    add_common_options(parser)
    parser.set_defaults(handler=_run_table)


def _add_cluster_options(parser):
    cluster = parser.add_argument_group(
        'Dask cluster', 'brute force runs its tasks on a Dask cluster (dask.distributed) '
                        'instead of in this process, with the same result; culling and '
                        'the local methods stay serial')
    where = cluster.add_mutually_exclusive_group()
    where.add_argument('--workers', type=worker_count, metavar='N',
                       help='start a local cluster of N worker processes on this machine '
                            '(loopback only)')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='use the running cluster of this scheduler')
    cluster.add_argument('--scheduler-timeout', type=finite_float, metavar='S',
                         default=DEFAULT_CONNECT_TIMEOUT_S,
                         help='how long to wait for the scheduler and its first worker '
                              f'(s, default {DEFAULT_CONNECT_TIMEOUT_S:g})')


def worker_count(text: str) -> int:
    """Parse a number of workers, a whole number >= 1 (argparse type)."""
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a whole number: {text!r}') from None
    if count < 1:
        raise argparse.ArgumentTypeError(f'at least 1 worker, got {count}')
    return count


def _cluster_spec(args):
    """Return the ClusterSpec of --workers or --scheduler, or None (run in this process)."""
    if args.workers is None and args.scheduler is None:
        return None
    if Method(args.method) is not Method.BRUTE:
        raise ParameterError(f'--workers and --scheduler apply to --method brute only; '
                             f'{args.method} runs in this process')
    return ClusterSpec(workers=args.workers or 0, scheduler=args.scheduler or '',
                       connect_timeout_s=args.scheduler_timeout)


@contextlib.contextmanager
def _sweep_cluster(spec):
    """Yield the SweepCluster of `spec`, closed afterwards; None for no spec."""
    if spec is None:
        yield None
        return
    with SweepCluster(spec) as cluster:
        yield cluster


def add_common_options(parser: argparse.ArgumentParser) -> None:
    """Add the options every optimisation command takes (output, config, criterion, grid)."""
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--config', metavar='FILE.yaml',
                        help='YAML file overriding the packaged config/optimise.yaml')
    add_design_options(parser)
    add_criterion_options(parser)
    grid = parser.add_argument_group(
        'grid', 'the design grid of eq. (69); one value for every optimised parameter, or one '
                'per optimised parameter in the order L1 L2 L3 l alpha; parameters not '
                'optimised keep the design (--xi)')
    grid.add_argument('--optimise', nargs='+', choices=design_names(), metavar='NAME',
                      help='the optimised parameters, from L1 L2 L3 l alpha '
                           '(default: from the config)')
    grid.add_argument('--center', nargs='+', type=finite_float, metavar='V',
                      help='grid centre xi_C (m, rad; default: from the config)')
    grid.add_argument('--step', nargs='+', type=finite_float, metavar='V',
                      help='grid step (m, rad; default: from the config)')
    grid.add_argument('--count', nargs='+', type=int, metavar='N',
                      help='number of values, odd, centred on xi_C (default: from the config)')
    grid.add_argument('--n-min', nargs='+', type=int, metavar='N',
                      help='values below the centre (instead of --count)')
    grid.add_argument('--n-max', nargs='+', type=int, metavar='N',
                      help='values above the centre (instead of --count)')


def optimisation_setup(
        args: argparse.Namespace) -> tuple[ModelParams, OptimiseConfig, DesignGrid]:
    """Return (params, config, grid) that the options select."""
    params = params_from_args(args)
    config = load_optimise_config(args.config)
    _require_design_order(args)
    grid = config.grid.grid(params.design.xi, optimise=args.optimise, center=args.center,
                            step=args.step, n_min=args.n_min, n_max=args.n_max,
                            count=args.count)
    return params, config, grid


def _require_design_order(args):
    # Per-parameter values follow the order L1 L2 L3 l alpha; names listed in another order
    # would silently pair values with the wrong parameters.
    if args.optimise is None or list(args.optimise) == sorted(args.optimise,
                                                              key=DESIGN_NAMES.index):
        return
    per_parameter = [option for option in ('center', 'step', 'n_min', 'n_max', 'count')
                     if getattr(args, option) is not None and len(getattr(args, option)) > 1]
    if per_parameter:
        raise ParameterError(
            f'--optimise {" ".join(args.optimise)}: list the names in the order '
            f'{" ".join(DESIGN_NAMES)} when giving --{per_parameter[0].replace("_", "-")} '
            'one value per parameter')


def _run_optimise(args):
    if uses_generic_path(args):
        with interrupt_requests() as interrupted:
            return mechanism_commands.run_optimise(
                args, _progress_printer() if args.progress else None, interrupted.is_set)
    params, config, grid = optimisation_setup(args)
    config = _with_local_options(config, args)
    on_progress = _progress_printer() if args.progress else None
    with _sweep_cluster(_cluster_spec(args)) as cluster, interrupt_requests() as interrupted:
        result = optimise(args.method, grid, params, config, on_progress=on_progress,
                          should_stop=interrupted.is_set, cluster=cluster)
    payload = result.as_dict()
    payload['grid'] = grid_payload(grid)
    emit(args, payload, _result_text(result, grid, params))
    return INTERRUPTED_EXIT_CODE if result.cancelled else 0


@contextlib.contextmanager
def interrupt_requests() -> Iterator[threading.Event]:
    """Turn Ctrl-C into a stop request: the run ends with the best design so far."""
    interrupted = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: interrupted.set())
    try:
        yield interrupted
    finally:
        signal.signal(signal.SIGINT, previous)


def _with_local_options(config, args):
    if args.top is not None:
        config = replace(config, search=replace(config.search, top=args.top))
    if args.local is not None:
        config = replace(config, pipeline_local=Method(args.local))
    if args.bounds is not None:
        bounds = Bounds(args.bounds)
        config = replace(config, nelder_mead=replace(config.nelder_mead, bounds=bounds),
                         epigraph=replace(config.epigraph, bounds=bounds))
    return config


def _progress_printer():
    last = [-PROGRESS_INTERVAL_S]

    def on_progress(progress):
        now = time.monotonic()
        if now - last[0] < PROGRESS_INTERVAL_S:
            return
        last[0] = now
        print(f'[{progress.phase.value}] evaluations {progress.evaluations}, best tau_max '
              f'{progress.tau_max:.2f} N m at {vector_text(progress.best_xi)}', file=sys.stderr)

    return on_progress


def grid_payload(grid: DesignGrid) -> dict[str, Any]:
    """Return the grid of eq. (69) as the --json output gives it."""
    return {'names': grid.names, 'center': grid.center, 'step': grid.step,
            'n_min': grid.n_min, 'n_max': grid.n_max, 'shape': grid.shape, 'size': grid.size}


def _result_text(result, grid, params):
    names = ' '.join(grid.names)
    stages = result.stages or (result,)
    unit = params.criterion.name.unit
    header = ('method', f'xi [{names}]', f'tau_max ({unit})', f'min_J (1/({unit}))',
              'feasible', 'min margin', 'evaluations', 'time (s)')
    rows = [(stage.method.value, vector_text(stage.xi), f'{stage.tau_max:.2f}',
             f'{stage.min_J:.4e}', yes_no(stage.feasible), f'{stage.min_margin:.2e}',
             str(stage.evaluations), f'{stage.seconds:.3f}') for stage in stages]
    lines = [
        f'optimise ({result.method.value}) over {names}: grid of {grid.size} designs '
        f'({" x ".join(map(str, grid.shape))}), box {vector_text(grid.lower)} .. '
        f'{vector_text(grid.upper)}',
        format_table(header, rows),
        f'result: xi = {vector_text(result.xi_full)} [L1 L2 L3 l alpha], '
        f'tau_max = 1/min_J = {result.tau_max:.2f} {unit}, feasible: '
        f'{yes_no(result.feasible)}, {result.evaluations} evaluations in '
        f'{result.seconds:.3f} s' + (' (cancelled)' if result.cancelled else ''),
        f'  {result.message}',
    ]
    if not params.criterion.is_report_criterion:
        lines.insert(1, f'  {criterion_title(params.criterion)}')
    if len(result.designs) > 1:
        lines += [f'The {len(result.designs)} best designs of the grid search, ranked as brute '
                  'force ranks them', format_table(
                      ('rank', f'xi [{names}]', f'tau_max ({unit})', 'feasible', 'grid index'),
                      [(str(entry.rank), vector_text(entry.xi), f'{entry.tau_max:.2f}',
                        yes_no(entry.feasible), str(entry.index)) for entry in result.designs])]
    return '\n'.join(lines)


def _run_table(args):
    if uses_generic_path(args):
        return mechanism_commands.run_table(args)
    params, config, grid = optimisation_setup(args)
    rows = table3(grid, params, config)
    payload = {
        'rows': [_row_payload(row) for row in rows],
        'note': "report = the report's printed values (section 6), for comparison only",
        'criterion': params.criterion.describe(),
    }
    emit(args, payload, _table_text(rows, grid, params))


def _row_payload(row):
    reported = row.reported
    return {
        'label': row.label, 'xi': row.xi, 'xi_full': row.xi_full, **row.summary.as_dict(),
        'evaluations': row.evaluations, 'seconds': row.seconds, 'cancelled': row.cancelled,
        'report': None if reported is None else {
            'xi': reported.xi, 'min_J': reported.min_J, 'tau_max': reported.tau_max,
            'evaluations': reported.evaluations, 'seconds': reported.seconds,
            'note': reported.note},
    }


def _table_text(rows, grid, params):
    names = ' '.join(grid.names)
    unit = params.criterion.name.unit
    header = ('', f'xi [{names}]', f'min_J (1/({unit}))', f'tau_max ({unit})', 'feasible',
              'evaluations', 'time (s)')
    computed = [(row.label, vector_text(row.xi), f'{row.min_J:.4e}', f'{row.tau_max:.2f}',
                 yes_no(row.feasible), str(row.evaluations), f'{row.seconds:.3f}')
                for row in rows]
    printed = [(row.label, vector_text(row.reported.xi), f'{row.reported.min_J:.3e}',
                f'{row.reported.tau_max:.1f}', _optional(row.reported.evaluations),
                _optional(row.reported.seconds), row.reported.note)
               for row in rows if row.reported is not None]
    report_header = ('', 'xi [L1 L2 L3 alpha]', 'min_J (1/(N m))', 'tau_max (N m)',
                     'evaluations', 'time (s)', '')
    lines = [f'Table 3 recomputed (grid of {grid.size} designs over {names})',
             format_table(header, computed)]
    if not params.criterion.is_report_criterion:
        lines.insert(1, f"  {criterion_title(params.criterion)}; the report's printed values "
                        'belong to its own criterion and are not shown')
    if printed:
        lines += ['', "The report's printed values, for comparison only (Matlab, 5 ms per "
                  'evaluation)', format_table(report_header, printed, align='lrrrrrl')]
    return '\n'.join(lines)


def _optional(value):
    return NO_VALUE if value is None else f'{value:g}'
