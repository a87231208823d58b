"""The optimise and table commands, run in-process through main()."""

import json
import signal

from conftest import run_cli, run_cli_json
import pytest

from manip_design.cli import main, optimise_commands
from manip_design.optimise import optimise

REQUIRED_FIELDS = {'method', 'xi', 'xi_full', 'min_J', 'tau_max', 'feasible', 'evaluations',
                   'seconds'}


def test_brute_force_on_the_reports_grid(capsys):
    payload = run_cli_json(capsys, 'optimise', '--method', 'brute')
    assert REQUIRED_FIELDS <= set(payload)
    assert payload['method'] == 'brute'
    assert payload['xi'] == pytest.approx([0.62, 0.46, 0.28, -0.1], abs=1e-12)
    assert payload['xi_full'] == pytest.approx([0.62, 0.46, 0.28, 0.15, -0.1], abs=1e-12)
    assert round(payload['tau_max'], 1) == 676.7
    assert payload['min_J'] == pytest.approx(1.0 / payload['tau_max'])
    assert payload['feasible'] is True
    assert payload['evaluations'] == 658845
    assert payload['grid']['size'] == 14641


def test_pipeline_on_a_small_asymmetric_grid(capsys):
    payload = run_cli_json(capsys, 'optimise', '--method', 'pipeline', '--local', 'nelder-mead',
                           '--optimise', 'L1', 'alpha', '--n-min', '1', '2',
                           '--n-max', '2', '0', '--step', '0.02', '0.05')
    assert payload['grid']['names'] == ['L1', 'alpha']
    assert payload['grid']['shape'] == [4, 3]
    assert payload['grid']['step'] == [0.02, 0.05]
    assert [stage['method'] for stage in payload['stages']] == ['culling', 'nelder-mead']
    assert len(payload['xi']) == 2
    assert payload['xi_full'][1:4] == [0.5, 0.2, 0.15]
    assert payload['feasible'] is True
    assert payload['tau_max'] <= payload['stages'][0]['tau_max']


def test_local_method_starts_from_the_design_option(capsys):
    payload = run_cli_json(capsys, 'optimise', '--method', 'epigraph', '--bounds', 'grid',
                           '--xi', '0.6', '0.5', '0.2', '0.12', '0.0')
    assert payload['method'] == 'epigraph'
    assert payload['xi_full'][3] == 0.12
    assert payload['feasible'] is True
    assert payload['tau_max'] < 749.0


def test_readable_output(capsys):
    assert main(['optimise', '--method', 'culling', '--count', '3', '--progress']) == 0
    captured = capsys.readouterr()
    assert 'tau_max = 1/min_J' in captured.out
    assert '[culling: column] evaluations 45' in captured.err


@pytest.mark.parametrize('options', [
    ['--step', '0'],
    ['--step', '-0.02'],
    ['--step', 'nan'],
    ['--center', 'inf', '0.5', '0.2', '0.0'],
    ['--count', '0'],
    ['--count', '2'],
    ['--count', '1.5'],
    ['--n-min', '-1'],
    ['--count', '3', '--n-min', '1'],
    ['--center', '0.6', '0.5'],
    ['--optimise', 'L1', 'L1'],
    ['--optimise', 'L4'],
    ['--method', 'simplex'],
    ['--bounds', 'box'],
])
def test_bad_grid_options_exit_2_with_one_line(capsys, options):
    code, out, err = run_cli(capsys, 'optimise', '--method', 'brute', *options)
    assert (code, out) == (2, '')
    assert err.count('\n') == 1 and 'error' in err


def test_table(capsys):
    payload = run_cli_json(capsys, 'table')
    rows = {row['label']: row for row in payload['rows']}
    nominal = rows['nominal (grid centre)']
    assert round(nominal['tau_max'], 1) == nominal['report']['tau_max']
    brute, culling = rows['grid optimum (brute force)'], rows['grid optimum (culling)']
    assert brute['xi'] == culling['xi']
    assert round(culling['tau_max'], 1) == culling['report']['tau_max']
    assert culling['evaluations'] < brute['evaluations'] == brute['report']['evaluations']
    nelder_mead = rows['Nelder-Mead from the grid optimum']
    assert nelder_mead['report']['xi'] == [0.5852, 0.4246, 0.3084, -0.1857]
    local = [nelder_mead] + [row for label, row in rows.items() if 'epigraph' in label]
    assert len(local) == 3
    for row in local:
        assert row['feasible'] and row['tau_max'] < culling['tau_max']
        assert {'min_J', 'tau_max', 'evaluations', 'seconds'} <= set(row)
    assert 'comparison only' in payload['note']


def test_table_text(capsys):
    assert main(['table', '--count', '3']) == 0
    out = capsys.readouterr().out
    assert 'Table 3 recomputed' in out
    assert "The report's printed values, for comparison only" in out


def test_ctrl_c_becomes_a_stop_request(monkeypatch, capsys):
    # SIGINT arrives during the run: the best design so far is printed, exit code 130.
    handler_before = signal.getsignal(signal.SIGINT)
    calls = []

    def interrupt_after_a_few_checks():
        calls.append(None)
        if len(calls) == 3:
            signal.raise_signal(signal.SIGINT)
        return original_should_stop()

    original_should_stop = None

    def run(method, grid, params, config, on_progress=None, should_stop=None, cluster=None):
        nonlocal original_should_stop
        original_should_stop = should_stop
        return optimise(method, grid, params, config, on_progress,
                        interrupt_after_a_few_checks)

    monkeypatch.setattr(optimise_commands, 'optimise', run)
    code = main(['optimise', '--method', 'brute', '--json'])
    result = json.loads(capsys.readouterr().out)
    assert code == optimise_commands.INTERRUPTED_EXIT_CODE
    assert result['cancelled'] and result['evaluations'] < 658845
    # The command's own handler is gone again.
    assert signal.getsignal(signal.SIGINT) is handler_before


@pytest.mark.parametrize('argv, named', [
    (['--optimise', 'alpha', 'L1', '--center', '0.05', '0.6'], 'list the names in the order'),
    (['--optimise', 'L1', '--center', '0.02', '--step', '0.02', '--count', '3'],
     'the grid of L1 spans [0, 0.04], beyond its domain [1e-06, 1000] m'),
    (['--optimise', 'alpha', '--center', '1.5', '--step', '0.1', '--count', '3'],
     'beyond its domain (-1.5708, 1.5708) rad'),
    (['--step', '0.0001', '--count', '101'], 'more than the'),
])
def test_grids_that_make_no_sense_are_refused(capsys, argv, named):
    assert main(['optimise', '--method', 'culling'] + argv) == 2
    error = capsys.readouterr().err
    assert named in error and error.count('\n') == 1
