"""The view command: the arm in a browser, playing the demo or following a running suite."""

from __future__ import annotations

import argparse
import signal
import socket
import sys
import threading
from typing import Any

from .common import add_design_options, params_from_args
from ..errors import InputError
from ..motion.trajectory import load_trajectory_config
from ..optimise.settings import load_optimise_config

DEFAULT_PORT = 8080
DEFAULT_HOST = '127.0.0.1'
DEFAULT_NAMESPACE = 'manip_design'
MAX_PORT = 65535
# Addresses that mean every interface: no browser opens them.
EVERY_INTERFACE = ('0.0.0.0', '::', '')


def register(subparsers: Any) -> None:
    """Add the view command to the manip-design parser."""
    description = ('a web page showing the arm in 3D (every body of both chains), the '
                   'workspace, the demo path and the trace, the torques live and the '
                   "design's numbers; standalone it plays the demo in a loop, with design "
                   'sliders beside the nominal design and the grid optimum')
    parser = subparsers.add_parser('view', help=description, description=description)
    parser.add_argument('--port', type=int, default=DEFAULT_PORT,
                        help=f'port of the page (default {DEFAULT_PORT}; the next free one '
                             'if taken: the address is printed)')
    parser.add_argument('--host', default=DEFAULT_HOST,
                        help=f'address to bind (default {DEFAULT_HOST}, this machine only; '
                             '0.0.0.0: every network interface)')
    parser.add_argument('--follow', action='store_true',
                        help='render a running suite: its joint_states, robot_description '
                             'and design switches (ROS 2)')
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE, metavar='NS',
                        help=f"the suite's namespace with --follow (default "
                             f'/{DEFAULT_NAMESPACE})')
    add_design_options(parser)
    parser.set_defaults(handler=_run_view)


def _stop_on_signals() -> threading.Event:
    # The first SIGINT (Ctrl-C) or SIGTERM ends the frame loop; the server is then stopped
    # in order, and later signals are ignored.
    stop = threading.Event()

    def handle(_number, _frame):
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_IGN)
        stop.set()

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, handle)
    return stop


def require_listenable(host: str) -> None:
    """Raise InputError unless `host` is an address of this machine that a server can bind.

    viser would otherwise try port after port on an address it can never bind.
    """
    try:
        family, kind, _, _, address = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError) as error:
        raise InputError(f'--host {host}: {getattr(error, "strerror", None) or error}') from None
    with socket.socket(family, kind) as probe:
        try:
            probe.bind((address[0], 0))
        except OSError as error:
            raise InputError(f'--host {host}: cannot listen there ({error.strerror})') from None


def _address(host: str, port: int) -> str:
    if host in EVERY_INTERFACE:
        return (f'http://127.0.0.1:{port} here, http://<name or address of this machine>:'
                f'{port} from elsewhere')
    return f'http://{host}:{port}'


def _run_view(args: argparse.Namespace) -> int:
    if not 0 < args.port <= MAX_PORT:
        raise InputError(f'--port must be 1 to {MAX_PORT}, got {args.port}')
    require_listenable(args.host)
    params = params_from_args(args)
    follower = None
    if args.follow:
        # rclpy only in this mode: the demo needs no ROS.
        from ..view.follow import SuiteFollower
        follower = SuiteFollower(args.namespace)
    from ..view.server import ArmViewer
    try:
        viewer = ArmViewer(params, load_trajectory_config(), load_optimise_config(),
                           host=args.host, port=args.port, source=follower)
        # From here on a signal ends the frame loop; before, Ctrl-C interrupts the start-up.
        stop = _stop_on_signals()
        try:
            print(f'manip-design view: {_address(args.host, viewer.port)} '
                  f'({"following /" + args.namespace.strip("/") if follower else "demo"}); '
                  'Ctrl-C stops', flush=True)
            viewer.run(stop.is_set)
        finally:
            viewer.stop()
    finally:
        if follower is not None:
            follower.close()
    print('manip-design view: stopped', file=sys.stderr)
    return 0
