"""Algorithm 1: the brute-force search of the design grid, vectorised and chunked."""

from __future__ import annotations

import math
import time

import numpy as np

from .grid import DesignGrid
from .grid_matrix import GridMatrix
from .matrix import JMatrix
from .results import (GridSearch, ignore_progress, make_result, Method, never_stop,
                      OptimisationResult, Phase, Progress, ProgressCallback, StopRequest)
from .settings import SearchSettings
from ..model.params import ModelParams

# Criterion evaluations computed in one call of the grid kernel (config/optimise.yaml).
DEFAULT_CHUNK_EVALUATIONS = SearchSettings().chunk_evaluations


def brute_force(matrix: JMatrix, chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                on_progress: ProgressCallback | None = None,
                should_stop: StopRequest | None = None, first_guess: int = 0) -> GridSearch:
    """Find the design with the largest min over the points by evaluating every pair.

    Parameters
    ----------
    matrix : CriterionMatrix or ArrayMatrix
        The J matrix, shape (N, M).
    chunk_evaluations : int
        At most this many pairs (and at least one design) per vectorised call; memory
        stays bounded whatever N.
    on_progress : callable(Progress), optional
        Called after every chunk.
    should_stop : callable() -> bool, optional
        Asked before every chunk; once it returns True no further pair is evaluated.
    first_guess : int
        The design reported if a stop comes before the first chunk (a grid's centre).

    Returns
    -------
    GridSearch
        Ties go to the lowest design index.
    """
    on_progress = on_progress or ignore_progress
    should_stop = should_stop or never_stop
    n_designs, n_points = matrix.shape
    designs_per_chunk = max(1, int(chunk_evaluations) // n_points)
    all_points = np.arange(n_points)
    best_index, best_value, evaluations = first_guess, -math.inf, 0
    for start in range(0, n_designs, designs_per_chunk):
        if should_stop():
            return GridSearch(best_index, best_value, evaluations, cancelled=True)
        designs = np.arange(start, min(start + designs_per_chunk, n_designs))
        minima = row_minima(matrix, designs, all_points)
        evaluations += designs.size * n_points
        local = int(np.argmax(minima))
        # Strictly greater: an equal value found later has a higher index and loses the tie.
        if minima[local] > best_value:
            best_index, best_value = int(designs[local]), float(minima[local])
        on_progress(Progress(Phase.BRUTE_FORCE, evaluations, matrix.design(best_index),
                             best_value))
    return GridSearch(best_index, best_value, evaluations, cancelled=False)


def row_minima(matrix: JMatrix, designs: np.ndarray, all_points: np.ndarray) -> np.ndarray:
    """Return min over the points of J for `designs`, shape (K,), from any J matrix."""
    # A GridMatrix computes the minimum directly, faster than J and then its minimum.
    minima = getattr(matrix, 'minima', None)
    if minima is not None:
        return np.asarray(minima(designs))
    return matrix.values(designs, all_points).min(axis=1)


def optimise_brute_force(grid: DesignGrid, params: ModelParams,
                         chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                         on_progress: ProgressCallback | None = None,
                         should_stop: StopRequest | None = None) -> OptimisationResult:
    """Run Algorithm 1 on a design grid.

    Parameters
    ----------
    grid : DesignGrid
    params : ModelParams
        Mass model and criterion settings.
    chunk_evaluations, on_progress, should_stop
        As for `brute_force`.

    Returns
    -------
    OptimisationResult
    """
    started = time.perf_counter()
    search = brute_force(GridMatrix(grid, params), chunk_evaluations, on_progress,
                         should_stop, first_guess=grid.center_index)
    return grid_search_result(Method.BRUTE, grid, params, search, time.perf_counter() - started)


def grid_search_result(method: Method, grid: DesignGrid, params: ModelParams,
                       search: GridSearch, seconds: float) -> OptimisationResult:
    """Turn a GridSearch over `grid` into an OptimisationResult."""
    if search.cancelled:
        message = 'stopped: best design so far'
    else:
        message = f'grid optimum over {grid.size} designs'
    return make_result(method, grid, grid.designs(search.index), params, search.evaluations,
                       seconds, search.cancelled, message)
