"""What the optimisers report: methods, progress, and results as frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math
from typing import Any, Callable, Sequence, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..criteria.criterion import (criterion_sites, DesignSummary, point_values, Summarised,
                                  summary_of)
from ..errors import ParameterError
from ..model.params import ModelParams
from ..validation import whole_number

if TYPE_CHECKING:
    from .grid import DesignGrid

# The longest shortlist a grid search returns: each entry is summarised separately.
MAX_TOP = 1000


class Method(str, enum.Enum):
    """The optimisation methods.

    BRUTE and CULLING search the design grid (Algorithms 1 and 2); NELDER_MEAD (Algorithm 3)
    and EPIGRAPH refine a design continuously; PIPELINE is culling, then a local method.
    """

    BRUTE = 'brute'
    CULLING = 'culling'
    NELDER_MEAD = 'nelder-mead'
    EPIGRAPH = 'epigraph'
    PIPELINE = 'pipeline'


LOCAL_METHODS = (Method.NELDER_MEAD, Method.EPIGRAPH)


class Phase(str, enum.Enum):
    """What an optimiser is doing when it reports progress."""

    BRUTE_FORCE = 'brute force'
    CULLING_SWEEP = 'culling: row sweep'
    CULLING_COLUMN = 'culling: column'
    NELDER_MEAD = 'nelder-mead'
    EPIGRAPH = 'epigraph'


@dataclass(frozen=True)
class Progress:
    """One progress report, passed to `on_progress`.

    Attributes
    ----------
    phase : Phase
    evaluations : int
        Criterion evaluations J(X, xi), one per (design, workspace point) pair, so far.
    best_xi : tuple of float
        The optimised parameters of the best design so far (for a bare J matrix, its
        column index).
    best_value : float
        Its min_J over the workspace (1/(N m)); -inf before any design is fully known.
    """

    phase: Phase
    evaluations: int
    best_xi: tuple[float, ...]
    best_value: float

    @property
    def tau_max(self) -> float:
        """Return 1 / best_value, the best worst-case torque bound so far (N m)."""
        return 1.0 / self.best_value if self.best_value > 0.0 else math.inf


def summarise_design(xi_full: npt.ArrayLike, params: ModelParams) -> DesignSummary:
    """Evaluate one design over the workspace of `params`.

    Parameters
    ----------
    xi_full : array-like, shape (5,)
        The design [L1 L2 L3 l alpha] (m, rad); it need not be assemblable.
    params : ModelParams

    Returns
    -------
    DesignSummary
    """
    values = point_values(criterion_sites(params.criterion), np.asarray(xi_full, dtype=float),
                          params.mass, params.criterion)
    return summary_of(values)


def shortlist_size(value: Any) -> int:
    """Return a shortlist length as an int; raise ParameterError unless 1 .. MAX_TOP."""
    top = whole_number('top', value, minimum=1)
    if top > MAX_TOP:
        raise ParameterError(f'top must be at most {MAX_TOP}, got {top}')
    return top


def ranked(indices: np.ndarray, values: np.ndarray,
           top: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the `top` best of designs `indices` with criteria `values`, best first.

    The order of brute force: the largest value first, the lowest index among equal values.

    Parameters
    ----------
    indices : ndarray of int, shape (K,)
    values : ndarray, shape (K,)
    top : int

    Returns
    -------
    indices, values : ndarray, shape (min(top, K),)
    """
    order = np.lexsort((indices, -values))[:top]
    return indices[order], values[order]


@dataclass(frozen=True)
class RankedDesign(Summarised):
    """One entry of a grid search's shortlist.

    Attributes
    ----------
    rank : int
        1 for the best design.
    index : int
        Its flat index in the grid.
    xi : tuple of float
        The optimised parameters (m, rad).
    xi_full : tuple of float
        [L1 L2 L3 l alpha].
    summary : DesignSummary
    """

    rank: int
    index: int
    xi: tuple[float, ...]
    xi_full: tuple[float, ...]
    summary: DesignSummary

    def as_dict(self) -> dict[str, Any]:
        """Return the entry as a mapping of plain values (the JSON fields)."""
        return {'rank': self.rank, 'index': self.index, 'xi': list(self.xi),
                'xi_full': list(self.xi_full), **self.summary.as_dict()}


@dataclass(frozen=True)
class OptimisationResult(Summarised):
    """The outcome of an optimiser.

    Attributes
    ----------
    method : Method
    names : tuple of str
        The optimised parameters, in the order of [L1 L2 L3 l alpha].
    xi : tuple of float
        Their values in the design found (m, rad).
    xi_full : tuple of float
        The full design [L1 L2 L3 l alpha].
    summary : DesignSummary
        The design's min_J, tau_max, feasible and min_margin (also read as attributes).
    evaluations : int
        Criterion evaluations J(X, xi) made, one per (design, point) pair.
    seconds : float
        Wall-clock time of the run (s).
    cancelled : bool
        The run was stopped by `should_stop`; the design is the best found so far.
    message : str
        How the run ended.
    stages : tuple of OptimisationResult
        The stages of a pipeline, in order; empty for a single method.
    designs : tuple of RankedDesign
        The shortlist of a grid search, best first (the first is the result's design); a
        pipeline's is its grid search's; empty for a local method.
    criterion : dict
        The criterion the run optimised (CriterionSettings.describe).
    """

    method: Method
    names: tuple[str, ...]
    xi: tuple[float, ...]
    xi_full: tuple[float, ...]
    summary: DesignSummary
    evaluations: int
    seconds: float
    cancelled: bool
    message: str = ''
    stages: tuple[OptimisationResult, ...] = ()
    designs: tuple[RankedDesign, ...] = ()
    criterion: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Return the result as a mapping of plain values (the JSON fields)."""
        return {
            'method': self.method.value,
            'names': list(self.names),
            'xi': list(self.xi),
            'xi_full': list(self.xi_full),
            **self.summary.as_dict(),
            'evaluations': self.evaluations,
            'seconds': self.seconds,
            'cancelled': self.cancelled,
            'message': self.message,
            'stages': [stage.as_dict() for stage in self.stages],
            'designs': [design.as_dict() for design in self.designs],
            'criterion': self.criterion,
        }


def make_result(method: Method | str, grid: DesignGrid, xi_full: npt.ArrayLike,
                params: ModelParams, evaluations: int, seconds: float, cancelled: bool,
                message: str = '', stages: tuple[OptimisationResult, ...] = (),
                designs: Sequence[RankedDesign] = ()) -> OptimisationResult:
    """Build an OptimisationResult for the design `xi_full`, shape (5,).

    The design's figures come from one more evaluation over the workspace, not counted in
    `evaluations`: it repeats values the optimiser has already computed.
    """
    xi_full = np.asarray(xi_full, dtype=float)
    return OptimisationResult(
        method=Method(method),
        names=grid.names,
        xi=tuple(grid.optimised_part(xi_full).tolist()),
        xi_full=tuple(xi_full.tolist()),
        summary=summarise_design(xi_full, params),
        evaluations=int(evaluations),
        seconds=float(seconds),
        cancelled=bool(cancelled),
        message=message,
        stages=tuple(stages),
        designs=tuple(designs),
        criterion=params.criterion.describe(),
    )


# What every optimiser takes: on_progress(Progress) and should_stop() -> bool.
ProgressCallback = Callable[['Progress'], Any]
StopRequest = Callable[[], bool]


def ignore_progress(progress: object) -> None:
    """Do nothing with a progress report (the default `on_progress`)."""


def never_stop() -> bool:
    """Return False: the default `should_stop`."""
    return False


@dataclass(frozen=True)
class GridSearch:
    """The outcome of a search over a J matrix.

    Attributes
    ----------
    index : int
        Flat index of the best design found: the one with the largest min_J, the lowest
        index among equal maxima.
    min_J : float
        Its min_J over the points; -inf if the search stopped before any design was fully
        evaluated (then `index` is where it would have started).
    evaluations : int
        Matrix entries computed, each (design, point) pair once.
    cancelled : bool
        The search was stopped by `should_stop`.
    shortlist : tuple of (int, float)
        (index, value) of the best designs, best first, as many as asked for (fewer if the
        search stopped early or the grid is smaller); its first is (index, min_J).
    """

    index: int
    min_J: float
    evaluations: int
    cancelled: bool
    shortlist: tuple[tuple[int, float], ...] = ()
