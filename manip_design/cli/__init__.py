"""The manip-design command line: the core's computations for people and scripts.

Each command group lives in a module of this package with a `register(subparsers)`
function; `main` builds the parser from them and maps the core's errors to exit code 2.
"""

import os
import sys

from .common import CliParser, one_line
from ..errors import ManipDesignError

PROG = 'manip-design'


def _command_modules():
    from . import model_commands, optimise_commands, trajectory_commands
    # The ROS commands import rclpy inside their handlers only.
    from ..ros import cli_commands as ros_commands
    return (model_commands, trajectory_commands, optimise_commands, ros_commands)


def build_parser():
    """Return the argument parser with every command registered."""
    parser = CliParser(prog=PROG, description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True,
                                       parser_class=CliParser)
    for module in _command_modules():
        module.register(subparsers)
    return parser


def main(argv=None):
    """Run the command line; return the process exit code."""
    args = build_parser().parse_args(argv)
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
