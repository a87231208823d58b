"""Fuzzing the command line: random argument vectors, random bytes and random YAML as files.

Whatever the input, the command line answers exit code 0 with finite numbers, or exit code
2 with one readable line and no traceback, and a good request right after is answered
correctly. Each property runs a bounded number of examples, so the file stays fast.
"""

import json
import math
import os

from conftest import run_cli_redirected as run
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import yaml

from manip_design.model.kinematics import dgm
from manip_design.model.params import Design, DESIGN_NAMES, MASS_NAMES

# FUZZ_EXAMPLES=N in the environment explores N fresh random examples per property instead
# of the fixed, reproducible ones CI runs.
EXPLORE = os.environ.get('FUZZ_EXAMPLES')
FUZZ = settings(max_examples=int(EXPLORE or 120), deadline=None, derandomize=not EXPLORE,
                suppress_health_check=[HealthCheck.too_slow])
# Commands that answer in milliseconds; the searches, the report and the ROS commands
# (which would start nodes) are left out.
COMMANDS = ('dgm', 'igm', 'idm', 'criterion', 'summary', 'trajectory', 'urdf')
OPTIONS = ('--json', '--xi', '--mu', '--params', '--inertia', '--branch', '--q', '--qd',
           '--qdd', '--xd', '--xdd', '--method', '--points', '--vmax', '--amax', '--force',
           '--')
WORDS = ('report', 'physical', 'other', 'both', 'pinocchio', 'closed-form', 'nan', 'inf',
         '-inf', 'NaN', '1e308', '-1e308', '1e-300', '-1e-3', '0x10', '1_000', '', ' ', '--',
         '-', 'é', '\x00', 'True')
ADVERSARIAL = (0.0, -0.0, 1e-300, -1e-300, 1e-6, 0.15, 0.5, -0.5, 1.2, 3.0, 1e3, 1e6,
               1e155, 1e308, -1e308, math.pi / 2, -math.pi)
NUMBERS = st.one_of(st.sampled_from(ADVERSARIAL),
                    st.floats(allow_nan=True, allow_infinity=True, width=64))
TOKENS = st.one_of(st.sampled_from(OPTIONS), st.sampled_from(WORDS),
                   NUMBERS.map(repr), NUMBERS.map(lambda v: f'{v:.3e}'),
                   st.text(max_size=8).filter(lambda t: t not in ('call', 'bringup', 'echo')))
# Known sections and keys of the config files, with values of every YAML kind.
YAML_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=6),
              st.integers(-10**6, 10**30)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.sampled_from(
                                DESIGN_NAMES + MASS_NAMES + ('workspace', 'step', 'K2')),
                                inner, max_size=3)),
    max_leaves=8)
MODEL_YAML = st.dictionaries(
    st.sampled_from(('design', 'mass', 'criterion', 'extra')),
    st.one_of(YAML_VALUES, st.dictionaries(
        st.sampled_from(DESIGN_NAMES + MASS_NAMES + ('gravity', 'inertia', 'workspace',
                                                     'gamma_min', 'a_nom', 'K2')),
        YAML_VALUES, max_size=4)),
    max_size=3)
GOOD_Q = (0.5, 1.2)


def refuse_non_finite(text):
    raise AssertionError(f'non-finite number {text} in a successful answer')


def assert_answer_or_one_line_error(argv):
    code, out, err = run(*argv)
    assert 'Traceback' not in err, (argv, err)
    if code == 0:
        if '--json' in argv and out.strip():
            for line in out.splitlines():
                json.loads(line, parse_constant=refuse_non_finite)
        else:
            for word in ('nan', 'inf'):
                assert word not in out.lower().split(), (argv, out)
        return
    assert code == 2, (argv, code, err)
    assert out == '', (argv, out)
    assert len(err.splitlines()) == 1 and err.startswith('manip-design'), (argv, err)


def assert_good_request_still_answered():
    code, out, err = run('dgm', *GOOD_Q, '--json')
    assert (code, err) == (0, '')
    answer = json.loads(out)
    np.testing.assert_allclose([answer['x'], answer['y']], dgm(GOOD_Q, Design()), rtol=0,
                               atol=1e-13)


@FUZZ
@given(command=st.sampled_from(COMMANDS), tokens=st.lists(TOKENS, max_size=12))
def test_random_argument_vectors(command, tokens):
    assert_answer_or_one_line_error([command] + tokens)
    assert_good_request_still_answered()


@FUZZ
@given(command=st.sampled_from(('dgm', 'idm', 'igm')),
       values=st.lists(NUMBERS, min_size=2, max_size=2),
       xi=st.lists(NUMBERS, min_size=5, max_size=5))
def test_random_numbers_in_well_formed_commands(command, values, xi):
    numbers = [repr(value) for value in values]
    argv = {'dgm': ['dgm', '--', *numbers], 'igm': ['igm', '--', *numbers],
            'idm': ['idm', '--qdd', *numbers, '--q', *map(str, GOOD_Q)]}[command]
    assert_answer_or_one_line_error(argv + ['--xi', *map(repr, xi), '--json'])
    assert_good_request_still_answered()


@pytest.fixture(scope='module')
def config_dir(tmp_path_factory):
    return tmp_path_factory.mktemp('fuzz_config')


@FUZZ
@given(content=st.binary(max_size=200), command=st.sampled_from((
    ('criterion', '--params'), ('summary', '--params'), ('trajectory', '--params'),
    ('optimise', '--method', 'culling', '--optimise', 'L1', '--count', '3', '--config'))))
def test_random_bytes_as_yaml_files(config_dir, content, command):
    path = config_dir / 'random.yaml'
    path.write_bytes(content)
    assert_answer_or_one_line_error([*command, path, '--json'])
    assert_good_request_still_answered()


@FUZZ
@given(data=MODEL_YAML)
def test_random_model_files(config_dir, data):
    path = config_dir / 'model.yaml'
    path.write_text(yaml.safe_dump(data, allow_unicode=True), encoding='utf-8')
    assert_answer_or_one_line_error(['criterion', '--params', path, '--json'])
    assert_good_request_still_answered()
