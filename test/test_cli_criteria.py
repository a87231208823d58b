"""The criterion options of the command line: results, defaults unchanged, bad input."""


from conftest import run_cli as run, run_cli_json as run_json
import pytest


PATH = ('-0.9', '0.3', '-0.9', '0.6', '-0.3', '0.6')


def without_times(value):
    if isinstance(value, dict):
        return {key: without_times(item) for key, item in value.items() if key != 'seconds'}
    if isinstance(value, list):
        return [without_times(item) for item in value]
    return value


@pytest.mark.parametrize('force', [[], ['--force', 0, -200]])
def test_path_peak_is_the_trajectory_commands_peak(capsys, force):
    for xi in ([], ['--xi', 0.62, 0.46, 0.28, 0.15, -0.1]):
        trajectory = run_json(capsys, 'trajectory', '--points', *PATH, '--vmax', 0.3,
                              '--amax', 1.5, *xi, *force)
        criterion = run_json(capsys, 'criterion', '--criterion', 'path-peak', '--path', *PATH,
                             '--path-vmax', 0.3, '--path-amax', 1.5, *xi, *force)
        assert criterion['tau_max'] == pytest.approx(trajectory['peak_tau_norm'], rel=1e-12)
        assert len(criterion['points']) == len(trajectory['samples'])
        assert criterion['grid_shape'] is None
        assert [point['t'] for point in criterion['points']] == [
            sample['t'] for sample in trajectory['samples']]
        assert criterion['criterion']['name'] == 'path-peak'


def test_the_defaults_spelled_out_change_nothing(capsys):
    # A small grid: what is compared is the choice of criterion, not the report's grid
    # (test_optimise_cli's table checks that).
    default = run_json(capsys, 'table', '--count', 3)
    explicit = run_json(capsys, 'table', '--count', 3, '--criterion', 'torque-bound',
                        '--aggregate', 'min', '--force', 0, 0, '--payload', 50)
    # The report's printed values are only shown for its own criterion with one payload.
    for row in explicit['rows']:
        row.pop('report')
    assert [{key: value for key, value in row.items() if key != 'report'}
            for row in without_times(default['rows'])] == without_times(explicit['rows'])
    assert default['rows'][0]['tau_max'] == pytest.approx(749.05, abs=0.005)
    assert default['criterion'] == {'name': 'torque-bound', 'aggregate': 'min', 'unit': 'N m',
                                    'force': [0.0, 0.0], 'payloads': None,
                                    'joint_range': None}


def test_optimise_returns_a_ranked_shortlist(capsys):
    result = run_json(capsys, 'optimise', '--method', 'culling', '--top', 3, '--criterion',
                      'worst-case', '--force', 0, -200, '--payload', 0, 50, 80)
    assert [entry['rank'] for entry in result['designs']] == [1, 2, 3]
    assert result['designs'][0]['xi'] == result['xi']
    values = [entry['min_J'] for entry in result['designs']]
    assert values == sorted(values, reverse=True)
    assert result['criterion']['payloads'] == [0.0, 50.0, 80.0]
    brute = run_json(capsys, 'optimise', '--method', 'brute', '--top', 3, '--criterion',
                     'worst-case', '--force', 0, -200, '--payload', 0, 50, 80)
    assert without_times(brute['designs']) == without_times(result['designs'])
    code, out, err = run(capsys, 'optimise', '--method', 'culling', '--top', 3, '--criterion',
                         'effort')
    assert code == 0 and 'The 3 best designs' in out and 'N^2 m^2' in out


def test_readable_criterion_output(capsys):
    code, out, _ = run(capsys, 'criterion', '--criterion', 'static', '--force', 0, -200)
    assert code == 0 and 'criterion static, aggregate min, F = [0.0 -200.0] N' in out
    code, out, _ = run(capsys, 'summary', '--criterion', 'path-rms')
    assert code == 0 and 'along the task path (476 samples)' in out


@pytest.mark.parametrize('argv, named', [
    (('criterion', '--force', 'nan', 0), 'not a finite number'),
    (('criterion', '--force', 'inf', 0), 'not a finite number'),
    (('criterion', '--force', 0, 1e13), 'force[1] must lie in'),
    (('criterion', '--force', 1), 'expected 2 arguments'),
    (('criterion', '--criterion', 'bogus'), 'invalid choice'),
    (('summary', '--aggregate', 'median'), 'invalid choice'),
    (('criterion', '--criterion', 'path-rms', '--aggregate', 'mean'), 'takes no aggregate'),
    (('criterion', '--payload'), 'expected at least one argument'),
    (('criterion', '--payload', 50, -1), 'M[1] must lie in'),
    (('optimise', '--top', 0), 'top must be at least 1'),
    (('optimise', '--top', -2), 'top must be at least 1'),
    (('optimise', '--top', 2.5), 'invalid int value'),
    (('criterion', '--criterion', 'path-peak', '--path', -0.85, 0.25, -1.3, 0.25),
     'leaves the workspace: point 2'),
    (('criterion', '--path', -0.85, 0.25, -1.3), 'pairs X Y'),
    (('criterion', '--path-vmax', 0), 'path.v_max must be positive'),
    (('table', '--criterion', 'path-peak', '--path', -0.85, 0.25, -0.85, 0.25),
     'same point'),
])
def test_bad_criterion_options_exit_2_with_one_line(capsys, argv, named):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ''
    assert err.count('\n') == 1 and named in err
