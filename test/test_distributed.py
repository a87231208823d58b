"""Brute force on a Dask cluster: the serial answer to the bit, stop, a lost worker, bad input.

One LocalCluster of two worker processes, on loopback, serves the whole module; the tests
that need another cluster connect to its scheduler with other settings.
"""

from dataclasses import replace
import functools
import json
import os
import signal
import time

from action_msgs.msg import GoalStatus
import numpy as np
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from ros_helpers import RosHarness

from manip_design.action import OptimiseDesign
from manip_design.cli import main
from manip_design.criteria.criterion import min_criterion
from manip_design.errors import ClusterError, ParameterError
from manip_design.optimise import brute_force, Method, optimise, optimise_brute_force
from manip_design.optimise.distributed import ClusterSpec, scheduler_address, SweepCluster
from manip_design.optimise.grid_matrix import GridMatrix
from manip_design.ros.conversions import ResultCode
from manip_design.ros.optimiser_node import OptimiserNode

pytestmark = pytest.mark.slow

CHUNK = 32768
# Small tasks: dozens of them even on small grids, finishing in any order.
TASK_EVALUATIONS = 200_000
# Nothing listens on port 1 of the loopback interface.
UNREACHABLE = 'tcp://127.0.0.1:1'
# How long a stopped run may take to return (s); the benchmark measures it properly.
STOP_DEADLINE_S = 5.0
ACTION = '/manip_design/optimise_design'


@pytest.fixture(scope='module')
def cluster():
    with SweepCluster(ClusterSpec(workers=2, task_evaluations=TASK_EVALUATIONS)) as cluster:
        yield cluster


@pytest.fixture(scope='module')
def fine_grid(params, config):
    """The report's box at step 0.01: 21^4 designs, 8.75 million evaluations."""
    return config.grid.grid(params.design.xi, step=0.01, count=21)


@pytest.fixture(scope='module')
def fine_serial(params, fine_grid):
    return brute_force(GridMatrix(fine_grid, params), CHUNK)


def connect(cluster, **settings):
    """Return another client of the module's cluster, with other settings."""
    return SweepCluster(ClusterSpec(scheduler=cluster.address, **settings))


def test_two_workers_equal_the_serial_run(cluster, params, config, fine_grid, fine_serial):
    assert cluster.workers == 2
    assert cluster.address.startswith('tcp://127.0.0.1:')
    assert cluster.search(fine_grid, params, CHUNK) == fine_serial
    grid = config.grid.grid(params.design.xi)
    expected = optimise_brute_force(grid, params, CHUNK)
    result = optimise(Method.BRUTE, grid, params, config, cluster=cluster)
    assert (result.xi, result.min_J, result.evaluations, result.cancelled) == (
        expected.xi, expected.min_J, expected.evaluations, False)
    assert result.message == expected.message + ' on 2 local Dask workers'


def test_ties_go_to_the_lowest_index_as_in_the_serial_run(cluster, params, config):
    # Links too short to reach the workspace: every design's min_J is 0, all tie.
    grid = config.grid.grid(params.design.xi, optimise=['L1', 'L2'], center=[0.15, 0.15],
                            step=0.01, count=9)
    serial = brute_force(GridMatrix(grid, params), CHUNK)
    assert (serial.index, serial.min_J) == (0, 0.0)
    with connect(cluster, task_evaluations=45) as one_design_per_task:
        assert one_design_per_task.search(grid, params, CHUNK) == serial


@pytest.mark.parametrize('changes', [{'name': 'worst-case', 'force': (0.0, -200.0)},
                                     {'name': 'path-peak', 'payloads': (0.0, 80.0)}])
def test_every_criterion_and_its_shortlist_equal_the_serial_run(
        cluster, params, config, changes):
    # The tasks take the criterion's own J matrix (the grid kernel), and each returns its
    # shortlist: merged in brute force's order, they are the serial run's.
    run_params = replace(params, criterion=replace(params.criterion, **changes))
    grid = config.grid.grid(params.design.xi, count=5)
    serial = optimise_brute_force(grid, run_params, CHUNK, top=7)
    with connect(cluster, task_evaluations=20_000) as small_tasks:
        result = small_tasks.brute_force(grid, run_params, CHUNK, top=7)
    assert (result.xi, result.min_J, result.evaluations) == (
        serial.xi, serial.min_J, serial.evaluations)
    assert [(entry.index, entry.min_J) for entry in result.designs] == [
        (entry.index, entry.min_J) for entry in serial.designs]


def test_progress_as_tasks_complete(cluster, params, fine_grid, fine_serial):
    reports = []
    cluster.search(fine_grid, params, CHUNK, reports.append)
    counts = [report.evaluations for report in reports]
    assert len(reports) > 10 and counts == sorted(counts)
    assert counts[-1] == fine_serial.evaluations
    assert reports[-1].best_value == fine_serial.min_J
    values = [report.best_value for report in reports]
    assert values == sorted(values)


def test_a_stop_cancels_the_tasks_with_the_best_design_so_far(cluster, params, config):
    # 184 million evaluations: a stop after the first task must not wait for the rest.
    grid = config.grid.grid(params.design.xi, optimise=['L1', 'L2', 'L3', 'l', 'alpha'],
                            step=0.01, count=21)
    reports, stopped_at = [], []

    def should_stop():
        # The first tasks hold the box's corner, designs that cannot reach everywhere.
        if reports and reports[-1].best_value > 0.0 and not stopped_at:
            stopped_at.append(time.monotonic())
        return bool(stopped_at)

    search = cluster.search(grid, params, CHUNK, reports.append, should_stop)
    assert time.monotonic() - stopped_at[0] < STOP_DEADLINE_S
    assert search.cancelled
    assert 0 < search.evaluations < grid.size * 45 // 10
    assert search.evaluations == reports[-1].evaluations
    assert search.min_J == reports[-1].best_value > 0.0
    xi = grid.designs(search.index)
    assert min_criterion(xi[None], params.mass, params.criterion)[0] == search.min_J
    # The cluster serves the next run at once.
    small = config.grid.grid(params.design.xi, count=3)
    assert cluster.search(small, params, CHUNK) == brute_force(GridMatrix(small, params))


def test_a_lost_worker_is_retried_without_changing_the_answer(cluster, params, fine_grid,
                                                              fine_serial):
    pids = list(cluster.client.run(os.getpid).values())
    killed = []

    def kill_one_worker(progress):
        if not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    assert cluster.search(fine_grid, params, CHUNK, kill_one_worker) == fine_serial
    assert killed
    # Its nanny starts a new worker process.
    cluster.client.wait_for_workers(2, timeout=30)
    assert pids[0] not in cluster.client.run(os.getpid).values()


def test_an_unreachable_scheduler_is_a_cluster_error_after_the_timeout():
    started = time.monotonic()
    with pytest.raises(ClusterError, match='cannot reach the Dask scheduler at '
                                           'tcp://127.0.0.1:1 within 0.5 s'):
        SweepCluster(ClusterSpec(scheduler=UNREACHABLE, connect_timeout_s=0.5))
    assert time.monotonic() - started < STOP_DEADLINE_S


@pytest.mark.parametrize('settings, message', [
    ({}, 'either a number of workers'),
    ({'workers': 2, 'scheduler': 'tcp://127.0.0.1:8786'}, 'not both'),
    ({'workers': -1}, 'at least 0'),
    ({'workers': 1.5}, 'whole number'),
    ({'workers': 1000}, 'at most 256'),
    ({'scheduler': 'http://127.0.0.1:8786'}, 'not a scheduler address'),
    ({'scheduler': 'tcp://127.0.0.1'}, 'not a scheduler address'),
    ({'scheduler': 'tcp://127.0.0.1:70000'}, 'not a scheduler address'),
    ({'workers': 1, 'connect_timeout_s': 0.0}, 'must be positive'),
    ({'workers': 1, 'task_evaluations': 0}, 'at least 1'),
])
def test_bad_cluster_settings(settings, message):
    with pytest.raises(ParameterError, match=message):
        ClusterSpec(**settings)


def test_addresses():
    assert scheduler_address('127.0.0.1:8786') == 'tcp://127.0.0.1:8786'
    assert scheduler_address(' tls://[::1]:8786 ') == 'tls://[::1]:8786'


def test_command_line_on_the_cluster(cluster, params, config, capsys):
    argv = ['optimise', '--method', 'brute', '--json', '--count', '5']
    assert main(argv) == 0
    serial = json.loads(capsys.readouterr().out)
    assert main(argv + ['--scheduler', cluster.address]) == 0
    distributed = json.loads(capsys.readouterr().out)
    for key in ('xi', 'min_J', 'evaluations', 'cancelled'):
        assert distributed[key] == serial[key]
    assert distributed['message'].endswith(f'on the Dask cluster at {cluster.address}')


def test_command_line_starts_a_local_cluster(capsys):
    assert main(['optimise', '--method', 'brute', '--json', '--count', '3',
                 '--workers', '1']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['evaluations'] == 81 * 45
    assert result['message'].endswith('on 1 local Dask workers')


@pytest.mark.parametrize('argv, named', [
    (['--workers', '0'], 'at least 1 worker'),
    (['--workers', '-2'], 'at least 1 worker'),
    (['--workers', 'two'], 'not a whole number'),
    (['--workers', '2', '--scheduler', UNREACHABLE], 'not allowed with'),
    (['--scheduler', UNREACHABLE, '--scheduler-timeout', '0.5'],
     'cannot reach the Dask scheduler at tcp://127.0.0.1:1 within 0.5 s'),
    (['--scheduler', 'localhost'], 'not a scheduler address'),
    (['--method', 'culling', '--workers', '2'], 'apply to --method brute only'),
])
def test_bad_cluster_options_exit_2_with_one_line(capsys, argv, named):
    argv = ['optimise'] + (argv if '--method' in argv else ['--method', 'brute'] + argv)
    started = time.monotonic()
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    error = capsys.readouterr().err
    assert code == 2
    assert named in error and error.count('\n') == 1
    assert time.monotonic() - started < STOP_DEADLINE_S


def _node_harness(**parameters):
    overrides = [Parameter(name, value=value) for name, value in parameters.items()]
    harness = RosHarness([functools.partial(OptimiserNode, parameter_overrides=overrides)])
    harness.action = ActionClient(harness.client_node, OptimiseDesign, ACTION)
    harness.spin_until(harness.action.server_is_ready)
    return harness


def _close(harness):
    # As the node tests do: a goal left running stops with the context.
    harness.action.destroy()
    harness.context.try_shutdown()
    harness.close()


def _run_goal(harness, feedback=None, cancel_after_feedback=False, **fields):
    callback = None if feedback is None else (lambda message: feedback.append(message.feedback))
    future = harness.action.send_goal_async(OptimiseDesign.Goal(**fields),
                                            feedback_callback=callback)
    harness.spin_until(future.done)
    handle = future.result()
    if cancel_after_feedback:
        harness.spin_until(lambda: feedback)
        cancel = handle.cancel_goal_async()
        harness.spin_until(cancel.done)
    result = handle.get_result_async()
    harness.spin_until(result.done)
    return result.result().status, result.result().result


def test_the_node_runs_brute_force_on_the_cluster(cluster, params, config):
    harness = _node_harness(dask_scheduler=cluster.address, feedback_rate_hz=50.0)
    try:
        status, result = _run_goal(harness, method='brute', n_min=[2], n_max=[2])
        expected = optimise_brute_force(config.grid.grid(params.design.xi, count=5), params)
        assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
        outcome = result.outcome
        assert (outcome.evaluations, outcome.min_j) == (expected.evaluations, expected.min_J)
        np.testing.assert_array_equal(
            [outcome.design.l1, outcome.design.l2, outcome.design.l3, outcome.design.l,
             outcome.design.alpha], expected.xi_full)
        assert result.message.endswith(f'on the Dask cluster at {cluster.address}')
        # 41^4 designs, far longer than the test: it ends by a cancel.
        feedback = []
        started = time.monotonic()
        status, result = _run_goal(harness, feedback, cancel_after_feedback=True,
                                   method='brute', step=[0.001], n_min=[20], n_max=[20])
        assert (status, result.code) == (GoalStatus.STATUS_CANCELED, ResultCode.CANCELED)
        assert 0 < feedback[-1].evaluations <= result.outcome.evaluations < 41 ** 4 * 45
        assert time.monotonic() - started < 2 * STOP_DEADLINE_S
    finally:
        _close(harness)


def test_the_node_answers_an_unreachable_scheduler_with_its_code():
    harness = _node_harness(dask_scheduler=UNREACHABLE, dask_timeout_s=0.5)
    try:
        status, result = _run_goal(harness, method='brute', n_min=[1], n_max=[1])
        assert (status, result.code) == (GoalStatus.STATUS_ABORTED,
                                         ResultCode.CLUSTER_UNAVAILABLE)
        assert 'cannot reach the Dask scheduler at tcp://127.0.0.1:1' in result.message
        # Methods that run in the node's process are not affected; the node keeps serving.
        status, result = _run_goal(harness, method='culling', n_min=[1], n_max=[1])
        assert (status, result.code) == (GoalStatus.STATUS_SUCCEEDED, ResultCode.SUCCESS)
    finally:
        _close(harness)


@pytest.mark.parametrize('parameters, named', [
    ({'dask_workers': 2, 'dask_scheduler': 'tcp://127.0.0.1:8786'}, 'not both'),
    ({'dask_scheduler': 'nowhere'}, 'not a scheduler address'),
])
def test_the_node_refuses_bad_cluster_parameters(monkeypatch, parameters, named):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(ParameterError, match=named):
            OptimiserNode(context=context, parameter_overrides=[
                Parameter(name, value=value) for name, value in parameters.items()])
    finally:
        context.try_shutdown()
