"""The generic criterion's shortcuts change no bit: the grid searches' path (blocks solved once
per value and kept, chains' frames taken from the blocks' tables, pairs and designs that fail
for sure left out) against the direct evaluation of one design at a time."""

import numpy as np
import pytest

from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.registry import load_mechanism
from manip_design.mechanisms.solver import _distinct, BlockStore

FIELDS = ('J', 'J_obj', 'J_pen', 'reachable', 'margin', 'q_active')


def same(fast, direct, row):
    """Assert a design's PointValues equal bit for bit (NaN where NaN)."""
    for name in FIELDS:
        mine, theirs = getattr(fast, name)[row], getattr(direct, name)[0]
        assert np.array_equal(mine, theirs, equal_nan=mine.dtype.kind == 'f'), name


@pytest.fixture(scope='module')
def five_bar():
    return load_mechanism('five-bar')


@pytest.mark.parametrize('criterion', [
    generic.MechanismCriterion(),
    generic.MechanismCriterion(name='worst-case', force=(10.0, -200.0))])
def test_five_bar_grid_path_equals_one_design_at_a_time(five_bar, criterion):
    grid = generic.default_grid(five_bar)
    matrix = generic.MechanismMatrix(five_bar, grid, criterion)
    rng = np.random.default_rng(7)
    index = np.sort(rng.choice(grid.size, 700, replace=False))
    xi = grid.designs(index)
    store = matrix._shared()
    # The frames come from the blocks' tables on this batch (the path under test).
    tables = five_bar.block_tables(xi, matrix.points, store)
    assert five_bar.shared_frames(tables, xi, matrix.points, five_bar.values(xi),
                                  five_bar.geometry(five_bar.values(xi), len(xi)),
                                  len(xi) * len(matrix.points)) is not None
    fast = generic.point_values(five_bar, xi, matrix.points, criterion, store)
    values = matrix.design_values(index)
    assert np.array_equal(values, fast.design_values())
    # A few designs that reach every point and a few that fail somewhere.
    good = np.flatnonzero(values > 0.0)
    bad = np.flatnonzero(values == 0.0)
    assert len(good) > 100 and len(bad) > 100
    for row in np.concatenate([rng.choice(good, 4, replace=False),
                               rng.choice(bad, 3, replace=False)]):
        direct = generic.evaluate(five_bar, xi[row], criterion)
        same(fast, direct, row)
        assert values[row] == direct.design_values()[0]


@pytest.mark.parametrize('name', ['pallet-loader', 'pallet-loader-base-drive'])
def test_one_block_mechanisms_batch_equals_one_design_at_a_time(name):
    """The pallet loaders' loops are one block: no sharing, only the screening."""
    mechanism = load_mechanism(name)
    grid = generic.default_grid(mechanism)
    criterion = generic.MechanismCriterion()
    rng = np.random.default_rng(8)
    index = np.sort(rng.choice(grid.size, 40, replace=False))
    xi = grid.designs(index)
    points = mechanism.spec.workspace.points()
    fast = generic.point_values(mechanism, xi, points, criterion)
    assert np.array_equal(generic.MechanismMatrix(mechanism, grid, criterion)
                          .design_values(index), fast.design_values())
    for row in rng.choice(len(xi), 4, replace=False):
        same(fast, generic.evaluate(mechanism, xi[row], criterion), row)


def test_random_designs_off_the_grid_equal_one_design_at_a_time(five_bar):
    rng = np.random.default_rng(9)
    nominal = np.array(five_bar.spec.nominal)
    xi = nominal + rng.uniform(-0.25, 0.25, size=(60, 5)) * [1, 1, 1, 1, 0]
    criterion = generic.MechanismCriterion()
    fast = generic.point_values(five_bar, xi, five_bar.spec.workspace.points(), criterion)
    assert 0.0 < fast.reachable.mean() < 1.0
    for row in rng.choice(len(xi), 5, replace=False):
        same(fast, generic.evaluate(five_bar, xi[row], criterion), row)


@pytest.mark.parametrize('aggregate', ['min', 'mean', 'rms'])
def test_designs_left_out_have_the_aggregate_of_every_point(five_bar, aggregate):
    """A design failing at a point is 0 whatever the aggregate: its other points can wait."""
    grid = generic.default_grid(five_bar)
    criterion = generic.MechanismCriterion(aggregate=aggregate)
    xi = grid.designs(np.arange(0, grid.size, 23))
    points = five_bar.spec.workspace.points()
    full = generic.point_values(five_bar, xi, points, criterion).design_values()
    assert np.array_equal(generic.design_values(five_bar, xi, points, criterion), full)
    assert np.count_nonzero(full == 0.0) > 50 and np.count_nonzero(full) > 50


def test_pairs_a_block_fails_are_out_of_reach(five_bar):
    """The screening's claim, checked on every pair of a batch solved and checked whole."""
    grid = generic.default_grid(five_bar)
    xi = grid.designs(np.arange(0, grid.size, 11))
    points = five_bar.spec.workspace.points()
    tables = five_bar.block_tables(xi, points, BlockStore())
    fails = five_bar.pairs_fail(tables, len(xi)).reshape(-1)
    configuration = five_bar.solve_inverse_grid(xi, points)
    assert fails.sum() > 1000
    assert not configuration.ok[fails].any()
    # Most failures are caught: little is left for the whole check.
    assert (~configuration.ok & ~fails).sum() < 0.2 * (~configuration.ok).sum()


def test_distinct_rows_are_numpys_unique():
    rng = np.random.default_rng(10)
    for _ in range(50):
        shape = (rng.integers(1, 300), rng.integers(1, 5))
        key = rng.choice([0.1, -0.3, 0.2, 1e-3], size=shape)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        mine = _distinct(key)
        assert np.array_equal(mine[0], first) and np.array_equal(mine[1], inverse.reshape(-1))
