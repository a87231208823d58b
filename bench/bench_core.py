"""Speed of the core's hot paths, beside the report's 5 ms per criterion evaluation.

Run it with the project's interpreter from the repository root:

    python bench/bench_core.py

It prints a table and writes bench/results/core.json. Times are medians over repeats
(time.perf_counter), per call and per criterion evaluation (one design at one workspace
point). The BLAS thread settings of the environment are left as they are and recorded.
"""

from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path
import platform
import statistics
import sys
import time

import numpy as np

from manip_design.criteria.criterion import min_criterion, point_values
from manip_design.model import chain_dynamics, dynamics
from manip_design.model.kinematics import Branch, igm
from manip_design.model.params import load_params
from manip_design.model.simulate import simulate
from manip_design.optimise.settings import load_optimise_config

# Section 5.2 of the report: Matlab, 5 ms per criterion evaluation; brute force over the
# grid estimated at 54.9 min.
REPORT_SECONDS_PER_EVALUATION = 5e-3
REPORT_BRUTE_FORCE_SECONDS = 54.9 * 60
REPEATS = 7
# Each repeat loops a call for about this long, far above the timer's resolution (s).
REPEAT_SECONDS = 0.1
REPOSITORY_ROOT = Path(__file__).resolve().parents[1]
RESULTS_PATH = REPOSITORY_ROOT / 'bench' / 'results' / 'core.json'
THREAD_VARIABLES = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


@dataclass(frozen=True)
class Measurement:
    """One timed operation.

    Attributes
    ----------
    name : str
        What was timed.
    seconds_per_call : float
        Median wall time of one call (s).
    evaluations_per_call : int
        Criterion evaluations (or IDM configurations) one call computes.
    """

    name: str
    seconds_per_call: float
    evaluations_per_call: int

    @property
    def seconds_per_evaluation(self):
        """Median time per criterion evaluation or IDM configuration (s)."""
        return self.seconds_per_call / self.evaluations_per_call

    @property
    def report_ratio(self):
        """How many times faster than the report's 5 ms per criterion evaluation."""
        return REPORT_SECONDS_PER_EVALUATION / self.seconds_per_evaluation


def median_seconds(function, repeats=REPEATS):
    """Return the median over `repeats` of the mean time of one call of `function` (s).

    A first, untimed call warms caches and lazy imports and sizes the loop of a repeat.
    """
    start = time.perf_counter()
    function()
    calls = max(1, math.ceil(REPEAT_SECONDS / (time.perf_counter() - start)))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        times.append((time.perf_counter() - start) / calls)
    return statistics.median(times)


def design_grid(params):
    """Return the designs of the configured grid (config/optimise.yaml), shape (N, 5).

    The packaged grid is the report's: 11^4 = 14641 designs over [L1 L2 L3 alpha].
    """
    grid = load_optimise_config().grid.grid(params.design.xi)
    return grid.designs(np.arange(grid.size))


def criterion_measurements(params):
    """Time the criterion: scalar, one design over the workspace, the whole design grid."""
    mass, settings = params.mass, params.criterion
    xi = params.design.xi
    points = settings.workspace.points()
    point = points[len(points) // 2]
    grid = design_grid(params)
    return [
        Measurement('criterion, scalar (1 design, 1 point, point_values)',
                    median_seconds(lambda: point_values(point, xi, mass, settings)), 1),
        Measurement(f'criterion, 1 design x {len(points)} points (min_criterion)',
                    median_seconds(lambda: min_criterion(xi[None, :], mass, settings)),
                    len(points)),
        Measurement(f'criterion, {len(grid)} designs x {len(points)} points (min_criterion)',
                    median_seconds(lambda: min_criterion(grid, mass, settings)),
                    len(grid) * len(points)),
    ]


def idm_measurements(params, rng):
    """Time the inverse dynamics: closed form per call and vectorised, Pinocchio per call."""
    design, mass = params.design, params.mass
    points = params.criterion.workspace.points()
    q_many = igm(points, design, Branch.REPORT).q_active
    qd_many, qdd_many = rng.normal(size=(2,) + q_many.shape)
    q_one, qd_one, qdd_one = q_many[0], qd_many[0], qdd_many[0]
    q_point, qd_point, qdd_point = (tuple(v.tolist()) for v in (q_one, qd_one, qdd_one))
    models = chain_dynamics.build_model(design, mass)
    data = chain_dynamics.create_data(models)
    # Both dynamics follow one convention: a model built once per design, a data workspace.
    arm = dynamics.build_model(design, mass)
    arm_data = dynamics.create_data(arm)
    return [
        Measurement('IDM closed form, 1 configuration',
                    median_seconds(lambda: dynamics.inverse_dynamics(
                        arm, arm_data, q_one, qd_one, qdd_one)), 1),
        Measurement('IDM closed form, 1 configuration in plain floats (the services)',
                    median_seconds(lambda: dynamics.inverse_dynamics_point(
                        arm, arm_data, q_point, qd_point, qdd_point)), 1),
        Measurement(f'IDM closed form, {len(q_many)} configurations',
                    median_seconds(lambda: dynamics.inverse_dynamics(
                        arm, arm_data, q_many, qd_many, qdd_many)),
                    len(q_many)),
        Measurement('IDM Pinocchio (chain cutting), 1 configuration',
                    median_seconds(lambda: chain_dynamics.inverse_dynamics(
                        models, data, q_one, qd_one, qdd_one)), 1),
        Measurement('Pinocchio chain models, built once per design',
                    median_seconds(lambda: chain_dynamics.build_model(design, mass)), 1),
    ]


def simulate_measurements(params):
    """Time the forward simulation: one integrator step of the README's 2 s fall, its DDM."""
    design, mass = params.design, params.mass
    times = np.linspace(0.0, 2.0, 21)
    steps = len(simulate(design, mass, [0.3, 1.5], [0.0, 0.0], 2.0).t) - 1
    models = chain_dynamics.build_model(design, mass)
    data = chain_dynamics.create_data(models)
    q, qd, tau = np.array([0.3, 1.5]), np.array([0.2, -0.1]), np.zeros(2)
    return [
        Measurement('DDM Pinocchio (chain cutting), 1 configuration, checked',
                    median_seconds(lambda: chain_dynamics.forward_dynamics(
                        models, data, q, qd, tau)), 1),
        Measurement("DDM Pinocchio, 1 configuration, the integrator's path",
                    median_seconds(lambda: chain_dynamics.forward_dynamics_checked(
                        models, data, q, qd, tau)), 1),
        # Per evaluation: per accepted DOP853 step (the CLI's default 21 samples).
        Measurement(f'simulate, 2 s fall from [0.3 1.5], per step ({steps} steps)',
                    median_seconds(lambda: simulate(design, mass, [0.3, 1.5], [0.0, 0.0], 2.0,
                                                    t_eval=times), repeats=3), steps),
    ]


def table(measurements):
    """Return the measurements as aligned text."""
    header = ('operation', 'per call', 'per evaluation', 'report 5 ms / this')
    rows = [(m.name, f'{m.seconds_per_call * 1e3:.4f} ms',
             f'{m.seconds_per_evaluation * 1e6:.4f} us', f'{m.report_ratio:.0f} x')
            for m in measurements]
    widths = [max(len(row[i]) for row in [header] + rows) for i in range(len(header))]
    lines = ['  '.join([row[0].ljust(widths[0])]
                       + [cell.rjust(width) for cell, width in zip(row[1:], widths[1:])])
             for row in [header] + rows]
    return '\n'.join(lines)


def environment():
    """Return what the timings depend on: versions, cores and BLAS thread settings."""
    return {
        'python': platform.python_version(),
        'numpy': np.__version__,
        'machine': platform.machine(),
        'cpu_count': os.cpu_count(),
        'threads': {name: os.environ.get(name) for name in THREAD_VARIABLES},
    }


def main():
    """Run every measurement, print the table and write the results file."""
    params = load_params()
    rng = np.random.default_rng(20151217)
    measurements = (criterion_measurements(params) + idm_measurements(params, rng)
                    + simulate_measurements(params))
    brute_force = next(m for m in measurements if m.evaluations_per_call > 1000)
    print(table(measurements))
    print(f'brute force over the design grid: {brute_force.seconds_per_call:.3f} s '
          f'(report: {REPORT_BRUTE_FORCE_SECONDS / 60:.1f} min estimated, '
          f'{REPORT_BRUTE_FORCE_SECONDS / brute_force.seconds_per_call:.0f} x)')
    results = {
        'report_seconds_per_evaluation': REPORT_SECONDS_PER_EVALUATION,
        'report_brute_force_seconds': REPORT_BRUTE_FORCE_SECONDS,
        'repeats': REPEATS,
        'design': params.design.xi.tolist(),
        'environment': environment(),
        'measurements': [
            {**asdict(m), 'seconds_per_evaluation': m.seconds_per_evaluation,
             'report_ratio': m.report_ratio} for m in measurements],
    }
    RESULTS_PATH.parent.mkdir(parents=True, exist_ok=True)
    RESULTS_PATH.write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    print(f'written: {RESULTS_PATH.relative_to(REPOSITORY_ROOT)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
