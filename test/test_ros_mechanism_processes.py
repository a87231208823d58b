"""The five-bar through the real transport: `manip-design bringup --mechanism five-bar` and
the command line's calls (what `ros2 service call` and `ros2 action send_goal` do), against
the core; a bad mechanism file refusing a node's start in one line, exit code 2.
"""

from dataclasses import replace
import json
import subprocess

import numpy as np
import pytest
from ros_processes import CLI, node_environment, start_node, stop_processes

from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.registry import load_mechanism
from manip_design.ros.client import Kind, RosClient

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures('private_ros_domain')]

START_DEADLINE_S = 60.0
CALL_DEADLINE_S = 60.0
STOP_DEADLINE_S = 20.0
FIVE_BAR = load_mechanism('five-bar')


@pytest.fixture(scope='module')
def bringup(tmp_path_factory, private_ros_domain):
    """The three nodes serving the five-bar in one process, once they serve."""
    log_path = tmp_path_factory.mktemp('five_bar') / 'bringup.log'
    with open(log_path, 'wb') as log:
        process = subprocess.Popen(CLI + ['bringup', '--mechanism', 'five-bar'],
                                   env=node_environment(), stdout=log,
                                   stderr=subprocess.STDOUT)
    ros = RosClient()
    try:
        for name, kind in (('evaluate_design', Kind.SERVICE), ('optimise_design', Kind.ACTION),
                           ('plan_trajectory', Kind.SERVICE)):
            ros.find(name, [kind], START_DEADLINE_S)
        yield process
    finally:
        ros.close()
        stop_processes([process], STOP_DEADLINE_S)


def call(*arguments):
    """Run `manip-design call ... --json`; return its last JSON object."""
    done = subprocess.run(CLI + ['call', *arguments, '--json'], env=node_environment(),
                          capture_output=True, text=True, timeout=CALL_DEADLINE_S)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_five_bar_through_the_command_line(bringup):
    evaluation = call('evaluate_design')
    expected = generic.evaluate(FIVE_BAR, FIVE_BAR.spec.nominal, generic.MechanismCriterion())
    assert evaluation['tau_max'] == pytest.approx(1.0 / float(expected.J.min()), rel=1e-12)
    assert round(evaluation['tau_max'], 2) == 363.11
    igm = call('solve_igm', '{x: -0.5, y: 0.4}')
    assert igm['passive_names'] == ['t1', 't2'] and igm['reachable']
    goal = call('optimise_design', '{method: brute, n_min: [1], n_max: [1]}')
    grid = generic.default_grid(FIVE_BAR)
    core = generic.grid_search(FIVE_BAR, replace(grid, count=(3, 3, 3, 3)),
                               generic.MechanismCriterion(), 'brute')
    outcome = goal['result']['outcome']
    assert outcome['design']['mechanism'] == 'five-bar'
    np.testing.assert_allclose(outcome['design']['xi'], core.xi_full, atol=1e-12)


def test_a_bad_mechanism_file_refuses_the_start_in_one_line(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text(open(FIVE_BAR.spec.source).read().replace('cuts:', 'cutz:'))
    # A namespace of its own: the module's bring-up serves /manip_design meanwhile.
    process = start_node('model', {'mechanism': str(path)}, namespace='/broken_mechanism',
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, stderr = process.communicate(timeout=START_DEADLINE_S)
    assert process.returncode == 2
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert 'broken.yaml' in lines[0] and 'cut' in lines[0]
