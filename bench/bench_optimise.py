"""Benchmark of the design optimisation beside the report's figures, and how it scales.

Prints three tables and writes bench/results/optimise.json:

1. The report's problem (L1 L2 L3 alpha, step 0.02, 11 values each): brute force and culling
   with the grid kernel (criteria/grid_kernel.py) and with the baseline, the criterion of
   criteria/criterion.py (point_values) that the searches used before, in the same run; the
   local methods; the report's 54.9 min (estimated at 5 ms per evaluation), 138 s and 27754
   evaluations beside them.
2. Scaling: finer grids over the same box (steps 0.02, 0.01, 0.005) and the 5-parameter
   problem (l too, steps 0.02, 0.01 and 0.0075, the last a brute force of more than 20 s in
   one process): evaluations, time and peak RSS of brute force in one
   process and on a local Dask cluster of 2 worker processes, and of culling (with the
   baseline kernel too). Each run has a process of its own, so that its peak RSS is its own;
   the Dask runs are timed from the first task submitted (the cluster is started first) and
   report the client's peak RSS and the largest worker's.
3. The speed-up of 2 workers over one process and an extrapolation to a cluster of 64.
4. Criteria: brute force and culling on the report's grid for the criteria of the family,
   all through the grid kernel, with F = 0, F = [0, -200] N and the payload set [0, 50, 80]
   kg, each brute force's time as a ratio to the torque bound's (F = 0, one payload) in the
   same run, beside the issue's targets (worst-case <= 2x, path-peak <= 10x, a payload set
   of 3 <= 3x, F != 0 <= 1.2x), and worst-case and path-peak once through the general path
   (criteria/criterion.py) for comparison.
5. Mechanisms as data (bench_mechanisms.py's tables): the five-bar's brute force through the
   generic path over its grid of 14641 designs beside the grid kernel's on the pallet
   loader's 14641 (CPU time, best of 3, alternating; the issue's target: within 10x), the
   pallet loader's own brute force through the generic path once, and the microseconds per
   evaluation of each path, the pallet loader's generic path beside its closed forms.

--skip-largest leaves out the brute force on the three largest grids (4 parameters at step
0.005, 5 parameters at 0.01 and 0.0075), which take most of the time (the full run: about 5
minutes on 2 cores). --criteria-only runs the fourth table alone (about 1 minute) and writes
bench/results/optimise_criteria.json instead; --mechanisms-only the fifth (about 30 s),
bench/results/optimise_mechanisms.json.

Run with the project's interpreter: python bench/bench_optimise.py [--skip-largest]
[--criteria-only] [--mechanisms-only]
"""

import argparse
from dataclasses import replace
import json
import math
import os
from pathlib import Path
import platform
import resource
import statistics
import subprocess
import sys
import time

# Elementwise numpy runs on one core anyway; keep any BLAS from spreading out too.
os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import bench_mechanisms  # noqa: E402  (this script's directory)
import numpy as np  # noqa: E402
import scipy  # noqa: E402

from manip_design.model.criterion_settings import CriterionName  # noqa: E402
from manip_design.model.params import load_params  # noqa: E402
from manip_design.optimise import (brute_force, CriterionMatrix, cull,  # noqa: E402
                                   load_optimise_config, optimise_brute_force,
                                   optimise_culling, refine_epigraph, refine_nelder_mead,
                                   REPORTED)
from manip_design.optimise.distributed import (ClusterSpec, SweepCluster,  # noqa: E402
                                               task_ranges)
from manip_design.optimise.grid_matrix import GridMatrix  # noqa: E402
from manip_design.optimise.settings import Bounds  # noqa: E402

RESULTS = Path(__file__).resolve().parent / 'results' / 'optimise.json'
CRITERIA_RESULTS = RESULTS.with_name('optimise_criteria.json')
MECHANISMS_RESULTS = RESULTS.with_name('optimise_mechanisms.json')
# The target: the five-bar's generic brute force within this many times the grid
# kernel's on the pallet loader's grid of the same size.
GENERIC_RATIO_TARGET = 10.0
REPEATS = 5
LOCAL_WORKERS = 2
# The worker count the written extrapolation is for.
CLUSTER_WORKERS = 64
# Targets of the issue: the grid kernel against the baseline on the report's grid, and 2
# workers against one process on a run of at least SPEED_UP_MIN_S.
KERNEL_SPEED_UP_TARGET = 3.0
WORKER_SPEED_UP_TARGET = 1.6
SPEED_UP_MIN_S = 20.0
# The report's Nelder-Mead point, as printed (N m): the target the epigraph method must beat.
REPORT_NELDER_MEAD_TAU = REPORTED['nelder-mead'].tau_max
FORCE_N = (0.0, -200.0)
PAYLOADS_KG = (0.0, 50.0, 80.0)
CRITERION_CASES = (
    # (criterion, end-effector force F (N), payload set (kg), the target ratio to
    # the first row: each one change from the report's criterion)
    (CriterionName.TORQUE_BOUND, (0.0, 0.0), (), None),
    (CriterionName.TORQUE_BOUND, FORCE_N, (), 1.2),
    (CriterionName.TORQUE_BOUND, (0.0, 0.0), PAYLOADS_KG, 3.0),
    (CriterionName.WORST_CASE, (0.0, 0.0), (), 2.0),
    (CriterionName.WORST_CASE, FORCE_N, (), None),
    (CriterionName.WORST_CASE, (0.0, 0.0), PAYLOADS_KG, None),
    (CriterionName.STATIC, (0.0, 0.0), (), None),
    (CriterionName.EFFORT, (0.0, 0.0), (), None),
    (CriterionName.PATH_PEAK, (0.0, 0.0), (), 10.0),
    (CriterionName.PATH_PEAK, FORCE_N, (), None),
    (CriterionName.PATH_PEAK, (0.0, 0.0), PAYLOADS_KG, None),
    (CriterionName.PATH_RMS, (0.0, 0.0), (), None),
)
# Criteria also timed through the general path, for comparison (one brute force each).
GENERAL_PATH_CASES = (CriterionName.WORST_CASE, CriterionName.PATH_PEAK)
CRITERIA_ROUNDS = 5
SCALING_CASES = (
    # (label, optimised parameters, step, values each side of the centre, largest)
    ('4 params, step 0.02', ('L1', 'L2', 'L3', 'alpha'), 0.02, 5, False),
    ('4 params, step 0.01', ('L1', 'L2', 'L3', 'alpha'), 0.01, 10, False),
    ('4 params, step 0.005', ('L1', 'L2', 'L3', 'alpha'), 0.005, 20, True),
    ('5 params, step 0.02', ('L1', 'L2', 'L3', 'l', 'alpha'), 0.02, 5, False),
    ('5 params, step 0.01', ('L1', 'L2', 'L3', 'l', 'alpha'), 0.01, 10, True),
    # A brute force of more than SPEED_UP_MIN_S in one process, for the speed-up of workers.
    ('5 params, step 0.0075', ('L1', 'L2', 'L3', 'l', 'alpha'), 0.0075, 13, True),
)
RUN_KINDS = ('brute', f'brute-{LOCAL_WORKERS}-workers', 'culling', 'culling-baseline')


def timed(function, repeats=REPEATS):
    """Return (last result, median seconds) of `repeats` calls of function()."""
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        seconds.append(time.perf_counter() - started)
    return result, statistics.median(seconds)


def report_problem(params, config):
    """Benchmark the kernels and every method on the report's problem; return the rows."""
    grid = config.grid.grid(params.design.xi)
    chunk = config.search.chunk_evaluations
    rows = []
    for kernel, matrix in (('grid kernel', lambda: GridMatrix(grid, params)),
                           ('baseline', lambda: CriterionMatrix(grid, params))):
        brute, brute_s = timed(lambda: brute_force(matrix(), chunk))
        culling, culling_s = timed(lambda: cull(matrix(), grid.center_index, chunk))
        rows.append(_search_row(f'brute force (Algorithm 1), {kernel}', grid, brute, brute_s,
                                REPORTED['brute force']))
        rows.append(_search_row(f'culling (Algorithm 2), {kernel}', grid, culling, culling_s,
                                REPORTED['culling']))
    start = grid.designs(rows[1]['index'])
    nelder_mead, nelder_mead_s = timed(
        lambda: refine_nelder_mead(grid, params, start, config.nelder_mead))
    rows.append(_result_row('Nelder-Mead from the grid optimum', nelder_mead, nelder_mead_s,
                            REPORTED['nelder-mead']))
    for bounds in (Bounds.GRID, Bounds.NONE):
        settings = replace(config.epigraph, bounds=bounds)
        result, seconds = timed(lambda: refine_epigraph(grid, params, start, settings))
        rows.append(_result_row(f'epigraph SLSQP, bounds {bounds.value}', result, seconds,
                                None))
    return grid, rows


def _search_row(label, grid, search, seconds, reported):
    return {
        'label': label, 'index': search.index, 'xi': grid.optimised_values(search.index).tolist(),
        'tau_max': 1.0 / search.min_J, 'min_J': search.min_J, 'feasible': None,
        'evaluations': search.evaluations, 'seconds': seconds,
        'report': _reported(reported),
    }


def _result_row(label, result, seconds, reported):
    return {
        'label': label, 'xi': list(result.xi), 'tau_max': result.tau_max,
        'min_J': result.min_J, 'feasible': result.feasible,
        'evaluations': result.evaluations, 'seconds': seconds,
        'report': _reported(reported),
    }


def _reported(reported):
    if reported is None:
        return None
    return {'xi': list(reported.xi), 'tau_max': reported.tau_max,
            'evaluations': reported.evaluations, 'seconds': reported.seconds,
            'note': reported.note}


def scaling_grid(params, config, label):
    """Return the DesignGrid of the scaling case `label`."""
    _, names, step, half, _ = next(case for case in SCALING_CASES if case[0] == label)
    return config.grid.grid(params.design.xi, optimise=names, step=step, count=2 * half + 1)


def measure(kind, label):
    """Run one search of `kind` on scaling case `label` in this process; return its figures."""
    params, config = load_params(), load_optimise_config()
    grid = scaling_grid(params, config, label)
    chunk = config.search.chunk_evaluations
    figures = {}
    cpu_started = _cpu_seconds()
    if kind == 'brute':
        started = time.perf_counter()
        search = brute_force(GridMatrix(grid, params), chunk)
    elif kind == f'brute-{LOCAL_WORKERS}-workers':
        started = time.perf_counter()
        with SweepCluster(ClusterSpec(workers=LOCAL_WORKERS)) as cluster:
            figures['start_seconds'] = time.perf_counter() - started
            workers_started = sum(cluster.client.run(_cpu_seconds).values())
            cpu_started = _cpu_seconds()
            started = time.perf_counter()
            search = cluster.search(grid, params, chunk)
            seconds = time.perf_counter() - started
            figures['worker_cpu_seconds'] = (sum(cluster.client.run(_cpu_seconds).values())
                                             - workers_started)
            figures['worker_peak_rss_mb'] = max(cluster.client.run(_peak_rss_mb).values())
        figures['seconds'] = seconds
    elif kind == 'culling':
        started = time.perf_counter()
        search = cull(GridMatrix(grid, params), grid.center_index, chunk)
    else:
        started = time.perf_counter()
        search = cull(CriterionMatrix(grid, params), grid.center_index, chunk)
    figures.setdefault('seconds', time.perf_counter() - started)
    figures['cpu_seconds'] = _cpu_seconds() - cpu_started
    figures.update(index=search.index, min_J=search.min_J, evaluations=search.evaluations,
                   peak_rss_mb=_peak_rss_mb())
    return figures


def _cpu_seconds():
    """Return the CPU time this process has used, user and system (s)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _measure_apart(kind, label):
    """Run `measure` in a process of its own; return its figures."""
    output = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), '--measure', kind, label],
        check=True, capture_output=True, text=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def scaling(params, config, skip_largest):
    """Measure every scaling case; return the rows."""
    rows = []
    for label, names, step, _, largest in SCALING_CASES:
        grid = scaling_grid(params, config, label)
        row = {'label': label, 'names': list(names), 'step': step, 'designs': grid.size,
               'brute_evaluations': grid.size * 45, 'runs': {}}
        for kind in RUN_KINDS:
            if largest and skip_largest and kind.startswith('brute'):
                continue
            row['runs'][kind] = _measure_apart(kind, label)
            print(f'  measured {label}: {kind}', file=sys.stderr)
        runs = row['runs']
        answers = {(run['index'], run['min_J']) for run in runs.values()}
        row['same_optimum'] = len(answers) == 1
        row['tau_max'] = 1.0 / runs['culling']['min_J']
        row['optimum'] = grid.optimised_values(runs['culling']['index']).tolist()
        row['culling_fraction'] = runs['culling']['evaluations'] / row['brute_evaluations']
        if 'brute' in runs:
            workers = runs[f'brute-{LOCAL_WORKERS}-workers']
            row['worker_speed_up'] = runs['brute']['seconds'] / workers['seconds']
            # The CPU time of the same work in one process over that of the workers: what
            # the machine's other load does not change, and bounds the speed-up on idle cores.
            row['worker_cpu_efficiency'] = (runs['brute']['cpu_seconds']
                                            / workers['worker_cpu_seconds'])
        row['culling_speed_up'] = (runs['culling-baseline']['seconds']
                                   / runs['culling']['seconds'])
        rows.append(row)
    return rows


def extrapolation(rows):
    """Return the estimated brute-force times on CLUSTER_WORKERS workers, per scaling row.

    Each worker works at the CPU efficiency measured on the 2-worker runs (the CPU time of
    the work in one process over the workers' CPU time, which the machine's other load does
    not change, unlike their wall time); every task also waits for the scheduler, about 1 ms,
    and the last round of tasks may leave workers idle: t = ceil(tasks / workers) * (task
    time + 1 ms), with the tasks of a 64-worker run (at least 4 per worker).
    """
    estimates = []
    for row in rows:
        runs = row['runs']
        if 'brute' not in runs:
            continue
        serial = runs['brute']['seconds']
        efficiency = min(1.0, row['worker_cpu_efficiency'])
        tasks = len(task_ranges(row['designs'], 45, ClusterSpec(workers=1).task_evaluations,
                                CLUSTER_WORKERS))
        task_s = serial / tasks / efficiency
        rounds = math.ceil(tasks / CLUSTER_WORKERS)
        estimates.append({'label': row['label'], 'serial_seconds': serial, 'tasks': tasks,
                          'efficiency': efficiency,
                          'seconds': rounds * (task_s + 1e-3),
                          'seconds_if_100x': math.ceil(100 * tasks / CLUSTER_WORKERS)
                          * (task_s + 1e-3)})
    return estimates


def criteria(params, config):
    """Benchmark brute force and culling on the report's grid per criterion; return the rows.

    The cases run in turns, CRITERIA_ROUNDS times, and each keeps its fastest run. The
    ratios and the cost per evaluation are of the CPU time (the kernel is single-threaded):
    on a shared machine the others' load stretches the wall time of long runs more than
    that of short ones (a short run fits in a time slice), not the CPU time.
    """
    grid = config.grid.grid(params.design.xi)
    chunk = config.search.chunk_evaluations
    cases = [replace(params, criterion=replace(params.criterion, name=name, force=force,
                                               payloads=payloads))
             for name, force, payloads, _ in CRITERION_CASES]
    brute_s, brute_cpu_s, culling_s = ([math.inf] * len(cases) for _ in range(3))
    results = [None] * len(cases)
    for _ in range(CRITERIA_ROUNDS):
        for k, run_params in enumerate(cases):
            cpu_started = time.process_time()
            brute, seconds = timed(lambda: optimise_brute_force(grid, run_params, chunk), 1)
            brute_cpu_s[k] = min(brute_cpu_s[k], time.process_time() - cpu_started)
            brute_s[k] = min(brute_s[k], seconds)
            culling, seconds = timed(lambda: optimise_culling(grid, run_params, chunk), 1)
            culling_s[k] = min(culling_s[k], seconds)
            results[k] = (brute, culling)
    rows = []
    for k, ((name, force, payloads, target), (brute, culling)) in enumerate(
            zip(CRITERION_CASES, results)):
        row = {
            'criterion': name.value, 'force': list(force), 'payloads': list(payloads),
            'points': brute.evaluations // grid.size, 'brute_evaluations': brute.evaluations,
            'brute_seconds': brute_s[k], 'culling_evaluations': culling.evaluations,
            'culling_seconds': culling_s[k],
            'culling_fraction': culling.evaluations / brute.evaluations,
            'same_optimum': (brute.xi, brute.min_J) == (culling.xi, culling.min_J),
            'optimum': list(culling.xi), 'tau_max': culling.tau_max, 'unit': name.unit,
            'brute_cpu_seconds': brute_cpu_s[k],
            'us_per_evaluation': 1e6 * brute_cpu_s[k] / brute.evaluations,
            'ratio': brute_cpu_s[k] / brute_cpu_s[0], 'target_ratio': target}
        if name in GENERAL_PATH_CASES and force == (0.0, 0.0) and not payloads:
            general, general_s = timed(
                lambda: brute_force(CriterionMatrix(grid, cases[k]), chunk), 1)
            row['general_path_brute_seconds'] = general_s
            row['general_path_same_optimum'] = (
                (tuple(grid.optimised_values(general.index).tolist()), general.min_J)
                == (brute.xi, brute.min_J))
        rows.append(row)
    return rows


def format_criteria(rows):
    """Return the criteria table as text."""
    header = ('criterion', 'F (N)', 'payloads (kg)', 'points', 'brute evals',
              'brute time (s)', 'brute CPU (s)', 'ratio (target)', 'us/eval',
              'general path (s)',
              'culling evals', 'culling %', 'culling time (s)', 'same optimum', 'optimum',
              'tau_max')
    lines = [header]
    for row in rows:
        target = row['target_ratio']
        lines.append((
            row['criterion'], _numbers(row['force']), _numbers(row['payloads']) or '-',
            str(row['points']), str(row['brute_evaluations']), f'{row["brute_seconds"]:.3f}',
            f'{row["brute_cpu_seconds"]:.3f}',
            f'{row["ratio"]:.2f}x' + (f' (<= {target:g}x)' if target else ''),
            f'{row["us_per_evaluation"]:.3f}',
            _optional_seconds(row.get('general_path_brute_seconds')),
            str(row['culling_evaluations']), f'{100 * row["culling_fraction"]:.2f}',
            f'{row["culling_seconds"]:.3f}', 'yes' if row['same_optimum'] else 'NO',
            _vector(row['optimum']), f'{row["tau_max"]:.2f} {row["unit"]}'))
    return _columns(lines)


def _numbers(values):
    return '[' + ' '.join(f'{value:g}' for value in values) + ']' if values else ''


def _optional_seconds(value):
    return '-' if value is None else f'{value:.3f}'


def criteria_targets(rows):
    """Return {target name: met} for the criteria table's ratios and optima."""
    targets = {}
    for row in rows:
        if row['target_ratio'] is not None:
            case = (f'{row["criterion"]}_F_{_numbers(row["force"])}'
                    f'_payloads_{_numbers(row["payloads"]) or "none"}')
            targets[f'{case}_at_most_{row["target_ratio"]:g}x'] = (
                row['ratio'] <= row['target_ratio'])
    targets['brute_force_and_culling_agree_for_every_criterion'] = all(
        row['same_optimum'] for row in rows)
    targets['general_path_agrees'] = all(
        row.get('general_path_same_optimum', True) for row in rows)
    return targets


def format_report(rows):
    """Return the first table as text."""
    header = ('method', 'xi', 'tau_max (N m)', 'evaluations', 'time (s)',
              'report: tau_max', 'evaluations', 'time (s)')
    lines = [header]
    for row in rows:
        reported = row['report'] or {}
        lines.append((
            row['label'], _vector(row['xi']), f'{row["tau_max"]:.2f}', str(row['evaluations']),
            f'{row["seconds"]:.4f}',
            f'{reported["tau_max"]:.1f}' if reported else '-',
            _optional(reported.get('evaluations')), _optional(reported.get('seconds')),
        ))
    return _columns(lines)


def format_scaling(rows):
    """Return the scaling table as text."""
    header = ('grid', 'designs', 'evaluations', 'run', 'time (s)', 'peak RSS (MB)',
              'speed-up', 'optimum', 'tau_max (N m)')
    lines = [header]
    for row in rows:
        for kind, run in row['runs'].items():
            rss = f'{run["peak_rss_mb"]:.0f}'
            if 'worker_peak_rss_mb' in run:
                rss += f' + {LOCAL_WORKERS} x {run["worker_peak_rss_mb"]:.0f}'
            speed_up = ''
            if kind.startswith('brute-') and 'worker_speed_up' in row:
                speed_up = (f'{row["worker_speed_up"]:.2f}x (CPU efficiency '
                            f'{row["worker_cpu_efficiency"]:.2f})')
            elif kind == 'culling':
                speed_up = f'{row["culling_speed_up"]:.2f}x'
            first = kind == next(iter(row['runs']))
            lines.append((
                row['label'] if first else '', str(row['designs']) if first else '',
                str(run['evaluations']), kind, f'{run["seconds"]:.2f}', rss, speed_up,
                (_vector(row['optimum']) + ('' if row['same_optimum'] else ' DIFFER'))
                if first else '', f'{row["tau_max"]:.2f}' if first else ''))
    return _columns(lines)


def format_extrapolation(estimates):
    """Return the extrapolation to CLUSTER_WORKERS workers as text."""
    header = ('grid', 'one process (s)', 'tasks', 'CPU efficiency',
              f'{CLUSTER_WORKERS} workers (s)',
              f'100x the work, {CLUSTER_WORKERS} workers (s)')
    lines = [header] + [(e['label'], f'{e["serial_seconds"]:.2f}', str(e['tasks']),
                         f'{e["efficiency"]:.2f}', f'{e["seconds"]:.2f}',
                         f'{e["seconds_if_100x"]:.1f}') for e in estimates]
    return _columns(lines)


def _columns(lines):
    widths = [max(len(line[k]) for line in lines) for k in range(len(lines[0]))]
    return '\n'.join('  '.join(cell.ljust(width) if k == 0 else cell.rjust(width)
                               for k, (cell, width) in enumerate(zip(line, widths)))
                     for line in lines)


def _vector(values):
    return '[' + ' '.join(f'{value:.4f}' for value in values) + ']'


def _optional(value):
    return '-' if value is None else f'{value:g}'


def _targets(rows, scaling_rows):
    brute, culling, brute_base, culling_base = rows[0], rows[1], rows[2], rows[3]
    long_runs = [row for row in scaling_rows if 'brute' in row['runs']
                 and row['runs']['brute']['seconds'] >= SPEED_UP_MIN_S]
    epigraph = rows[-1]
    return {
        f'grid_kernel_brute_force_{KERNEL_SPEED_UP_TARGET:g}x_faster':
            brute_base['seconds'] / brute['seconds'] >= KERNEL_SPEED_UP_TARGET,
        'same_optimum_value_and_evaluations_as_the_baseline': all(
            (new['index'], new['min_J'], new['evaluations'])
            == (old['index'], old['min_J'], old['evaluations'])
            for new, old in ((brute, brute_base), (culling, culling_base))),
        'culling_evaluations_at_most_27754':
            culling['evaluations'] <= REPORTED['culling'].evaluations,
        f'{LOCAL_WORKERS}_workers_{WORKER_SPEED_UP_TARGET:g}x_on_runs_of_{SPEED_UP_MIN_S:g}_s':
            all(row['worker_speed_up'] >= WORKER_SPEED_UP_TARGET for row in long_runs)
            if long_runs else None,
        # The same target on idle cores, from the CPU time: the machine may be shared.
        f'{LOCAL_WORKERS}_workers_cpu_efficiency_for_{WORKER_SPEED_UP_TARGET:g}x_on_idle_cores':
            all(LOCAL_WORKERS * row['worker_cpu_efficiency'] >= WORKER_SPEED_UP_TARGET
                for row in long_runs) if long_runs else None,
        'same_optimum_in_every_scaling_run': all(row['same_optimum'] for row in scaling_rows),
        'epigraph_beats_report_nelder_mead_653': epigraph['feasible']
        and epigraph['tau_max'] < REPORT_NELDER_MEAD_TAU,
    }


def main():
    """Run the benchmark, print the tables and write the JSON results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--skip-largest', action='store_true',
                        help='no brute force on the three largest grids')
    parser.add_argument('--criteria-only', action='store_true',
                        help='only the criteria table (written to optimise_criteria.json)')
    parser.add_argument('--mechanisms-only', action='store_true',
                        help='only the mechanisms table (written to optimise_mechanisms.json)')
    parser.add_argument('--measure', nargs=2, metavar=('KIND', 'GRID'),
                        help='internal: one run in this process, its figures as JSON')
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(*args.measure)))
        return
    params = load_params()
    config = load_optimise_config()
    started = time.perf_counter()
    load_before = os.getloadavg()
    if args.criteria_only:
        _criteria_only(params, config, started, load_before)
        return
    if args.mechanisms_only:
        _mechanisms_only(started, load_before)
        return
    grid, rows = report_problem(params, config)
    scaling_rows = scaling(params, config, args.skip_largest)
    estimates = extrapolation(scaling_rows)
    criteria_rows = criteria(params, config)
    mechanism_figures = bench_mechanisms.measure_all()
    targets = _targets(rows, scaling_rows)
    brute, brute_base = rows[0], rows[2]
    print(f"The report's problem: {grid.size} designs x 45 points, one core "
          f'(median of {REPEATS} runs)')
    print(format_report(rows))
    print(f'\nGrid kernel against the baseline in this run: brute force '
          f'{brute_base["seconds"] / brute["seconds"]:.1f}x faster '
          f'({brute["evaluations"] / brute["seconds"]:.3g} evaluations per second), culling '
          f'{rows[3]["seconds"] / rows[1]["seconds"]:.1f}x. The report ran Matlab at 5 ms per '
          'evaluation.')
    print('\nScaling: the same box (grid centre +- 0.1 m or rad), finer steps, and l too; '
          f'each run in a process of its own; speed-up: {LOCAL_WORKERS} workers over one '
          'process, culling over the baseline kernel')
    print(format_scaling(scaling_rows))
    print(f'\nExtrapolated to {CLUSTER_WORKERS} workers (each at the CPU efficiency of the '
          f'{LOCAL_WORKERS}-worker runs, 1 ms of scheduling per task)')
    print(format_extrapolation(estimates))
    _print_criteria(criteria_rows)
    targets.update(criteria_targets(criteria_rows))
    _print_mechanisms(mechanism_figures)
    targets.update(mechanisms_targets(mechanism_figures))
    _print_targets(targets)
    total_s = time.perf_counter() - started
    print(f'Total benchmark time: {total_s:.1f} s; load average before and after: '
          f'{load_before[0]:.2f}, {os.getloadavg()[0]:.2f}')
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        'machine': _machine(load_before),
        'report_problem': rows, 'scaling': scaling_rows, 'extrapolation': estimates,
        'criteria': criteria_rows, 'mechanisms': mechanism_figures, 'targets': targets,
        'total_seconds': total_s,
        'report_note': "report = the report's printed values, for comparison only",
    }, indent=2) + '\n', encoding='utf-8')
    print(f'Wrote {RESULTS.relative_to(Path(__file__).resolve().parents[1])}')


def _print_criteria(rows):
    print("\nCriteria on the report's grid, all through the grid kernel: brute force and "
          f'culling (the fastest of {CRITERIA_ROUNDS} runs each, the cases in turns), ratio: '
          "brute force CPU time over the torque bound's (first row); the path criteria evaluate "
          'the samples of the demo path; general path: one brute force through '
          'criterion.point_values')
    print(format_criteria(rows))


def mechanisms_targets(figures):
    """Return {target name: met} for the mechanisms table."""
    brute = figures['brute_force']
    five_bar = brute['five_bar_generic']
    return {
        f'five_bar_generic_brute_force_at_most_{GENERIC_RATIO_TARGET:g}x_the_kernel':
            brute['ratio'] <= GENERIC_RATIO_TARGET,
        # The README's structures row: the five-bar's optimum over its grid.
        'five_bar_optimum_252.16_at_0.38_0.70_0.38_0.70':
            round(five_bar['tau_max'], 2) == 252.16
            and [round(value, 2) for value in five_bar['xi']] == [0.38, 0.7, 0.38, 0.7],
        'pallet_loader_generic_finds_the_kernels_optimum':
            [round(value, 2) for value in brute['pallet_loader_generic']['xi']]
            == [round(value, 2) for value in brute['pallet_loader_kernel']['xi']],
    }


def _print_mechanisms(figures):
    print('\nMechanisms as data: the generic path beside the closed forms (as '
          'bench_mechanisms.py)')
    print(bench_mechanisms.format_tables(figures))


def _mechanisms_only(started, load_before):
    """Run and print the mechanisms table alone; write MECHANISMS_RESULTS."""
    figures = bench_mechanisms.measure_all()
    targets = mechanisms_targets(figures)
    _print_mechanisms(figures)
    _print_targets(targets)
    total_s = time.perf_counter() - started
    print(f'Total benchmark time: {total_s:.1f} s; load average before and after: '
          f'{load_before[0]:.2f}, {os.getloadavg()[0]:.2f}')
    MECHANISMS_RESULTS.parent.mkdir(parents=True, exist_ok=True)
    MECHANISMS_RESULTS.write_text(json.dumps({
        'machine': _machine(load_before), 'mechanisms': figures, 'targets': targets,
        'total_seconds': total_s}, indent=2) + '\n', encoding='utf-8')
    print(f'Wrote {MECHANISMS_RESULTS.relative_to(Path(__file__).resolve().parents[1])}')


def _print_targets(targets):
    print('\nTargets: ' + ', '.join(
        f'{name}: {"not measured" if met is None else "met" if met else "MISSED"}'
        for name, met in targets.items()))


def _criteria_only(params, config, started, load_before):
    """Run and print the criteria table alone; write CRITERIA_RESULTS."""
    rows = criteria(params, config)
    targets = criteria_targets(rows)
    _print_criteria(rows)
    _print_targets(targets)
    total_s = time.perf_counter() - started
    print(f'Total benchmark time: {total_s:.1f} s; load average before and after: '
          f'{load_before[0]:.2f}, {os.getloadavg()[0]:.2f}')
    CRITERIA_RESULTS.parent.mkdir(parents=True, exist_ok=True)
    CRITERIA_RESULTS.write_text(json.dumps({
        'machine': _machine(load_before), 'criteria': rows, 'targets': targets,
        'total_seconds': total_s}, indent=2) + '\n', encoding='utf-8')
    print(f'Wrote {CRITERIA_RESULTS.relative_to(Path(__file__).resolve().parents[1])}')


def _machine(load_before):
    return {'python': platform.python_version(), 'numpy': np.__version__,
            'scipy': scipy.__version__, 'processor': platform.machine(),
            'cores': os.cpu_count(), 'load_average': [load_before[0], os.getloadavg()[0]]}


if __name__ == '__main__':
    main()
