"""The simulate command: the forward dynamics (DDM, eq. 43) integrated from a state.

The arm starts at (q, qd) and moves under constant actuator torques (none: it falls under
gravity) while the end effector exerts a constant force F; the motion is sampled uniformly
and checked against the energy balance. Times in s, joints in rad, torques in N m, forces
in N, positions in m in the base frame F0, energies in J.
"""

from __future__ import annotations

import argparse
import csv
import json
from typing import Any, Iterator

import numpy as np

from . import mechanism_commands
from .common import (
    add_design_options, emit, finite_float, format_table, jsonable, params_from_args,
    uses_generic_path, vector_text)
from ..errors import InputError, ParameterError
from ..mechanisms.simulate import (
    end_effector_path, energy_balance as mechanism_energy_balance, simulate_mechanism)
from ..model.kinematics import dgm
from ..model.simulate import (
    energy_balance, EnergyBalance, MAX_SAMPLES, MAX_STEPS, simulate, Trajectory)
from ..validation import positive_number

# Enough rows for a readable table; files take --samples as large as MAX_SAMPLES.
DEFAULT_SAMPLES = 21
CSV_COLUMNS = ('t', 'q1', 'q2', 'qd1', 'qd2', 'x', 'y', 'kinetic', 'potential',
               'work_torque', 'work_force', 'residual')
# Enough digits to round-trip a float64.
CSV_FORMAT = '{:.17g}'
# The integrator's tolerances (model.simulate) close the balance to ~1e-11 of the energy
# exchanged; a motion that misses this by far has left the integrator's accuracy.
BALANCE_TOLERANCE = 1e-8


def register(subparsers: Any) -> None:
    """Add the simulate command to the manip-design parser."""
    description = ('forward dynamics: integrate the motion from a state under constant '
                   'torques (none: a fall under gravity) and an end-effector force, with its '
                   'energy balance')
    parser = subparsers.add_parser(
        'simulate', help=description, description=description,
        epilog='--json keys: xi; q0, qd0 (rad, rad/s); tau (N m); force (N); duration (s); '
               'energy = {scale, max_residual, relative_residual, tolerance, closes}; '
               'samples = [{t, q, qd, x, kinetic, potential, work_torque, work_force, '
               'residual}] (energies in J)')
    parser.add_argument('--q', nargs=2, type=finite_float, required=True,
                        metavar=('Q1', 'Q2'), help='start positions of the active joints (rad)')
    parser.add_argument('--qd', nargs=2, type=finite_float, metavar=('QD1', 'QD2'),
                        help='start rates (rad/s; default: at rest)')
    parser.add_argument('--tau', nargs=2, type=finite_float, metavar=('TAU1', 'TAU2'),
                        help='constant actuator torques (N m; default: none, the arm falls)')
    parser.add_argument('--force', nargs=2, type=finite_float, metavar=('FX', 'FY'),
                        help='constant force F the end effector exerts on its surroundings '
                             '(N, F0; their reaction -F acts on the arm; default: 0 0)')
    parser.add_argument('--duration', type=finite_float, required=True, metavar='S',
                        help='simulated time (s)')
    parser.add_argument('--samples', type=int, default=DEFAULT_SAMPLES, metavar='N',
                        help=f'uniform samples from 0 to the duration, 2 to {MAX_SAMPLES} '
                             f'(default: {DEFAULT_SAMPLES})')
    parser.add_argument('--max-steps', type=int, default=MAX_STEPS, metavar='N',
                        help=f'the most integrator steps, 1 to {MAX_STEPS} (default: '
                             f'{MAX_STEPS}, about a millisecond each)')
    parser.add_argument('--out', metavar='FILE',
                        help='write every sample to FILE: JSON if it ends in .json, CSV '
                             'otherwise; print the summary')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object with every sample')
    add_design_options(parser)
    parser.set_defaults(handler=_run_simulate)


def _run_simulate(args: argparse.Namespace) -> None:
    duration = positive_number('duration', args.duration)
    times = np.linspace(0.0, duration, _sample_count(args.samples))
    q0, qd0 = np.array(args.q), _or_zero(args.qd)
    tau, force = _or_zero(args.tau), _or_zero(args.force)
    # Without --tau and --force the motion is exactly the unloaded one.
    options = {'torque': None if args.tau is None else tau,
               'f_ee_n': None if args.force is None else force, 't_eval': times,
               'max_steps': args.max_steps}
    if uses_generic_path(args):
        xi, x_ee, trajectory, balance, header = _generic_motion(args, q0, qd0, duration,
                                                                options)
    else:
        params = params_from_args(args)
        xi, header = params.design.xi, {}
        trajectory = simulate(params.design, params.mass, q0, qd0, duration, **options)
        balance = energy_balance(params.design, params.mass, trajectory, tau, force)
        x_ee = dgm(trajectory.q_active, params.design)
    payload = {**_payload(xi, x_ee, q0, qd0, tau, force, duration, trajectory, balance),
               **header}
    if args.out:
        _write(args.out, payload)
    text = _text(payload, args.out)
    if header:
        text = (f'{header["mechanism"]} ({header["solver"]} solver), xi = {vector_text(xi)} '
                f'[{" ".join(header["design"])}]\n' + text)
    emit(args, payload, text)


def _generic_motion(args, q0, qd0, duration, options):
    """Simulate a declared mechanism (or --solver generic) by its generic DDM."""
    selection = mechanism_commands.select(args)
    mechanism, xi = selection.mechanism, selection.xi
    trajectory = simulate_mechanism(mechanism, xi, q0, qd0, duration, **options)
    balance = mechanism_energy_balance(mechanism, xi, trajectory, options['torque'],
                                       options['f_ee_n'])
    x_ee = end_effector_path(mechanism, xi, trajectory.q_active)
    return xi, x_ee, trajectory, balance, selection.header()


def _sample_count(count: int) -> int:
    if not 2 <= count <= MAX_SAMPLES:
        raise ParameterError(f'--samples must lie in [2, {MAX_SAMPLES}], got {count}')
    return count


def _or_zero(values: list[float] | None) -> np.ndarray:
    return np.zeros(2) if values is None else np.array(values)


def _payload(xi: np.ndarray, x_ee: np.ndarray, q0: np.ndarray, qd0: np.ndarray,
             tau: np.ndarray, force: np.ndarray, duration: float, trajectory: Trajectory,
             balance: EnergyBalance) -> dict[str, Any]:
    residual = balance.residual_j
    max_residual = float(np.max(np.abs(residual)))
    return {
        'xi': xi, 'q0': q0, 'qd0': qd0, 'tau': tau, 'force': force,
        'duration': duration,
        'energy': {'scale': balance.scale_j, 'max_residual': max_residual,
                   'relative_residual': balance.relative_residual,
                   'tolerance': BALANCE_TOLERANCE,
                   'closes': balance.relative_residual <= BALANCE_TOLERANCE},
        'samples': [
            {'t': t, 'q': q, 'qd': qd, 'x': x, 'kinetic': kinetic, 'potential': potential,
             'work_torque': work_tau, 'work_force': work_f, 'residual': error}
            for t, q, qd, x, kinetic, potential, work_tau, work_f, error in zip(
                trajectory.t, trajectory.q_active, trajectory.qd_active, x_ee,
                balance.kinetic_j, balance.potential_j, balance.work_torque_j,
                balance.work_force_j, residual)],
    }


def _rows(payload: dict[str, Any]) -> Iterator[tuple[float, ...]]:
    for sample in payload['samples']:
        yield (sample['t'], *sample['q'], *sample['qd'], *sample['x'], sample['kinetic'],
               sample['potential'], sample['work_torque'], sample['work_force'],
               sample['residual'])


def _write(path: str, payload: dict[str, Any]) -> None:
    try:
        with open(path, 'w', encoding='utf-8', newline='') as stream:
            if str(path).endswith('.json'):
                json.dump(jsonable(payload), stream)
                return
            writer = csv.writer(stream)
            writer.writerow(CSV_COLUMNS)
            writer.writerows([CSV_FORMAT.format(value) for value in row]
                             for row in _rows(payload))
    except OSError as error:
        raise InputError(f'cannot write {path}: {error.strerror}') from None


def _text(payload: dict[str, Any], out: str | None) -> str:
    energy = payload['energy']
    lines = [
        f'Forward dynamics from q = {vector_text(payload["q0"])} rad, qd = '
        f'{vector_text(payload["qd0"])} rad/s for {payload["duration"]:g} s, '
        f'tau = {vector_text(payload["tau"], 2)} N m, F = {vector_text(payload["force"], 2)} N',
    ]
    if out:
        lines.append(f'  {len(payload["samples"])} samples written to {out}')
    else:
        header = ('t (s)', 'q1 (rad)', 'q2 (rad)', 'qd1 (rad/s)', 'qd2 (rad/s)', 'x (m)',
                  'y (m)', 'T (J)', 'V (J)', 'W_tau (J)', 'W_F (J)', 'residual (J)')
        rows = [[f'{value:.4f}' for value in row[:-1]] + [f'{row[-1]:.1e}']
                for row in _rows(payload)]
        lines.append(format_table(header, rows, align='r' * len(header)))
    lines.append(
        f'  energy balance (T + V) - (T0 + V0) = W_tau + W_F: largest residual '
        f'{energy["max_residual"]:.2e} J = {energy["relative_residual"]:.1e} of the '
        f'{energy["scale"]:.2f} J exchanged ('
        + ('closes' if energy['closes'] else 'does NOT close')
        + f' to {energy["tolerance"]:g})')
    return '\n'.join(lines)
