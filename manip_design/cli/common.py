"""What every command shares: design options, number parsing, output and errors."""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import math
import re
from typing import Any, Sequence

import numpy as np

from ..errors import InputError, ParameterError
from ..mechanisms.registry import (
    DEFAULT_MECHANISM, load_mechanism, mechanism_file, resolve_solver, SHIPPED, Solver)
from ..model.criterion_settings import Aggregate, CriterionName, payload_set
from ..model.params import Design, load_params, MassModel, ModelParams, parse_inertia_reading


# Shown where a table has no value.
NO_VALUE = '-'


# Every spelling of a negative number: argparse's own pattern misses the exponent form
# (-1e-3) and the non-finite ones, and would take them for options. No option of this
# command line looks like a number, so such an argument is always a value (and -inf and
# -nan reach the number check, which refuses them).
NEGATIVE_NUMBER = re.compile(
    r'^-(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|infinity|nan)$', re.IGNORECASE)


class CliParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2.

    Negative numbers in any form are values, never options.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> Any:
        self.exit(2, f'{self.prog}: error: {one_line(message)}\n')


def one_line(message: Any) -> str:
    """Return `message` with its line breaks and runs of spaces folded into single spaces."""
    return ' '.join(str(message).split())


def finite_float(text: str) -> float:
    """Parse a finite float (argparse type); NaN and inf are refused."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text!r}')
    return value


# The design vector --xi takes: the pallet loader's, or the --mechanism's of the command line
# (set by the command line before it builds its parser, see design_vector_names).
_PALLET_LOADER_XI = {'names': ('L1', 'L2', 'L3', 'l', 'alpha'), 'units': 'm, m, m, m, rad'}
_XI_NAMES = dict(_PALLET_LOADER_XI)


def design_vector_names(argv: Sequence[str]) -> None:
    """Make --xi take the design vector of the mechanism that `argv` names (--mechanism).

    Raises
    ------
    MechanismFileError
        If the mechanism named cannot be loaded.
    """
    name = DEFAULT_MECHANISM
    for index, argument in enumerate(argv):
        if argument == '--mechanism' and index + 1 < len(argv):
            name = str(argv[index + 1])
        elif str(argument).startswith('--mechanism='):
            name = str(argument).split('=', 1)[1]
    _XI_NAMES.update(_PALLET_LOADER_XI)
    if name != DEFAULT_MECHANISM:
        spec = load_mechanism(mechanism_file(name)).spec
        _XI_NAMES['names'] = spec.parameter_names
        _XI_NAMES['units'] = ', '.join(p.unit or '-' for p in spec.parameters)


def design_names() -> tuple[str, ...]:
    """Return the names of the design vector --xi takes (see design_vector_names)."""
    return tuple(_XI_NAMES['names'])


def add_mechanism_options(parser: argparse.ArgumentParser) -> None:
    """Add --mechanism and --solver to a command's parser."""
    group = parser.add_argument_group('mechanism')
    group.add_argument('--mechanism', metavar='NAME|FILE', default=DEFAULT_MECHANISM,
                       help=f'a shipped mechanism ({", ".join(SHIPPED)}) or a mechanism file '
                            f"(default {DEFAULT_MECHANISM}, the report's arm)")
    group.add_argument('--solver', choices=[solver.value for solver in Solver],
                       help='closed-form: the fast path a mechanism registers (default where '
                            "there is one); generic: the report's general method")


def uses_generic_path(args: argparse.Namespace) -> bool:
    """Whether a command runs on the generic path (not the pallet loader's closed forms)."""
    mechanism = getattr(args, 'mechanism', DEFAULT_MECHANISM)
    solver = getattr(args, 'solver', None)
    if mechanism == DEFAULT_MECHANISM and solver in (None, Solver.CLOSED_FORM.value):
        return False
    return resolve_solver(load_mechanism(mechanism), solver) is Solver.GENERIC


def add_design_options(parser: argparse.ArgumentParser) -> None:
    """Add --xi, --mu, --params, --inertia, --mechanism and --solver to a command's parser."""
    group = parser.add_argument_group('design')
    group.add_argument('--params', metavar='FILE.yaml',
                       help='YAML file overriding the packaged config/model.yaml')
    names = design_names()
    group.add_argument('--xi', nargs=len(names), type=finite_float, metavar=names,
                       help=f'design parameters ({_XI_NAMES["units"]}), in the order of the '
                            'mechanism')
    group.add_argument('--mu', nargs=5, type=finite_float,
                       metavar=('r1', 'r2', 'rho', 'M', 'Mmot'),
                       help='dynamic parameters (m, m, kg/m^3, kg, kg)')
    group.add_argument('--inertia', choices=['report', 'physical'],
                       help='reading of the link inertias (default: from the parameters)')
    add_mechanism_options(parser)


def add_criterion_options(parser: argparse.ArgumentParser) -> None:
    """Add the criterion options (--criterion, --aggregate, --force, --payload, --path...)."""
    group = parser.add_argument_group(
        'criterion', "the design criterion (default: from the parameters, the report's "
                     'torque bound of eq. 65)')
    # Their dests are their own: other commands' --force (idm, trajectory) mean other things.
    group.add_argument('--criterion', dest='criterion_name',
                       choices=[name.value for name in CriterionName],
                       help='torque-bound: eq. (65); worst-case: the exact worst torque norm '
                            'over every acceleration direction; static: eq. (57) '
                            '||G + J^T F||; effort: eq. (53) tau1^2 + tau2^2 in the worst '
                            'direction (N^2 m^2); path-peak, path-rms: the torque norm along '
                            'the task path (--path)')
    group.add_argument('--aggregate', dest='criterion_aggregate',
                       choices=[aggregate.value for aggregate in Aggregate],
                       help="how the points make a design's J: min (the report's max-min), "
                            'mean or rms of J_pen + J_obj')
    group.add_argument('--force', dest='criterion_force', nargs=2, type=finite_float,
                       metavar=('FX', 'FY'),
                       help='the force F the end effector must exert (N, frame F0); adds '
                            'J^T F to the static torques')
    group.add_argument('--payload', dest='criterion_payload', nargs='+', type=finite_float,
                       metavar='KG',
                       help='a payload set M (kg): the criterion is the worst case over it '
                            "(one motion, as the summary's sample, carries the heaviest)")
    group.add_argument('--path', dest='criterion_path', nargs='+', type=finite_float,
                       metavar='X Y',
                       help='the task path of the path criteria, X1 Y1 X2 Y2 ... (m, inside '
                            'the workspace; default: config/trajectory.yaml)')
    group.add_argument('--path-vmax', dest='criterion_path_vmax', type=finite_float,
                       metavar='V',
                       help='speed limit along the task path (m/s)')
    group.add_argument('--path-amax', dest='criterion_path_amax', type=finite_float,
                       metavar='A',
                       help='acceleration limit along the task path (m/s^2)')


def params_from_args(args: argparse.Namespace) -> ModelParams:
    """Return the ModelParams that a command's design and criterion options select.

    Raises
    ------
    ParameterError
        If the options ask for a declared mechanism or the generic solver, which this
        command does not take.
    """
    if uses_generic_path(args):
        raise ParameterError(f"{getattr(args, 'command', 'this command')} takes the pallet "
                             "loader's closed forms only: leave out --mechanism and --solver")
    params = load_params(args.params)
    design, mass = params.design, params.mass
    if args.xi is not None:
        design = Design.from_xi(args.xi)
    if args.mu is not None:
        mass = MassModel.from_mu(args.mu, gravity=mass.gravity, inertia=mass.inertia)
    if args.inertia is not None:
        mass = MassModel.from_mu(mass.mu, gravity=mass.gravity,
                                 inertia=parse_inertia_reading(args.inertia))
    criterion = params.criterion
    changes = _criterion_changes(args, criterion)
    if 'payloads' in changes:
        # As for a list mass.M in a parameter file: one motion carries the heaviest.
        mass = replace(mass, M=max(changes['payloads']))
    if changes:
        criterion = replace(criterion, **changes)
    return type(params)(design=design, mass=mass, criterion=criterion)


def _criterion_changes(args: argparse.Namespace, criterion: Any) -> dict[str, Any]:
    changes: dict[str, Any] = {}
    for name in ('name', 'aggregate', 'force'):
        if getattr(args, f'criterion_{name}', None) is not None:
            changes[name] = getattr(args, f'criterion_{name}')
    if getattr(args, 'criterion_payload', None) is not None:
        changes['payloads'] = payload_set(args.criterion_payload)
    path: dict[str, Any] = {}
    points = getattr(args, 'criterion_path', None)
    if points is not None:
        if len(points) % 2:
            raise InputError(f'--path needs pairs X Y, got {len(points)} numbers')
        path['points'] = tuple(zip(points[::2], points[1::2]))
    for option, name in (('criterion_path_vmax', 'v_max'), ('criterion_path_amax', 'a_max')):
        if getattr(args, option, None) is not None:
            path[name] = getattr(args, option)
    if path:
        changes['path'] = replace(criterion.path, **path)
    return changes


def criterion_title(settings: Any) -> str:
    """Return one line naming the criterion, its aggregate and its settings."""
    parts = [f'criterion {settings.name.value}',
             f'aggregate {settings.criterion_aggregate.value}']
    if settings.has_force:
        parts.append(f'F = {vector_text(settings.force, 1)} N')
    if settings.payloads:
        parts.append(f'payloads {vector_text(settings.payloads, 1)} kg')
    if settings.joint_range is not None:
        parts.append('joint ranges ' + ' '.join(
            f'q{i + 1} in {settings.joint_range.center[i]:g} +- '
            f'{settings.joint_range.range[i]:g} rad' for i in range(2)))
    return ', '.join(parts)


def jsonable(value: Any) -> Any:
    """Convert numpy arrays and scalars to JSON types; NaN and inf become null."""
    if isinstance(value, dict):
        return {str(key): jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if hasattr(value, 'value'):  # enums
        return value.value
    return value


def emit(args: argparse.Namespace, payload: Any, text: str) -> None:
    """Print `payload` as one JSON object with --json, otherwise the readable `text`."""
    if getattr(args, 'json', False):
        print(json.dumps(jsonable(payload)))
    else:
        print(text)


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]], align: str | None = None,
                 indent: str = '  ') -> str:
    """Return rows of cells as aligned text columns under `header`.

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : sequence of sequence of str
        The cells, already formatted.
    align : str, optional
        One letter per column, 'l' or 'r'. Default: the first column left, the others right
        (labels, then numbers).
    indent : str
        Prefix of every line.
    """
    table = [list(header)] + [list(row) for row in rows]
    align = align or 'l' + 'r' * (len(header) - 1)
    widths = [max(len(row[column]) for row in table) for column in range(len(header))]
    lines = []
    for row in table:
        cells = [cell.ljust(width) if side == 'l' else cell.rjust(width)
                 for cell, width, side in zip(row, widths, align)]
        lines.append(indent + '  '.join(cells).rstrip())
    return '\n'.join(lines)


def vector_text(values: Any, decimals: int = 4) -> str:
    """Return numbers as '[a b c]' with `decimals` decimals."""
    return '[' + ' '.join(f'{value:.{decimals}f}' for value in np.ravel(values)) + ']'


def yes_no(flag: Any) -> str:
    """Return 'yes' or 'no'."""
    return 'yes' if flag else 'no'
