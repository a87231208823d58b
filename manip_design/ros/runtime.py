"""Running nodes: one executor, a clean shutdown on Ctrl-C or SIGTERM, an exit code."""

import os
import sys

import rclpy
from rclpy.executors import (
    ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor)

from ..errors import ManipDesignError

MIN_THREADS = 4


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
    # rclpy's default signal handlers turn SIGINT and SIGTERM into a shutdown of the
    # context, which ends the spin below.
    rclpy.init(args=args)
    nodes = []
    try:
        for factory in node_factories:
            nodes.append(factory())
    except ManipDesignError as error:
        print(f'manip_design: error: {error}', file=sys.stderr)
        _destroy(nodes)
        return 2
    executor = make_executor(nodes)
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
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
