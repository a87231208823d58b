"""Algorithms 1 and 2: brute force and culling find the same grid optimum."""

import numpy as np
import pytest

from manip_design.errors import InputError, ParameterError
from manip_design.optimise import (ArrayMatrix, brute_force, CriterionMatrix, cull,
                                   load_optimise_config, optimise_brute_force,
                                   optimise_culling)

REPORT_BRUTE_FORCE_EVALUATIONS = 14641 * 45


class RecordingMatrix:
    """Wraps a J matrix and records every (design, point) pair it is asked for."""

    def __init__(self, matrix):
        self.matrix = matrix
        self.shape = matrix.shape
        self.requested = []

    def values(self, design_index, point_index):
        designs, points = np.meshgrid(design_index, point_index, indexing='ij')
        self.requested.append(designs.ravel() * self.shape[1] + points.ravel())
        return self.matrix.values(design_index, point_index)

    def design(self, design_index):
        return self.matrix.design(design_index)

    @property
    def pairs(self):
        return np.concatenate(self.requested) if self.requested else np.zeros(0, int)


@pytest.fixture(scope='module')
def report_grid(params):
    return load_optimise_config().grid.grid(params.design.xi)


@pytest.fixture(scope='module')
def brute(report_grid, params):
    return optimise_brute_force(report_grid, params)


def test_brute_force_finds_the_reports_grid_optimum(brute):
    np.testing.assert_allclose(brute.xi, [0.62, 0.46, 0.28, -0.1], atol=1e-12)
    np.testing.assert_allclose(brute.xi_full, [0.62, 0.46, 0.28, 0.15, -0.1], atol=1e-12)
    assert round(brute.tau_max, 1) == 676.7
    assert brute.min_J == pytest.approx(1.0 / brute.tau_max, rel=1e-15)
    assert brute.feasible and brute.min_margin > 0.0
    assert brute.evaluations == REPORT_BRUTE_FORCE_EVALUATIONS
    assert not brute.cancelled


def test_culling_finds_it_with_far_fewer_evaluations(report_grid, params, brute):
    matrix = RecordingMatrix(CriterionMatrix(report_grid, params))
    search = cull(matrix, report_grid.center_index)
    result = optimise_culling(report_grid, params)
    assert result.xi == brute.xi
    assert result.min_J == pytest.approx(brute.min_J, rel=1e-12)
    assert result.evaluations == search.evaluations
    assert search.evaluations < REPORT_BRUTE_FORCE_EVALUATIONS // 10
    # Every pair computed once, and the count is the number of pairs computed.
    assert np.unique(matrix.pairs).size == matrix.pairs.size == search.evaluations


def test_brute_force_chunks_do_not_change_the_answer(params):
    grid = load_optimise_config().grid.grid(params.design.xi, optimise=['L1', 'l', 'alpha'],
                                            count=5)
    whole = brute_force(CriterionMatrix(grid, params), chunk_evaluations=10 ** 9)
    for chunk in (1, 44, 46, 1000):
        chunked = brute_force(CriterionMatrix(grid, params), chunk_evaluations=chunk)
        assert (chunked.index, chunked.min_J, chunked.evaluations) == (
            whole.index, whole.min_J, whole.evaluations)


def _random_table(rng):
    n_designs, n_points = rng.integers(1, 80), rng.integers(1, 10)
    kind = rng.integers(4)
    if kind == 0:  # continuous values: ties unlikely
        return rng.random((n_designs, n_points))
    if kind == 1:  # few distinct levels: many ties, also between column minima
        return rng.integers(0, rng.integers(1, 5), size=(n_designs, n_points)).astype(float)
    if kind == 2:  # identical columns: every design ties
        return np.tile(rng.random(n_points), (n_designs, 1))
    # Infeasible designs (J = 0 somewhere) mixed with continuous ones.
    table = rng.random((n_designs, n_points))
    table[rng.random((n_designs, n_points)) < 0.2] = 0.0
    return table


def test_culling_agrees_with_brute_force_on_random_problems():
    rng = np.random.default_rng(20150601)
    for _ in range(400):
        table = _random_table(rng)
        start = int(rng.integers(table.shape[0]))
        chunk = int(rng.integers(1, 20))
        matrix = RecordingMatrix(ArrayMatrix(table))
        search = cull(matrix, start, chunk_evaluations=chunk)
        expected_index = int(np.argmax(table.min(axis=1)))  # the first of equal maxima
        assert search.index == expected_index
        assert search.min_J == table.min(axis=1).max()
        assert brute_force(ArrayMatrix(table), chunk_evaluations=chunk).index == expected_index
        assert np.unique(matrix.pairs).size == matrix.pairs.size == search.evaluations
        assert search.evaluations <= table.size
        assert not search.cancelled


def test_culling_saves_evaluations_on_the_reports_small_example():
    # The report's illustration: N = 20 designs, M = 10 points, integer values; culling
    # needed 97 of 200 evaluations there. A random matrix of that kind needs far fewer
    # than brute force as well.
    rng = np.random.default_rng(97)
    counts = [cull(ArrayMatrix(rng.integers(0, 30, size=(20, 10))), 0).evaluations
              for _ in range(50)]
    assert max(counts) < 200
    assert np.mean(counts) < 150


def test_culling_on_a_criterion_subgrid_matches_brute_force(params):
    config = load_optimise_config()
    rng = np.random.default_rng(3)
    for _ in range(3):
        center = np.array([0.6, 0.5, 0.2, 0.15, 0.0]) + rng.uniform(-0.1, 0.1, 5)
        grid = config.grid.grid(params.design.xi, optimise=['L1', 'L2', 'L3', 'l', 'alpha'],
                                center=center, step=0.03, count=3)
        matrix = CriterionMatrix(grid, params)
        assert cull(matrix, grid.center_index).index == brute_force(matrix).index


def test_bad_inputs():
    with pytest.raises(ParameterError, match='start column'):
        cull(ArrayMatrix(np.ones((3, 2))), start=3)
    with pytest.raises(InputError, match='finite'):
        ArrayMatrix([[1.0, np.nan]])
    with pytest.raises(InputError, match='shape'):
        ArrayMatrix(np.ones(3))
