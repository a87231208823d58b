"""The three nodes as real processes talking over loopback: every service against the core,
an optimisation goal, the joint-state stream's torques before and after the switch to the
optimised design, and a clean stop on SIGTERM."""

from pathlib import Path
import signal
import subprocess
import time

from conftest import arm
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from ros_processes import CLI, node_environment, NODE_EXECUTABLES, start_node, stop_processes
from std_srvs.srv import Trigger

from manip_design.action import OptimiseDesign
from manip_design.criteria.criterion import evaluate_design
from manip_design.model.dynamics import (
    gravity_torques, inverse_dynamics, mass_matrix, velocity_torques)
from manip_design.model.kinematics import dgm, igm, jacobian, JOINT_NAMES, passive_joints
from manip_design.model.params import Design, DESIGN_NAMES, InertiaReading, load_params, MassModel
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.optimise import load_optimise_config, make_grid, Method, optimise
from manip_design.ros.client import Kind, RosClient
from manip_design.ros.conversions import design_to_msg
from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM

ROOT = Path(__file__).resolve().parents[1]
PARAMS_FILE = ROOT / 'config' / 'nodes.yaml'
START_DEADLINE_S = 20.0
STOP_DEADLINE_S = 10.0
CALL_DEADLINE_S = 10.0
# Faster than the default 100 Hz, so that a few messages come quickly; the samples the node
# streams are the core's at this rate.
RATE_HZ = 200.0
STATES_PER_CHECK = 25
# A loaded 2-core machine now and then misses a tick or two of the 200 Hz stream.
MAX_TICKS_BETWEEN_STATES = 10
# A brute-force search of 3^4 designs around the report's grid centre.
GRID = {'names': ('L1', 'L2', 'L3', 'alpha'), 'step': 0.02, 'n_min': 1, 'n_max': 1}
CASES = 8
# Nodes and clients talk over loopback, in a ROS domain of the module's own.
# Nodes as real processes: slow, skipped by scripts/test.sh --fast.
pytestmark = [pytest.mark.slow, pytest.mark.usefixtures('private_ros_domain')]


@pytest.fixture(scope='module')
def nodes(tmp_path_factory, private_ros_domain):
    """The model, optimiser and trajectory nodes as processes; killed if a test left one."""
    logs = tmp_path_factory.mktemp('node_logs')
    processes = {}
    try:
        for node in NODE_EXECUTABLES:
            parameters = {'rate_hz': RATE_HZ} if node == 'trajectory' else None
            with open(logs / f'{node}.log', 'wb') as log:
                processes[node] = start_node(node, parameters, params_file=PARAMS_FILE,
                                             stdout=log, stderr=subprocess.STDOUT)
        yield processes, logs
    finally:
        stop_processes(list(processes.values()), STOP_DEADLINE_S)


@pytest.fixture(scope='module')
def client(nodes):
    """A client node in this process, once every node serves."""
    ros = RosClient()
    try:
        for name, kind in (('evaluate_design', Kind.SERVICE), ('optimise_design', Kind.ACTION),
                           ('restart_trajectory', Kind.SERVICE)):
            ros.find(name, [kind], START_DEADLINE_S)
        yield ros
    finally:
        ros.close()


@pytest.fixture(scope='module')
def model():
    return load_params()


def call(client, service_type, name, **fields):
    response = client.call(service_type, name, service_type.Request(**fields), CALL_DEADLINE_S)
    assert response.code == 0, response.message
    return response


def test_every_service_against_the_core(client, model, rng):
    design, mass = model.design, model.mass
    physical = MassModel.from_mu(mass.mu, gravity=mass.gravity,
                                 inertia=InertiaReading.PHYSICAL)
    points = model.criterion.workspace.points()
    for x_ee in points[rng.choice(len(points), CASES, replace=False)]:
        response = call(client, SolveIGM, 'solve_igm', x=float(x_ee[0]), y=float(x_ee[1]))
        q_active = igm(x_ee, design).q_active
        np.testing.assert_allclose(response.q, q_active, rtol=1e-12)
        np.testing.assert_allclose(response.q_passive, passive_joints(q_active, design),
                                   rtol=1e-12)
    for _ in range(CASES):
        q, qd, qdd = rng.uniform([-1.0, 0.3], [2.5, 2.8]), rng.normal(size=2), rng.normal(size=2)
        response = call(client, SolveDGM, 'solve_dgm', q=q.tolist())
        np.testing.assert_allclose([response.x, response.y], dgm(q, design), rtol=1e-12)
        np.testing.assert_allclose(response.jacobian, jacobian(q, design).ravel(), rtol=1e-12)
        for reading, masses in (('', mass), ('physical', physical)):
            response = call(client, SolveIDM, 'solve_idm', q=q.tolist(), qd=qd.tolist(),
                            qdd=qdd.tolist(), inertia=reading)
            np.testing.assert_allclose(
                response.tau, inverse_dynamics(*arm(design, masses), q, qd, qdd), rtol=1e-12)
            np.testing.assert_allclose(response.mass_matrix,
                                       mass_matrix(*arm(design, masses), q).ravel(), rtol=1e-12)
            np.testing.assert_allclose(response.gravity, gravity_torques(*arm(design, masses), q),
                                       rtol=1e-12)
            np.testing.assert_allclose(response.velocity_torques,
                                       velocity_torques(*arm(design, masses), q, qd), atol=1e-12)


@pytest.mark.parametrize('xi', [Design().xi, [0.62, 0.46, 0.28, 0.15, -0.1]])
def test_evaluate_design_against_the_core(client, model, xi):
    design = Design.from_xi(xi)
    response = call(client, EvaluateDesign, 'evaluate_design', use_design=True,
                    design=design_to_msg(design))
    expected = evaluate_design(design, model.mass, model.criterion)
    assert response.tau_max == pytest.approx(expected.tau_max, rel=1e-12)
    assert response.min_j == pytest.approx(expected.min_J, rel=1e-12)
    assert response.feasible == expected.feasible
    np.testing.assert_allclose([p.criterion for p in response.points], expected.values.J,
                               rtol=1e-12)
    assert (response.worst.x, response.worst.y) == tuple(expected.worst_point)


def joint_states(client, count):
    states = []
    received = client.echo('joint_states', states.append, count, CALL_DEADLINE_S)
    assert received == count
    return states


def assert_states_follow_the_core(states, design, model):
    """Each state is the next sample of the core's trajectory, its efforts the core's IDM."""
    samples = sample_trajectory(load_trajectory_config().plan(), model.with_design(design),
                                RATE_HZ)
    indices = []
    for state in states:
        assert list(state.name) == list(JOINT_NAMES)
        q_active, qd_active = np.array(state.position[:2]), np.array(state.velocity[:2])
        k = np.argmin(np.linalg.norm(samples.q_active - q_active, axis=1)
                      + np.linalg.norm(samples.qd_active - qd_active, axis=1))
        np.testing.assert_allclose(q_active, samples.q_active[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd_active, samples.qd_active[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(state.position[2:], passive_joints(q_active, design),
                                   atol=1e-12)
        tau = inverse_dynamics(*arm(design, model.mass), q_active, qd_active,
                               samples.qdd_active[k])
        np.testing.assert_allclose(state.effort[:2], tau, rtol=1e-12, atol=1e-9)
        assert list(state.effort[2:]) == [0.0] * 5
        indices.append(k)
    # The stream plays in real time: consecutive messages are later samples (a tick that a
    # loaded machine missed is skipped, never played late; a looping stream wraps), and
    # within a cycle each message is stamped with its own sample's time.
    steps = np.diff(indices) % len(samples.t_s)
    assert np.all(steps >= 1) and np.all(steps <= MAX_TICKS_BETWEEN_STATES), indices
    for (before, k_before), (after, k_after) in zip(zip(states, indices),
                                                    zip(states[1:], indices[1:])):
        if k_after > k_before:
            sample_step_ns = round((samples.t_s[k_after] - samples.t_s[k_before]) * 1e9)
            assert abs(stamp_ns(after) - stamp_ns(before) - sample_step_ns) <= 1


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_joint_states_carry_the_cores_torques(client, model):
    assert_states_follow_the_core(joint_states(client, STATES_PER_CHECK), model.design, model)


def test_optimisation_goal_then_the_stream_switches(client, model):
    feedback = []
    goal = OptimiseDesign.Goal(method='brute', n_min=[GRID['n_min']], n_max=[GRID['n_max']],
                               step=[GRID['step']])
    handle = client.send_goal(OptimiseDesign, 'optimise_design', goal, feedback.append,
                              CALL_DEADLINE_S)
    assert handle.accepted
    outcome = client.goal_result(handle, CALL_DEADLINE_S)
    assert outcome.status_text == 'succeeded' and outcome.result.code == 0
    grid = make_grid(GRID['names'], model.design.xi, Design().xi[[0, 1, 2, 4]], GRID['step'],
                     GRID['n_min'], GRID['n_max'])
    expected = optimise(Method.BRUTE, grid, model, load_optimise_config())
    result = outcome.result.outcome
    assert result.complete
    assert result.evaluations == expected.evaluations == 3 ** 4 * 45
    design = Design(L1=result.design.l1, L2=result.design.l2, L3=result.design.l3,
                    l=result.design.l, alpha=result.design.alpha)
    np.testing.assert_allclose(design.xi, expected.xi_full, rtol=0, atol=1e-15)
    assert result.tau_max == pytest.approx(expected.tau_max, rel=1e-12)
    assert not np.allclose(design.xi, model.design.xi)

    # The trajectory node takes the latched result into its design parameters, then streams
    # it from the next cycle on; a restart starts that cycle now.
    names = [f'design.{name.lower()}' for name in DESIGN_NAMES]

    def trajectory_design():
        values = call_parameters(client, names)
        return np.array([value.double_value for value in values])

    deadline = time.monotonic() + CALL_DEADLINE_S
    while not np.array_equal(trajectory_design(), design.xi):
        assert time.monotonic() < deadline, 'the trajectory node kept its design'
        time.sleep(0.05)
    assert client.call(Trigger, 'restart_trajectory', Trigger.Request()).success
    # A new subscription: every state it gets was published after the restart.
    assert_states_follow_the_core(joint_states(client, STATES_PER_CHECK), design, model)


def call_parameters(client, names):
    response = client.call(GetParameters, 'trajectory/get_parameters',
                           GetParameters.Request(names=names), CALL_DEADLINE_S)
    return response.values


def test_sigterm_stops_every_node_cleanly(nodes, client):
    processes, logs = nodes
    codes = stop_processes(list(processes.values()), STOP_DEADLINE_S)
    assert codes == [0] * len(processes), {
        node: (logs / f'{node}.log').read_text() for node in processes}
    assert all(process.poll() is not None for process in processes.values())


# --- manip-design bringup: the three nodes in one process -----------------------------------


def test_bringup_serves_every_node_and_stops_on_ctrl_c(tmp_path, model):
    # -p follows the file: it overrides the file's entries for every node (/**).
    command = CLI + ['bringup', '--params-file', str(PARAMS_FILE), '--ros-args', '-p',
                     'inertia:=physical']
    with open(tmp_path / 'bringup.log', 'wb') as log:
        process = subprocess.Popen(command, env=node_environment(), stdout=log,
                                   stderr=subprocess.STDOUT)
    try:
        with RosClient() as client:
            client.find('optimise_design', [Kind.ACTION], START_DEADLINE_S)
            client.echo('joint_states', lambda state: None, 1, START_DEADLINE_S)
            q, qd, qdd = [1.0, 1.3], [0.4, -0.2], [1.5, 0.5]
            response = call(client, SolveIDM, 'solve_idm', q=q, qd=qd, qdd=qdd)
        physical = MassModel.from_mu(model.mass.mu, gravity=model.mass.gravity,
                                     inertia=InertiaReading.PHYSICAL)
        np.testing.assert_allclose(
            response.tau, inverse_dynamics(*arm(model.design, physical), q, qd, qdd), rtol=1e-12)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=STOP_DEADLINE_S) == 0, (tmp_path / 'bringup.log').read_text()
    finally:
        stop_processes([process], STOP_DEADLINE_S)
