"""Commands above the model on any declared mechanism: trajectory, summary, simulate, urdf,
report.

The pallet loader's generic path against its closed forms; the five-bar and a 2R arm written
here (test_mechanisms_files.TWO_LINK) through each command; bad input one line, exit 2.
"""

import math

import numpy as np
import pytest
from test_cli import run, run_json
from test_mechanisms_files import TWO_LINK

from manip_design.errors import UnreachableError
from manip_design.mechanisms.criterion import MechanismCriterion, min_criterion
from manip_design.mechanisms.dynamics import pinocchio_idm
from manip_design.mechanisms.registry import load_mechanism
from manip_design.model.params import ModelParams
from manip_design.motion import mechanism_trajectory
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.report.mechanism_report import body_outlines


@pytest.fixture
def two_link(tmp_path):
    path = tmp_path / 'two-link.yaml'
    path.write_text(TWO_LINK, encoding='utf-8')
    return path


def _array(samples, key):
    return np.array([sample[key] for sample in samples])


def test_the_pallet_loaders_trajectory_by_the_generic_path_matches_its_closed_forms(capsys):
    closed = run_json(capsys, 'trajectory', '--force', 0, -150)
    generic_run = run_json(capsys, 'trajectory', '--force', 0, -150, '--solver', 'generic')
    assert generic_run['solver'] == 'generic' and generic_run['mechanism'] == 'pallet-loader'
    for key in ('duration', 'segment_durations', 'points', 'rate', 'xi', 'segment_forces'):
        assert generic_run[key] == closed[key]
    assert len(generic_run['samples']) == len(closed['samples'])
    for key in ('q', 'qd', 'qdd', 'tau'):
        assert np.allclose(_array(generic_run['samples'], key), _array(closed['samples'], key),
                           rtol=1e-9, atol=1e-9), key
    assert generic_run['peak_tau'] == pytest.approx(closed['peak_tau'], rel=1e-9)
    assert generic_run['peak_tau_norm'] == pytest.approx(closed['peak_tau_norm'], rel=1e-9)
    # The declared margins are the parallelogram angle limits the closed forms check.
    config = load_trajectory_config()
    margin = sample_trajectory(config.plan(), ModelParams(), config.rate_hz).angle_margin
    assert generic_run['min_margin'] == pytest.approx(float(np.min(margin)), abs=1e-12)
    assert generic_run['feasible'] and set(generic_run['margins']) == {
        'base parallelogram (P2)', 'elbow parallelogram (P3)'}


def test_the_five_bars_trajectory_follows_the_path_with_its_own_dynamics(capsys):
    motion = run_json(capsys, 'trajectory', '--mechanism', 'five-bar')
    samples = motion['samples']
    assert motion['mechanism'] == 'five-bar' and motion['active_names'] == ['q1', 'q2']
    assert motion['passive_names'] == ['t1', 't2']
    assert motion['feasible'] and motion['min_margin'] > 0
    assert motion['peak_tau_norm'] == pytest.approx(
        max(np.hypot(*sample['tau']) for sample in samples))
    t, q, qd, qdd = (_array(samples, key) for key in ('t', 'q', 'qd', 'qdd'))
    # The IIK's rates are the derivatives of the IGM's positions (central differences
    # inside the first segment's cruise, 0.25 s to 1.4 s).
    inside = slice(30, 135)
    dt = t[1] - t[0]
    assert np.allclose((q[2:] - q[:-2])[inside] / (2 * dt), qd[1:-1][inside], atol=1e-4)
    assert np.allclose((qd[2:] - qd[:-2])[inside] / (2 * dt), qdd[1:-1][inside], atol=1e-3)
    # The torques against the report's chain cutting on Pinocchio, at a few samples.
    mechanism = load_mechanism('five-bar')
    xi = np.array(mechanism.spec.nominal)[None]
    values = mechanism.values(xi)
    for index in (10, 200, 400):
        configuration = mechanism.solve_passive(xi, q[index][:, None])
        tau = pinocchio_idm(mechanism, values, configuration.q, configuration.H, qd[index],
                            qdd[index])
        assert np.allclose(tau, samples[index]['tau'], rtol=1e-8)
        _, x, y = mechanism.end_effector(values, configuration.frames, 1)
        assert math.hypot(x[0] - samples[index]['x'], y[0] - samples[index]['y']) < 1e-9


def test_a_2r_arm_written_here_takes_the_trajectory(two_link, capsys, tmp_path):
    out = tmp_path / 'samples.csv'
    code, text, err = run(capsys, 'trajectory', '--mechanism', two_link, '--points',
                          -0.8, 0.3, -0.4, 0.6, '--force', 10, -20, '--csv', out)
    assert (code, err) == (0, '') and 'declared margin of two-link' in text
    rows = np.loadtxt(out, delimiter=',', skiprows=1)
    columns = (0, 1, 2, 7, 8, 11, 12, 13, 14)
    t, x, y, q1, q2, qdd1, qdd2, tau1, tau2 = (rows[:, k] for k in columns)
    a = b = 0.6
    assert np.allclose(-0.545 + a * np.cos(q1) + b * np.cos(q1 + q2), x, atol=1e-9)
    assert np.allclose(-0.3 + a * np.sin(q1) + b * np.sin(q1 + q2), y, atol=1e-9)
    # At rest at both ends: the torques are the static ones, gravity and J^T F.
    m_a, m_b, payload, g = 10.0, 8.0, 20.0, 9.81
    for k in (0, -1):
        c1, c12, s1, s12 = (np.cos(q1[k]), np.cos(q1[k] + q2[k]), np.sin(q1[k]),
                            np.sin(q1[k] + q2[k]))
        jacobian = np.array([[-a * s1 - b * s12, -b * s12], [a * c1 + b * c12, b * c12]])
        gravity = np.array([g * ((m_a / 2 + m_b + payload) * a * c1 + (m_b / 2 + payload) * b
                                 * c12), g * (m_b / 2 + payload) * b * c12])
        c2 = np.cos(q2[k])
        b12 = m_b * (b ** 2 / 3 + a * b * c2 / 2) + payload * (b ** 2 + a * b * c2)
        mass = np.array([[m_a * a ** 2 / 3 + m_b * (a ** 2 + b ** 2 / 3 + a * b * c2)
                          + payload * (a ** 2 + b ** 2 + 2 * a * b * c2), b12],
                         [b12, m_b * b ** 2 / 3 + payload * b ** 2]])
        expected = gravity + jacobian.T @ [10, -20] + mass @ [qdd1[k], qdd2[k]]
        assert np.allclose([tau1[k], tau2[k]], expected, rtol=1e-9)
    assert t[-1] == pytest.approx(0.5 / 0.25 + 0.25 / 1.0)


@pytest.mark.parametrize('argv, words', [
    (('--points', 0.5, 0.5, 0.6, 0.6), 'point 1 of the path'),
    (('--points', -0.9, 0.3, -1.6, 0.3), 'point 2 of the path'),
    (('--xi', 0.5, 0.7), 'expected 5 arguments'),
    (('--xi', 0.5, 0.7, 0.5, 0.7, 9), 'outside the intervals'),
    (('--params', 'x.yaml'), '--params belongs'),
    (('--points', -0.9, 0.3, -0.5), '--points needs pairs'),
    (('--vmax', 0), 'v_max'),
])
def test_bad_trajectories_of_a_declared_mechanism_are_one_line(capsys, argv, words):
    code, out, err = run(capsys, 'trajectory', '--mechanism', 'five-bar', *argv)
    assert code == 2 and out == '' and len(err.splitlines()) == 1 and words in err


def test_the_pallet_loader_simulated_by_the_generic_ddm_matches_its_closed_forms(capsys):
    argv = ('simulate', '--q', 2.6, 0.5, '--duration', 0.25, '--tau', 40, 60, '--force', 5, -10,
            '--samples', 6)
    closed = run_json(capsys, *argv)
    generic_run = run_json(capsys, *argv, '--solver', 'generic')
    assert generic_run['solver'] == 'generic' and generic_run['energy']['closes']
    for key in ('q', 'qd', 'x', 'kinetic', 'work_torque', 'work_force'):
        assert np.allclose(_array(generic_run['samples'], key), _array(closed['samples'], key),
                           rtol=1e-9, atol=1e-9), key
    # The potentials' zeros differ; their changes do not.
    potential = [_array(run['samples'], 'potential') for run in (generic_run, closed)]
    assert np.allclose(potential[0] - potential[0][0], potential[1] - potential[1][0],
                       atol=1e-8)


def test_the_five_bar_and_a_2r_arm_simulated_close_their_energy_balance(two_link, capsys):
    five_bar = run_json(capsys, 'simulate', '--mechanism', 'five-bar', '--q', 2.6919, 0.4497,
                        '--duration', 0.2, '--tau', 50, -50, '--force', 10, 20)
    energy = five_bar['energy']
    assert energy['closes'] and energy['scale'] > 100 and energy['relative_residual'] < 1e-9
    assert five_bar['mechanism'] == 'five-bar' and len(five_bar['samples']) == 21
    # It falls: the payload's height drops and the potential energy with it.
    assert five_bar['samples'][-1]['x'][1] < five_bar['samples'][0]['x'][1] - 0.2
    # The 2R arm from rest: the first instants follow qdd = B^-1 (tau - G).
    arm = run_json(capsys, 'simulate', '--mechanism', two_link, '--q', 0.9, 1.3, '--duration',
                   1e-3, '--samples', 2, '--tau', 300, 100)
    assert arm['energy']['closes']
    idm = run_json(capsys, 'idm', '--q', 0.9, 1.3, '--mechanism', two_link)
    qdd = np.linalg.solve(np.array(idm['B']), np.array([300, 100]) - np.array(idm['G']))
    assert np.allclose(arm['samples'][-1]['qd'], qdd * 1e-3, rtol=1e-3)


@pytest.mark.parametrize('argv, words', [
    (('--q', 2.6919, 0.4497, '--duration', 2.0), 'left the declared modes'),
    (('--q', 0.0, 0.0, '--duration', 0.1), 'do not close'),
    (('--q', 2.6919, 0.4497, '--duration', -1), 'duration'),
    (('--q', 2.6919, 0.4497, '--duration', 1e6), 'at most 10000 s'),
    (('--q', 2.6919, 0.4497, '--duration', 0.1, '--mu', 0.05, 0.03, 2800, 50, 30), '--mu'),
])
def test_bad_simulations_of_a_declared_mechanism_are_one_line(capsys, argv, words):
    code, out, err = run(capsys, 'simulate', '--mechanism', 'five-bar', *argv)
    assert code == 2 and out == '' and len(err.splitlines()) == 1 and words in err, err


def test_the_pallet_loaders_summary_by_the_generic_path_matches_its_closed_forms(capsys):
    closed = run_json(capsys, 'summary')
    generic_run = run_json(capsys, 'summary', '--solver', 'generic')
    assert generic_run['design'] == closed['design'] and generic_run['solver'] == 'generic'
    for name, link in closed['links'].items():
        assert generic_run['links'][name]['mass'] == pytest.approx(link['mass'], rel=1e-12)
        if name not in ('link3', 'link6'):  # they translate: their Izz never acts
            assert generic_run['links'][name]['Izz'] == pytest.approx(link['Izz'], rel=1e-12)
    for key in ('min_J', 'tau_max', 'min_margin'):
        assert generic_run['criterion'][key] == pytest.approx(closed['criterion'][key],
                                                              rel=1e-10)
    assert generic_run['criterion']['worst_point'] == closed['criterion']['worst_point']
    for key in ('q', 'passive', 'qdd', 'tau', 'G', 'tau_norm', 'J_obj'):
        assert np.allclose(generic_run['sample'][key], closed['sample'][key], rtol=1e-9), key
    assert generic_run['sample']['bounds_sample']


def test_the_five_bars_summary(two_link, capsys):
    summary = run_json(capsys, 'summary', '--mechanism', 'five-bar')
    # Solid cylinders m = rho pi r^2 L, Izz = m (r^2/4 + L^2/12), and the payload.
    proximal = 2800 * math.pi * 0.05 ** 2 * 0.5
    assert summary['links']['proximal 1']['mass'] == pytest.approx(proximal)
    assert summary['links']['proximal 1']['Izz'] == pytest.approx(
        proximal * (0.05 ** 2 / 4 + 0.5 ** 2 / 12))
    assert summary['links']['payload'] == {'mass': 50.0, 'Izz': 0.0}
    assert round(summary['criterion']['tau_max'], 2) == 363.11
    sample = summary['sample']
    # At rest, lifting at a_nom: |tau| is at most the bound J_obj.
    assert sample['reachable'] and sample['tau_norm'] <= sample['J_obj'] + 1e-9
    assert np.allclose(sample['x'], summary['criterion']['worst_point'])
    arm = run_json(capsys, 'summary', '--mechanism', two_link, '--xi', 0.7, 0.5)
    assert arm['design'] == {'a': 0.7, 'b': 0.5} and arm['mechanism'] == 'two-link'
    code, out, err = run(capsys, 'summary', '--mechanism', two_link, '--xi', 0.7, 9)
    assert code == 2 and out == '' and len(err.splitlines()) == 1


@pytest.mark.parametrize('name', ['five-bar', 'pallet-loader', 'two-link'])
def test_the_urdf_of_a_declared_mechanism_is_its_cut_tree(name, two_link, capsys, tmp_path):
    pin = pytest.importorskip('pinocchio')
    source = two_link if name == 'two-link' else name
    out = tmp_path / 'robot.urdf'
    code, text, err = run(capsys, 'urdf', '--mechanism', source, '--solver', 'generic',
                          '--out', out)
    assert (code, text, err) == (0, '', '')
    model = pin.buildModelFromXML(out.read_text(encoding='utf-8'))
    mechanism = load_mechanism(source)
    spec = mechanism.spec
    assert [model.names[i] for i in range(1, model.njoints)] == list(spec.joint_names)
    # At a configuration the generic solver closes, the cut frames coincide and tool0 is
    # the end effector.
    xi = np.array(spec.nominal)[None]
    values = mechanism.values(xi)
    x_ee = mechanism.x_ref + [0.03, -0.02]
    configuration = mechanism.solve_inverse(xi, x_ee[:, None])
    assert configuration.ok[0]
    q = configuration.q[:, 0]
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)

    def position(frame):
        return data.oMf[model.getFrameId(frame)].translation

    assert np.allclose(position('tool0'), [x_ee[0], 0.0, x_ee[1]], atol=1e-9)
    for number, cut in enumerate(spec.cuts, start=1):
        label = cut.name or f'cut{number}'
        assert np.allclose(position(f'{label}_first'), position(f'{label}_second'), atol=1e-9)
    # Its inertias: RNEA on the tree, projected with H^T, is the generic IDM (gravity along
    # base_link's -z is F0's -y).
    qd_a, qdd_a = np.array([0.3, -0.2]), np.array([1.0, 0.5])
    h = configuration.H
    geometry = mechanism.geometry(values, 1)
    qdd = h[..., 0] @ qdd_a + mechanism.velocity_bias(values, geometry, configuration.q,
                                                      qd_a[:, None], h)[:, 0]
    tau = h[..., 0].T @ pin.rnea(model, data, q, h[..., 0] @ qd_a, qdd)
    generic_run = run_json(capsys, 'idm', '--q', *configuration.q[mechanism.active, 0],
                           '--qd', *qd_a, '--qdd', *qdd_a, '--mechanism', source, '--solver',
                           'generic')
    assert np.allclose(tau, generic_run['tau'], rtol=1e-9)


def test_the_pallet_loaders_urdf_stays_its_own(capsys):
    code, text, _ = run(capsys, 'urdf')
    assert code == 0 and 'tool0_loop' in text and 'elbow_loop' in text


def test_the_five_bars_bodies_are_drawn_closed_at_the_path_points():
    mechanism = load_mechanism('five-bar')
    points = np.array([[-0.85, 0.25], [-0.25, 0.6]])
    chains, outlines = body_outlines(mechanism, mechanism.spec.nominal, points)
    assert len(chains) == 4  # two legs per pose
    for pose, point in enumerate(points):
        leg1, leg2 = chains[2 * pose], chains[2 * pose + 1]
        # Each leg from its base joint A_i through its elbow B_i to P, where both meet.
        assert np.allclose(leg1[0], [-0.645, -0.2]) and np.allclose(leg2[0], [-0.445, -0.2])
        assert np.allclose(leg1[-1], point, atol=1e-9) and np.allclose(leg2[-1], point,
                                                                       atol=1e-9)
        assert math.dist(leg1[0], leg1[1]) == pytest.approx(0.5)
        assert math.dist(leg1[1], leg1[2]) == pytest.approx(0.7)
    assert all(outline.shape[1] == 2 for outline in outlines)
    with pytest.raises(UnreachableError):
        body_outlines(mechanism, mechanism.spec.nominal, [[0.9, 0.9]])


def test_the_report_of_a_declared_mechanism(two_link, capsys, tmp_path):
    report = run_json(capsys, 'report', '--mechanism', two_link, '--out', tmp_path / 'out')
    rows = {row['design']: row for row in report['rows']}
    nominal = run_json(capsys, 'criterion', '--mechanism', two_link)
    assert rows['nominal']['tau_max'] == pytest.approx(nominal['tau_max'], rel=1e-12)
    optimum = run_json(capsys, 'optimise', '--mechanism', two_link, '--method', 'culling')
    assert rows['culling optimum']['xi_full'] == pytest.approx(optimum['xi_full'])
    assert rows['culling optimum']['tau_max'] == pytest.approx(optimum['tau_max'], rel=1e-12)
    path = run_json(capsys, 'trajectory', '--mechanism', two_link)
    assert rows['nominal']['peak_tau_norm'] == pytest.approx(path['peak_tau_norm'], rel=1e-12)
    for name in ('mechanism', 'torques'):
        assert report['figures'][name].endswith('.png')
        with open(report['figures'][name], 'rb') as figure:
            assert figure.read(8) == b'\x89PNG\r\n\x1a\n'
    assert '| culling optimum |' in (tmp_path / 'out' / 'report.md').read_text(encoding='utf-8')
    code, out, err = run(capsys, 'report', '--mechanism', two_link, '--out',
                         tmp_path / 'missing' / 'out')
    assert code == 2 and out == '' and len(err.splitlines()) == 1


def test_the_trajectory_in_chunks_is_the_trajectory_at_once(capsys, monkeypatch):
    whole = run_json(capsys, 'trajectory', '--mechanism', 'five-bar')
    monkeypatch.setattr(mechanism_trajectory, 'CHUNK_SAMPLES', 50)
    chunked = run_json(capsys, 'trajectory', '--mechanism', 'five-bar')
    assert chunked == whole


def test_table_3_of_the_five_bar_is_the_report_method_on_its_grid(capsys):
    table = run_json(capsys, 'table', '--mechanism', 'five-bar', '--optimise', 'a1', 'a2',
                     '--count', '3')
    nominal, brute, culling, local = table['rows']
    assert table['mechanism'] == 'five-bar' and nominal['report'] is None
    assert nominal['tau_max'] == pytest.approx(
        run_json(capsys, 'criterion', '--mechanism', 'five-bar')['tau_max'], rel=1e-12)
    # Brute force's optimum is the best of the nine designs, each evaluated on its own.
    mechanism = load_mechanism('five-bar')
    designs = np.tile(mechanism.spec.nominal, (9, 1))
    designs[:, [0, 2]] = np.array(np.meshgrid([0.46, 0.5, 0.54], [0.46, 0.5, 0.54],
                                              indexing='ij')).reshape(2, -1).T
    best = designs[np.argmax(min_criterion(mechanism, designs, MechanismCriterion()))]
    assert brute['xi_full'] == pytest.approx(best.tolist(), abs=1e-12)
    assert (culling['xi_full'], culling['tau_max']) == (brute['xi_full'], brute['tau_max'])
    assert culling['evaluations'] < brute['evaluations'] == 9 * 45
    # Nelder-Mead keeps the best design it steps to: never worse than its start.
    assert local['tau_max'] <= culling['tau_max'] and local['feasible']


def test_the_five_bars_shortlist_from_culling_is_brute_forces(capsys):
    args = ('optimise', '--mechanism', 'five-bar', '--count', 3, '--top', 3)
    culling = run_json(capsys, *args, '--method', 'culling')
    brute = run_json(capsys, *args, '--method', 'brute')
    assert [entry['rank'] for entry in culling['designs']] == [1, 2, 3]
    assert culling['designs'] == brute['designs']
    assert culling['designs'][0]['xi_full'] == culling['xi_full']
    assert culling['evaluations'] < brute['evaluations']
    values = [entry['min_J'] for entry in brute['designs']]
    assert values == sorted(values, reverse=True)
