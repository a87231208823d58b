"""Commands over ROS 2: bringup, call and echo.

They are this package's `ros2 launch`, `ros2 service call`, `ros2 action send_goal` and
`ros2 topic echo`, for where the ros2 command line is missing.

Names are absolute or relative to --namespace (default /manip_design); the interface types
come from the ROS graph. Requests and goals are YAML mappings of their fields. Output is
YAML-like text, or with --json one JSON object per message. Exit codes: 0 answered with
success, 1 answered with an error code (or a goal rejected, cancelled or aborted), 2 no
answer (nothing of that name, a timeout, a malformed request), 130 interrupted. A service
call whose response did not come is sent again (--retries; the services are idempotent); an
action goal never is.

This module is imported by every `manip-design` command, so it imports rclpy and the ROS
modules only inside the handlers: the core's commands run without ROS.
"""

import argparse
import json
import sys
from typing import Any

import yaml

from .common import jsonable
from ..errors import InputError

DEFAULT_NAMESPACE = 'manip_design'
DEFAULT_WAIT_S = 5.0
DEFAULT_ECHO_S = 10.0
DEFAULT_RETRIES = 2
MAX_RETRIES = 100
# An optimisation of the report's whole problem takes seconds; the deadline only keeps a
# lost server from hanging a script.
DEFAULT_GOAL_S = 600.0
# Deadlines beyond a week are typing mistakes (and overflow the middleware's timeouts).
MAX_SECONDS = 7 * 24 * 3600.0
# A request longer than this in an error message is cut to a prefix.
QUOTED_REQUEST = 40
EXIT_OK, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 130
# No line breaks inside a field's value.
YAML_WIDTH = 1 << 16


def register(subparsers: Any) -> None:
    """Add bringup, call and echo to the manip-design parser."""
    description = ('run the model, optimiser and trajectory nodes in this process (one '
                   'MultiThreadedExecutor) until Ctrl-C or SIGTERM')
    parser = subparsers.add_parser('bringup', help=description, description=description)
    parser.add_argument('--params-file', metavar='FILE.yaml',
                        help='ROS parameter file for the nodes (example: config/nodes.yaml)')
    _add_namespace(parser, "the nodes' namespace")
    parser.add_argument('--autostart', choices=('true', 'false'), default='true',
                        help='true: the nodes configure and activate themselves; false: they '
                        'wait unconfigured for ros2 lifecycle set NODE configure, then '
                        'activate (default: true)')
    parser.add_argument('--mechanism', metavar='NAME|FILE',
                        help='the mechanism the nodes serve: a shipped one (pallet-loader, the '
                        'default; pallet-loader-base-drive, five-bar) or a mechanism file')
    parser.add_argument('--ros-args', nargs=argparse.REMAINDER, default=[], metavar='ARG',
                        help='ROS arguments for the nodes (-p name:=value, -r ..., etc.)')
    parser.set_defaults(handler=_run_bringup)

    description = ('call a service, or send an action goal, with the request fields as YAML '
                   '(e.g. solve_igm "{x: -0.5, y: 0.4}"); Ctrl-C cancels a goal')
    parser = subparsers.add_parser('call', help=description, description=description)
    parser.add_argument('name', metavar='NAME',
                        help='service or action, absolute or relative to --namespace')
    parser.add_argument('request', nargs='?', default='{}', metavar='YAML',
                        help='the request (goal) fields as a YAML mapping; default: {}')
    parser.add_argument('--feedback', action='store_true',
                        help='print the feedback of an action goal as it arrives')
    parser.add_argument('--wait', type=seconds, default=DEFAULT_WAIT_S, metavar='S',
                        help=f'deadline for the server to appear and answer (s, default '
                             f'{DEFAULT_WAIT_S:g})')
    parser.add_argument('--retries', type=retry_count, default=DEFAULT_RETRIES, metavar='N',
                        help=f'send a service request again up to N times if its response '
                             f'does not come (within --wait in all; default {DEFAULT_RETRIES}); '
                             'action goals are never sent again')
    parser.add_argument('--timeout', type=seconds, default=DEFAULT_GOAL_S, metavar='S',
                        help=f'deadline for an action result; then the goal is cancelled (s, '
                             f'default {DEFAULT_GOAL_S:g})')
    _add_namespace(parser, 'the namespace of relative names')
    parser.add_argument('--json', action='store_true', help='print JSON, one object a line')
    parser.set_defaults(handler=_run_call)

    description = 'print the messages of a topic, a bounded number or for a bounded time'
    parser = subparsers.add_parser('echo', help=description, description=description)
    parser.add_argument('topic', metavar='TOPIC', help='absolute or relative to --namespace')
    parser.add_argument('--count', type=int, metavar='N',
                        help='stop after N messages (default: at the timeout)')
    parser.add_argument('--timeout', type=seconds, default=DEFAULT_ECHO_S, metavar='S',
                        help=f'stop after S seconds (default {DEFAULT_ECHO_S:g})')
    _add_namespace(parser, 'the namespace of a relative topic name')
    parser.add_argument('--json', action='store_true', help='print one JSON object a message')
    parser.set_defaults(handler=_run_echo)


def _add_namespace(parser, what):
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE, metavar='NS',
                        help=f'{what}, absolute or relative to / (default {DEFAULT_NAMESPACE})')


def seconds(text: str) -> float:
    """Parse a deadline (argparse type): a positive, finite number of s, at most a week."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number of seconds: {_prefix(text)}') from None
    if not 0.0 < value <= MAX_SECONDS:
        raise argparse.ArgumentTypeError(
            f'a deadline must be more than 0 and at most {MAX_SECONDS:g} s, got {_prefix(text)}')
    return value


def retry_count(text: str) -> int:
    """Parse a number of retries (argparse type): an integer from 0 to MAX_RETRIES."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {_prefix(text)}') from None
    if not 0 <= value <= MAX_RETRIES:
        raise argparse.ArgumentTypeError(f'retries must be 0 to {MAX_RETRIES}, got {value}')
    return value


def _prefix(text):
    """Return `text` quoted, cut to a short prefix if long."""
    if len(text) <= QUOTED_REQUEST:
        return repr(text)
    return f'{text[:QUOTED_REQUEST]!r}... ({len(text)} characters)'


def namespace_path(namespace: str) -> str:
    """Return the absolute form of a --namespace value ('cell1' -> '/cell1').

    Raises
    ------
    InputError
        If it is not a valid ROS namespace.
    """
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace
    absolute = '/' + namespace.strip('/')
    try:
        validate_namespace(absolute)
    except InvalidNamespaceException:
        raise InputError(f'not a ROS namespace: {_prefix(namespace)}') from None
    return absolute


# --- bringup ------------------------------------------------------------------------------


def _run_bringup(args):
    from ..ros import bringup
    return bringup.run(args.params_file, args.ros_args, namespace_path(args.namespace),
                       autostart=args.autostart == 'true', mechanism=args.mechanism)


# --- call ---------------------------------------------------------------------------------


def parse_fields(text: str) -> dict:
    """Return the mapping of a YAML request text ('' or null: {}).

    Raises
    ------
    InputError
        If the text is not YAML or not a mapping.
    """
    try:
        fields = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise InputError(f'the request is not YAML: {" ".join(str(error).split())}') from None
    except ValueError as error:  # a value YAML cannot convert (an integer of 5000 digits)
        raise InputError(f'the request holds a value that cannot be read: {error}') from None
    if fields is None:
        return {}
    if not isinstance(fields, dict):
        raise InputError(f'the request must be a YAML mapping of fields, got {_prefix(text)}')
    return fields


def _run_call(args):
    from ..ros.client import Kind, RosClient, set_fields
    fields = parse_fields(args.request)

    def on_retry(attempt, attempts, waited_s):
        print(f'manip-design: no response within {waited_s:.2g} s: sending the request again '
              f'({attempt} of {attempts})', file=sys.stderr, flush=True)

    with RosClient(namespace=namespace_path(args.namespace)) as client:
        endpoint = client.find(args.name, [Kind.SERVICE, Kind.ACTION], args.wait)
        interface = endpoint.interface
        if endpoint.kind is Kind.SERVICE:
            request = set_fields(interface.Request(), fields)
            response = client.call(interface, endpoint.name, request, args.wait, args.retries,
                                   on_retry)
            _print_message(args, response)
            return _exit_code(response)
        goal = set_fields(interface.Goal(), fields)
        return _run_goal(args, client, interface, endpoint.name, goal)


def _run_goal(args, client, action_type, name, goal):
    on_feedback = (lambda feedback: _print_message(args, feedback, 'feedback', flow=True)
                   ) if args.feedback else None
    handle = client.send_goal(action_type, name, goal, on_feedback, args.wait)
    if not handle.accepted:
        print(f'goal rejected by {name}: it runs another goal, or is not active (its '
              '/diagnostics says which)', file=sys.stderr)
        return EXIT_REFUSED
    _print_line(args, {'goal': 'accepted'}, f'goal accepted by {name}')
    try:
        outcome = client.goal_result(handle, args.timeout)
    except KeyboardInterrupt:
        print('cancelling the goal', file=sys.stderr, flush=True)
        _print_outcome(args, client.cancel_goal(handle, args.wait))
        return EXIT_INTERRUPTED
    _print_outcome(args, outcome)
    if outcome.status_text != 'succeeded':
        return EXIT_REFUSED
    return _exit_code(outcome.result)


def _print_outcome(args, outcome):
    _print_line(args, {'status': outcome.status_text}, f'status: {outcome.status_text}')
    _print_message(args, outcome.result, 'result')


def _exit_code(response):
    """0 for a response without a code field or with code 0, else 1."""
    return EXIT_OK if getattr(response, 'code', 0) == 0 else EXIT_REFUSED


# --- echo ---------------------------------------------------------------------------------


def _run_echo(args):
    from ..ros.client import RosClient
    if args.count is not None and args.count < 1:
        raise InputError(f'--count must be at least 1, got {args.count}')

    def on_message(message):
        _print_message(args, message)
        if not args.json:
            print('---', flush=True)

    with RosClient(namespace=namespace_path(args.namespace)) as client:
        received = client.echo(args.topic, on_message, args.count, args.timeout)
    if args.count is not None and received < args.count:
        print(f'manip-design: {received} of {args.count} messages within {args.timeout:g} s',
              file=sys.stderr)
        return EXIT_REFUSED
    return EXIT_OK


# --- output -------------------------------------------------------------------------------


def message_text(message: Any, flow: bool = False) -> str:
    """Return a message as YAML text: a field a line, its lists and small messages inline.

    flow=True puts the whole message on one line.
    """
    from ..ros.client import message_to_dict
    fields = message_to_dict(message)
    if flow:
        return _yaml(fields, flow_style=True)
    # Block style for the fields; None lets lists and mappings of scalars go inline.
    return '\n'.join(
        _yaml({name: value}, flow_style=None if isinstance(value, (dict, list)) else False)
        for name, value in fields.items())


def _yaml(value, flow_style):
    return yaml.safe_dump(value, sort_keys=False, width=YAML_WIDTH,
                          default_flow_style=flow_style).rstrip('\n')


def _print_message(args, message, label=None, flow=False):
    from ..ros.client import message_to_dict
    if args.json:
        payload = message_to_dict(message)
        _print_line(args, {label: payload} if label else payload, None)
        return
    text = message_text(message, flow)
    if label is None:
        print(text, flush=True)
    elif flow:
        print(f'{label}: {text}', flush=True)
    else:
        print(f'{label}:\n' + '\n'.join('  ' + line for line in text.splitlines()), flush=True)


def _print_line(args, payload, text):
    print(json.dumps(jsonable(payload)) if args.json else text, flush=True)
