"""The urdf command: the robot description of one design, printed or written to a file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import mechanism_commands
from .common import add_design_options, params_from_args, uses_generic_path
from ..mechanisms.urdf import mechanism_description
from ..model.urdf import load_actuator_limits, robot_description


def register(subparsers: Any) -> None:
    """Add the urdf command to the manip-design parser."""
    description = ('the URDF of the design: every link with its mass, centre of mass and '
                   'inertia, cylinders of the rod radii, the two loops cut into a tree whose '
                   'joints are the seven joints of the joint-state stream; a declared '
                   "mechanism (--mechanism): its chains as the tree, cut at its file's cuts")
    parser = subparsers.add_parser('urdf', help=description, description=description)
    parser.add_argument('--out', metavar='FILE',
                        help='write the URDF to FILE instead of printing it')
    parser.add_argument('--actuators', metavar='FILE.yaml',
                        help='YAML file overriding the actuator ratings of config/urdf.yaml '
                             '(effort, velocity)')
    add_design_options(parser)
    parser.set_defaults(handler=_run_urdf)


def _run_urdf(args):
    if uses_generic_path(args):
        # A declared mechanism: its chains as the tree, cut at its declared cuts.
        selection = mechanism_commands.select(args)
        text = mechanism_description(selection.mechanism, selection.xi,
                                     load_actuator_limits(args.actuators))
    else:
        params = params_from_args(args)
        text = robot_description(params.design, params.mass, params.criterion,
                                 load_actuator_limits(args.actuators))
    if args.out is None:
        print(text, end='')
        return
    # The whole text exists before the file is opened: a refused design writes nothing.
    Path(args.out).write_text(text, encoding='utf-8')
