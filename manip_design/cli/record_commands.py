"""Commands over ROS 2 bags: record (the suite's topics into an MCAP file) and bag-info.

`manip-design record` is this package's `ros2 bag record -s mcap` for where the ros2 command
line is missing; the file it writes is a ROS 2 bag that `ros2 bag info`, `ros2 bag play` and
Foxglove open. Like the other ROS commands, this module imports rclpy inside its handlers
only, so the core's commands start without ROS.
"""

import argparse
import signal
from typing import Any

from .common import finite_float

DEFAULT_WAIT_S = 10.0
DEFAULT_NAMESPACE = 'manip_design'


def positive_seconds(text: str) -> float:
    """Parse a positive, finite number of seconds (argparse type)."""
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f'not a positive number of seconds: {text!r}')
    return value


def register(subparsers: Any) -> None:
    """Add record and bag-info to the manip-design parser."""
    description = ('record the topics of the suite into an MCAP file in the ROS 2 format '
                   '(what ros2 bag record -s mcap writes), for a duration or until Ctrl-C')
    parser = subparsers.add_parser('record', help=description, description=description)
    parser.add_argument('--out', required=True, metavar='FILE.mcap',
                        help='the file to write; it must not exist')
    parser.add_argument('--duration', type=positive_seconds, metavar='S',
                        help='record for S seconds after the topics are found (default: '
                             'until Ctrl-C or SIGTERM)')
    parser.add_argument('--topic', action='append', default=[], metavar='T',
                        help='record this topic (absolute or relative to --namespace); '
                             'repeat for more. Default: every topic in the namespace and '
                             '/diagnostics, also those that appear later')
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE, metavar='NS',
                        help=f"the suite's namespace (default {DEFAULT_NAMESPACE})")
    parser.add_argument('--wait', type=positive_seconds, default=DEFAULT_WAIT_S, metavar='S',
                        help=f'deadline for the topics to appear (s, default '
                             f'{DEFAULT_WAIT_S:g})')
    parser.set_defaults(handler=_run_record)

    description = 'print the summary of an MCAP file: topics, types, message counts, duration'
    parser = subparsers.add_parser('bag-info', help=description, description=description)
    parser.add_argument('path', metavar='FILE.mcap')
    parser.set_defaults(handler=_run_bag_info)


def _run_record(args):
    from .. import __version__
    from .ros_commands import namespace_path
    from ..ros.record import record, summary_text
    stopping = []
    # SIGTERM ends the recording like Ctrl-C: the file is finished, not left half written.
    previous = signal.signal(signal.SIGTERM, lambda *_: stopping.append(True))
    try:
        summary = record(args.out, args.duration, args.topic, args.wait,
                         should_stop=lambda: bool(stopping),
                         library=f'manip_design {__version__}',
                         namespace=namespace_path(args.namespace))
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(summary_text(summary))


def _run_bag_info(args):
    from ..ros.record import bag_summary, summary_text
    print(summary_text(bag_summary(args.path)))
