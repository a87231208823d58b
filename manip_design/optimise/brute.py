"""Algorithm 1: the brute-force search of the design grid, vectorised and chunked."""

from __future__ import annotations

import math
import time

import numpy as np

from .grid import DesignGrid
from .grid_matrix import GridMatrix
from .matrix import JMatrix
from .results import (GridSearch, ignore_progress, make_result, Method, never_stop,
                      OptimisationResult, Phase, Progress, ProgressCallback, ranked,
                      RankedDesign, shortlist_size, StopRequest, summarise_design)
from .settings import SearchSettings
from ..model.params import ModelParams

# Criterion evaluations computed in one call of the grid kernel (config/optimise.yaml).
DEFAULT_CHUNK_EVALUATIONS = SearchSettings().chunk_evaluations


def brute_force(matrix: JMatrix, chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                on_progress: ProgressCallback | None = None,
                should_stop: StopRequest | None = None, first_guess: int = 0,
                top: int = 1) -> GridSearch:
    """Find the design with the largest criterion over the points by evaluating every pair.

    Parameters
    ----------
    matrix : CriterionMatrix or ArrayMatrix
        The J matrix, shape (N, M); a design's value is its `design_values` if it has one
        (the criterion's aggregate), else its min over the points.
    chunk_evaluations : int
        At most this many pairs (and at least one design) per vectorised call; memory
        stays bounded whatever N.
    on_progress : callable(Progress), optional
        Called after every chunk.
    should_stop : callable() -> bool, optional
        Asked before every chunk; once it returns True no further pair is evaluated.
    first_guess : int
        The design reported if a stop comes before the first chunk (a grid's centre).
    top : int
        How many of the best designs to keep in the shortlist.

    Returns
    -------
    GridSearch
        Ranked by value, ties to the lowest design index.
    """
    on_progress = on_progress or ignore_progress
    should_stop = should_stop or never_stop
    top = shortlist_size(top)
    n_designs, n_points = matrix.shape
    designs_per_chunk = max(1, int(chunk_evaluations) // n_points)
    all_points = np.arange(n_points)
    best_indices = np.zeros(0, dtype=np.int64)
    best_values = np.zeros(0)
    evaluations = 0
    for start in range(0, n_designs, designs_per_chunk):
        if should_stop():
            return _search(first_guess, best_indices, best_values, evaluations, True)
        designs = np.arange(start, min(start + designs_per_chunk, n_designs))
        values = design_values(matrix, designs, all_points)
        evaluations += designs.size * n_points
        best_indices, best_values = ranked(np.concatenate([best_indices, designs]),
                                           np.concatenate([best_values, values]), top)
        on_progress(Progress(Phase.BRUTE_FORCE, evaluations,
                             matrix.design(int(best_indices[0])), float(best_values[0])))
    return _search(first_guess, best_indices, best_values, evaluations, False)


def design_values(matrix: JMatrix, designs: np.ndarray, all_points: np.ndarray) -> np.ndarray:
    """Return the criterion J(xi) of `designs` over all the points, shape (K,).

    A CriterionMatrix or GridMatrix aggregates as its criterion says (the GridMatrix without
    J at every pair where the aggregate is MIN); any other matrix gives its row minima.
    """
    for name in ('design_values', 'minima'):
        method = getattr(matrix, name, None)
        if method is not None:
            return np.asarray(method(designs))
    return matrix.values(designs, all_points).min(axis=1)


def search_matrix(grid: DesignGrid, params: ModelParams) -> JMatrix:
    """Return the J matrix the grid searches read for `grid` and the criterion of `params`.

    The grid kernel (GridMatrix, criteria.grid_kernel) covers the whole criterion family
    (every criterion, a force, a payload set, a joint range, every aggregate) and equals
    the general path (CriterionMatrix, criterion.point_values) to the bit.
    """
    return GridMatrix(grid, params)


def _search(first_guess: int, indices: np.ndarray, values: np.ndarray, evaluations: int,
            cancelled: bool) -> GridSearch:
    shortlist = tuple(zip(indices.tolist(), values.tolist()))
    if not shortlist:
        return GridSearch(first_guess, -math.inf, evaluations, cancelled)
    return GridSearch(shortlist[0][0], shortlist[0][1], evaluations, cancelled, shortlist)


def optimise_brute_force(grid: DesignGrid, params: ModelParams,
                         chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                         on_progress: ProgressCallback | None = None,
                         should_stop: StopRequest | None = None,
                         top: int = 1) -> OptimisationResult:
    """Run Algorithm 1 on a design grid.

    Parameters
    ----------
    grid : DesignGrid
    params : ModelParams
        Mass model and criterion settings.
    chunk_evaluations, on_progress, should_stop, top
        As for `brute_force`.

    Returns
    -------
    OptimisationResult
        With the shortlist of the `top` best designs in `designs`.
    """
    started = time.perf_counter()
    search = brute_force(search_matrix(grid, params), chunk_evaluations, on_progress,
                         should_stop, first_guess=grid.center_index, top=top)
    return grid_search_result(Method.BRUTE, grid, params, search, time.perf_counter() - started)


def grid_search_result(method: Method, grid: DesignGrid, params: ModelParams,
                       search: GridSearch, seconds: float,
                       note: str = '') -> OptimisationResult:
    """Turn a GridSearch over `grid` into an OptimisationResult with its shortlist."""
    if search.cancelled:
        message = 'stopped: best design so far'
    else:
        message = f'grid optimum over {grid.size} designs'
    if len(search.shortlist) > 1:
        message += f'; the {len(search.shortlist)} best in designs'
    message += note
    designs = []
    for rank, (index, _) in enumerate(search.shortlist, start=1):
        xi_full = grid.designs(index)
        designs.append(RankedDesign(
            rank=rank, index=int(index), xi=tuple(grid.optimised_part(xi_full).tolist()),
            xi_full=tuple(xi_full.tolist()), summary=summarise_design(xi_full, params)))
    return make_result(method, grid, grid.designs(search.index), params, search.evaluations,
                       seconds, search.cancelled, message, designs=designs)
