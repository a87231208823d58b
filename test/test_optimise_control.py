"""Progress reports and stop requests of every optimiser."""

from dataclasses import replace

import numpy as np
import pytest

from manip_design.model.params import load_params
from manip_design.optimise import (ArrayMatrix, cull, load_optimise_config, Method, optimise,
                                   Phase)

SMALL_CHUNK = 4096
METHODS = [Method.BRUTE, Method.CULLING, Method.NELDER_MEAD, Method.EPIGRAPH,
           Method.PIPELINE]


@pytest.fixture(scope='module')
def setup():
    params = load_params()
    config = load_optimise_config()
    grid = config.grid.grid(params.design.xi)
    return params, config, grid


class StopAfter:
    """should_stop that says stop on its k-th call; on_progress that records reports."""

    def __init__(self, calls):
        self.calls_left = calls
        self.reports = []
        self.evaluations_at_stop = None

    def on_progress(self, progress):
        self.reports.append(progress)

    def should_stop(self):
        self.calls_left -= 1
        if self.calls_left > 0:
            return False
        if self.evaluations_at_stop is None:
            self.evaluations_at_stop = self.reports[-1].evaluations if self.reports else 0
        return True


def _with_small_chunks(config):
    return replace(config, search=replace(config.search, chunk_evaluations=SMALL_CHUNK))


@pytest.mark.parametrize('method', METHODS)
@pytest.mark.parametrize('calls', [1, 5])
def test_a_stop_is_honoured_at_once(setup, method, calls):
    params, config, grid = setup
    stopper = StopAfter(calls)
    result = optimise(method, grid, params, _with_small_chunks(config),
                      on_progress=stopper.on_progress, should_stop=stopper.should_stop)
    assert result.cancelled
    # No criterion evaluation after the stop request.
    assert result.evaluations == stopper.evaluations_at_stop
    if stopper.reports:
        # The best design so far is what is returned.
        assert result.xi == pytest.approx(stopper.reports[-1].best_xi, abs=1e-15)


def test_a_stop_during_the_local_stage_of_the_pipeline(setup):
    params, config, grid = setup
    config = _with_small_chunks(config)
    counter = StopAfter(10 ** 9)
    culling = optimise(Method.CULLING, grid, params, config, should_stop=counter.should_stop)
    culling_calls = 10 ** 9 - counter.calls_left
    stopper = StopAfter(culling_calls + 3)
    result = optimise(Method.PIPELINE, grid, params, config, on_progress=stopper.on_progress,
                      should_stop=stopper.should_stop)
    assert result.cancelled
    assert [stage.method for stage in result.stages] == [Method.CULLING, Method.EPIGRAPH]
    assert result.stages[0].evaluations == culling.evaluations
    assert culling.evaluations < result.evaluations == stopper.evaluations_at_stop
    assert result.tau_max <= culling.tau_max


@pytest.mark.parametrize('method', METHODS)
def test_progress_is_monotonic(setup, method):
    params, config, grid = setup
    reports = []
    result = optimise(method, grid, params, _with_small_chunks(config),
                      on_progress=reports.append)
    assert not result.cancelled
    assert reports
    evaluations = [report.evaluations for report in reports]
    assert evaluations == sorted(evaluations)
    assert evaluations[-1] == result.evaluations
    # From a feasible start, the best value only grows within a stage.
    for phase in {report.phase for report in reports}:
        values = [report.best_value for report in reports if report.phase is phase]
        assert values == sorted(values)
    assert all(isinstance(report.phase, Phase) for report in reports)
    assert reports[-1].tau_max == pytest.approx(1.0 / reports[-1].best_value)


def test_culling_stop_on_a_bare_matrix_evaluates_nothing_more():
    rng = np.random.default_rng(11)
    table = rng.random((500, 12))
    full = cull(ArrayMatrix(table), 0, chunk_evaluations=7)
    for calls in range(1, 40, 3):
        stopper = StopAfter(calls)
        search = cull(ArrayMatrix(table), 0, chunk_evaluations=7,
                      on_progress=stopper.on_progress, should_stop=stopper.should_stop)
        assert search.cancelled
        assert search.evaluations == stopper.evaluations_at_stop < full.evaluations
        # The best so far is a fully evaluated design with its true minimum.
        if search.evaluations:
            assert search.min_J == table[search.index].min()


@pytest.mark.parametrize('method', [Method.BRUTE, Method.CULLING])
def test_a_stop_before_any_evaluation_reports_the_grid_centre(setup, method):
    params, config, grid = setup
    result = optimise(method, grid, params, config, should_stop=lambda: True)
    assert result.cancelled and result.evaluations <= len(params.criterion.workspace.points())
    np.testing.assert_allclose(result.xi_full, grid.designs(grid.center_index))
