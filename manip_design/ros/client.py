"""A short-lived client node: service calls, action goals and topic echoes, each bounded.

ROS 2's command line (`ros2 service call`, `ros2 action send_goal`, `ros2 topic echo`) is not
everywhere this package runs; `RosClient` does their work for `manip-design call` and
`manip-design echo`, the tests and the benchmark. Interface types come from the ROS graph,
so any service, action or topic works, not only this package's. Every wait has a deadline,
and spinning is a plain spin_once loop: rclpy's spin_until_future_complete costs about ten
times more per call.

`set_fields` fills a message from a YAML-like mapping and `message_to_dict` turns a message
back into plain Python values; neither needs rclpy.init().

Discovery follows ROS's defaults and the environment (ROS_AUTOMATIC_DISCOVERY_RANGE,
ROS_STATIC_PEERS, ROS_DOMAIN_ID), as for the nodes.
"""

import array
from dataclasses import dataclass
import enum
import importlib
import os
import reprlib
import time

from action_msgs.msg import GoalStatus
import numpy as np
import rclpy
from rclpy.action import ActionClient, get_action_names_and_types
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosidl_parser import definition

from .names import SERVICE_QOS
from ..errors import InputError, ManipDesignError

DEFAULT_NAMESPACE = '/manip_design'
# Long enough for discovery on a loaded machine, short enough for a script to notice.
DEFAULT_WAIT_S = 5.0
# spin_once's wait: short, so a deadline or a finished future is noticed promptly.
SPIN_STEP_S = 0.01
# How often the graph is read while waiting for a name to appear.
GRAPH_POLL_S = 0.005
# A subscriber's queue: deep enough for a 1 kHz stream read by a Python callback.
ECHO_QUEUE_DEPTH = 100
# A result that was sent just before its server went away may still be on its way.
LAST_RESULT_S = 0.5
# Bad input is quoted in error messages by a short prefix, never whole.
MAX_NAME = 40
QUOTE = reprlib.Repr()
QUOTE.maxstring = QUOTE.maxother = MAX_NAME
QUOTE.maxlist = QUOTE.maxtuple = QUOTE.maxdict = 4
QUOTE.maxlevel = 2


# The explicitly sized integer types of the interface files, by their number of bits.
INTEGER_BITS = {f'{sign}int{bits}': bits for sign in ('', 'u') for bits in (8, 16, 32, 64)}


class ClientTimeout(ManipDesignError):
    """A server, a publisher or an answer did not appear within its deadline."""


class Kind(enum.Enum):
    """What a name in the ROS graph is."""

    SERVICE = 'service'
    ACTION = 'action'
    TOPIC = 'topic'


@dataclass(frozen=True)
class Endpoint:
    """A resolved name: its kind, its absolute name and its interface type."""

    kind: Kind
    name: str
    type_name: str

    @property
    def interface(self):
        """Return the interface class ('manip_design/srv/SolveIGM' -> SolveIGM)."""
        return interface_type(self.type_name)


@dataclass(frozen=True)
class GoalOutcome:
    """How a goal ended: its final GoalStatus and its result message."""

    status: int
    result: object

    @property
    def status_text(self):
        """Return the status as text ('succeeded', 'canceled', 'aborted', ...)."""
        return STATUS_TEXT.get(self.status, f'status {self.status}')


STATUS_TEXT = {
    GoalStatus.STATUS_UNKNOWN: 'unknown', GoalStatus.STATUS_ACCEPTED: 'accepted',
    GoalStatus.STATUS_EXECUTING: 'executing', GoalStatus.STATUS_CANCELING: 'canceling',
    GoalStatus.STATUS_SUCCEEDED: 'succeeded', GoalStatus.STATUS_CANCELED: 'canceled',
    GoalStatus.STATUS_ABORTED: 'aborted',
}


def quoted(value):
    """Return a short repr of `value` for an error message (long input cut to a prefix)."""
    try:
        return QUOTE.repr(value)
    except ValueError:  # an integer too long for repr
        return f'<an {type(value).__name__} too long to show>'


def resolve_name(name, namespace=DEFAULT_NAMESPACE):
    """Return the absolute form of a ROS name: relative names are in `namespace`.

    Raises
    ------
    InputError
        If `name` is empty or ends with a slash.
    """
    if not name or name.endswith('/'):
        raise InputError(f'not a service, action or topic name: {quoted(name)}')
    return name if name.startswith('/') else f'{namespace.rstrip("/")}/{name}'


def interface_type(type_name):
    """Return the class of an interface type name ('sensor_msgs/msg/JointState').

    Raises
    ------
    InputError
        If the name is malformed or its package is not installed.
    """
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts):
        raise InputError(f'not an interface type: {quoted(type_name)} (package/kind/Name)')
    package, kind, name = parts
    try:
        module = importlib.import_module(f'{package}.{kind}')
        if hasattr(module, name):
            return getattr(module, name)
        # A service's or action's own messages ('OptimiseDesign_Result') are attributes of
        # its class, not names of the module.
        outer, _, inner = name.partition('_')
        return getattr(getattr(module, outer), inner)
    except (ImportError, AttributeError):
        raise InputError(f'interface {type_name} is not installed here') from None


# --- messages as plain values -------------------------------------------------------------


def set_fields(message, values, path=''):
    """Set fields of `message` from a mapping; return the message.

    Nested messages take mappings, arrays and sequences take lists (of mappings for
    messages); integers are accepted where a float is expected.

    Parameters
    ----------
    message : a ROS message
    values : dict
        Field name -> value; fields left out keep their defaults.
    path : str
        Where `message` sits in the outer message, for error texts.

    Raises
    ------
    InputError
        Naming the field, if a field is unknown or a value has the wrong type or length.
    """
    if not isinstance(values, dict):
        raise InputError(f'{path or type(message).__name__} takes a mapping of field names, '
                         f'got {quoted(values)}')
    fields = list(message.get_fields_and_field_types())
    for name, value in values.items():
        label = name if isinstance(name, str) and len(name) <= MAX_NAME else quoted(name)
        where = f'{path}.{label}' if path else label
        if name not in fields:
            raise InputError(f'unknown field {where!r} of {type(message).__name__}; its '
                             f'fields: {", ".join(fields) or "none"}')
        slot_type = message.SLOT_TYPES[fields.index(name)]
        converted = _field_value(slot_type, value, where)
        try:
            setattr(message, name, converted)
        except (AssertionError, TypeError, ValueError) as error:
            raise InputError(f'{where}: {error}') from None
    return message


def _field_value(slot_type, value, where):
    if isinstance(slot_type, definition.NamespacedType):
        return set_fields(_message_class(slot_type)(), value, where)
    if isinstance(slot_type, definition.AbstractNestedType):
        return _sequence_value(slot_type, value, where)
    return _scalar_value(slot_type, value, where)


def _sequence_value(slot_type, value, where):
    if not isinstance(value, (list, tuple)):
        raise InputError(f'{where} takes a list, got {quoted(value)}')
    if isinstance(slot_type, definition.Array) and len(value) != slot_type.size:
        raise InputError(f'{where} takes exactly {slot_type.size} values, got {len(value)}')
    if (isinstance(slot_type, definition.BoundedSequence)
            and len(value) > slot_type.maximum_size):
        raise InputError(f'{where} takes at most {slot_type.maximum_size} values, '
                         f'got {len(value)}')
    return [_field_value(slot_type.value_type, item, f'{where}[{index}]')
            for index, item in enumerate(value)]


def _scalar_value(slot_type, value, where):
    typename = getattr(slot_type, 'typename', None)
    if typename in definition.FLOATING_POINT_TYPES:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f'{where} takes a number, got {quoted(value)}')
        return float(value)
    if typename in definition.INTEGER_TYPES:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f'{where} takes an integer, got {quoted(value)}')
        return _in_range(typename, value, where)
    if typename == definition.BOOLEAN_TYPE and not isinstance(value, bool):
        raise InputError(f'{where} takes true or false, got {quoted(value)}')
    if isinstance(slot_type, definition.AbstractGenericString):
        if not isinstance(value, str):
            raise InputError(f'{where} takes a string, got {quoted(value)}')
        limit = getattr(slot_type, 'maximum_size', None)
        if limit is not None and len(value) > limit:
            raise InputError(f'{where} takes at most {limit} characters, got {len(value)}')
    return value


def _in_range(typename, value, where):
    # The generated setters check ranges only when asked to (ROS_PYTHON_CHECK_FIELDS).
    bits = INTEGER_BITS.get(typename)
    if bits is None:
        return value
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if typename.startswith('int') \
        else (0, (1 << bits) - 1)
    if not low <= value <= high:
        raise InputError(f'{where} is a {typename}: it takes {low} to {high}, got '
                         f'{quoted(value)}')
    return value


def _message_class(slot_type):
    return interface_type('/'.join([*slot_type.namespaces, slot_type.name]))


def message_to_dict(message):
    """Return a message as a dict of plain Python values (nested dicts and lists)."""
    return {name: _plain(getattr(message, name))
            for name in message.get_fields_and_field_types()}


def _plain(value):
    if hasattr(value, 'get_fields_and_field_types'):
        return message_to_dict(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple, array.array)):
        return [_plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        # A `byte` field (DiagnosticStatus.level) is a bytes of length 1 in rclpy: its number,
        # as JSON and YAML print it (not a bytes object, YAML's '!!binary AA==').
        return value[0] if len(value) == 1 else list(value)
    return value


# --- the client node ----------------------------------------------------------------------


class RosClient:
    """One node in a context of its own, spun in bounded loops; use it as a context manager.

    Parameters
    ----------
    node_name : str, optional
        Default: 'manip_design_client_<pid>', unique on the machine.
    args : list of str, optional
        Command-line arguments for rclpy (--ros-args ...).
    namespace : str
        Relative names of services, actions and topics are in this namespace.

    Notes
    -----
    rclpy installs no signal handler here: Ctrl-C raises KeyboardInterrupt in the caller and
    the context stays up, so that a running goal can still be cancelled.
    """

    def __init__(self, node_name=None, args=None, namespace=DEFAULT_NAMESPACE):
        self.namespace = namespace
        # Service calls sent again because no response came (for a caller to report).
        self.resent_calls = 0
        self.context = rclpy.Context()
        rclpy.init(args=args, context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(
                node_name or f'manip_design_client_{os.getpid()}', context=self.context,
                start_parameter_services=False)
            self._executor = SingleThreadedExecutor(context=self.context)
            self._executor.add_node(self.node)
        except BaseException:
            self.context.try_shutdown()
            raise
        self._clients = {}
        self._action_client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def close(self):
        """Destroy the node and shut the context down."""
        self._executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    def spin_until(self, done, timeout_s):
        """Spin until done() holds; return False if `timeout_s` passed first."""
        deadline = time.monotonic() + timeout_s
        while not done():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False
            self._executor.spin_once(timeout_sec=min(SPIN_STEP_S, remaining))
        return True

    def wait_until(self, done, timeout_s):
        """Sleep in short steps until done() holds; return False if `timeout_s` passed first.

        For conditions on the ROS graph, which discovery updates without the executor.
        """
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() >= deadline:
                return False
            time.sleep(GRAPH_POLL_S)
        return True

    # --- names ---------------------------------------------------------------------------

    def find(self, name, kinds, timeout_s=DEFAULT_WAIT_S):
        """Return the Endpoint of `name`, waiting for it to appear in the graph.

        Parameters
        ----------
        name : str
            Absolute, or relative to the client's namespace.
        kinds : sequence of Kind
            What it may be, in order of preference.

        Raises
        ------
        ClientTimeout
            If no such name appears within `timeout_s`.
        """
        absolute = resolve_name(name, self.namespace)
        found = []

        def look():
            for kind in kinds:
                types = dict(self._names_and_types(kind)).get(absolute)
                if types:
                    found.append(Endpoint(kind, absolute, types[0]))
                    return True
            return False

        if not self.wait_until(look, timeout_s):
            what = ' or '.join(kind.value for kind in kinds)
            raise ClientTimeout(f'no {what} {absolute} within {timeout_s:g} s: are the '
                                'nodes up (manip-design bringup)?')
        return found[0]

    def _names_and_types(self, kind):
        if kind is Kind.SERVICE:
            return self.node.get_service_names_and_types()
        if kind is Kind.ACTION:
            return get_action_names_and_types(self.node)
        return self.node.get_topic_names_and_types()

    # --- services ------------------------------------------------------------------------

    def call(self, service_type, name, request, timeout_s=DEFAULT_WAIT_S, retries=0,
             on_retry=None):
        """Call a service; return its response, calling again if no response comes.

        The services of this package are idempotent: a request whose response was lost
        (the middleware drops one now and then under load) can be sent again.

        Parameters
        ----------
        service_type : a service class (SolveIGM)
        name : str
            Absolute, or relative to the client's namespace.
        request : service_type.Request
        timeout_s : float
            Deadline for the server to appear and for its answer (s); the time left once
            the server is there is shared out evenly among the 1 + `retries` attempts.
        retries : int
            How many times to send the request again after an attempt got no response.
        on_retry : callable(attempt, attempts, waited_s), optional
            Called before each repeated attempt (attempt counts from 1).

        Raises
        ------
        ClientTimeout
            If no server appears, or no attempt gets a response, within `timeout_s`.
        """
        deadline = time.monotonic() + timeout_s
        key = (service_type, resolve_name(name, self.namespace))
        if key not in self._clients:
            # A deep response queue: a burst of calls gets every response (names.py).
            self._clients[key] = self.node.create_client(*key, qos_profile=SERVICE_QOS)
        client = self._clients[key]
        if not self.wait_until(client.service_is_ready, timeout_s):
            raise ClientTimeout(f'no service {key[1]} within {timeout_s:g} s')
        attempts = 1 + retries
        for attempt in range(1, attempts + 1):
            attempt_s = (deadline - time.monotonic()) / (attempts - attempt + 1)
            future = client.call_async(request)
            if self.spin_until(future.done, attempt_s):
                return future.result()
            # A response that comes after this is dropped by rclpy (no pending request).
            client.remove_pending_request(future)
            if attempt < attempts:
                self.resent_calls += 1
                if on_retry is not None:
                    on_retry(attempt + 1, attempts, attempt_s)
        tries = f' ({attempts} attempts)' if attempts > 1 else ''
        raise ClientTimeout(f'{key[1]} did not answer within {timeout_s:g} s{tries}')

    # --- actions -------------------------------------------------------------------------

    def send_goal(self, action_type, name, goal, on_feedback=None, timeout_s=DEFAULT_WAIT_S):
        """Send a goal; return its ClientGoalHandle once the server accepted or rejected it.

        A goal is sent once, never again: running it twice is not the same as once.

        Parameters
        ----------
        action_type : an action class (OptimiseDesign)
        name : str
            Absolute, or relative to the client's namespace.
        goal : action_type.Goal
        on_feedback : callable(action_type.Feedback), optional
            Called from the spin loops of `goal_result` and `cancel_goal`.
        timeout_s : float
            Deadline for the server to appear and for its answer to the goal, each (s).

        Raises
        ------
        ClientTimeout
            If no server appears, or it does not answer, within `timeout_s`.
        """
        absolute = resolve_name(name, self.namespace)
        client = ActionClient(self.node, action_type, absolute,
                              goal_service_qos_profile=SERVICE_QOS,
                              result_service_qos_profile=SERVICE_QOS,
                              cancel_service_qos_profile=SERVICE_QOS)
        if not self.wait_until(client.server_is_ready, timeout_s):
            raise ClientTimeout(f'no action server {absolute} within {timeout_s:g} s')
        callback = None if on_feedback is None else (lambda msg: on_feedback(msg.feedback))
        future = client.send_goal_async(goal, feedback_callback=callback)
        try:
            answered = self.spin_until(future.done, timeout_s)
        except KeyboardInterrupt:
            # The server may accept the goal all the same: cancel it, or it keeps running.
            if self.spin_until(future.done, DEFAULT_WAIT_S) and future.result().accepted:
                self.cancel_goal(future.result())
            raise
        if not answered:
            raise ClientTimeout(f'{absolute} did not answer the goal within {timeout_s:g} s')
        # goal_result watches this server: a result never comes from a server that is gone.
        self._action_client = client
        return future.result()

    def goal_result(self, handle, timeout_s):
        """Wait for an accepted goal's result; return its GoalOutcome.

        Raises
        ------
        ClientTimeout
            If the result does not arrive within `timeout_s`; the goal is then cancelled.
        """
        future = handle.get_result_async()

        def finished():
            return future.done() or not self._action_client.server_is_ready()

        if not self.spin_until(finished, timeout_s):
            self.cancel_goal(handle, DEFAULT_WAIT_S)
            raise ClientTimeout(f'no result within {timeout_s:g} s: the goal was cancelled')
        if not future.done() and not self.spin_until(future.done, LAST_RESULT_S):
            raise ClientTimeout('the action server went away before sending the result')
        return GoalOutcome(status=future.result().status, result=future.result().result)

    def cancel_goal(self, handle, timeout_s=DEFAULT_WAIT_S):
        """Cancel a goal and wait for its result (the best found so far); return its outcome.

        Raises
        ------
        ClientTimeout
            If the server does not answer the cancel request, or send the result, within
            `timeout_s` each.
        """
        cancel = handle.cancel_goal_async()
        if not self.spin_until(cancel.done, timeout_s):
            raise ClientTimeout(f'the action server did not answer the cancel request within '
                                f'{timeout_s:g} s')
        future = handle.get_result_async()
        if not self.spin_until(future.done, timeout_s):
            raise ClientTimeout(f'no result within {timeout_s:g} s after cancelling')
        return GoalOutcome(status=future.result().status, result=future.result().result)

    # --- topics --------------------------------------------------------------------------

    def echo(self, name, on_message, count=None, timeout_s=DEFAULT_WAIT_S):
        """Subscribe to a topic and pass each message to `on_message`; return how many came.

        Waits for a publisher first. The subscription's QoS follows the publishers' (as
        `ros2 topic echo` does): a transient-local publisher's latest message comes too.

        Parameters
        ----------
        name : str
            Absolute, or relative to the client's namespace.
        on_message : callable(message)
        count : int, optional
            Stop after this many messages; None: only the deadline stops.
        timeout_s : float
            Deadline for the whole echo, the wait for a publisher included (s).

        Raises
        ------
        ClientTimeout
            If no publisher of the topic appears within `timeout_s`.
        """
        deadline = time.monotonic() + timeout_s
        endpoint = self.find(name, [Kind.TOPIC], timeout_s)
        if not self.wait_until(lambda: self.node.count_publishers(endpoint.name) > 0,
                               deadline - time.monotonic()):
            raise ClientTimeout(f'no publisher on {endpoint.name} within {timeout_s:g} s')
        received = []

        def callback(message):
            received.append(None)
            on_message(message)

        subscription = self.node.create_subscription(
            endpoint.interface, endpoint.name, callback, self.publisher_qos(endpoint.name))
        try:
            self.spin_until(lambda: count is not None and len(received) >= count,
                            deadline - time.monotonic())
        finally:
            self.node.destroy_subscription(subscription)
        return len(received)

    def publisher_qos(self, topic):
        """Return a subscription QoS that matches every publisher of `topic` now known."""
        profiles = [info.qos_profile for info in self.node.get_publishers_info_by_topic(topic)]
        durable = bool(profiles) and all(
            p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
        reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
        return QoSProfile(
            depth=ECHO_QUEUE_DEPTH,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
            reliability=(ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT))
