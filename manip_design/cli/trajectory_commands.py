"""Commands over the demo trajectory and the design report: trajectory, report.

Positions in m in the base frame F0, times in s, joints in rad, torques in N m.
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import replace
import os
import sys
from typing import Any

import numpy as np

from . import mechanism_commands
from .common import (
    add_criterion_options, add_design_options, emit, finite_float, format_table,
    params_from_args, uses_generic_path, vector_text)
from ..errors import InputError
from ..mechanisms.registry import Solver
from ..motion.mechanism_trajectory import mechanism_trajectory_at
from ..motion.trajectory import (
    load_trajectory_config, sample_times, sample_trajectory, TrajectoryConfig, TrajectoryPlan,
    TrajectorySamples)
from ..optimise.settings import load_optimise_config
from ..report.document import Compare, write_report
from ..report.mechanism_report import write_mechanism_report

CSV_COLUMNS = ('t', 'x', 'y', 'xd', 'yd', 'xdd', 'ydd', 'q1', 'q2', 'qd1', 'qd2', 'qdd1',
               'qdd2', 'tau1', 'tau2', 'fx', 'fy')
# Enough digits to round-trip a float64.
CSV_FORMAT = '{:.17g}'


def register(subparsers: Any) -> None:
    """Add this module's commands to the manip-design parser."""
    description = ('the demo trajectory: straight segments through points with a trapezoidal '
                   'speed profile, the joint motion by IGM and IIK, the torques by the IDM')
    parser = subparsers.add_parser('trajectory', help=description, description=description)
    parser.add_argument('--points', nargs='+', type=finite_float, metavar='X Y',
                        help='the path X1 Y1 X2 Y2 ... (m, at least two points; default: '
                             'config/trajectory.yaml)')
    parser.add_argument('--vmax', type=finite_float, metavar='V',
                        help='speed limit along the path (m/s)')
    parser.add_argument('--amax', type=finite_float, metavar='A',
                        help='acceleration limit along the path (m/s^2)')
    parser.add_argument('--rate', type=finite_float, metavar='HZ', help='sampling rate (Hz)')
    parser.add_argument('--force', nargs='+', type=finite_float, metavar='FX FY',
                        help='the force F the end effector exerts (N, F0; tau = B qdd + C qd '
                             '+ G + J_man^T F): one FX FY for the whole path, or one pair per '
                             'segment (default: config/trajectory.yaml, zero)')
    output = parser.add_mutually_exclusive_group()
    output.add_argument('--json', action='store_true',
                        help='print one JSON object with every sample')
    output.add_argument('--csv', metavar='FILE',
                        help='write every sample to a CSV file and print the summary')
    add_design_options(parser)
    parser.set_defaults(handler=_run_trajectory)

    description = ('the design report: Table 3 recomputed (culling, Nelder-Mead, epigraph), '
                   'the peak torques along the demo trajectory and the figures, as PNG files '
                   'and report.md')
    parser = subparsers.add_parser('report', help=description, description=description)
    parser.add_argument('--out', required=True, metavar='DIR',
                        help='directory for report.md and the figures (created if missing; '
                             'its parent must exist)')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object: the files written and the table')
    parser.add_argument('--compare', choices=[choice.value for choice in Compare],
                        default=Compare.BEST.value,
                        help='the local optimum the local comparison figures show beside the '
                             "grid optimum: best, the pipeline's local step (*_local_optimum, "
                             "the default); report, the report's Nelder-Mead "
                             '(*_nelder_mead_optimum); both')
    add_design_options(parser)
    add_criterion_options(parser)
    parser.set_defaults(handler=_run_report)


def trajectory_config_from_args(args: argparse.Namespace) -> TrajectoryConfig:
    """Return the TrajectoryConfig of the packaged defaults overridden by the options."""
    defaults = load_trajectory_config()
    points = defaults.points if args.points is None else _pairs(args.points)
    return TrajectoryConfig(
        points=points,
        v_max_mps=defaults.v_max_mps if args.vmax is None else args.vmax,
        a_max_mps2=defaults.a_max_mps2 if args.amax is None else args.amax,
        rate_hz=defaults.rate_hz if args.rate is None else args.rate,
        force_n=defaults.force_n if args.force is None else _forces(args.force))


def _pairs(values, option='--points', pair='X Y'):
    if len(values) % 2:
        raise InputError(f'{option} needs pairs {pair}, got {len(values)} numbers')
    return np.reshape(values, (-1, 2))


def _forces(values):
    forces = _pairs(values, '--force', 'FX FY')
    return forces[0] if len(forces) == 1 else forces


def _run_trajectory(args):
    if uses_generic_path(args):
        return _run_mechanism_trajectory(args)
    params = params_from_args(args)
    config = trajectory_config_from_args(args)
    plan = config.plan()
    samples = sample_trajectory(plan, params, config.rate_hz)
    if args.csv:
        write_csv(args.csv, samples)
    payload = trajectory_payload(plan, samples, config.rate_hz, params.design.xi)
    emit(args, payload, trajectory_text(plan, samples, config.rate_hz, args.csv))


def _run_mechanism_trajectory(args):
    """Run the trajectory on a declared mechanism (or --solver generic): the generic path."""
    selection = mechanism_commands.select(args)
    config = trajectory_config_from_args(args)
    plan = config.plan()
    motion = mechanism_trajectory_at(selection.mechanism, selection.xi, plan,
                                     sample_times(plan, config.rate_hz))
    samples = motion.samples
    if args.csv:
        write_csv(args.csv, samples)
    spec = selection.mechanism.spec
    payload = {**trajectory_payload(plan, samples, config.rate_hz, selection.xi),
               'min_margin': float(np.min(samples.angle_margin)), 'feasible': motion.feasible,
               'margins': motion.smallest_margins(),
               'active_names': [spec.joint_names[i] for i in spec.active],
               'passive_names': [spec.joint_names[i] for i in spec.passive],
               **selection.header()}
    emit(args, payload, f'{spec.name} ({Solver.GENERIC.value} solver), xi = '
                        f'{vector_text(selection.xi)} [{" ".join(spec.parameter_names)}]\n'
         + trajectory_text(plan, samples, config.rate_hz, args.csv,
                           margin_label=f'declared margin of {spec.name}'))


def trajectory_payload(plan: TrajectoryPlan, samples: TrajectorySamples, rate_hz: float,
                       xi: np.ndarray) -> dict[str, Any]:
    """Return the trajectory's --json keys (timing, peak torques, every sample)."""
    return {
        'duration': plan.duration_s,
        'segment_durations': plan.segment_durations_s,
        'points': plan.points,
        'rate': rate_hz,
        'xi': xi,
        'peak_tau': samples.peak_tau_nm,
        'peak_tau_norm': samples.peak_tau_norm_nm,
        'segment_forces': plan.forces_n,
        'samples': [
            {'t': t, 'x': x[0], 'y': x[1], 'q': q, 'qd': qd, 'qdd': qdd, 'tau': tau,
             'force': force}
            for t, x, q, qd, qdd, tau, force in zip(
                samples.t_s, samples.x_ee, samples.q_active, samples.qd_active,
                samples.qdd_active, samples.tau_nm, samples.f_ee_n)],
    }


def write_csv(path: str | os.PathLike[str], samples: TrajectorySamples) -> None:
    """Write one row per sample with the columns CSV_COLUMNS (SI units, rad)."""
    columns = np.column_stack([samples.t_s, samples.x_ee, samples.xd_ee, samples.xdd_ee,
                               samples.q_active, samples.qd_active, samples.qdd_active,
                               samples.tau_nm, samples.f_ee_n])
    try:
        with open(path, 'w', encoding='utf-8', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(CSV_COLUMNS)
            writer.writerows([CSV_FORMAT.format(value) for value in row] for row in columns)
    except OSError as error:
        raise InputError(f'cannot write {path}: {error.strerror}') from None


def trajectory_text(plan: TrajectoryPlan, samples: TrajectorySamples, rate_hz: float,
                    csv_path: str | None = None,
                    margin_label: str = 'parallelogram angle margin') -> str:
    """Return the readable summary: the segments' timing, the peak torques, the margin."""
    rows = []
    for number, (segment, force) in enumerate(zip(plan.segments, plan.forces_n), start=1):
        rows.append((
            str(number), _pair(segment.start), _pair(segment.end), f'{segment.length_m:.4f}',
            'triangular' if segment.triangular else 'trapezoidal',
            f'{segment.v_peak_mps:.4f}', f'{segment.t_start_s:.4f}',
            f'{segment.duration_s:.4f}', _pair(force, 1)))
    header = ('segment', 'from (m)', 'to (m)', 'length (m)', 'profile', 'v_peak (m/s)',
              'start (s)', 'duration (s)', 'force F (N)')
    lines = [
        f'Trajectory through {len(plan.points)} points, v_max = {plan.v_max_mps:g} m/s, '
        f'a_max = {plan.a_max_mps2:g} m/s^2',
        format_table(header, rows, align='rllrlrrrl'),
        f'  total duration {plan.duration_s:.4f} s; {len(samples.t_s)} samples at '
        f'{rate_hz:g} Hz',
        f'  peak |tau1| = {samples.peak_tau_nm[0]:.2f} N m, peak |tau2| = '
        f'{samples.peak_tau_nm[1]:.2f} N m, peak |tau| = {samples.peak_tau_norm_nm:.2f} N m',
        f'  smallest {margin_label} along the path: '
        f'{np.min(samples.angle_margin):.4f} (negative: a limit is violated)',
    ]
    if csv_path:
        lines.append(f'  samples written to {csv_path}')
    return '\n'.join(lines)


def _pair(values, decimals=3):
    return '[' + ' '.join(f'{value:.{decimals}f}' for value in values) + ']'


def _run_report(args):
    if uses_generic_path(args):
        return _run_mechanism_report(args)
    params = params_from_args(args)
    trajectory_config = load_trajectory_config()
    if params.criterion.has_force:
        # The end effector exerts the criterion's force along the demo path too.
        trajectory_config = replace(trajectory_config, force_n=params.criterion.force)
    result = write_report(args.out, params, load_optimise_config(), trajectory_config,
                          on_progress=_print_step, compare=Compare(args.compare))
    rows = [{'design': row.label, 'method': row.method, 'xi_full': row.xi_full,
             'min_J': row.min_J, 'tau_max': row.tau_max, 'feasible': row.feasible,
             'evaluations': row.evaluations, 'seconds': row.seconds,
             'peak_tau': row.peak_tau_nm, 'peak_tau_norm': row.peak_tau_norm_nm}
            for row in result.rows]
    payload = {'report': str(result.markdown),
               'figures': {figure.value: str(path) for figure, path in result.figures.items()},
               'animation': None if result.animation is None else result.animation.path,
               'rows': rows, 'criterion': params.criterion.describe()}
    lines = [f'wrote {result.markdown}'] + [f'wrote {path}' for path in result.figures.values()]
    if result.animation is not None:
        lines.append(f'wrote {result.animation.path}')
    lines += [f'  {row.label:<20} tau_max = {row.tau_max:7.2f} N m   peak |tau| on the path = '
              f'{row.peak_tau_norm_nm:7.2f} N m' for row in result.rows]
    emit(args, payload, '\n'.join(lines))


def _run_mechanism_report(args):
    """Write the report of a declared mechanism (or --solver generic): the generic path."""
    selection = mechanism_commands.select(args)
    trajectory_config = load_trajectory_config()
    force = selection.criterion.force
    if any(force):
        trajectory_config = replace(trajectory_config, force_n=force)
    result = write_mechanism_report(args.out, selection.mechanism, selection.xi,
                                    selection.criterion, trajectory_config)
    payload = {'report': str(result.markdown),
               'figures': {name: str(path) for name, path in result.figures.items()},
               'animation': None, 'rows': list(result.rows),
               'criterion': selection.criterion.describe(), **selection.header()}
    lines = [f'wrote {result.markdown}'] + [f'wrote {path}' for path in result.figures.values()]
    lines += [f'  {row["design"]:<20} tau_max = {row["tau_max"]:7.2f} N m   peak |tau| on the '
              f'path = {row["peak_tau_norm"]:7.2f} N m' for row in result.rows]
    emit(args, payload, '\n'.join(lines))


def _print_step(progress):
    """Print a line on stderr when a step of the report starts."""
    if progress.optimiser is None:
        print(f'[report] {progress.step.value}', file=sys.stderr, flush=True)
