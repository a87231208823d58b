"""Regressions of the bad inputs once answered with NaN, inf, a traceback or a silent success.

Each test names the item of the reliability review it guards (its number in the list of
what did not hold).
"""

import json
import math

from conftest import arm, run_cli as run
import numpy as np
import pytest

from manip_design.errors import InputError, ParameterError
from manip_design.model import dynamics
from manip_design.model.kinematics import dgm, igm_point
from manip_design.model.params import Design, load_params
from manip_design.motion.trajectory import load_trajectory_config
from manip_design.optimise.settings import load_optimise_config

NOT_UTF8 = b'design:\n  L1: 0.6 \xff\xfe\n'


def assert_one_line_error(code, out, err, named=''):
    assert code == 2, err
    assert out == ''
    assert len(err.splitlines()) == 1 and err.startswith('manip-design')
    assert 'Traceback' not in err
    assert named in err


# Item 3: services answered SUCCESS with NaN or inf, or failed inside, on finite input.

@pytest.mark.parametrize('qdd', [(1e308, -1e308), (1e308, 1e308)])
def test_3_huge_accelerations_are_refused_not_answered_with_nan(qdd):
    model, data = arm(Design(), load_params().mass)
    with pytest.raises(InputError, match=r'qdd must lie in \[-1e\+06, 1e\+06\] rad/s\^2'):
        dynamics.inverse_dynamics_point(model, data, (0.5, 1.2), (0.0, 0.0), qdd)


def test_3_huge_joint_values_are_refused_by_the_idm_and_the_dgm():
    model, data = arm(Design(), load_params().mass)
    with pytest.raises(InputError, match='q must lie in'):
        dynamics.inverse_dynamics_point(model, data, (1e308, 1e308), (0.0, 0.0), (0.0, 0.0))
    with pytest.raises(InputError, match='q_active must lie in'):
        dgm([1e308, 1e308], Design())


def test_3_absurd_lengths_are_refused_where_they_once_overflowed_or_divided_by_zero():
    with pytest.raises(ParameterError, match='L1 must lie in'):
        Design(L1=1e155)
    with pytest.raises(ParameterError, match='L1 must lie in'):
        Design(L1=1e-200, L2=1e-200)
    # At the smallest lengths of the domain the IGM still answers in finite numbers.
    small = Design(L1=1e-6, L2=1e-6, L3=1e-6, l=1e-6)
    q_active = igm_point(-1e-6 + 1e-6, 1.5e-6, small)
    assert q_active is not None and all(map(math.isfinite, q_active))


@pytest.mark.parametrize('argv', [
    ['idm', '--q', 0.5, 1.2, '--qdd', 1e308, -1e308],
    ['idm', '--q', 1e308, 1e308],
    ['dgm', 1e308, 1e308],
    ['igm', -0.5, 0.4, '--xi', 1e-200, 1e-200, 0.2, 0.15, 0.0],
    ['idm', '--q', 0.5, 1.2, '--xi', 1e155, 0.5, 0.2, 0.15, 0.0],
    ['idm', '--q', 0.5, 1.2, '--xd', 1e308, 0.0],
])
def test_3_the_command_line_refuses_them_in_one_line(capsys, argv):
    assert_one_line_error(*run(capsys, *argv), named='must lie in')


# Item 4: design.L1 = 1e308 was accepted, and everything after it answered nonsense.

def test_4_a_design_of_1e308_is_refused(capsys):
    with pytest.raises(ParameterError, match='L1'):
        Design(L1=1e308)
    assert_one_line_error(*run(capsys, 'criterion', '--xi', 1e308, 0.5, 0.2, 0.15, 0.0),
                          named='L1 must lie in')


# Item 6: non-UTF-8 YAML gave a UnicodeDecodeError traceback.

def test_6_non_utf8_yaml_is_a_parameter_error_in_every_loader(tmp_path):
    path = tmp_path / 'latin.yaml'
    path.write_bytes(NOT_UTF8)
    for load in (load_params, load_optimise_config, load_trajectory_config):
        with pytest.raises(ParameterError, match='is not UTF-8 text'):
            load(path)


@pytest.mark.parametrize('option, command', [('--params', ['criterion']),
                                             ('--config', ['table']),
                                             ('--config', ['optimise', '--method', 'brute'])])
def test_6_non_utf8_yaml_on_the_command_line_is_one_line(capsys, tmp_path, option, command):
    path = tmp_path / 'latin.yaml'
    path.write_bytes(NOT_UTF8)
    assert_one_line_error(*run(capsys, *command, option, path), named='not UTF-8')


# Item 8: the Pinocchio IDM of an absurd design failed inside Pinocchio.

def test_8_the_pinocchio_idm_of_an_absurd_design_is_one_line(capsys):
    assert_one_line_error(*run(capsys, 'idm', '--q', 0.5, 1.2, '--method', 'pinocchio',
                               '--xi', 1e308, 0.5, 0.2, 0.15, 0.0), named='L1 must lie in')


# Item 9: negative numbers in exponent form were taken for options.

def test_9_negative_numbers_in_exponent_form_are_values(capsys):
    code, out, err = run(capsys, 'dgm', '-1e-3', '1.2', '--json')
    assert (code, err) == (0, '')
    np.testing.assert_allclose([json.loads(out)['x'], json.loads(out)['y']],
                               dgm([-1e-3, 1.2], Design()), rtol=0, atol=1e-13)
    code, out, err = run(capsys, 'idm', '--q', '0.5', '-1e-3', '--qd', '-2E+0', '-.5',
                         '--json')
    assert (code, err) == (0, '')
    answer = json.loads(out)
    assert answer['q'] == [0.5, -1e-3] and answer['qd'] == [-2.0, -0.5]


@pytest.mark.parametrize('text', ['-inf', '-Infinity', '-nan'])
def test_9_negative_non_finite_numbers_are_refused_as_values(capsys, text):
    assert_one_line_error(*run(capsys, 'dgm', text, '1.2'), named='not a finite number')


# Item 11: a grid of 1.6e13 designs started fine; report --out grew a whole tree.

def test_11_a_huge_configured_grid_is_refused_when_loaded(capsys, tmp_path):
    path = tmp_path / 'huge.yaml'
    path.write_text('grid:\n  n_min: 1000\n  n_max: 1000\n', encoding='utf-8')
    with pytest.raises(ParameterError, match='more than the'):
        load_optimise_config(path)
    assert_one_line_error(*run(capsys, 'optimise', '--config', path), named='designs')


def test_11_report_creates_at_most_the_last_folder(capsys, tmp_path):
    missing = tmp_path / 'missing' / 'sub'
    assert_one_line_error(*run(capsys, 'report', '--out', missing),
                          named='is not an existing directory')
    assert not (tmp_path / 'missing').exists()
