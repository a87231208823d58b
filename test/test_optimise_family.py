"""Every optimiser with every criterion, and the shortlists of the grid searches."""

from dataclasses import replace

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from manip_design.errors import ParameterError
from manip_design.model.criterion_settings import Aggregate, CriterionName, JointRange
from manip_design.model.params import load_params
from manip_design.optimise import (
    ArrayMatrix, brute_force, CriterionMatrix, cull, load_optimise_config, Method, optimise,
    optimise_brute_force, optimise_culling)
from manip_design.optimise.brute import design_values, search_matrix
from manip_design.optimise.grid_matrix import GridMatrix
from manip_design.optimise.pipeline import feasibility_first
from manip_design.optimise.results import MAX_TOP, summarise_design

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
FORCE = (0.0, -200.0)
# Small integers make ties common; a few columns of one value make long ties.
MATRICES = st.integers(1, 9).flatmap(lambda designs: st.integers(1, 6).flatmap(
    lambda points: st.lists(st.lists(st.integers(0, 4), min_size=points, max_size=points),
                            min_size=designs, max_size=designs)))


@pytest.fixture(scope='module')
def small_grid(params, config):
    """3^4 = 81 designs around the grid optimum: quick to search exhaustively."""
    return config.grid.grid(params.design.xi, center=[0.62, 0.46, 0.28, -0.1], count=3,
                            step=0.02)


def full_sort(table, top):
    """The shortlist by sorting every column's minimum: largest first, lowest index first."""
    minima = np.asarray(table, dtype=float).min(axis=1)
    order = sorted(range(len(minima)), key=lambda index: (-minima[index], index))[:top]
    return tuple((index, float(minima[index])) for index in order)


@PROPERTY
@given(table=MATRICES, top=st.integers(1, 12), chunk=st.integers(1, 20),
       start=st.integers(0, 8))
def test_shortlists_equal_a_full_sort(table, top, chunk, start):
    matrix = ArrayMatrix(table)
    expected = full_sort(table, top)
    brute = brute_force(matrix, chunk_evaluations=chunk, top=top)
    culling = cull(matrix, start=start % len(table), chunk_evaluations=chunk, top=top)
    assert brute.shortlist == culling.shortlist == expected
    assert (brute.index, brute.min_J) == (culling.index, culling.min_J) == expected[0]
    assert culling.evaluations <= brute.evaluations == matrix.table.size


@pytest.mark.parametrize('name', list(CriterionName))
def test_culling_keeps_brute_forces_shortlist_for_every_criterion(params, small_grid, name):
    criterion = replace(params.criterion, name=name, force=FORCE, payloads=(0.0, 80.0))
    run_params = replace(params, criterion=criterion)
    brute = optimise_brute_force(small_grid, run_params, top=5)
    culling = optimise_culling(small_grid, run_params, top=5)
    assert [entry.index for entry in brute.designs] == [entry.index for entry in culling.designs]
    assert [entry.rank for entry in brute.designs] == [1, 2, 3, 4, 5]
    values = [entry.min_J for entry in brute.designs]
    assert values == sorted(values, reverse=True) and values[0] == brute.min_J > 0.0
    assert culling.designs[0].xi == culling.xi
    # The shortlist's values are the designs' own criteria, and brute force's row minima.
    matrix = CriterionMatrix(small_grid, run_params)
    all_values = matrix.design_values(np.arange(small_grid.size))
    order = np.lexsort((np.arange(small_grid.size), -all_values))[:5]
    assert [entry.index for entry in brute.designs] == order.tolist()
    for entry in brute.designs:
        assert entry.summary == summarise_design(entry.xi_full, run_params)
    if criterion.criterion_aggregate is Aggregate.MIN:
        assert culling.evaluations < brute.evaluations
    else:
        assert culling.evaluations == brute.evaluations
        assert 'every design evaluated' in culling.message


def test_culling_finds_the_worst_case_shortlist_of_the_reports_grid(params, config):
    grid = config.grid.grid(params.design.xi)
    run_params = replace(params, criterion=replace(params.criterion,
                                                   name=CriterionName.WORST_CASE))
    brute = optimise_brute_force(grid, run_params, top=3)
    culling = optimise_culling(grid, run_params, top=3)
    assert [entry.xi for entry in culling.designs] == [entry.xi for entry in brute.designs]
    # A shortlist of 3 lowers the cut-off to the third best: still a fraction of the pairs.
    assert culling.evaluations < brute.evaluations // 5
    bound = optimise_culling(grid, params)
    # The exact worst case lies below the bound of eq. (65) at the bound's optimum.
    assert culling.tau_max <= summarise_design(bound.xi_full, run_params).tau_max
    assert summarise_design(bound.xi_full, run_params).tau_max < bound.tau_max


def test_payload_set_optimum_is_the_max_of_the_minimum_over_separate_runs(params, small_grid):
    payloads = (0.0, 50.0, 80.0)
    together = CriterionMatrix(small_grid, replace(params, criterion=replace(
        params.criterion, payloads=payloads)))
    designs = np.arange(small_grid.size)
    separate = [CriterionMatrix(small_grid, replace(params, mass=replace(params.mass, M=m)))
                .design_values(designs) for m in payloads]
    assert np.array_equal(together.design_values(designs), np.minimum.reduce(separate))
    search = brute_force(together, top=1)
    assert search.min_J == np.minimum.reduce(separate).max()


@pytest.mark.parametrize('name', list(CriterionName))
@pytest.mark.parametrize('method', ['nelder-mead', 'epigraph'])
def test_local_methods_work_with_every_criterion(params, config, small_grid, name, method):
    criterion = replace(params.criterion, name=name, force=FORCE)
    start = replace(params, criterion=criterion).with_design(
        params.design.__class__.from_xi(small_grid.designs(small_grid.center_index)))
    quick = replace(config, nelder_mead=replace(config.nelder_mead,
                                                max_evaluations_per_parameter=25),
                    epigraph=replace(config.epigraph, max_iterations=15))
    result = optimise(method, small_grid, start, quick)
    before = summarise_design(start.design.xi, start)
    assert before.feasible and result.feasible
    assert result.min_J >= before.min_J
    assert result.criterion['name'] == name.value and result.designs == ()


def test_the_pipeline_keeps_the_cullings_shortlist(params, config, small_grid):
    run_params = replace(params, criterion=replace(params.criterion, name='static'))
    quick = replace(config, search=replace(config.search, top=4),
                    epigraph=replace(config.epigraph, max_iterations=10))
    result = optimise('pipeline', small_grid, run_params, quick)
    assert result.designs == result.stages[0].designs and len(result.designs) == 4
    assert result.as_dict()['designs'][0]['rank'] == 1


@pytest.mark.parametrize('top', [0, -1, 1.5, MAX_TOP + 1, True, 'three'])
def test_bad_shortlist_lengths_are_refused(top):
    matrix = ArrayMatrix([[1.0]])
    with pytest.raises(ParameterError, match='top'):
        brute_force(matrix, top=top)
    with pytest.raises(ParameterError, match='top'):
        cull(matrix, top=top)


def test_epigraph_goes_on_from_its_best_design_when_slsqp_fails(params, config):
    # From this grid optimum of path-peak, SLSQP's first step goes far beyond where its
    # linearisation holds and the line search fails; the restarts go on from the best
    # feasible design inside the grid's extent around it.
    start = replace(params, criterion=replace(params.criterion, name='path-peak')).with_design(
        params.design.__class__(0.52, 0.44, 0.3, 0.15, -0.1))
    grid = config.grid.grid(start.design.xi)
    before = summarise_design(start.design.xi, start)
    result = optimise('epigraph', grid, start, config)
    assert result.feasible and result.tau_max < before.tau_max - 100.0
    assert 'restarts from the best feasible design' in result.message


@pytest.mark.parametrize('changes', [{}, {'name': 'worst-case'}, {'force': FORCE},
                                     {'payloads': (50.0,)}, {'aggregate': 'mean'},
                                     {'joint_range': JointRange()}])
def test_the_grid_kernel_serves_every_criterion_of_the_family(params, small_grid, changes):
    run_params = replace(params, criterion=replace(params.criterion, **changes))
    matrix = search_matrix(small_grid, run_params)
    assert isinstance(matrix, GridMatrix)
    # The same design values as the general path's, to the bit.
    designs = np.arange(small_grid.size)
    assert np.array_equal(design_values(matrix, designs, np.arange(matrix.shape[1])),
                          CriterionMatrix(small_grid, run_params).design_values(designs))


@pytest.mark.parametrize('changes', [{'payloads': (1e9, 1e9)}, {'force': (1e12, -1e12)}],
                         ids=['payloads 1e9 kg', 'force 1e12 N'])
def test_feasibility_wins_at_any_scale(changes):
    # Culling returned [0.58 0.4 0.3 0.15 -0.1], margin -0.042, for payloads of 1e9 kg: the
    # penalties (1e8) drowned in J_obj ~ 9e9, though feasible designs were in the grid.
    params = load_params()
    params = replace(params, criterion=replace(params.criterion, **changes))
    config = load_optimise_config()
    grid = config.grid.grid(params.design.xi)
    result = optimise(Method.CULLING, grid, params, config)
    assert result.feasible and result.min_margin >= 0.0
    # The scaled weights leave the report's scale alone.
    assert feasibility_first(load_params(), grid) == load_params()
