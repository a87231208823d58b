"""Benchmark of the generic path of declared mechanisms beside the pallet loader's closed forms.

Prints two tables and writes bench/results/mechanisms.json, all from one run:

1. Brute force over 14641 designs and the 45 workspace points (658845 evaluations): the
   pallet loader with its grid kernel (the closed forms), the five-bar through the generic
   path, and their ratio (the issue's target: within 10x); and once, the pallet loader's own
   grid through the generic path (its loops are one IGM block: nothing is shared).
2. Microseconds per criterion evaluation (design, point) of the report's torque bound: the
   pallet loader by the grid kernel, by the general closed-form path (criteria.criterion),
   and by the generic solver (on random designs, and in its brute force); the five-bar and
   the pallet loader with its drive on the base by the generic solver.

Each timing is the best of a few repeats of the process's CPU time (time.process_time, which a
shared machine's other work does not inflate as it does the wall clock), the two brute forces
alternating. bench_optimise.py prints the same table in its run.

Run with the project's interpreter: python bench/bench_mechanisms.py
"""

import json
import os
from pathlib import Path
import platform
import time

# Elementwise numpy runs on one core anyway; keep any BLAS from spreading out too.
os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402

from manip_design.criteria.criterion import point_values  # noqa: E402
from manip_design.mechanisms import criterion as generic  # noqa: E402
from manip_design.mechanisms.registry import load_mechanism  # noqa: E402
from manip_design.model.params import ModelParams  # noqa: E402
from manip_design.optimise import load_optimise_config, optimise_brute_force  # noqa: E402

RESULTS = Path(__file__).resolve().parent / 'results' / 'mechanisms.json'
REPEATS = 3
# Designs timed per evaluation measurement (x 45 points).
SAMPLE_DESIGNS = 1000


def best_time(function, repeats=REPEATS):
    """Return (best CPU seconds, last result) of `repeats` calls."""
    best, result = float('inf'), None
    for _ in range(repeats):
        started = time.process_time()
        result = function()
        best = min(best, time.process_time() - started)
    return best, result


def brute_forces():
    """Time the pallet loader's kernel and the five-bar's generic brute force, alternating."""
    params = ModelParams()
    grid = load_optimise_config().grid.grid(params.design.xi)
    five_bar = load_mechanism('five-bar')
    five_grid = generic.default_grid(five_bar)
    criterion = generic.MechanismCriterion()
    kernel_s = generic_s = float('inf')
    for _ in range(REPEATS):
        seconds, kernel = best_time(lambda: optimise_brute_force(grid, params), 1)
        kernel_s = min(kernel_s, seconds)
        seconds, found = best_time(lambda: generic.grid_search(five_bar, five_grid, criterion,
                                                               'brute'), 1)
        generic_s = min(generic_s, seconds)
    return {
        'pallet_loader_kernel': {'designs': grid.size, 'evaluations': kernel.evaluations,
                                 'seconds': kernel_s, 'xi': list(kernel.xi),
                                 'tau_max': kernel.tau_max},
        'five_bar_generic': {'designs': five_grid.size, 'evaluations': found.evaluations,
                             'seconds': generic_s, 'xi': list(found.xi),
                             'tau_max': found.summary.tau_max},
        'ratio': generic_s / kernel_s,
    }


def pallet_loader_generic_brute_force(kernel_seconds):
    """Time the pallet loader's brute force through the generic path once (CPU seconds)."""
    pallet = load_mechanism('pallet-loader')
    grid = generic.default_grid(pallet)
    seconds, found = best_time(lambda: generic.grid_search(
        pallet, grid, generic.MechanismCriterion(), 'brute'), 1)
    return {'designs': grid.size, 'evaluations': found.evaluations, 'seconds': seconds,
            'xi': list(found.xi), 'tau_max': found.summary.tau_max,
            'ratio': seconds / kernel_seconds}


def per_evaluation(kernel_seconds, kernel_evaluations):
    """Return microseconds per evaluation of each path."""
    rng = np.random.default_rng(5)
    pallet = load_mechanism('pallet-loader')
    params = ModelParams()
    points = params.criterion.workspace.points()
    designs = np.column_stack([rng.uniform(0.5, 0.7, SAMPLE_DESIGNS),
                               rng.uniform(0.4, 0.6, SAMPLE_DESIGNS),
                               rng.uniform(0.1, 0.3, SAMPLE_DESIGNS),
                               np.full(SAMPLE_DESIGNS, 0.15),
                               rng.uniform(-0.1, 0.1, SAMPLE_DESIGNS)])
    count = SAMPLE_DESIGNS * len(points)
    criterion = generic.MechanismCriterion()
    closed_s, _ = best_time(lambda: point_values(points[None], designs[:, None, :],
                                                 params.mass, params.criterion))
    generic_s, _ = best_time(lambda: generic.point_values(pallet, designs, points, criterion))
    rows = {'pallet-loader, grid kernel (closed forms)': kernel_seconds / kernel_evaluations,
            'pallet-loader, closed-form general path': closed_s / count,
            'pallet-loader, generic solver': generic_s / count}
    for name in ('five-bar', 'pallet-loader-base-drive'):
        mechanism = load_mechanism(name)
        nominal = np.array(mechanism.spec.nominal)
        sample = nominal + rng.uniform(-0.05, 0.05, size=(SAMPLE_DESIGNS, len(nominal))) * (
            np.array([p.step is not None for p in mechanism.spec.parameters]))
        seconds, _ = best_time(lambda: generic.point_values(mechanism, sample, points,
                                                            criterion))
        rows[f'{name}, generic solver'] = seconds / count
    return {name: 1e6 * seconds for name, seconds in rows.items()}


def measure_all():
    """Return both tables' figures: {'brute_force': ..., 'us_per_evaluation': ...}."""
    brute = brute_forces()
    kernel = brute['pallet_loader_kernel']
    pallet = pallet_loader_generic_brute_force(kernel['seconds'])
    brute['pallet_loader_generic'] = pallet
    micro = per_evaluation(kernel['seconds'], kernel['evaluations'])
    micro['pallet-loader, generic solver, its brute force'] = (
        1e6 * pallet['seconds'] / pallet['evaluations'])
    return {'brute_force': brute, 'us_per_evaluation': micro}


def format_tables(figures):
    """Return both tables as text."""
    brute = figures['brute_force']
    kernel_s = brute['pallet_loader_kernel']['seconds']
    lines = ['Brute force over 14641 designs x 45 points (658845 evaluations), CPU time '
             f'(best of {REPEATS}; the pallet loader through the generic path once)']
    for key in ('pallet_loader_kernel', 'five_bar_generic', 'pallet_loader_generic'):
        row = brute[key]
        lines.append(f'  {key:22s} {row["seconds"]:8.3f} s  {row["seconds"] / kernel_s:6.1f}x '
                     f'the kernel   tau_max {row["tau_max"]:8.2f} N m   '
                     f'xi {np.round(row["xi"], 4).tolist()}')
    lines.append('\nCPU microseconds per criterion evaluation (torque bound, one design at one '
                 'point)')
    for name, value in figures['us_per_evaluation'].items():
        lines.append(f'  {name:48s} {value:8.3f} us')
    return '\n'.join(lines)


def main():
    """Run the benchmark, print its tables and write the results file."""
    figures = measure_all()
    print(format_tables(figures))
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps({**figures, 'machine': platform.platform(),
                                   'cpus': os.cpu_count(),
                                   'load_average': os.getloadavg()}, indent=2) + '\n',
                       encoding='utf-8')
    print(f'\nwritten: {RESULTS.name}')


if __name__ == '__main__':
    main()
