"""Bursts through the real transport: one bring-up process, clients in this process.

A cell fires requests in bursts: 50 concurrent service requests from one client must all be
answered, and of 20 goals sent at once each must get a goal response (accepted, or rejected
because another runs) while a cancel sent meanwhile gets its reply. A goal whose client was
killed must not hold the optimiser.
"""

import subprocess
import sys
import time

import pytest
from rclpy.action import ActionClient
from ros_processes import CLI, node_environment, stop_processes

from manip_design.action import OptimiseDesign
from manip_design.ros.client import Kind, RosClient
from manip_design.ros.codes import ResultCode
from manip_design.ros.names import SERVICE_QOS
from manip_design.srv import SolveIGM

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures('private_ros_domain')]

START_DEADLINE_S = 30.0
STOP_DEADLINE_S = 15.0
ANSWER_DEADLINE_S = 30.0
REQUESTS = 50
GOALS = 20
# A brute force of 3^4 designs: done in well under a second.
SHORT_GOAL = {'method': 'brute', 'n_min': [1], 'n_max': [1]}
# A brute force of 41^4 designs: runs far longer than any test.
LONG_GOAL = {'method': 'brute', 'n_min': [20], 'n_max': [20], 'step': [0.001]}
# The same with a path criterion, 476 samples a design (1.3e9 evaluations, minutes with the
# grid kernel): it runs far longer than the graph takes to see a killed client gone (the
# lease of its participant, 2 s with SHORT_LEASE_PROFILE, 20 s by default). Its suite allows
# that many evaluations.
DOOMED_GOAL = dict(LONG_GOAL, criterion='path-peak')
DOOMED_PARAMETERS = '/**/optimiser:\n  ros__parameters:\n    max_goal_evaluations: 1000000000000\n'
# A client that sends that goal, says so, then sleeps until it is killed.
GOAL_CLIENT = f'''
import sys, time
import rclpy
from rclpy.action import ActionClient
from manip_design.action import OptimiseDesign
rclpy.init()
node = rclpy.create_node('doomed_client')
client = ActionClient(node, OptimiseDesign, '/doomed/optimise_design')
client.wait_for_server()
future = client.send_goal_async(OptimiseDesign.Goal(**{DOOMED_GOAL!r}))
rclpy.spin_until_future_complete(node, future)
print('accepted' if future.result().accepted else 'rejected', flush=True)
while True:
    rclpy.spin_once(node, timeout_sec=0.1)
'''
# How long the node may take to see a killed client gone: its check (optimiser_node
# CLIENT_GONE_S) plus the graph's discovery of the loss.
CLIENT_LOSS_DEADLINE_S = 60.0
# The doomed client's DDS participant announces a lease of 2 s instead of Fast DDS's 20 s:
# the graph drops it that much sooner once it is killed, and its goal computes that much less.
SHORT_LEASE_PROFILE = '''<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="short_lease" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseDuration><sec>2</sec></leaseDuration>
      <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
'''


@pytest.fixture(scope='module')
def bringup(tmp_path_factory, private_ros_domain):
    """The three nodes in one bring-up process; its log file."""
    log_path = tmp_path_factory.mktemp('bursts') / 'bringup.log'
    with open(log_path, 'wb') as log:
        process = subprocess.Popen(CLI + ['bringup'], env=node_environment(), stdout=log,
                                   stderr=subprocess.STDOUT)
    try:
        yield process, log_path
    finally:
        stop_processes([process], STOP_DEADLINE_S)


@pytest.fixture(scope='module')
def ros(bringup):
    """A client in this process, once the optimiser serves."""
    with RosClient() as client:
        client.find('optimise_design', [Kind.ACTION], START_DEADLINE_S)
        client.find('solve_igm', [Kind.SERVICE], START_DEADLINE_S)
        yield client


def spin_until(ros, done, deadline_s=ANSWER_DEADLINE_S):
    return ros.spin_until(done, deadline_s)


def wait_for_line(path, text, deadline_s):
    deadline = time.monotonic() + deadline_s
    while text not in path.read_text() and time.monotonic() < deadline:
        time.sleep(0.2)
    return text in path.read_text()


# A suite of its own, in a namespace of its own: no other client of its action may exist in
# the graph meanwhile (the node sees a client's loss as the loss of the action's last client,
# and this process may hold clients of /manip_design's from other tests).
DOOMED_NAMESPACE = '/doomed'


def test_a_killed_clients_goal_ends_and_frees_the_optimiser(ros, tmp_path):
    log_path = tmp_path / 'doomed_bringup.log'
    parameters = tmp_path / 'doomed.yaml'
    parameters.write_text(DOOMED_PARAMETERS)
    with open(log_path, 'wb') as log:
        suite = subprocess.Popen(CLI + ['bringup', '--namespace', DOOMED_NAMESPACE,
                                        '--params-file', str(parameters)],
                                 env=node_environment(), stdout=log, stderr=subprocess.STDOUT)
    try:
        ros.find(f'{DOOMED_NAMESPACE}/optimise_design', [Kind.ACTION], START_DEADLINE_S)
        kill_a_client_mid_goal(ros, log_path, tmp_path)
    finally:
        stop_processes([suite], STOP_DEADLINE_S)


def kill_a_client_mid_goal(ros, log_path, tmp_path):
    profile = tmp_path / 'short_lease.xml'
    profile.write_text(SHORT_LEASE_PROFILE)
    env = node_environment()
    env.update(FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
               FASTDDS_DEFAULT_PROFILES_FILE=str(profile))
    doomed = subprocess.Popen([sys.executable, '-c', GOAL_CLIENT], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert doomed.stdout.readline().decode().strip() == 'accepted'
    finally:
        doomed.kill()
        doomed.wait()
    assert wait_for_line(log_path, "the goal's client is gone", CLIENT_LOSS_DEADLINE_S), (
        log_path.read_text())
    handle = ros.send_goal(OptimiseDesign, f'{DOOMED_NAMESPACE}/optimise_design',
                           OptimiseDesign.Goal(**SHORT_GOAL))
    assert handle.accepted, 'the goal of the killed client still holds the optimiser'
    assert ros.goal_result(handle, ANSWER_DEADLINE_S).result.code == ResultCode.SUCCESS


def test_a_burst_of_50_requests_from_one_client_is_answered_whole(ros):
    client = ros.node.create_client(SolveIGM, '/manip_design/solve_igm', qos_profile=SERVICE_QOS)
    try:
        assert spin_until(ros, client.service_is_ready)
        futures = [client.call_async(SolveIGM.Request(x=-0.5, y=0.2 + 0.01 * index))
                   for index in range(REQUESTS)]
        spin_until(ros, lambda: all(future.done() for future in futures))
        answered = [future.result() for future in futures if future.done()]
        assert len(answered) == REQUESTS
        assert [response.code for response in answered] == [ResultCode.SUCCESS] * REQUESTS
    finally:
        ros.node.destroy_client(client)


def test_20_goals_at_once_each_get_a_goal_response_and_a_cancel_its_reply(ros):
    client = ActionClient(ros.node, OptimiseDesign, '/manip_design/optimise_design',
                          goal_service_qos_profile=SERVICE_QOS,
                          result_service_qos_profile=SERVICE_QOS,
                          cancel_service_qos_profile=SERVICE_QOS)
    try:
        assert spin_until(ros, client.server_is_ready)
        first = client.send_goal_async(OptimiseDesign.Goal(**LONG_GOAL))
        others = [client.send_goal_async(OptimiseDesign.Goal(**SHORT_GOAL))
                  for _ in range(GOALS - 1)]
        assert spin_until(ros, first.done)
        running = first.result()
        assert running.accepted
        cancel = running.cancel_goal_async()
        spin_until(ros, lambda: cancel.done() and all(goal.done() for goal in others))
        assert cancel.done(), 'the cancel request got no reply'
        assert [goal.done() for goal in others] == [True] * (GOALS - 1)
        result = running.get_result_async()
        assert spin_until(ros, result.done)
        assert result.result().result.code == ResultCode.CANCELED
        # Those that came while the long goal ran were rejected at goal time; any that came
        # after its cancel were accepted one at a time, and served.
        accepted = [goal.result() for goal in others if goal.result().accepted]
        assert len(accepted) < GOALS - 1
        for handle in accepted:
            served = handle.get_result_async()
            assert spin_until(ros, served.done)
            assert served.result().result.code == ResultCode.SUCCESS
    finally:
        client.destroy()
