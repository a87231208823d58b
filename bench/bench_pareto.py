"""Benchmark of the design trade-offs: exact grid fronts and NSGA-II's beside them.

Prints three tables and writes bench/results/pareto.json:

1. The report's grid (L1 L2 L3 alpha, step 0.02, 14641 designs): brute force and the exact
   front of two objectives (tau_max, moving_mass) and of three (min_margin too), in the same
   run, interleaved, the best of REPEATS each; the target: the front within 2x brute force.
2. Memory: the exact front of the 5-parameter grid at step 0.01 (21^5 = 4.08 M designs, 184 M
   criterion evaluations), once, in a process of its own: its time, its peak RSS, and the
   process's RSS before the run (imports and the grid); what a table of every design's
   objectives would take beside it.
3. NSGA-II over the report's box (the grid's [lower, upper]) for a few seeds: its
   hypervolume from the exact grid front's reference point against the grid front's
   (target: at least 0.98 of it), its evaluations and time.

Run with the project's interpreter: python bench/bench_pareto.py
"""

import argparse
import json
import os
from pathlib import Path
import platform
import resource
import subprocess
import sys
import time

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from manip_design.model.params import load_params  # noqa: E402
from manip_design.optimise import load_optimise_config, optimise_brute_force  # noqa: E402
from manip_design.optimise.nsga2 import nsga2_front, Nsga2Settings  # noqa: E402
from manip_design.optimise.pareto import grid_front  # noqa: E402

RESULTS = Path(__file__).resolve().parent / 'results' / 'pareto.json'
REPEATS = 5
THREE = ('tau_max', 'moving_mass', 'min_margin')
FRONT_TIME_TARGET = 2.0
HYPERVOLUME_TARGET = 0.98
NSGA2_SEEDS = (1, 2, 3)
NSGA2_SETTINGS = Nsga2Settings()
# Bytes a table of every design's objectives would hold per design: the index, xi (5), the
# three objectives and the flag.
TABLE_BYTES_PER_DESIGN = 8 + 5 * 8 + 3 * 8 + 1


def _peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def report_grid(params, config):
    """Return the rows of table 1: brute force and the fronts, best of REPEATS."""
    grid = config.grid.grid(params.design.xi)
    runs = {'brute force': lambda: optimise_brute_force(grid, params),
            'front (tau_max, moving_mass)': lambda: grid_front(grid, params),
            'front (3 objectives)': lambda: grid_front(grid, params, THREE)}
    times = {label: [] for label in runs}
    answers = {}
    for _ in range(REPEATS):
        for label, run in runs.items():
            started = time.perf_counter()
            answers[label] = run()
            times[label].append(time.perf_counter() - started)
    brute = min(times['brute force'])
    rows = []
    for label, answer in answers.items():
        row = {'label': label, 'seconds': min(times[label]),
               'ratio': min(times[label]) / brute, 'evaluations': answer.evaluations}
        if label != 'brute force':
            row.update(members=len(answer.members), hypervolume=answer.hypervolume,
                       reference_point=list(answer.reference_point),
                       torque_end=answer.members[0].as_dict(),
                       mass_end=min((m.as_dict() for m in answer.members),
                                    key=lambda m: m['moving_mass']),
                       knee=answer.members[answer.knee].as_dict())
        else:
            row.update(xi=list(answer.xi), tau_max=answer.tau_max)
        rows.append(row)
    return grid, rows


def large_front():
    """Run the 5-parameter front at step 0.01 in this process; return its figures."""
    params, config = load_params(), load_optimise_config()
    grid = config.grid.grid(params.design.xi, optimise=['L1', 'L2', 'L3', 'l', 'alpha'],
                            step=0.01, count=21)
    before = _peak_rss_mb()
    started = time.perf_counter()
    front = grid_front(grid, params)
    seconds = time.perf_counter() - started
    return {'designs': grid.size, 'evaluations': front.evaluations, 'seconds': seconds,
            'members': len(front.members), 'rss_before_mb': before,
            'peak_rss_mb': _peak_rss_mb(),
            'table_mb': grid.size * TABLE_BYTES_PER_DESIGN / 2 ** 20,
            'torque_end': front.members[0].as_dict(),
            'lightest': min((m.as_dict() for m in front.members),
                            key=lambda m: m['moving_mass'])}


def _large_front_apart():
    output = subprocess.run([sys.executable, str(Path(__file__).resolve()), '--large'],
                            check=True, capture_output=True, text=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def nsga2_rows(grid, params, exact):
    """Return the rows of table 3: NSGA-II per seed against the exact grid front."""
    rows = []
    for seed in NSGA2_SEEDS:
        settings = Nsga2Settings(NSGA2_SETTINGS.population, NSGA2_SETTINGS.generations, seed)
        front = nsga2_front(grid, params, settings=settings).measured(exact['reference_point'])
        rows.append({'seed': seed, 'population': settings.population,
                     'generations': settings.generations, 'designs': front.designs,
                     'evaluations': front.evaluations, 'seconds': front.seconds,
                     'members': len(front.members), 'hypervolume': front.hypervolume,
                     'ratio': front.hypervolume / exact['hypervolume'],
                     'least_tau_max': min(m.tau_max for m in front.members),
                     'least_mass': min(m.moving_mass for m in front.members)})
    return rows


def _earlier_large():
    """Return table 2 of the results file of an earlier run, or None."""
    if not RESULTS.exists():
        return None
    return json.loads(RESULTS.read_text()).get('large_grid')


def _print_large(large, earlier):
    if large is None:
        print('  not run (--skip-large), and no earlier run')
        return
    print(f'  time {large["seconds"]:.2f} s, front of {large["members"]} designs; peak RSS '
          f'{large["peak_rss_mb"]:.0f} MB ({large["rss_before_mb"]:.0f} MB before the run); '
          f'a table of every design would hold {large["table_mb"]:.0f} MB'
          + (' (from an earlier run)' if earlier else ''))


def main():
    """Run the benchmark, print the tables and write the JSON results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--large', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--skip-large', action='store_true',
                        help='leave the 4.08 M-design run out (table 2 then comes from the '
                             'results file of an earlier run, if any)')
    args = parser.parse_args()
    if args.large:
        print(json.dumps(large_front()))
        return
    params, config = load_params(), load_optimise_config()
    grid, rows = report_grid(params, config)
    print(f"1. The report's grid ({grid.size} designs), best of {REPEATS}, same run")
    print(f'  {"run":<30} {"time (s)":>9} {"x brute":>8} {"members":>8} {"hypervolume":>12}')
    for row in rows:
        print(f'  {row["label"]:<30} {row["seconds"]:>9.4f} {row["ratio"]:>8.2f} '
              f'{row.get("members", ""):>8} {row.get("hypervolume", ""):>12}')
    worst_front = max(row['ratio'] for row in rows[1:])
    print(f'  target: the fronts within {FRONT_TIME_TARGET:g}x brute force: '
          f'{"met" if worst_front <= FRONT_TIME_TARGET else "MISSED"} '
          f'({worst_front:.2f}x at most)')
    large = _earlier_large() if args.skip_large else _large_front_apart()
    print('2. The 5-parameter grid at step 0.01 (4.08 M designs, 184 M evaluations), once, '
          'in a process of its own')
    _print_large(large, args.skip_large)
    exact = rows[1]
    nsga2 = nsga2_rows(grid, params, exact)
    print("3. NSGA-II over the report's box against the exact grid front (hypervolume "
          f'{exact["hypervolume"]:.4f} from {exact["reference_point"]})')
    print(f'  {"seed":>4} {"designs":>8} {"evaluations":>12} {"time (s)":>9} {"members":>8} '
          f'{"hypervolume":>12} {"ratio":>7}')
    for row in nsga2:
        print(f'  {row["seed"]:>4} {row["designs"]:>8} {row["evaluations"]:>12} '
              f'{row["seconds"]:>9.2f} {row["members"]:>8} {row["hypervolume"]:>12.4f} '
              f'{row["ratio"]:>7.4f}')
    worst = min(row['ratio'] for row in nsga2)
    print(f"  target: at least {HYPERVOLUME_TARGET:g} of the grid front's: "
          f'{"met" if worst >= HYPERVOLUME_TARGET else "MISSED"} (worst seed {worst:.4f})')
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({
        'machine': {'python': platform.python_version(), 'processor': platform.processor(),
                    'cpus': os.cpu_count()},
        'report_grid': rows, 'large_grid': large, 'nsga2': nsga2,
        'targets': {'front_time_ratio': FRONT_TIME_TARGET,
                    'hypervolume_ratio': HYPERVOLUME_TARGET}}, indent=1))
    print(f'Wrote {RESULTS.relative_to(Path(__file__).resolve().parents[1])}')


if __name__ == '__main__':
    main()
