"""The manip-design command line: its answers against the core, and every error path."""

import json
import os
from pathlib import Path
import subprocess
import sys

from conftest import arm, random_configurations, run_cli as run, run_cli_json as run_json
import numpy as np
import pytest

from manip_design.criteria.criterion import evaluate_design
from manip_design.model import chain_dynamics, dynamics
from manip_design.model.kinematics import Branch, dgm, dik, igm, iik, jacobian, passive_joints
from manip_design.model.mass_properties import link_inertias, LINK_NAMES
from manip_design.model.params import Design, InertiaReading, MassModel

# Round trips and re-derivations in double precision: a few ulps of the link lengths.
TIGHT = 1e-12
# The CLI prints JSON from the same float64 values: identical up to the JSON round trip.
SAME = 1e-13
SCRIPT_NAME = 'manip-design'
GRID_OPTIMUM_XI = [0.62, 0.46, 0.28, 0.15, -0.1]


def workspace_points(rng, count, params):
    """Return `count` random points inside the workspace rectangle, shape (count, 2)."""
    workspace = params.criterion.workspace
    return rng.uniform(workspace.lower_left, workspace.upper_right, size=(count, 2))


def test_dgm_matches_the_core(capsys, rng, report_params):
    for q_active in random_configurations(rng, 4):
        answer = run_json(capsys, 'dgm', *q_active)
        design = report_params.design
        np.testing.assert_allclose([answer['x'], answer['y']], dgm(q_active, design),
                                   rtol=0, atol=SAME)
        np.testing.assert_allclose(answer['passive'], passive_joints(q_active, design),
                                   rtol=0, atol=SAME)


def test_igm_then_dgm_round_trip_on_both_branches(capsys, rng, report_params):
    for x_ee in workspace_points(rng, 4, report_params):
        answer = run_json(capsys, 'igm', *x_ee, '--branch', 'both')
        assert answer['reachable'] is True
        assert answer['branches'] == ['report', 'other']
        assert len(answer['q']) == len(answer['passive']) == 2
        for branch, q_active, passive in zip(Branch, answer['q'], answer['passive']):
            expected = igm(x_ee, report_params.design, branch).q_active
            np.testing.assert_allclose(q_active, expected, rtol=0, atol=SAME)
            back = run_json(capsys, 'dgm', *q_active)
            np.testing.assert_allclose([back['x'], back['y']], x_ee, rtol=0, atol=TIGHT)
            np.testing.assert_allclose(back['passive'], passive, rtol=0, atol=SAME)


def test_igm_default_branch_is_the_reports(capsys):
    answer = run_json(capsys, 'igm', -0.5, 0.4)
    assert answer['branches'] == ['report']
    q2 = answer['q'][0][1]
    assert 0.0 < q2 < np.pi


def test_unreachable_point_is_an_answer(capsys):
    answer = run_json(capsys, 'igm', 5.0, 5.0, '--branch', 'both')
    assert answer == {'reachable': False, 'branches': ['report', 'other'], 'q': [],
                      'passive': []}
    code, out, err = run(capsys, 'igm', 5.0, 5.0)
    assert (code, err) == (0, '')
    assert 'unreachable' in out


def test_idm_matches_the_closed_form(capsys, rng, report_params):
    design, mass = report_params.design, report_params.mass
    for q_active in random_configurations(rng, 3):
        qd_active, qdd_active = rng.normal(size=(2, 2))
        answer = run_json(capsys, 'idm', '--q', *q_active, '--qd', *qd_active,
                          '--qdd', *qdd_active)
        tau = dynamics.inverse_dynamics(*arm(design, mass), q_active, qd_active, qdd_active)
        np.testing.assert_allclose(answer['tau'], tau, rtol=SAME)
        B = np.array(answer['B'])
        np.testing.assert_array_equal(B, B.T)
        recomposed = B @ qdd_active + np.array(answer['C_qd']) + np.array(answer['G'])
        np.testing.assert_allclose(recomposed, tau, rtol=TIGHT)
        np.testing.assert_allclose(answer['G'],
                                   dynamics.gravity_torques(*arm(design, mass), q_active),
                                   rtol=SAME)


@pytest.mark.parametrize('inertia', ['report', 'physical'])
def test_idm_methods_agree(capsys, rng, report_params, inertia):
    q_active = random_configurations(rng, 1)[0]
    qd_active, qdd_active = rng.normal(size=(2, 2))
    motion = ['--q', *q_active, '--qd', *qd_active, '--qdd', *qdd_active, '--inertia', inertia]
    closed_form = run_json(capsys, 'idm', *motion)
    chains = run_json(capsys, 'idm', *motion, '--method', 'pinocchio')
    assert (closed_form['method'], chains['method']) == ('closed-form', 'pinocchio')
    for key in ('tau', 'B', 'C_qd', 'G'):
        scale = np.max(np.abs(closed_form[key]))
        np.testing.assert_allclose(chains[key], closed_form[key], rtol=0, atol=1e-9 * scale)
    mass = MassModel(inertia=InertiaReading(inertia))
    models = chain_dynamics.build_model(report_params.design, mass)
    tau = chain_dynamics.inverse_dynamics(models, chain_dynamics.create_data(models),
                                          q_active, qd_active, qdd_active)
    np.testing.assert_allclose(chains['tau'], tau, rtol=SAME)


@pytest.mark.parametrize('method', ['closed-form', 'pinocchio'])
def test_idm_with_an_end_effector_force(capsys, rng, report_params, method):
    design, mass = report_params.design, report_params.mass
    q_active = random_configurations(rng, 1)[0]
    qd_active, qdd_active = rng.normal(size=(2, 2))
    force = rng.normal(0.0, 300.0, 2)
    motion = ['--q', *q_active, '--qd', *qd_active, '--qdd', *qdd_active, '--method', method]
    loaded = run_json(capsys, 'idm', *motion, '--force', *force)
    unloaded = run_json(capsys, 'idm', *motion)
    assert unloaded['force'] == [0.0, 0.0] and unloaded['J_T_F'] == [0.0, 0.0]
    np.testing.assert_allclose(loaded['force'], force, rtol=SAME)
    statics = jacobian(q_active, design).T @ force
    np.testing.assert_allclose(loaded['J_T_F'], statics, rtol=1e-9)
    tau = dynamics.inverse_dynamics(*arm(design, mass), q_active, qd_active, qdd_active, force)
    np.testing.assert_allclose(loaded['tau'], tau, rtol=1e-9)
    np.testing.assert_allclose(np.array(loaded['tau']) - unloaded['tau'], statics, rtol=1e-9)
    code, out, err = run(capsys, 'idm', *motion, '--force', *force)
    assert 'J^T F (N m)' in out and 'exerted by the end effector' in out


def test_idm_without_motion_holds_against_gravity(capsys):
    answer = run_json(capsys, 'idm', '--q', 2.0, 0.7)
    assert answer['qd'] == answer['qdd'] == [0.0, 0.0]
    assert answer['C_qd'] == [0.0, 0.0]
    np.testing.assert_allclose(answer['tau'], answer['G'], rtol=0, atol=0)


def test_idm_from_end_effector_motion(capsys, rng, report_params):
    design = report_params.design
    q_active = random_configurations(rng, 1)[0]
    xd_ee, xdd_ee = rng.normal(size=(2, 2))
    answer = run_json(capsys, 'idm', '--q', *q_active, '--xd', *xd_ee, '--xdd', *xdd_ee)
    xd_back, xdd_back = dik(q_active, answer['qd'], answer['qdd'], design)
    np.testing.assert_allclose(xd_back, xd_ee, rtol=0, atol=TIGHT)
    np.testing.assert_allclose(xdd_back, xdd_ee, rtol=0, atol=1e-11)
    joint_space = run_json(capsys, 'idm', '--q', *q_active, '--qd', *answer['qd'],
                           '--qdd', *answer['qdd'])
    np.testing.assert_allclose(joint_space['tau'], answer['tau'], rtol=SAME)


def test_criterion_of_the_nominal_design(capsys, report_params):
    answer = run_json(capsys, 'criterion')
    assert answer['tau_max'] == pytest.approx(1.0 / answer['min_J'], rel=SAME)
    assert round(answer['tau_max'], 1) == 749.1
    assert answer['feasible'] is True and answer['min_margin'] > 0.0
    assert answer['grid_shape'] == [9, 5]
    points = answer['points']
    assert len(points) == 45
    values = np.array([[p['J'], p['J_obj'], p['J_pen']] for p in points])
    np.testing.assert_allclose(values[:, 0], 1.0 / (values[:, 1] + values[:, 2]), rtol=TIGHT)
    worst = int(np.argmin(values[:, 0]))
    assert values[worst, 0] == answer['min_J']
    assert [points[worst]['x'], points[worst]['y']] == answer['worst_point']
    np.testing.assert_allclose(
        [[p['x'], p['y']] for p in points], report_params.criterion.workspace.points(),
        rtol=0, atol=0)


@pytest.mark.parametrize('options, design, inertia', [
    (['--xi', *GRID_OPTIMUM_XI], Design.from_xi(GRID_OPTIMUM_XI), InertiaReading.REPORT),
    (['--inertia', 'physical'], Design(), InertiaReading.PHYSICAL),
])
def test_design_options_reach_the_criterion(capsys, report_params, options, design, inertia):
    answer = run_json(capsys, 'criterion', *options)
    mass = MassModel(inertia=inertia)
    expected = evaluate_design(design, mass, report_params.criterion)
    assert answer['min_J'] == pytest.approx(expected.min_J, rel=SAME)
    assert answer['worst_point'] == expected.worst_point.tolist()
    nominal = run_json(capsys, 'criterion')
    assert answer['min_J'] != pytest.approx(nominal['min_J'], rel=1e-6)


def test_params_file_and_mu_options(capsys, tmp_path, report_params):
    path = tmp_path / 'design.yaml'
    path.write_text('design:\n  L1: 0.62\n  L2: 0.46\n  L3: 0.28\n  alpha: -0.1\n'
                    'mass:\n  M: 40.0\n', encoding='utf-8')
    from_file = run_json(capsys, 'criterion', '--params', path)
    from_options = run_json(capsys, 'criterion', '--xi', *GRID_OPTIMUM_XI,
                            '--mu', 0.05, 0.03, 2800, 40, 30)
    assert from_file['min_J'] == pytest.approx(from_options['min_J'], rel=SAME)
    expected = evaluate_design(Design.from_xi(GRID_OPTIMUM_XI), MassModel(M=40.0),
                               report_params.criterion)
    assert from_file['min_J'] == pytest.approx(expected.min_J, rel=SAME)


def test_summary_agrees_with_the_core(capsys, report_params):
    answer = run_json(capsys, 'summary')
    design, mass = report_params.design, report_params.mass
    assert answer['design'] == dict(zip(('L1', 'L2', 'L3', 'l', 'alpha'), design.xi.tolist()))
    assert answer['mass']['inertia'] == 'report'
    links = link_inertias(design.xi, mass)
    for name in LINK_NAMES:
        assert answer['links'][name]['mass'] == pytest.approx(float(links[name].mass), rel=SAME)
    criterion = run_json(capsys, 'criterion')
    for key in ('min_J', 'tau_max', 'worst_point', 'feasible', 'min_margin'):
        assert answer['criterion'][key] == criterion[key]
    sample = answer['sample']
    assert sample['x'] == criterion['worst_point'] and sample['reachable'] is True
    qd_active, qdd_active = iik(sample['q'], sample['xd'], sample['xdd'], design)
    tau = dynamics.inverse_dynamics(*arm(design, mass), sample['q'], qd_active, qdd_active)
    np.testing.assert_allclose(sample['tau'], tau, rtol=TIGHT)
    # J_obj bounds |tau| over every direction of the end-effector acceleration.
    assert sample['tau_norm'] <= sample['J_obj'] * (1.0 + TIGHT)
    assert sample['J_obj'] == pytest.approx(criterion['tau_max'], rel=SAME)


@pytest.mark.parametrize('argv', [
    ['dgm', 0.5, 1.2], ['igm', -0.5, 0.4, '--branch', 'both'], ['igm', 5.0, 5.0],
    ['idm', '--q', 0.5, 1.2, '--qd', 0.1, 0.2, '--qdd', 1.0, 2.0],
    ['idm', '--q', 0.5, 1.2, '--xdd', 0.0, 1.0, '--method', 'pinocchio'],
    ['criterion'], ['summary'],
])
def test_text_output_is_a_table(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert (code, err) == (0, '')
    assert len(out.splitlines()) >= 2 or 'unreachable' in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


BAD_YAML = 'design: [0.6, 0.5\n'
NAN_YAML = 'design:\n  L1: .nan\n'
UNKNOWN_KEY_YAML = 'design:\n  L7: 1.0\n'


@pytest.mark.parametrize('argv, yaml_text', [
    (['dgm', 'nan', 0.0], None),
    (['dgm', 0.0, 'inf'], None),
    (['dgm', '-inf', 0.0, 1.0], None),
    (['dgm', 'one', 0.0], None),
    (['dgm', 0.1], None),
    (['dgm', 0.1, 0.2, 0.3], None),
    (['igm', 'NaN', 0.4], None),
    (['igm', -0.5, 'Infinity'], None),
    (['igm', -0.5, 0.4, '--branch', 'left'], None),
    (['idm', '--q', 0.5], None),
    (['idm', '--qd', 0.0, 0.0], None),
    (['idm', '--q', 0.5, 1.2, '--qdd', 'nan', 0.0], None),
    (['idm', '--q', 0.5, 1.2, '--qd', 0.1, 0.2, '--xd', 0.1, 0.2], None),
    (['idm', '--q', 0.5, 0.0, '--xd', 0.1, 0.0], None),
    (['idm', '--q', 0.5, np.pi, '--xdd', 0.0, 1.0], None),
    (['idm', '--q', 0.5, 0.0, '--xd', 0.1, 0.0, '--method', 'pinocchio'], None),
    (['idm', '--q', 0.5, 1.2, '--method', 'newton'], None),
    (['idm', '--q', 0.5, 1.2, '--force', 'nan', 0.0], None),
    (['idm', '--q', 0.5, 1.2, '--force', 0.0, '-inf'], None),
    (['idm', '--q', 0.5, 1.2, '--force', 2e12, 0.0], None),
    (['idm', '--q', 0.5, 1.2, '--force', 0.0, -1e13, '--method', 'pinocchio'], None),
    (['idm', '--q', 0.5, 1.2, '--force', 10.0], None),
    (['criterion', '--xi', 0.6, 0.5, 0.2, 0.15], None),
    (['criterion', '--xi', 0.0, 0.5, 0.2, 0.15, 0.0], None),
    (['criterion', '--xi', 0.6, -0.5, 0.2, 0.15, 0.0], None),
    (['criterion', '--xi', 0.6, 0.5, 0.1, 0.15, 1.0], None),
    (['criterion', '--xi', 0.6, 0.5, 0.2, 0.15, 2.0], None),
    (['criterion', '--mu', 0.05, 0.03, -2800, 50, 30], None),
    (['criterion', '--mu', 0.05, 0.03, 2800, 50, 'inf'], None),
    (['criterion', '--inertia', 'guess'], None),
    (['summary', '--params', 'missing.yaml'], None),
    (['summary', '--params'], BAD_YAML),
    (['criterion', '--params'], NAN_YAML),
    (['dgm', 0.1, 0.2, '--params'], UNKNOWN_KEY_YAML),
    (['frobnicate'], None),
    ([], None),
])
def test_bad_input_is_one_line_and_exit_code_2(capsys, tmp_path, argv, yaml_text):
    if yaml_text is not None:
        path = tmp_path / 'params.yaml'
        path.write_text(yaml_text, encoding='utf-8')
        argv = argv + [path]
    elif 'missing.yaml' in argv:
        argv = [tmp_path / arg if arg == 'missing.yaml' else arg for arg in argv]
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ''
    assert len(err.splitlines()) == 1 and err.startswith('manip-design')
    assert 'Traceback' not in err


def test_console_script_entry_point(report_params):
    script = Path(sys.executable).parent / SCRIPT_NAME
    # A child inheriting the ROS bootstrap marker would skip its library set-up.
    env = {key: value for key, value in os.environ.items()
           if key != '_ROS_WHEELS_BOOTSTRAP_COMPLETE'}
    done = subprocess.run([str(script), 'dgm', '0.5', '1.2', '--json'], env=env,
                          capture_output=True, text=True, timeout=60, check=False)
    assert (done.returncode, done.stderr) == (0, '')
    answer = json.loads(done.stdout)
    np.testing.assert_allclose([answer['x'], answer['y']],
                               dgm([0.5, 1.2], report_params.design), rtol=0, atol=SAME)
    refused = subprocess.run([str(script), 'dgm', 'nan', '1.2'], env=env,
                             capture_output=True, text=True, timeout=60, check=False)
    assert refused.returncode == 2
    assert len(refused.stderr.splitlines()) == 1 and 'Traceback' not in refused.stderr


def test_every_command_is_in_the_table_of_command_modules():
    from manip_design.cli import build_parser, COMMAND_MODULES
    subparsers = next(action for action in build_parser()._actions
                      if action.dest == 'command')
    assert list(subparsers.choices) == list(COMMAND_MODULES)
    for command in COMMAND_MODULES:
        one = next(action for action in build_parser(command)._actions
                   if action.dest == 'command')
        assert command in one.choices
