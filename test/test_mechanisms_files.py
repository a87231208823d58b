"""Mechanism files: the restricted expressions, a file written here through the whole
pipeline, bad files (one line, exit code 2), and the shipped mechanisms on the command line."""

import math
from pathlib import Path

import numpy as np
import pytest
from test_cli import run, run_json

from manip_design.errors import MechanismFileError, ParameterError
from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.expressions import parse_expression
from manip_design.mechanisms.registry import load_mechanism

TWO_LINK = '''\
name: two-link
parameters:
  - {name: a, unit: m, nominal: 0.6, interval: [0.05, 3], grid: {step: 0.05, count: 5}}
  - {name: b, unit: m, nominal: 0.6, interval: [0.05, 3], grid: {step: 0.05, count: 5}}
constants: {m_a: 10.0, m_b: 8.0, M: 20.0}
chains:
  - base: {x: -0.545, y: -0.3}
    joints:
      - {name: q1, active: true, length: a}
      - {name: q2, active: true, length: b}
cuts: []
end_effector: {joint: q2}
masses:
  - {joint: q1, type: rigid, mass: m_a, at: [-a/2, 0], izz: m_a*a**2/12}
  - {joint: q2, type: rigid, mass: m_b, at: [-b/2, 0], izz: m_b*b**2/12}
  - {joint: q2, type: point, mass: M}
modes:
  - {name: elbow left, expr: sin(q2), sign: positive}
criterion:
  a_nom: 1.0
  gamma_min: 0.26
  margins: [{expr: abs(sin(q2)) - sin(gamma_min), weight: 1.0e+8}]
workspace: {lower_left: [-0.97, 0.2], upper_right: [-0.12, 0.7], step: [0.10625, 0.125]}
reference: {q1: 0.6, q2: 1.6}
'''
FIVE_BAR = Path(__file__).resolve().parents[1] / 'config' / 'mechanisms' / 'five-bar.yaml'


@pytest.fixture
def two_link(tmp_path):
    path = tmp_path / 'two-link.yaml'
    path.write_text(TWO_LINK, encoding='utf-8')
    return path


def test_expressions_compute_and_refuse_everything_else():
    names = {'a', 'b'}
    assert math.isclose(parse_expression('f', 'sqrt(a**2 + b**2) - pi/2', names)(
        {'a': 3.0, 'b': 4.0}), 5.0 - math.pi / 2)
    values = parse_expression('f', 'atan2(b, a) + min(a, b)', names)(
        {'a': np.array([1.0, 2.0]), 'b': np.array([1.0, 0.5])})
    assert np.allclose(values, [math.pi / 4 + 1.0, math.atan2(0.5, 2.0) + 0.5])
    for text in ("__import__('os')", 'a.real', 'a[0]', 'a if b else 1', 'lambda: 1', 'a < b',
                 'exp(a)', "'text'", 'sin(a, b)', 'c + 1', '1e999', 'a +'):
        with pytest.raises(ParameterError) as error:
            parse_expression('chains[0].x', text, names)
        assert 'chains[0].x' in str(error.value) and '\n' not in str(error.value)


def test_a_file_written_here_runs_through_the_pipeline(two_link, capsys):
    mechanism = load_mechanism(two_link)
    a, b = mechanism.spec.nominal
    # Its dynamics against the two-link arm's textbook equations of motion.
    q = np.array([0.9, 1.3])
    configuration = mechanism.solve_passive(np.array([[a, b]]), q[:, None])
    values = mechanism.values(np.array([[a, b]]))
    from manip_design.mechanisms.dynamics import dynamics_terms
    terms = dynamics_terms(mechanism, values, configuration.q, configuration.H)
    m_a, m_b, payload, g = 10.0, 8.0, 20.0, 9.81
    c2 = math.cos(q[1])
    b11 = (m_a * a ** 2 / 3 + m_b * (a ** 2 + b ** 2 / 3 + a * b * c2)
           + payload * (a ** 2 + b ** 2 + 2 * a * b * c2))
    b12 = m_b * (b ** 2 / 3 + a * b * c2 / 2) + payload * (b ** 2 + a * b * c2)
    b22 = m_b * b ** 2 / 3 + payload * b ** 2
    assert np.allclose(terms.B[..., 0], [[b11, b12], [b12, b22]], rtol=1e-12)
    c1, c12 = math.cos(q[0]), math.cos(q.sum())
    gravity = [g * ((m_a / 2 + m_b + payload) * a * c1 + (m_b / 2 + payload) * b * c12),
               g * (m_b / 2 + payload) * b * c12]
    assert np.allclose(terms.G[:, 0], gravity, rtol=1e-12)
    # The criterion, brute force and culling, and every command.
    grid = generic.default_grid(mechanism)
    criterion = generic.MechanismCriterion()
    brute = generic.grid_search(mechanism, grid, criterion, 'brute')
    assert brute.xi == generic.grid_search(mechanism, grid, criterion, 'culling').xi
    best = generic.min_criterion(mechanism, grid.designs(np.arange(grid.size)), criterion).max()
    assert brute.summary.min_J == pytest.approx(best, rel=1e-12)
    dgm = run_json(capsys, 'dgm', 0.9, 1.3, '--mechanism', two_link)
    assert dgm['x'] == pytest.approx(-0.545 + a * c1 + b * c12)
    igm = run_json(capsys, 'igm', dgm['x'], dgm['y'], '--mechanism', two_link)
    assert igm['reachable'] and np.allclose(igm['q'][0], q)
    idm = run_json(capsys, 'idm', '--q', 0.9, 1.3, '--mechanism', two_link)
    assert np.allclose(idm['tau'], gravity) and np.allclose(idm['G'], gravity)
    assert run_json(capsys, 'idm', '--q', 0.9, 1.3, '--qdd', 1, 2, '--method', 'pinocchio',
                    '--mechanism', two_link)['tau'] == pytest.approx(
        list(terms.B[..., 0] @ [1, 2] + np.array(gravity)), rel=1e-10)
    evaluated = run_json(capsys, 'criterion', '--mechanism', two_link, '--xi', a, b)
    assert len(evaluated['points']) == 45 and evaluated['tau_max'] > 0
    optimised = run_json(capsys, 'optimise', '--mechanism', two_link, '--method', 'brute')
    assert tuple(optimised['xi']) == brute.xi
    assert optimised['tau_max'] == pytest.approx(brute.summary.tau_max)


BAD_FILES = [
    ('parameters', lambda text: text.replace('parameters:', 'parameter:'), 'parameter'),
    ('missing', lambda text: text.replace('end_effector: {joint: q2}\n', ''), 'end_effector'),
    ('joint', lambda text: text.replace('end_effector: {joint: q2}', 'end_effector: {joint: q9}'),
     'q9'),
    ('expression', lambda text: text.replace('length: b}', 'length: b + c}'), 'c'),
    ('non-finite', lambda text: text.replace('m_a: 10.0', 'm_a: .inf'), 'constants.m_a'),
    ('cuts', lambda text: text.replace(
        'cuts: []', 'cuts: [{between: [{joint: q1}, {joint: q2}]}]'), 'cannot close'),
    ('eval', lambda text: text.replace('length: a}', "length: __import__('os')}"), 'length'),
    ('reference', lambda text: text.replace('q2: 1.6}', 'q2: -1.6}'), 'modes'),
]


@pytest.mark.parametrize('label, edit, named', BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_files_are_one_line_naming_the_field_and_exit_code_2(tmp_path, capsys, label,
                                                                 edit, named):
    path = tmp_path / f'{label}.yaml'
    path.write_text(edit(TWO_LINK), encoding='utf-8')
    with pytest.raises(MechanismFileError) as error:
        load_mechanism(path)
    assert named in str(error.value) and '\n' not in str(error.value)
    code, out, err = run(capsys, 'criterion', '--mechanism', path)
    assert code == 2 and out == ''
    assert len(err.splitlines()) == 1 and err.startswith('manip-design: error:')
    assert named in err


def test_a_loop_that_cannot_close_at_the_nominal_design(tmp_path):
    text = FIVE_BAR.read_text(encoding='utf-8').replace(
        'nominal: 0.7, interval: [0.01, 5.0], meaning: distal link of leg 1',
        'nominal: 0.05, interval: [0.01, 5.0], meaning: distal link of leg 1')
    path = tmp_path / 'short.yaml'
    path.write_text(text, encoding='utf-8')
    with pytest.raises(MechanismFileError, match='cannot close'):
        load_mechanism(path)


def test_the_five_bar_through_every_command(capsys):
    xi = ['--mechanism', 'five-bar']
    dgm = run_json(capsys, 'dgm', 2.6, 0.5, *xi)
    igm = run_json(capsys, 'igm', dgm['x'], dgm['y'], *xi)
    assert np.allclose(igm['q'][0], [2.6, 0.5]) and np.allclose(igm['passive'][0],
                                                                dgm['passive'])
    assert igm['passive_names'] == ['t1', 't2']
    numpy_idm = run_json(capsys, 'idm', '--q', 2.6, 0.5, '--xdd', 0.3, 1.0, *xi)
    pinocchio_idm = run_json(capsys, 'idm', '--q', 2.6, 0.5, '--xdd', 0.3, 1.0,
                             '--method', 'pinocchio', *xi)
    assert np.allclose(numpy_idm['tau'], pinocchio_idm['tau'], rtol=1e-10)
    evaluated = run_json(capsys, 'criterion', *xi)
    assert evaluated['tau_max'] == pytest.approx(363.115, abs=5e-3)
    assert evaluated['feasible'] and evaluated['grid_shape'] == [9, 5]
    optimised = run_json(capsys, 'optimise', *xi, '--method', 'culling', '--count', 3)
    assert optimised['tau_max'] < evaluated['tau_max']
    assert optimised['names'] == ['a1', 'b1', 'a2', 'b2'] and optimised['grid']['size'] == 81
    code, out, err = run(capsys, 'view', *xi)
    assert code == 2 and 'closed forms only' in err


def test_the_pallet_loader_by_its_generic_path_on_the_command_line(capsys):
    closed = run_json(capsys, 'criterion')
    generic_run = run_json(capsys, 'criterion', '--solver', 'generic')
    assert generic_run['tau_max'] == pytest.approx(closed['tau_max'], rel=1e-10)
    assert round(generic_run['tau_max'], 2) == 749.05
    assert [p['J'] for p in generic_run['points']] == pytest.approx(
        [p['J'] for p in closed['points']], rel=1e-10)
    code, _, err = run(capsys, 'criterion', '--mechanism', 'five-bar', '--solver',
                       'closed-form')
    assert code == 2 and 'no registered closed forms' in err
    code, _, err = run(capsys, 'criterion', '--mechanism', 'five-bar', '--xi', 0.5, 0.7)
    assert code == 2 and len(err.splitlines()) == 1


def test_a_copy_of_the_pallet_loader_takes_the_generic_path(tmp_path, capsys):
    copy = tmp_path / 'heavier.yaml'
    copy.write_text(FIVE_BAR.with_name('pallet-loader.yaml').read_text(encoding='utf-8')
                    .replace('M: 50.0', 'M: 80.0'), encoding='utf-8')
    heavier = run_json(capsys, 'criterion', '--mechanism', copy)
    assert heavier['solver'] == 'generic'
    closed = run_json(capsys, 'criterion', '--mu', 0.05, 0.03, 2800, 80, 30)
    assert heavier['tau_max'] == pytest.approx(closed['tau_max'], rel=1e-10)
    code, _, err = run(capsys, 'criterion', '--mechanism', copy, '--solver', 'closed-form')
    assert code == 2 and 'no registered closed forms' in err


def test_structures_compares_the_mechanisms(two_link, capsys):
    table = run_json(capsys, 'structures', '--mechanisms', 'five-bar', two_link)
    rows = {row['mechanism']: row for row in table['rows']}
    assert set(rows) == {'five-bar', 'two-link'}
    assert rows['five-bar']['tau_nominal'] == pytest.approx(363.115, abs=5e-3)
    # The README's structures table.
    five_bar = rows['five-bar']
    assert np.round(five_bar['xi'], 2).tolist() == [0.38, 0.7, 0.38, 0.7]
    assert round(five_bar['tau_max'], 2) == 252.16 and five_bar['evaluations'] == 55253
    pallet = run_json(capsys, 'structures', '--mechanisms', 'pallet-loader')['rows'][0]
    assert pallet['solver'] == 'closed-form' and round(pallet['tau_nominal'], 2) == 749.05
    assert round(pallet['tau_max'], 2) == 676.73 and pallet['evaluations'] == 27032
    for row in rows.values():
        assert row['tau_max'] <= row['tau_nominal'] and row['solver'] == 'generic'


def test_the_readme_shows_the_five_bar_file_as_shipped():
    readme = (FIVE_BAR.parents[2] / 'README.md').read_text(encoding='utf-8')
    section = readme.split('### The file format, the five-bar as the worked example', 1)[1]
    shown = section.split('```yaml\n', 1)[1].split('```', 1)[0]
    assert shown == FIVE_BAR.read_text(encoding='utf-8')
