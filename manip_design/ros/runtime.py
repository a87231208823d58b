"""Running nodes: one executor, a clean shutdown on Ctrl-C or SIGTERM, an exit code."""

import os
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import (
    ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor)

from ..errors import ManipDesignError

MIN_THREADS = 4
DISCOVERY_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOCALHOST = 'LOCALHOST'
# How often the spin loop looks whether the context is still up.
SPIN_STEP_S = 0.1


def keep_discovery_local():
    """Make ROS discovery stay on this machine unless the environment already says more.

    ROS 2's default discovery range reaches the whole subnet: every process of this package
    starts on loopback instead.
    """
    os.environ.setdefault(DISCOVERY_VARIABLE, LOCALHOST)


def run_nodes(node_factories, args=None):
    """Create the nodes, spin them in one executor, shut down cleanly.

    The executor is a MultiThreadedExecutor when a node's class sets
    `parallel_callbacks = True` (a node whose callbacks run long, like an action), and
    otherwise rclpy's SingleThreadedExecutor, whose dispatch costs less per callback.

    Parameters
    ----------
    node_factories : sequence of callable() -> rclpy.node.Node
        Called after rclpy.init(), in order.
    args : list of str, optional
        Command-line arguments for rclpy (--ros-args ...).

    Returns
    -------
    int
        0 after a requested shutdown, 2 if a node refused its parameters.
    """
    keep_discovery_local()
    # rclpy's default signal handlers turn SIGINT and SIGTERM into a shutdown of the
    # context, which ends the spin below.
    try:
        rclpy.init(args=args)
    except RuntimeError as error:  # rcl's own error: command-line arguments it cannot parse
        print(f'manip_design: error: {error}', file=sys.stderr)
        return 2
    nodes = []
    try:
        for factory in node_factories:
            nodes.append(factory())
    except (ManipDesignError, ParameterException, OSError) as error:
        # A start-up value of the wrong type or range, a parameter file that is missing.
        print(f'manip_design: error: {error}', file=sys.stderr)
        _destroy(nodes)
        return 2
    executor = make_executor(nodes)
    for node in nodes:
        executor.add_node(node)
    try:
        # Not executor.spin(): it can miss the wake-up of a shutdown under load and wait on.
        while rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_STEP_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        _destroy(nodes)
    return 0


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
