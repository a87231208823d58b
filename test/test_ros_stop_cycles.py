"""Many stops in a row: a cell stops its processes hundreds of times a day.

Each cycle starts a bring-up, waits until it serves, puts it in one situation (idle, a goal
running, a burst of requests in flight), stops it with SIGINT or SIGTERM, and accepts only
exit code 0 and a log without a traceback or a "never retrieved" exception (rclpy's line
for a callback that failed because its node was destroyed under it).
"""

import itertools
import signal
import subprocess

import pytest
from ros_processes import CLI, node_environment, stop_processes

from manip_design.action import OptimiseDesign
from manip_design.ros.client import Kind, RosClient
from manip_design.ros.codes import ResultCode
from manip_design.ros.names import SERVICE_QOS
from manip_design.srv import SolveIGM

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures('private_ros_domain')]

START_DEADLINE_S = 30.0
STOP_DEADLINE_S = 15.0
SITUATIONS = ('idle', 'mid-goal', 'under load')
SIGNALS = (signal.SIGINT, signal.SIGTERM)
# Every situation with every signal, twice: 12 stops.
CYCLES = list(itertools.product(SITUATIONS, SIGNALS)) * 2
BURST = 50
LONG_GOAL = {'method': 'brute', 'n_min': [20], 'n_max': [20], 'step': [0.001]}
FAULTS = ('never retrieved', 'Traceback', 'Destroyable', 'Segmentation', 'Fatal Python error')


def put_in(situation, client):
    """Leave the bring-up in `situation`, the work unfinished."""
    # Discovery now and then takes until the next announcement (3 s): a generous wait.
    answer = client.call(SolveIGM, 'solve_igm', SolveIGM.Request(x=-0.5, y=0.4),
                         START_DEADLINE_S)
    assert answer.code == ResultCode.SUCCESS
    if situation == 'mid-goal':
        handle = client.send_goal(OptimiseDesign, 'optimise_design',
                                  OptimiseDesign.Goal(**LONG_GOAL), timeout_s=START_DEADLINE_S)
        assert handle.accepted
    elif situation == 'under load':
        service = client.node.create_client(SolveIGM, '/manip_design/solve_igm',
                                            qos_profile=SERVICE_QOS)
        assert client.wait_until(service.service_is_ready, START_DEADLINE_S)
        for index in range(BURST):
            service.call_async(SolveIGM.Request(x=-0.5, y=0.2 + 0.01 * index))
        # Let the burst reach the node: spin a little without waiting for the answers.
        client.spin_until(lambda: False, 0.05)


def test_every_stop_in_a_row_is_clean(tmp_path):
    for cycle, (situation, number) in enumerate(CYCLES):
        log_path = tmp_path / f'bringup_{cycle}.log'
        with open(log_path, 'wb') as log:
            process = subprocess.Popen(CLI + ['bringup'], env=node_environment(), stdout=log,
                                       stderr=subprocess.STDOUT)
        try:
            with RosClient() as client:
                client.find('optimise_design', [Kind.ACTION], START_DEADLINE_S)
                put_in(situation, client)
                process.send_signal(number)
                code = process.wait(timeout=STOP_DEADLINE_S)
        finally:
            stop_processes([process], STOP_DEADLINE_S)
        text = log_path.read_text()
        where = f'cycle {cycle}: {situation}, {signal.Signals(number).name}'
        assert code == 0, f'{where}: exit {code}\n{text}'
        assert not [fault for fault in FAULTS if fault in text], f'{where}\n{text}'
