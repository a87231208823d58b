"""The soak benchmark: its answer checks catch wrong answers, and a short run of the script
itself (4 clients x 25 calls against the bring-up, both goals, one round of the bursts) ends
clean with 0 failures."""

import importlib.util
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from ros_processes import LOCALHOST, node_environment

from manip_design.model.params import load_params

SCRIPT = Path(__file__).resolve().parents[1] / 'bench' / 'bench_soak.py'
CLIENTS, CALLS = 4, 25
# One round of each burst: the default queue's lost responses cost a round its whole wait,
# which the benchmark's five rounds of 30 s turn into minutes. The deep queue's 50 answers
# come within a second even on a loaded machine.
BURST_ROUNDS, BURST_WAIT_S = 1, 10.0
# Start-up, 100 calls, two goals and the stop take about 10 s; on a loaded machine more.
RUN_DEADLINE_S = 240.0


def load_bench():
    spec = importlib.util.spec_from_file_location('bench_soak', SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def bench():
    return load_bench()


def response_of(bench, case):
    """Return the response message the node should give to a valid case."""
    response = bench.SERVICE_TYPES[case.service].Response(code=case.code)
    for name, value in case.values.items():
        value = np.asarray(value)
        setattr(response, name, value.item() if value.ndim == 0 else value.tolist())
    return response


def test_the_answer_checks_catch_wrong_values_and_codes(bench, rng):
    pools = bench.case_pools(rng, load_params())
    for service in bench.SERVICE_TYPES:
        case = pools[(service, True)][0]
        response = response_of(bench, case)
        assert case.wrong(response) is None
        # The first float field off by a millionth.
        name = next(name for name, value in case.values.items()
                    if np.asarray(value).dtype.kind == 'f')
        value = np.array(getattr(response, name), dtype=float) * (1.0 + 1e-6) + 1e-9
        setattr(response, name, value.item() if value.ndim == 0 else value.tolist())
        assert name in case.wrong(response)
        response = response_of(bench, case)
        response.code = response.INVALID_INPUT
        assert 'code 1' in case.wrong(response)
        refused = pools[(service, False)][0]
        assert refused.code != 0
        assert refused.wrong(type(response)(code=refused.code)) is None
        assert refused.wrong(type(response)(code=0)) is not None


def test_schedule_mixes_the_services_and_invalid_requests(bench, rng):
    pools = bench.case_pools(rng, load_params())
    cases = bench.schedule(rng, pools, 2000)
    services = [case.service for case in cases]
    for service, share in bench.SERVICE_MIX.items():
        assert services.count(service) / len(cases) == pytest.approx(share, abs=0.04)
    invalid = sum(case.code != 0 for case in cases) / len(cases)
    assert invalid == pytest.approx(bench.INVALID_SHARE, abs=0.03)


@pytest.mark.slow
def test_a_short_soak_run_ends_clean_with_no_failure(tmp_path):
    results = tmp_path / 'soak.json'
    run = subprocess.run(
        [sys.executable, str(SCRIPT), '--clients', str(CLIENTS), '--calls', str(CALLS),
         '--results', str(results), '--deadline', str(RUN_DEADLINE_S - 30.0),
         '--burst-rounds', str(BURST_ROUNDS), '--burst-wait', str(BURST_WAIT_S)],
        env=node_environment(LOCALHOST), capture_output=True, timeout=RUN_DEADLINE_S)
    log = results.with_suffix('.log')
    assert run.returncode == 0, (run.stdout.decode(), run.stderr.decode(),
                                 log.read_text() if log.exists() else '')
    data = json.loads(results.read_text())
    assert {'clients', 'total', 'goals', 'rss', 'targets', 'bringup_exit_code',
            'client_exit_codes', 'problems'} <= set(data)
    assert [row['calls'] for row in data['clients']] == [CALLS] * CLIENTS
    total = data['total']
    assert total['calls'] == CLIENTS * CALLS
    assert total['failures'] == total['unanswered'] == total['wrong'] == 0
    # About one call in ten is invalid, answered with its typed code.
    assert 0 < total['invalid_requests'] < CLIENTS * CALLS / 2
    assert total['retries'] >= 0 and 0.0 < total['median_ms'] <= total['p99_ms']
    assert [goal['status'] for goal in data['goals']] == ['succeeded', 'canceled']
    assert all(goal['problem'] is None for goal in data['goals'])
    rss = data['rss']
    assert 10.0 < rss['start_mb'] <= rss['peak_mb'] and rss['end_mb'] <= rss['peak_mb']
    assert data['bringup_exit_code'] == 0 and data['client_exit_codes'] == [0] * CLIENTS
    assert data['problems'] == []
    bursts = data['bursts']
    assert bursts['rounds'] == BURST_ROUNDS
    deep = bursts['requests']['requests (deep client queue)']
    assert deep['answered'] == deep['sent'] == 50 * BURST_ROUNDS
    assert bursts['goals']['responses'] == bursts['goals']['sent'] == 20 * BURST_ROUNDS
    assert bursts['goals']['cancels_replied'] == BURST_ROUNDS
    assert 'total' in run.stdout.decode()
