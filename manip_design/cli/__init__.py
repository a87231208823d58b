"""The manip-design command line: the core's computations for people and scripts.

Each command group lives in a module of this package with a `register(subparsers)`
function; `main` builds the parser from them and maps the core's errors to exit code 2.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Sequence

from .common import CliParser, design_vector_names, one_line
from ..errors import ManipDesignError

PROG = 'manip-design'
# The module that registers each command, in the order of the help. A command line imports
# only its own command's module: scipy, matplotlib, Pinocchio and rclpy take a second to
# import, which `manip-design call` should not pay. The help imports them all.
COMMAND_MODULES = {
    'dgm': 'model_commands', 'igm': 'model_commands', 'idm': 'model_commands',
    'criterion': 'model_commands', 'summary': 'model_commands',
    'simulate': 'simulate_commands',
    'trajectory': 'trajectory_commands', 'report': 'trajectory_commands',
    'optimise': 'optimise_commands', 'table': 'optimise_commands',
    'pareto': 'pareto_commands',
    'urdf': 'urdf_commands',
    'structures': 'mechanism_commands',
    'view': 'view_commands',
    # The ROS commands import rclpy and the ROS layer inside their handlers only.
    'bringup': 'ros_commands', 'call': 'ros_commands', 'echo': 'ros_commands',
    'record': 'record_commands', 'bag-info': 'record_commands',
}


def _command_modules(command=None):
    names = ([COMMAND_MODULES[command]] if command in COMMAND_MODULES
             else list(dict.fromkeys(COMMAND_MODULES.values())))
    return [importlib.import_module(name if name.startswith('..') else '.' + name,
                                    __name__) for name in names]


def build_parser(command: str | None = None) -> CliParser:
    """Return the argument parser with `command`'s module registered (default: all)."""
    parser = CliParser(prog=PROG, description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True,
                                       parser_class=CliParser)
    for module in _command_modules(command):
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        # --xi takes the design vector of the mechanism named (the pallet loader's by default).
        design_vector_names(argv)
    except ManipDesignError as error:
        print(f'{PROG}: error: {one_line(error)}', file=sys.stderr)
        return 2
    args = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        return args.handler(args) or 0
    except ManipDesignError as error:
        print(f'{PROG}: error: {one_line(error)}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader (head, a pager) left early; point stdout at nothing so that the flush
        # at exit does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as error:
        # A file that cannot be read or written (a missing config, a report folder in the
        # way): the system's own words name it.
        print(f'{PROG}: error: {one_line(error)}', file=sys.stderr)
        return 2
