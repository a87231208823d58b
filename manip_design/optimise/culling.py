"""Algorithm 2: the culling search of the design grid (section 5.2.1 of the report).

Read the J matrix as designs (columns of the report's J_val) by workspace points (rows).
Every column keeps a running minimum: the smallest J over the rows evaluated for it so far,
an upper bound on its true minimum. The search

1. fully evaluates a start column (the grid centre), finds its minimum and worst row; it is
   the best known column;
2. sweeps the worst row: evaluates it for every surviving column, updating their running
   minima, and culls every column whose running minimum falls below the best known
   minimum (it cannot be the optimum);
3. fully evaluates the surviving column with the largest running minimum; if its minimum
   is better, it becomes the best; its worst row is swept next (step 2) unless that row has
   been swept already;
4. repeats 3 until no candidate is left.

Every entry is computed once: a column fully evaluated needs only the rows not swept yet
(every surviving column holds all swept rows), and a row is swept once. Ties follow the
brute force: among equal minima the lowest column index wins, so a column whose running
minimum equals the best minimum is culled only when its index is higher.

A shortlist of the k best columns (`top` = k) keeps the search exact: the cut-off is the
k-th best fully evaluated column instead of the best (none until k columns are known), so a
column is culled only when its upper bound ranks below the k-th best, and the k best fully
evaluated columns at the end are the k best of the matrix, in brute force's order.

The running minimum bounds a column's criterion only when that criterion is the minimum
over the rows (the MIN aggregate, the report's max-min). For the MEAN and RMS aggregates
no partial row gives such a bound without a bound on the rows not yet seen, so culling
evaluates every column, as brute force does, and says so.
"""

from __future__ import annotations

import enum
import math
import time

import numpy as np

from .brute import brute_force, DEFAULT_CHUNK_EVALUATIONS, grid_search_result, search_matrix
from .grid import DesignGrid
from .matrix import JMatrix
from .results import (GridSearch, ignore_progress, Method, never_stop, OptimisationResult,
                      Phase, Progress, ProgressCallback, shortlist_size, StopRequest)
from ..errors import ParameterError
from ..model.criterion_settings import Aggregate
from ..model.params import ModelParams


class _Status(enum.IntEnum):
    ALIVE = 0
    CULLED = 1
    EVALUATED = 2


class _Stopped(Exception):
    """Raised inside the search when should_stop() asks it to end."""


class _Culling:
    """The state of one culling search over a J matrix of shape (N, M)."""

    def __init__(self, matrix, chunk_evaluations, on_progress, should_stop, top=1):
        self.matrix = matrix
        self.top = top
        n_designs, n_points = matrix.shape
        self.chunk = max(1, int(chunk_evaluations))
        self.on_progress = on_progress
        self.should_stop = should_stop
        self.running_min = np.full(n_designs, math.inf)
        # The row where the running minimum is attained (the lowest of equal rows); n_points
        # before any row is known, so that every real row wins a tie against it.
        self.worst_row = np.full(n_designs, n_points, dtype=np.int64)
        self.status = np.full(n_designs, _Status.ALIVE, dtype=np.int8)
        self.swept = np.zeros(n_points, dtype=bool)
        self.best_index, self.best_value = 0, -math.inf
        # The fully evaluated columns' (index, value), best first, at most `top` of them.
        self.shortlist = []
        self.evaluations = 0

    def run(self, start):
        """Search from column `start`; return the GridSearch."""
        self.best_index = start
        try:
            self._check_stop()
            pending_row = self._evaluate_column(start)
            while pending_row is not None:
                self._sweep(pending_row)
                pending_row = self._next_row()
        except _Stopped:
            return self._search(True)
        return self._search(False)

    def _search(self, cancelled):
        return GridSearch(self.best_index, self.best_value, self.evaluations, cancelled,
                          tuple(self.shortlist))

    def _cutoff(self):
        """Return (value, index) of the k-th best column, or None while fewer are known."""
        if len(self.shortlist) < self.top:
            return None
        index, value = self.shortlist[-1]
        return value, index

    def _next_row(self):
        """Evaluate candidates, best first, until one's worst row has not been swept."""
        self._cull()
        alive = np.flatnonzero(self.status == _Status.ALIVE)
        # Largest running minimum first, lowest index among equals (argsort is stable).
        for column in alive[np.argsort(-self.running_min[alive], kind='stable')]:
            if self._cannot_win(column, self.running_min[column]):
                return None  # and so can no later candidate: their bounds are no larger
            self._check_stop()
            row = self._evaluate_column(column)
            if not self.swept[row]:
                return row
        return None

    def _cannot_win(self, column, bound):
        cutoff = self._cutoff()
        if cutoff is None:
            return False
        value, index = cutoff
        return bound < value or (bound == value and column > index)

    def _cull(self):
        cutoff = self._cutoff()
        if cutoff is None:
            return
        value, index = cutoff
        alive = np.flatnonzero(self.status == _Status.ALIVE)
        bound = self.running_min[alive]
        hopeless = (bound < value) | ((bound == value) & (alive > index))
        self.status[alive[hopeless]] = _Status.CULLED

    def _evaluate_column(self, column):
        """Complete column `column`, update the best; return its worst row."""
        rows = np.flatnonzero(~self.swept)
        if rows.size:
            values = self.matrix.values(np.array([column]), rows)[0]
            self.evaluations += rows.size
            worst = int(np.argmin(values))
            self._lower(np.array([column]), values[worst:worst + 1], rows[worst])
        self.status[column] = _Status.EVALUATED
        value = float(self.running_min[column])
        self._enter(int(column), value)
        self._report(Phase.CULLING_COLUMN)
        return int(self.worst_row[column])

    def _enter(self, column, value):
        """Rank a fully evaluated column into the shortlist (brute force's order)."""
        entries = self.shortlist + [(column, value)]
        entries.sort(key=lambda entry: (-entry[1], entry[0]))
        self.shortlist = entries[:self.top]
        self.best_index, self.best_value = self.shortlist[0]

    def _sweep(self, row):
        """Evaluate row `row` for every surviving column, chunk by chunk."""
        self.swept[row] = True
        alive = np.flatnonzero(self.status == _Status.ALIVE)
        for start in range(0, alive.size, self.chunk):
            self._check_stop()
            columns = alive[start:start + self.chunk]
            values = self.matrix.values(columns, np.array([row]))[:, 0]
            self.evaluations += columns.size
            self._lower(columns, values, row)
            self._report(Phase.CULLING_SWEEP)

    def _lower(self, columns, values, row):
        current = self.running_min[columns]
        lower = (values < current) | ((values == current) & (row < self.worst_row[columns]))
        self.running_min[columns[lower]] = values[lower]
        self.worst_row[columns[lower]] = row

    def _check_stop(self):
        if self.should_stop():
            raise _Stopped

    def _report(self, phase):
        self.on_progress(Progress(phase, self.evaluations, self.matrix.design(self.best_index),
                                  self.best_value))


def cull(matrix: JMatrix, start: int = 0, chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
         on_progress: ProgressCallback | None = None,
         should_stop: StopRequest | None = None, top: int = 1) -> GridSearch:
    """Find the design with the largest min over the points by the culling algorithm.

    Parameters
    ----------
    matrix : CriterionMatrix or ArrayMatrix
        The J matrix, shape (N, M).
    start : int
        The first column evaluated; a good guess of the optimum saves evaluations.
    chunk_evaluations : int
        At most this many pairs per vectorised call of a row sweep.
    on_progress : callable(Progress), optional
        Called after every column evaluated and every chunk of a row sweep.
    should_stop : callable() -> bool, optional
        Asked before every column and every chunk; once it returns True no further pair
        is evaluated, and the best column fully evaluated so far is returned.
    top : int
        How many of the best columns to return in the shortlist.

    Returns
    -------
    GridSearch
        The same optimum and shortlist as `brute_force` (ties to the lowest index), with
        the number of pairs computed. For a matrix whose aggregate is not MIN, brute force's
        own search.
    """
    n_designs = matrix.shape[0]
    start = int(start)
    top = shortlist_size(top)
    if not 0 <= start < n_designs:
        raise ParameterError(f'start column {start} out of range [0, {n_designs})')
    if not bounded_by_rows(matrix):
        return brute_force(matrix, chunk_evaluations, on_progress, should_stop,
                           first_guess=start, top=top)
    search = _Culling(matrix, chunk_evaluations, on_progress or ignore_progress,
                      should_stop or never_stop, top)
    return search.run(start)


def bounded_by_rows(matrix: JMatrix) -> bool:
    """Return whether a column's running minimum bounds its criterion (the MIN aggregate)."""
    return getattr(matrix, 'aggregate', Aggregate.MIN) is Aggregate.MIN


def optimise_culling(grid: DesignGrid, params: ModelParams,
                     chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                     on_progress: ProgressCallback | None = None,
                     should_stop: StopRequest | None = None,
                     top: int = 1) -> OptimisationResult:
    """Run Algorithm 2 on a design grid, starting from its centre.

    Parameters
    ----------
    grid : DesignGrid
    params : ModelParams
        Mass model and criterion settings.
    chunk_evaluations, on_progress, should_stop, top
        As for `cull`.

    Returns
    -------
    OptimisationResult
        With the shortlist of the `top` best designs in `designs`.
    """
    started = time.perf_counter()
    matrix = search_matrix(grid, params)
    search = cull(matrix, grid.center_index, chunk_evaluations, on_progress, should_stop,
                  top)
    note = '' if bounded_by_rows(matrix) else (
        f'; every design evaluated: the {params.criterion.criterion_aggregate.value} '
        'aggregate gives culling no bound')
    return grid_search_result(Method.CULLING, grid, params, search,
                              time.perf_counter() - started, note)
