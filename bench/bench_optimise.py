"""Benchmark of the design optimisation beside the report's figures.

Prints two tables and writes bench/results/optimise.json:

1. The report's problem (L1 L2 L3 alpha, step 0.02, 11 values each): brute force, culling
   and the local methods, with the report's 54.9 min (estimated at 5 ms per evaluation),
   138 s and 27754 evaluations beside them.
2. Scaling: finer grids over the same box (steps 0.02, 0.01, 0.005) and the 5-parameter
   problem (l too), evaluations and time of brute force and culling. A brute force
   expected to take longer than BRUTE_LIMIT_S is run for a while and extrapolated from its
   measured rate; the table says so.

Run with the project's interpreter: python bench/bench_optimise.py
"""

from dataclasses import replace
import json
import os
from pathlib import Path
import platform
import statistics
import sys
import time

# Elementwise numpy runs on one core anyway; keep any BLAS from spreading out too.
os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from manip_design.model.params import load_params  # noqa: E402
from manip_design.optimise import (brute_force, CriterionMatrix, cull,  # noqa: E402
                                   load_optimise_config, optimise_brute_force,
                                   optimise_culling, refine_epigraph, refine_nelder_mead,
                                   REPORTED)
from manip_design.optimise.settings import Bounds  # noqa: E402

RESULTS = Path(__file__).resolve().parent / 'results' / 'optimise.json'
REPEATS = 3
# A brute force expected to take longer than this is extrapolated instead (s).
BRUTE_LIMIT_S = 60.0
# How long the extrapolated brute force runs to measure its rate (s).
RATE_SAMPLE_S = 5.0
# The report's Nelder-Mead point, as printed (N m): the target the epigraph method must beat.
REPORT_NELDER_MEAD_TAU = REPORTED['nelder-mead'].tau_max
SCALING_CASES = (
    # (label, optimised parameters, step, values each side of the centre)
    ('4 params, step 0.02', ('L1', 'L2', 'L3', 'alpha'), 0.02, 5),
    ('4 params, step 0.01', ('L1', 'L2', 'L3', 'alpha'), 0.01, 10),
    ('4 params, step 0.005', ('L1', 'L2', 'L3', 'alpha'), 0.005, 20),
    ('5 params, step 0.02', ('L1', 'L2', 'L3', 'l', 'alpha'), 0.02, 5),
    ('5 params, step 0.01', ('L1', 'L2', 'L3', 'l', 'alpha'), 0.01, 10),
)


def timed(function, repeats=REPEATS):
    """Return (last result, median seconds) of `repeats` calls of function()."""
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        seconds.append(time.perf_counter() - started)
    return result, statistics.median(seconds)


def report_problem(params, config):
    """Benchmark every method on the report's problem; return the rows."""
    grid = config.grid.grid(params.design.xi)
    chunk = config.search.chunk_evaluations
    brute, brute_s = timed(lambda: optimise_brute_force(grid, params, chunk))
    culling, culling_s = timed(lambda: optimise_culling(grid, params, chunk))
    start = culling.xi_full
    rows = [
        _row('brute force (Algorithm 1)', brute, brute_s, REPORTED['brute force']),
        _row('culling (Algorithm 2)', culling, culling_s, REPORTED['culling']),
    ]
    nelder_mead, nelder_mead_s = timed(
        lambda: refine_nelder_mead(grid, params, start, config.nelder_mead))
    rows.append(_row('Nelder-Mead from the grid optimum', nelder_mead, nelder_mead_s,
                     REPORTED['nelder-mead']))
    for bounds in (Bounds.GRID, Bounds.NONE):
        settings = replace(config.epigraph, bounds=bounds)
        result, seconds = timed(lambda: refine_epigraph(grid, params, start, settings))
        rows.append(_row(f'epigraph SLSQP, bounds {bounds.value}', result, seconds, None))
    return grid, rows


def _row(label, result, seconds, reported):
    return {
        'label': label, 'xi': list(result.xi), 'tau_max': result.tau_max,
        'min_J': result.min_J, 'feasible': result.feasible, 'min_margin': result.min_margin,
        'evaluations': result.evaluations, 'seconds': seconds,
        'report': None if reported is None else {
            'xi': list(reported.xi), 'tau_max': reported.tau_max,
            'evaluations': reported.evaluations, 'seconds': reported.seconds,
            'note': reported.note},
    }


def scaling(params, config, brute_rate):
    """Benchmark brute force and culling on finer and larger grids; return the rows."""
    rows = []
    for label, names, step, half in SCALING_CASES:
        grid = config.grid.grid(params.design.xi, optimise=names, step=step, count=2 * half + 1)
        matrix = CriterionMatrix(grid, params)
        chunk = config.search.chunk_evaluations
        pairs = grid.size * matrix.shape[1]
        started = time.perf_counter()
        culling = cull(matrix, grid.center_index, chunk)
        culling_s = time.perf_counter() - started
        row = {'label': label, 'names': list(names), 'step': step, 'designs': grid.size,
               'brute_evaluations': pairs, 'culling_evaluations': culling.evaluations,
               'culling_fraction': culling.evaluations / pairs, 'culling_seconds': culling_s,
               'optimum': list(grid.optimised_values(culling.index)),
               'tau_max': 1.0 / culling.min_J}
        if pairs / brute_rate <= BRUTE_LIMIT_S:
            started = time.perf_counter()
            brute = brute_force(matrix, chunk)
            row.update(brute_seconds=time.perf_counter() - started, brute_estimated=False,
                       same_optimum=brute.index == culling.index)
        else:
            row.update(brute_seconds=_extrapolated_seconds(matrix, chunk),
                       brute_estimated=True, same_optimum=None)
        rows.append(row)
        print(f'  measured {label}', file=sys.stderr)
    return rows


def _extrapolated_seconds(matrix, chunk):
    deadline = [None]

    def should_stop():
        return time.perf_counter() > deadline[0]

    started = time.perf_counter()
    deadline[0] = started + RATE_SAMPLE_S
    partial = brute_force(matrix, chunk, should_stop=should_stop)
    rate = partial.evaluations / (time.perf_counter() - started)
    return matrix.shape[0] * matrix.shape[1] / rate


def format_report(rows):
    """Return the first table as text."""
    header = ('method', 'xi', 'tau_max (N m)', 'feasible', 'evaluations', 'time (s)',
              'report: tau_max', 'evaluations', 'time (s)')
    lines = [header]
    for row in rows:
        reported = row['report'] or {}
        lines.append((
            row['label'], _vector(row['xi']), f'{row["tau_max"]:.2f}',
            'yes' if row['feasible'] else 'no', str(row['evaluations']),
            f'{row["seconds"]:.4f}',
            f'{reported["tau_max"]:.1f}' if reported else '-',
            _optional(reported.get('evaluations')), _optional(reported.get('seconds')),
        ))
    return _columns(lines)


def format_scaling(rows):
    """Return the scaling table as text."""
    header = ('grid', 'designs', 'brute evals', 'brute time (s)', 'culling evals',
              'culling %', 'culling time (s)', 'same optimum', 'tau_max (N m)')
    lines = [header]
    for row in rows:
        brute = f'{row["brute_seconds"]:.2f}' + (' (estimated)' if row['brute_estimated']
                                                 else '')
        same = {True: 'yes', False: 'NO', None: '-'}[row['same_optimum']]
        lines.append((
            row['label'], str(row['designs']), str(row['brute_evaluations']), brute,
            str(row['culling_evaluations']), f'{100 * row["culling_fraction"]:.2f}',
            f'{row["culling_seconds"]:.2f}', same, f'{row["tau_max"]:.2f}'))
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


def main():
    """Run the benchmark, print the tables and write the JSON results."""
    params = load_params()
    config = load_optimise_config()
    started = time.perf_counter()
    grid, rows = report_problem(params, config)
    brute = rows[0]
    brute_rate = brute['evaluations'] / brute['seconds']
    scaling_rows = scaling(params, config, brute_rate)
    epigraph = rows[-1]
    targets = {
        'brute_force_under_1_s': brute['seconds'] < 1.0,
        'culling_evaluations_at_most_27754': rows[1]['evaluations']
        <= REPORTED['culling'].evaluations,
        'epigraph_beats_report_nelder_mead_653': epigraph['feasible']
        and epigraph['tau_max'] < REPORT_NELDER_MEAD_TAU,
    }
    print(f"The report's problem: {grid.size} designs x 45 points, one core "
          f'(median of {REPEATS} runs)')
    print(format_report(rows))
    print(f'\nThe report ran Matlab at 5 ms per criterion evaluation; here brute force '
          f'evaluates {brute_rate:.3g} per second.')
    print('\nScaling: the same box (grid centre +- 0.1 m or rad), finer steps, and l too')
    print(format_scaling(scaling_rows))
    print('\nTargets: ' + ', '.join(f'{name}: {"met" if met else "MISSED"}'
                                    for name, met in targets.items()))
    total_s = time.perf_counter() - started
    print(f'Total benchmark time: {total_s:.1f} s')
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        'machine': {'python': platform.python_version(), 'numpy': np.__version__,
                    'scipy': scipy.__version__, 'processor': platform.machine()},
        'report_problem': rows, 'brute_evaluations_per_second': brute_rate,
        'scaling': scaling_rows, 'targets': targets, 'total_seconds': total_s,
        'report_note': "report = the report's printed values, for comparison only",
    }, indent=2) + '\n', encoding='utf-8')
    print(f'Wrote {RESULTS.relative_to(Path(__file__).resolve().parents[1])}')


if __name__ == '__main__':
    main()
