"""The orderly stop of an executor: no callback outlives the stop, none is left unfinished.

rclpy 7.1.6's Executor.shutdown() returns while a callback of its thread pool still runs; the
nodes destroyed then were destroyed under it ("cannot use Destroyable because destruction
was requested", now and then a crash of the middleware). runtime.stop_executor waits.
"""

import os
import threading

import rclpy
from rclpy.executors import MultiThreadedExecutor

from manip_design.ros.runtime import stop_executor


def test_the_stop_waits_for_a_running_callback_before_it_returns():
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('slow_callback', context=context)
    started, release, ended = threading.Event(), threading.Event(), threading.Event()

    def slow():
        timer.cancel()
        started.set()
        # Held until the stop has begun: the stop must wait for it.
        release.wait(timeout=30.0)
        ended.set()

    timer = node.create_timer(0.01, slow)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    try:
        while not started.is_set():
            executor.spin_once(timeout_sec=0.1)
        releaser = threading.Timer(0.5, release.set)
        releaser.start()
        assert stop_executor(executor, timeout_s=30.0)
        # Returned only once the callback had ended, never under it.
        assert ended.is_set()
        releaser.join()
    finally:
        release.set()
        node.destroy_node()
        context.try_shutdown()


def test_the_stop_gives_up_on_a_callback_that_does_not_end(capsys):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('stuck_callback', context=context)
    started, release = threading.Event(), threading.Event()

    def stuck():
        timer.cancel()
        started.set()
        release.wait(timeout=30.0)

    timer = node.create_timer(0.01, stuck)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    try:
        while not started.is_set():
            executor.spin_once(timeout_sec=0.1)
        assert not stop_executor(executor, timeout_s=0.2)
        assert 'did not end' in capsys.readouterr().err
    finally:
        release.set()
        node.destroy_node()
        context.try_shutdown()
