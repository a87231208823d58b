"""Running nodes: one executor, one suite per namespace, a clean stop on Ctrl-C or SIGTERM.

`run_nodes` is the main loop of every node process (the node executables and
`manip-design bringup`):

- Discovery follows ROS's own defaults and the environment (ROS_AUTOMATIC_DISCOVERY_RANGE,
  ROS_STATIC_PEERS, ROS_DOMAIN_ID); nothing here changes them.
- Before its nodes exist, the process looks at the ROS graph for nodes of the same names in
  the same namespace, for up to DUPLICATE_WAIT_S (discovery needs that long), and refuses to
  start (exit code 2, one line naming them) if there are any: one suite per namespace.
- SIGINT and SIGTERM, once or repeatedly (a terminal's Ctrl-C reaches a node under
  `ros2 launch` twice: from the terminal, then from launch), ask for one orderly stop: the
  nodes end their running work while the executor still spins (a running goal is aborted
  with a result that says why, and that result is delivered), then every callback still
  running or queued ends, then the nodes are destroyed and the process exits with code 0,
  without a traceback. So does a process whose managed nodes were all shut down
  (`ros2 lifecycle set NODE shutdown`, lifecycle.py).

rclpy 7.1.6's `Executor.shutdown()` does not wait for running callbacks, though it says so:
it sets its flag, then tests the flag it has just set (`if not self._is_shutdown`) before
waiting, and returns at once (with a 2 s callback running it returned after 0.000 s). The
nodes destroyed then are destroyed under a callback of the thread pool: the callback fails
with "cannot use Destroyable because destruction was requested" (printed at exit as "The
following exception was never retrieved"), and now and then the middleware's C code crashes
(SIGSEGV). `stop_executor` waits for them before any node is destroyed.
"""

from collections import Counter
import ctypes
import math
import os
import signal
import sys
import threading
import time

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import (
    ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor)
from rclpy.signals import SignalHandlerOptions

from .lifecycle import FINALIZED
from ..errors import ManipDesignError

MIN_THREADS = 4
# How often the spin loop looks whether a stop was asked for.
SPIN_STEP_S = 0.1
# How long start-up looks for nodes of the same names before creating its own: Fast DDS
# usually discovers the nodes of another process within 0.2 s, but now and then only at the
# other participant's next announcement (every 3 s). The environment variable of that name
# sets another wait (s; 0: no check), e.g. longer across a slow network.
DUPLICATE_WAIT_VARIABLE = 'MANIP_DESIGN_DUPLICATE_WAIT_S'
DUPLICATE_WAIT_S = 3.5
GRAPH_POLL_S = 0.02
# How long the nodes get to end their running work after a stop was asked for; a goal sees
# the stop within one chunk of evaluations.
STOP_WORK_S = 5.0
# After work was stopped: time for the executor to send its last answers (a goal's result)
# and for the middleware to deliver them before the node and its server are destroyed.
LAST_ANSWERS_S = 0.3
EXIT_OK, EXIT_REFUSED = 0, 2
# glibc's mallopt parameter, and the size from which every allocation gets pages of its own,
# given back to the system when it is freed. glibc's default threshold (128 KiB) rises to
# the size of each large block freed, up to 32 MiB: the copies of a refused request of 10
# million characters then stay in the heaps of the executor's threads (a node went from 120
# to 214 MB after three, never given back; with this threshold, 146 MB, the middleware's one
# buffer it reuses).
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 256 * 1024
PROGRAM = 'manip_design'
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Turns the first SIGINT or SIGTERM into a request to stop; later ones are ignored.

    rclpy's own handlers would shut the context down at once (no goal could then be told
    why it ends), and its KeyboardInterrupt reaches whatever code runs at the second
    signal, usually a node's destroy_node.
    """

    def __init__(self):
        self._event = threading.Event()
        self.signal_name = None

    def install(self):
        """Handle SIGINT and SIGTERM with this request (main thread only)."""
        for number in STOP_SIGNALS:
            signal.signal(number, self._handle)

    def _handle(self, number, frame):
        self.signal_name = signal.Signals(number).name
        # From now on the process stops by itself within a bounded time. Later signals are
        # ignored: one arriving during Python's finalisation, when the interpreter has put
        # back the default handlers, would kill the process with that signal.
        for other in STOP_SIGNALS:
            signal.signal(other, signal.SIG_IGN)
        self._event.set()

    @property
    def requested(self):
        """Return True once a stop signal has arrived."""
        return self._event.is_set()

    @property
    def reason(self):
        """Return why the nodes stop, for logs and results."""
        return f'the node is shutting down ({self.signal_name or "shutdown"})'


def run_nodes(node_factories, args=None, node_names=()):
    """Create the nodes, spin them in one executor, stop cleanly; return the exit code.

    The executor is a MultiThreadedExecutor when a node's class sets
    `parallel_callbacks = True` (a node whose callbacks run long, like an action), and
    otherwise rclpy's SingleThreadedExecutor, whose dispatch costs less per callback.

    A node may take part in the orderly stop with two methods: `stop_work(reason)` (end
    the running work soon, telling its clients `reason`; return True if work was running)
    and `work_done()` (True once it has ended).

    Parameters
    ----------
    node_factories : sequence of callable() -> rclpy.node.Node
        Called after rclpy.init(), in order.
    args : list of str, optional
        Command-line arguments for rclpy (--ros-args ...).
    node_names : sequence of str
        The names the nodes will have; start-up refuses if nodes of these names already
        exist in the namespace of the ROS arguments. Empty: no check.

    Returns
    -------
    int
        0 after a requested stop, 2 if the nodes could not start (invalid parameters or
        arguments, nodes of the same names already running).
    """
    stop = StopRequest()
    stop.install()
    give_back_large_blocks()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as error:  # rcl's own error: command-line arguments it cannot parse
        return _refuse(error)
    nodes = []
    try:
        duplicates = existing_nodes(node_names, _duplicate_wait_s(), stop)
        if duplicates:
            return _refuse(duplicate_message(duplicates))
        for factory in node_factories:
            if stop.requested:
                return EXIT_OK
            nodes.append(factory())
        _spin(nodes, stop)
    except (ManipDesignError, ParameterException, OSError) as error:
        # A start-up value of the wrong type or range, a parameter file that is missing.
        return _refuse(error)
    finally:
        _destroy(nodes)
    return EXIT_OK


def give_back_large_blocks():
    """Let every large allocation of the process go back to the system when freed (glibc)."""
    try:
        ctypes.CDLL(None).mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    except (AttributeError, OSError):
        pass  # not glibc: its own allocator's policy holds


def _refuse(error):
    print(f'{PROGRAM}: error: {" ".join(str(error).split())}', file=sys.stderr)
    return EXIT_REFUSED


def _duplicate_wait_s():
    text = os.environ.get(DUPLICATE_WAIT_VARIABLE, '')
    if not text:
        return DUPLICATE_WAIT_S
    try:
        wait_s = float(text)
    except ValueError:
        wait_s = math.nan
    if not 0.0 <= wait_s <= 60.0:
        raise ManipDesignError(f'{DUPLICATE_WAIT_VARIABLE} must be 0 to 60 (s), got '
                               f'{text[:20]!r}')
    return wait_s


def existing_nodes(node_names, wait_s, stop=None):
    """Return the fully qualified names of nodes called `node_names` already in the graph.

    A probe node (in the namespace of the context's ROS arguments) watches the graph for up
    to `wait_s`, and returns as soon as one of the names appears.

    Parameters
    ----------
    node_names : sequence of str
        Node names, relative to the namespace.
    wait_s : float
        How long to wait for discovery (s).
    stop : StopRequest, optional
        Ends the wait early.

    Returns
    -------
    list of str
        Sorted; empty if none appeared.
    """
    if not node_names or wait_s <= 0.0:
        return []
    probe_name = f'manip_design_start_{os.getpid()}'
    probe = rclpy.create_node(probe_name, start_parameter_services=False, enable_rosout=False)
    try:
        own = (probe.get_name(), probe.get_namespace())
        if own[0] != probe_name:
            # A __node remap names every node of the process, this probe too.
            node_names = [own[0]]
        wanted = [(name, own[1]) for name in node_names]
        deadline = time.monotonic() + wait_s
        while True:
            counts = Counter(probe.get_node_names_and_namespaces())
            counts[own] -= 1
            found = [key for key in wanted if counts[key] > 0]
            if found or time.monotonic() >= deadline or (stop is not None and stop.requested):
                return sorted(full_name(*key) for key in found)
            time.sleep(GRAPH_POLL_S)
    finally:
        probe.destroy_node()


def full_name(name, namespace):
    """Return the fully qualified name of a node ('model', '/cell1' -> '/cell1/model')."""
    return f'{namespace.rstrip("/")}/{name}'


def duplicate_message(names):
    """Return the one-line refusal of a start-up that found `names` already running."""
    domain = rclpy.get_default_context().get_domain_id()
    return (f'{", ".join(names)} already running on ROS domain {domain}: one suite per '
            'namespace; stop it, or start this one in another namespace')


def _spin(nodes, stop):
    executor = make_executor(nodes)
    for node in nodes:
        executor.add_node(node)
    try:
        # Not executor.spin(): it can miss the wake-up of a shutdown under load and wait on.
        while rclpy.ok() and not stop.requested and not all_finalized(nodes):
            executor.spin_once(timeout_sec=SPIN_STEP_S)
        if rclpy.ok():
            _stop_work(nodes, executor, stop.reason)
    except ExternalShutdownException:
        pass
    finally:
        stop_executor(executor)


def stop_executor(executor, timeout_s=STOP_WORK_S):
    """Shut `executor` down and wait until no callback of it runs or waits to run.

    Parameters
    ----------
    executor : rclpy.executors.Executor
    timeout_s : float
        The longest wait for the running callbacks (s); a callback that takes longer (one
        that ignores the stop) is left running, with a warning.

    Returns
    -------
    bool
        True if every callback ended in time.
    """
    # rclpy's MultiThreadedExecutor keeps the tasks it handed to its thread pool in
    # `_futures` (7.1.6); the SingleThreadedExecutor runs each callback inside spin_once.
    # Waited for before shutdown(), which destroys the guard condition that a running
    # callback triggers when it ends.
    tasks = list(getattr(executor, '_futures', ()))
    deadline = time.monotonic() + timeout_s
    ended = True
    while ended and not all(task.done() for task in tasks):
        ended = time.monotonic() < deadline
        time.sleep(SPIN_STEP_S / 10)
    executor.shutdown(timeout_sec=0.0)
    if not ended:
        print(f'{PROGRAM}: warning: a callback did not end within {timeout_s:g} s of the '
              'stop', file=sys.stderr)
        return False
    for task in tasks:
        # Fetched and told here, once: not again as "never retrieved" at the task's end.
        error = task.exception()
        if error is not None:
            print(f'{PROGRAM}: a callback failed during the stop: {error!r}', file=sys.stderr)
    pool = getattr(executor, '_executor', None)
    if pool is not None:
        pool.shutdown(wait=True)
    return True


def all_finalized(nodes):
    """Return True once every managed node of `nodes` was shut down (lifecycle.py)."""
    states = [getattr(node, 'lifecycle_state', None) for node in nodes]
    return bool(states) and all(state == FINALIZED for state in states)


def _stop_work(nodes, executor, reason):
    """Let the nodes end their running work while the executor still serves them."""
    stopping = [node for node in nodes
                if hasattr(node, 'stop_work') and node.stop_work(reason)]
    if not stopping:
        return
    deadline = time.monotonic() + STOP_WORK_S
    while time.monotonic() < deadline and not all(node.work_done() for node in stopping):
        executor.spin_once(timeout_sec=SPIN_STEP_S / 10)
    last_answers = time.monotonic() + LAST_ANSWERS_S
    while time.monotonic() < last_answers:
        executor.spin_once(timeout_sec=SPIN_STEP_S / 10)


def make_executor(nodes):
    """Return the executor `nodes` need (see run_nodes)."""
    if any(getattr(type(node), 'parallel_callbacks', False) for node in nodes):
        # A long optimisation holds one thread: keep others free for services and timers.
        return MultiThreadedExecutor(num_threads=max(MIN_THREADS, os.cpu_count() or 1))
    return SingleThreadedExecutor()


def _destroy(nodes):
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()
