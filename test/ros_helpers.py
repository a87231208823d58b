"""Helpers of the in-process ROS tests: a private context, bounded spinning, service calls."""

import os
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import MultiThreadedExecutor

from manip_design.ros.runtime import stop_executor

DEADLINE_S = 10.0
# How long a spinning thread waits for work before it looks at its stop flag (s).
SPIN_PERIOD_S = 0.05
# The nodes' namespace, given as the launch file and the bring-up give it.
NAMESPACE = '/manip_design'


class SpinThread:
    """An executor spun in a thread of its own until `stop`.

    `stop` returns once the thread has left the executor: shutting the executor down after
    it destroys nothing the thread still waits on (rclpy's spin() in a thread, stopped by
    shutdown(), could raise InvalidHandle there).
    """

    def __init__(self, executor):
        self._executor = executor
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=SPIN_PERIOD_S)

    def stop(self):
        """Stop spinning and wait for the thread to end."""
        self._stop.set()
        self._thread.join()


class RosHarness:
    """Nodes under test and a client node in one private context, spun in bounded loops."""

    def __init__(self, node_factories, namespace=NAMESPACE):
        # In-process tests: nothing leaves the process.
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=['test', '--ros-args', '-r', f'__ns:={namespace}'])
        self.nodes = [factory(context=self.context) for factory in node_factories]
        self.client_node = rclpy.create_node('test_client', context=self.context)
        self.executor = MultiThreadedExecutor(context=self.context)
        for node in self.nodes + [self.client_node]:
            self.executor.add_node(node)
        self._clients = {}

    def spin_until(self, done, deadline_s=DEADLINE_S):
        """Spin until done() holds; fail after deadline_s."""
        deadline = time.monotonic() + deadline_s
        while not done():
            assert time.monotonic() < deadline, 'timed out'
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, service_type, name, request):
        """Call a service and return its response."""
        key = (service_type, name)
        if key not in self._clients:
            self._clients[key] = self.client_node.create_client(service_type, name)
        client = self._clients[key]
        self.spin_until(client.service_is_ready)
        future = client.call_async(request)
        self.spin_until(future.done)
        return future.result()

    def diagnostics(self, name, accept=lambda status: True, deadline_s=DEADLINE_S):
        """Return the first status named `name` on /diagnostics for which accept() holds."""
        found = []

        def on_array(array):
            found.extend(status for status in array.status
                         if status.name == name and accept(status))

        subscription = self.client_node.create_subscription(
            DiagnosticArray, '/diagnostics', on_array, 10)
        try:
            self.spin_until(lambda: found, deadline_s)
        finally:
            self.client_node.destroy_subscription(subscription)
        return found[0]

    def close(self):
        """Stop as the nodes' processes stop, destroy everything and shut the context down.

        stop_executor waits for the running callbacks and fetches their errors: rclpy's own
        shutdown returns at once, and a callback destroyed under it left a "never retrieved"
        line on stderr, printed later into whichever test collected it.
        """
        stop_executor(self.executor)
        for node in self.nodes + [self.client_node]:
            node.destroy_node()
        self.context.try_shutdown()
