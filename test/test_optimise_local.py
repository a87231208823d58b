"""Local refinement: Nelder-Mead and the epigraph form, from the grid optimum."""

from dataclasses import replace

import numpy as np
import pytest

from manip_design.criteria.criterion import point_values
from manip_design.model.params import load_params
from manip_design.optimise import (load_optimise_config, Method, optimise_culling,
                                   refine_epigraph, refine_nelder_mead, run_pipeline,
                                   summarise_design)
from manip_design.optimise.settings import Bounds

# Box test slack: SLSQP keeps bounds exactly up to rounding (m, rad).
BOX_TOLERANCE = 1e-12


@pytest.fixture(scope='module')
def setup():
    params = load_params()
    config = load_optimise_config()
    grid = config.grid.grid(params.design.xi)
    start = optimise_culling(grid, params)
    return params, config, grid, start


def _check_refinement(result, start, method, grid, params):
    assert result.method is method
    assert not result.cancelled
    assert result.feasible
    assert result.min_margin >= 0.0
    assert result.tau_max <= start.tau_max
    assert result.evaluations > 0 and result.evaluations % 45 == 0
    assert result.names == grid.names
    np.testing.assert_array_equal(np.array(result.xi_full)[list(grid.indices)], result.xi)
    assert result.xi_full[3] == start.xi_full[3]  # l is not optimised
    # Feasible: the bound 1/min_J is the largest torque term itself.
    values = point_values(params.criterion.workspace.points(), np.array(result.xi_full),
                          params.mass, params.criterion)
    assert np.all(values.J_pen == 0.0)
    assert result.tau_max == pytest.approx(np.max(values.J_obj), rel=1e-12)


def test_nelder_mead_improves_the_grid_optimum(setup):
    params, config, grid, start = setup
    result = refine_nelder_mead(grid, params, start.xi_full, config.nelder_mead)
    _check_refinement(result, start, Method.NELDER_MEAD, grid, params)
    assert result.tau_max < start.tau_max - 1.0


def test_nelder_mead_within_the_grid_box(setup):
    params, config, grid, start = setup
    settings = replace(config.nelder_mead, bounds=Bounds.GRID)
    result = refine_nelder_mead(grid, params, start.xi_full, settings)
    _check_refinement(result, start, Method.NELDER_MEAD, grid, params)
    assert np.all(np.array(result.xi) >= grid.lower - BOX_TOLERANCE)
    assert np.all(np.array(result.xi) <= grid.upper + BOX_TOLERANCE)


@pytest.mark.parametrize('bounds', [Bounds.GRID, Bounds.NONE])
def test_epigraph_improves_the_grid_optimum(setup, bounds):
    params, config, grid, start = setup
    settings = replace(config.epigraph, bounds=bounds)
    result = refine_epigraph(grid, params, start.xi_full, settings)
    _check_refinement(result, start, Method.EPIGRAPH, grid, params)
    assert result.tau_max < start.tau_max - 1.0
    if bounds is Bounds.GRID:
        assert np.all(np.array(result.xi) >= grid.lower - BOX_TOLERANCE)
        assert np.all(np.array(result.xi) <= grid.upper + BOX_TOLERANCE)
    # A local optimum of the epigraph form has an active angle limit or torque ridge:
    # a margin at the buffer, not far inside the feasible set.
    assert result.min_margin < 1e-6


def test_epigraph_from_the_nominal_design(setup):
    params, config, grid, start = setup
    nominal = summarise_design(params.design.xi, params)
    result = refine_epigraph(grid, params, params.design.xi, config.epigraph)
    assert result.feasible
    assert result.tau_max < start.tau_max < nominal.tau_max


@pytest.mark.parametrize('refine', [refine_nelder_mead, refine_epigraph])
def test_local_methods_never_end_worse_than_an_infeasible_start(setup, refine):
    params, config, grid, _ = setup
    start_xi = grid.designs(grid.size - 1)  # the box's upper corner violates a limit
    start = summarise_design(start_xi, params)
    assert not start.feasible
    settings = config.nelder_mead if refine is refine_nelder_mead else config.epigraph
    result = refine(grid, params, start_xi, settings)
    assert result.min_J >= start.min_J


def test_pipeline_is_culling_then_the_configured_local_method(setup):
    params, config, grid, start = setup
    for local in (Method.EPIGRAPH, Method.NELDER_MEAD):
        result = run_pipeline(grid, params, replace(config, pipeline_local=local))
        assert result.method is Method.PIPELINE
        assert [stage.method for stage in result.stages] == [Method.CULLING, local]
        assert result.stages[0].xi == start.xi
        assert result.xi == result.stages[1].xi
        assert result.evaluations == sum(stage.evaluations for stage in result.stages)
        assert result.feasible and result.tau_max < start.tau_max
