"""The exact Pareto front of a design grid, and what every front reports.

The grid front is brute force over the grid that keeps, instead of the best design, every
feasible design that no other feasible design dominates. A design dominates another if it
is at least as good in every objective and better in one (objectives.Objective gives each
one's sense). Designs with equal objective vectors do not dominate each other; of them the
front keeps the one brute force would: the lowest grid index. The front is therefore a
function of the grid alone, not of how it is split: each chunk of designs (and each Dask
task, a range of chunks) keeps its own non-dominated set, and merging two sets is the
non-dominated set of their union. Memory stays bounded by a chunk plus the front.

Fronts are listed in lexicographic order of their costs (the first objective first, each in
its minimised form), ties by grid index. Hypervolumes (pymoo's HV) are taken of the costs,
maximised objectives negated, from a reference point given in the objectives' own sense and
units; the default is the exact grid front's nadir pushed out by a tenth of the front's range
per objective (`reference_point`). The knee is the member nearest the ideal point after
scaling each objective to [0, 1] over the front (`knee_index`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import enum
import math
import time
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from .grid import DesignGrid
from .objectives import (evaluate_designs, GridObjectives, Objective, ObjectiveTable,
                         parse_objectives)
from .results import ignore_progress, never_stop, StopRequest
from .settings import SearchSettings
from ..criteria.criterion import criterion_sites
from ..errors import ParameterError
from ..model.params import ModelParams

DEFAULT_CHUNK_EVALUATIONS = SearchSettings().chunk_evaluations
# Rows the dominance test of three or more objectives compares at once with the front kept.
DOMINANCE_BLOCK = 256
# How far the default reference point lies beyond the front's nadir, per objective, as a
# fraction of the front's range of that objective.
REFERENCE_OFFSET = 0.1


class FrontMethod(str, enum.Enum):
    """How a front was found."""

    GRID = 'grid'
    NSGA2 = 'nsga2'


@dataclass(frozen=True)
class FrontProgress:
    """One progress report of a front's search, passed to `on_progress`.

    Attributes
    ----------
    method : FrontMethod
    evaluations : int
        Criterion evaluations, one per (design, point) pair, so far.
    designs : int
        Designs evaluated so far.
    total_designs : int
        Designs the search evaluates in all (the grid's size, or NSGA-II's budget).
    front_size : int
        Members of the front so far.
    generation : int
        NSGA-II's generation; the chunks (or tasks) done for the grid.
    """

    method: FrontMethod
    evaluations: int
    designs: int
    total_designs: int
    front_size: int
    generation: int


FrontProgressCallback = Callable[[FrontProgress], Any]


def non_dominated(costs: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Return the positions of the non-dominated rows of `costs`, in front order.

    Parameters
    ----------
    costs : ndarray, shape (K, n)
        Objective values to minimise, finite.
    keys : ndarray of int, shape (K,)
        Distinct tie-breakers: of rows with equal costs only the one of the lowest key stays.

    Returns
    -------
    ndarray of int, shape (F,)
        Sorted by the costs lexicographically (column 0 first), then by key.
    """
    costs = np.asarray(costs, dtype=float)
    order = np.lexsort((keys,) + tuple(costs[:, j] for j in reversed(range(costs.shape[1]))))
    ordered = costs[order]
    # Every row that dominates or equals a row comes before it in this order; a row stays
    # if no earlier one is at least as good in every column.
    if costs.shape[1] == 2:
        previous = np.minimum.accumulate(np.concatenate([[math.inf], ordered[:-1, 1]]))
        return order[ordered[:, 1] < previous]
    kept = np.zeros(0, dtype=np.int64)
    per_block = max(1, min(DOMINANCE_BLOCK, len(ordered)))
    for start in range(0, len(ordered), per_block):
        block = ordered[start:start + per_block]
        # Dominated by (or equal to) a member kept so far, or by an earlier row of the block.
        beaten = _covered(ordered[kept], block).any(axis=0)
        beaten |= np.triu(_covered(block, block), k=1).any(axis=0)
        kept = np.concatenate([kept, start + np.flatnonzero(~beaten)])
    return order[kept]


def _covered(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Return where row i of `first` is <= row j of `second` in every column, shape (I, J)."""
    covered = np.ones((len(first), len(second)), dtype=bool)
    for column in range(first.shape[1]):
        covered &= first[:, column, None] <= second[None, :, column]
    return covered


@dataclass(frozen=True)
class FrontSet:
    """A set of non-dominated designs: grid indices (or -1) and their objectives.

    Attributes
    ----------
    index : ndarray of int, shape (F,)
        Grid flat indices; for designs off a grid, their order of evaluation.
    xi : ndarray, shape (F, p)
        The full designs: [L1 L2 L3 l alpha] (m, rad), or a declared mechanism's
        parameters in its file's order.
    table : ObjectiveTable
        Their objectives, shape (F,).
    """

    index: np.ndarray
    xi: np.ndarray
    table: ObjectiveTable

    @classmethod
    def empty(cls, width: int = 5) -> FrontSet:
        """Return the set of no design, of designs of `width` parameters."""
        nothing = np.zeros(0)
        return cls(np.zeros(0, dtype=np.int64), np.zeros((0, width)),
                   ObjectiveTable(nothing, nothing, nothing, np.zeros(0, dtype=bool)))

    def __len__(self) -> int:
        return len(self.index)

    def take(self, positions: Any) -> FrontSet:
        """Return the members at `positions`."""
        return FrontSet(self.index[positions], self.xi[positions], self.table.take(positions))

    def merged(self, other: FrontSet, objectives: Sequence[Objective]) -> FrontSet:
        """Return the non-dominated set of the feasible designs of both, in front order."""
        union = FrontSet(np.concatenate([self.index, other.index]),
                         np.concatenate([self.xi, other.xi]),
                         ObjectiveTable.concatenate([self.table, other.table]))
        union = union.take(np.flatnonzero(union.table.feasible))
        return union.take(non_dominated(union.table.minimised(objectives), union.index))


@dataclass(frozen=True)
class FrontMember:
    """One design of a front.

    Attributes
    ----------
    index : int
        Its flat index in the grid; -1 for a design off the grid.
    xi : tuple of float
        The optimised parameters (m, rad).
    xi_full : tuple of float
        [L1 L2 L3 l alpha].
    tau_max, moving_mass, min_margin : float
        Its objectives (N m, kg, 1).
    feasible : bool
    """

    index: int
    xi: tuple[float, ...]
    xi_full: tuple[float, ...]
    tau_max: float
    moving_mass: float
    min_margin: float
    feasible: bool

    def value(self, objective: Objective) -> float:
        """Return one of its objectives."""
        return float(getattr(self, objective.value))

    def as_dict(self) -> dict[str, Any]:
        """Return the member as plain values (the JSON fields)."""
        return {'index': self.index, 'xi': list(self.xi), 'xi_full': list(self.xi_full),
                'tau_max': self.tau_max, 'moving_mass': self.moving_mass,
                'min_margin': self.min_margin, 'feasible': self.feasible}


@dataclass(frozen=True)
class ParetoFront:
    """A front and how it was found.

    Attributes
    ----------
    method : FrontMethod
    objectives : tuple of Objective
    names : tuple of str
        The optimised parameters, in the order of [L1 L2 L3 l alpha].
    members : tuple of FrontMember
        In front order (see the module).
    evaluations : int
        Criterion evaluations, one per (design, point) pair.
    designs : int
        Designs evaluated.
    seconds : float
        Wall-clock time (s).
    cancelled : bool
        Stopped by `should_stop`: the front of the designs evaluated so far.
    message : str
    reference_point : tuple of float
        Where the hypervolume is measured from, per objective in its own sense and units;
        empty until `measured`.
    hypervolume : float
        Of the members' costs from `reference_point` (NaN until `measured`).
    knee : int
        Position of the knee in `members` (-1 for an empty front).
    extra : dict
        Method-specific numbers (NSGA-II's settings, the grid front's hypervolume beside).
    """

    method: FrontMethod
    objectives: tuple[Objective, ...]
    names: tuple[str, ...]
    members: tuple[FrontMember, ...]
    evaluations: int
    designs: int
    seconds: float
    cancelled: bool
    message: str = ''
    reference_point: tuple[float, ...] = ()
    hypervolume: float = math.nan
    knee: int = -1
    extra: dict[str, Any] = field(default_factory=dict)

    def costs(self) -> np.ndarray:
        """Return the members' objectives to minimise, shape (F, n)."""
        return np.array([[_cost(objective, member.value(objective))
                          for objective in self.objectives] for member in self.members],
                        dtype=float).reshape(len(self.members), len(self.objectives))

    def values(self, objective: Objective) -> np.ndarray:
        """Return one objective of every member, shape (F,)."""
        return np.array([member.value(objective) for member in self.members])

    def measured(self, reference: Sequence[float] | None = None) -> ParetoFront:
        """Return the front with its hypervolume from `reference` (default: its own) and knee."""
        if reference is None:
            reference = reference_point(self)
        reference = tuple(float(value) for value in reference)
        return replace(self, reference_point=reference,
                       hypervolume=hypervolume(self.costs(), self.objectives, reference),
                       knee=knee_index(self.costs()))

    def as_dict(self) -> dict[str, Any]:
        """Return the front as plain values (the JSON fields)."""
        knee = self.members[self.knee].as_dict() if self.knee >= 0 else None
        return {
            'method': self.method.value, 'objectives': [o.value for o in self.objectives],
            'names': list(self.names), 'front': [member.as_dict() for member in self.members],
            'hypervolume': _plain(self.hypervolume),
            'reference_point': list(self.reference_point), 'knee': knee,
            'knee_rank': self.knee,
            'named': {name: member.as_dict() for name, member in named_members(self).items()},
            'evaluations': self.evaluations, 'designs': self.designs,
            'seconds': self.seconds, 'cancelled': self.cancelled, 'message': self.message,
            **self.extra}


def named_members(front: ParetoFront) -> dict[str, FrontMember]:
    """Return the front's named designs: least_tau_max, lightest and knee ({} if empty).

    The least tau_max and the lightest are the first members (front order) of the least
    value; on a grid front with tau_max among the objectives the first is brute force's
    optimum of the feasible designs, the second the lightest feasible design of the grid.
    """
    if not front.members:
        return {}
    members = front.members
    return {
        'least_tau_max': members[int(np.argmin(front.values(Objective.TAU_MAX)))],
        'lightest': members[int(np.argmin(front.values(Objective.MOVING_MASS)))],
        'knee': members[knee_index(front.costs())],
    }


def _plain(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _cost(objective: Objective, value: float) -> float:
    return -value if objective.maximised else value


def reference_point(front: ParetoFront) -> tuple[float, ...]:
    """Return the default reference point of `front`, per objective in its own sense.

    The nadir of the front (its worst value of each objective) moved away from the ideal by
    REFERENCE_OFFSET times the front's range (by REFERENCE_OFFSET times the value's size,
    or 1, where the range is zero).

    Raises
    ------
    ParameterError
        If the front is empty.
    """
    costs = front.costs()
    if not len(costs):
        raise ParameterError('an empty front has no reference point')
    nadir, ideal = costs.max(axis=0), costs.min(axis=0)
    spread = nadir - ideal
    spread = np.where(spread > 0.0, spread, np.maximum(np.abs(nadir), 1.0))
    point = nadir + REFERENCE_OFFSET * spread
    return tuple(_cost(objective, float(value))
                 for objective, value in zip(front.objectives, point))


def hypervolume(costs: np.ndarray, objectives: Sequence[Objective],
                reference: Sequence[float]) -> float:
    """Return the hypervolume of `costs`, shape (F, n), from `reference` (pymoo HV).

    `reference` holds one value per objective in its own sense (a margin, not its negative);
    members not better than it in every objective add nothing. Units: the product of the
    objectives' units.
    """
    from pymoo.indicators.hv import HV
    if len(reference) != len(objectives):
        raise ParameterError(f'the reference point needs {len(objectives)} values (one per '
                             f'objective), got {len(reference)}')
    point = np.array([_cost(objective, float(value))
                      for objective, value in zip(objectives, reference)])
    if not np.all(np.isfinite(point)):
        raise ParameterError('the reference point must be finite')
    costs = np.asarray(costs, dtype=float).reshape(-1, len(objectives))
    inside = costs[np.all(costs < point, axis=1)]
    if not len(inside):
        return 0.0
    return float(HV(ref_point=point)(inside))


def knee_index(costs: np.ndarray) -> int:
    """Return the position of the knee of a front's costs, shape (F, n); -1 if empty.

    The knee: the member nearest (Euclidean) to the ideal point once every objective is
    scaled to [0, 1] between the front's best and worst value; the first of ties.
    """
    costs = np.asarray(costs, dtype=float)
    if not len(costs):
        return -1
    low, high = costs.min(axis=0), costs.max(axis=0)
    scale = np.where(high > low, high - low, 1.0)
    return int(np.argmin(np.linalg.norm((costs - low) / scale, axis=1)))


class DesignEvaluator(Protocol):
    """What the chunked front asks of an evaluator of a grid's designs.

    GridObjectives (the pallet loader: the grid kernel, or point_values) and
    mechanism_front.MechanismObjectives (a declared mechanism, the generic path) have it.
    """

    n_points: int

    def evaluate(self, design_index: Any, xi: Any = None,
                 margins: bool = True) -> ObjectiveTable:
        """Return the objectives of designs `design_index` (xi: their designs, shape (K, p))."""

    def complete(self, xi: np.ndarray, table: ObjectiveTable) -> ObjectiveTable:
        """Return `table` of designs xi with any margins `evaluate` left out filled in."""


def range_front(grid: DesignGrid, params: ModelParams, objectives: Sequence[Objective],
                start: int, stop: int,
                chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                on_chunk: Callable[[FrontSet, int], Any] | None = None,
                should_stop: StopRequest | None = None) -> tuple[FrontSet, int, bool]:
    """Return the front of designs start .. stop - 1 of `grid` (one Dask task, or all).

    The pallet loader's GridObjectives through `chunked_front`, which documents the
    parameters and the result.
    """
    return chunked_front(GridObjectives(grid, params), grid, objectives, start, stop,
                         chunk_evaluations, on_chunk, should_stop)


def chunked_front(evaluator: DesignEvaluator, grid: Any, objectives: Sequence[Objective],
                  start: int, stop: int,
                  chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                  on_chunk: Callable[[FrontSet, int], Any] | None = None,
                  should_stop: StopRequest | None = None) -> tuple[FrontSet, int, bool]:
    """Return the front of designs start .. stop - 1 of `grid`, chunk by chunk.

    Parameters
    ----------
    evaluator : DesignEvaluator
        The objectives of the grid's designs.
    grid : DesignGrid or MechanismGrid
        Gives the designs of flat indices (`designs`, shape (K, p)).
    objectives : sequence of Objective
    start, stop : int
        The range of flat indices.
    chunk_evaluations : int
        At most this many (design, point) pairs (and at least one design) per chunk.
    on_chunk : callable(FrontSet, int), optional
        Called after every chunk with the front so far and the designs done.
    should_stop : callable() -> bool, optional
        Asked before every chunk.

    Returns
    -------
    front : FrontSet
    designs : int
        Designs evaluated.
    cancelled : bool
    """
    should_stop = should_stop or never_stop
    per_chunk = max(1, int(chunk_evaluations) // evaluator.n_points)
    margins = Objective.MIN_MARGIN in objectives
    front, done, cancelled = FrontSet.empty(len(grid.designs(0))), 0, False
    for first in range(start, stop, per_chunk):
        if should_stop():
            cancelled = True
            break
        index = np.arange(first, min(first + per_chunk, stop))
        xi = grid.designs(index)
        front = front.merged(FrontSet(index, xi, evaluator.evaluate(index, xi, margins)),
                             objectives)
        done = int(index[-1]) + 1 - start
        if on_chunk is not None:
            on_chunk(front, done)
    front = FrontSet(front.index, front.xi, evaluator.complete(front.xi, front.table))
    return front, done, cancelled


def grid_front(grid: DesignGrid, params: ModelParams,
               objectives: Sequence[Any] | None = None,
               chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
               on_progress: FrontProgressCallback | None = None,
               should_stop: StopRequest | None = None, cluster: Any = None) -> ParetoFront:
    """Return the exact Pareto front of the feasible designs of `grid`.

    Parameters
    ----------
    grid : DesignGrid
    params : ModelParams
        Mass model and criterion (any of the family).
    objectives : sequence of str or Objective, optional
        Two or more; default tau_max and moving_mass.
    chunk_evaluations : int
        (design, point) pairs per chunk: bounds the memory with the front's size.
    on_progress : callable(FrontProgress), optional
        Called after every chunk (every completed task on a cluster).
    should_stop : callable() -> bool, optional
        Asked before every chunk; once True the front of the designs done is returned.
    cluster : SweepCluster, optional
        Run the ranges of designs as tasks on this Dask cluster: the same front.

    Returns
    -------
    ParetoFront
        Measured from its own reference point (`measured`); the same members, in the same
        order, however the grid is split.
    """
    objectives = parse_objectives(objectives)
    if cluster is None:
        return evaluator_front(GridObjectives(grid, params), grid, objectives,
                               chunk_evaluations, on_progress, should_stop)
    on_progress = on_progress or ignore_progress
    should_stop = should_stop or never_stop
    started = time.perf_counter()
    n_points = len(criterion_sites(params.criterion))
    front, designs, cancelled = cluster_front(cluster, grid, params, objectives,
                                              chunk_evaluations, on_progress, should_stop)
    return _grid_result(grid, objectives, front, designs, n_points, started, cancelled)


def evaluator_front(evaluator: DesignEvaluator, grid: Any, objectives: Sequence[Objective],
                    chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                    on_progress: FrontProgressCallback | None = None,
                    should_stop: StopRequest | None = None) -> ParetoFront:
    """Return the exact front of every design of `grid` in this process (see `grid_front`).

    `evaluator` gives the objectives (DesignEvaluator), `grid` the designs: the pallet
    loader's GridObjectives and DesignGrid, or a declared mechanism's.
    """
    on_progress = on_progress or ignore_progress
    started = time.perf_counter()
    n_points = evaluator.n_points
    # chunked_front's chunks: all full but the last.
    per_chunk = max(1, int(chunk_evaluations) // n_points)

    def on_chunk(front: FrontSet, done: int) -> None:
        on_progress(FrontProgress(FrontMethod.GRID, done * n_points, done, grid.size,
                                  len(front), -(-done // per_chunk)))

    front, designs, cancelled = chunked_front(evaluator, grid, objectives, 0, grid.size,
                                              chunk_evaluations, on_chunk, should_stop)
    return _grid_result(grid, objectives, front, designs, n_points, started, cancelled)


def _grid_result(grid: Any, objectives: Sequence[Objective], front: FrontSet, designs: int,
                 n_points: int, started: float, cancelled: bool) -> ParetoFront:
    seconds = time.perf_counter() - started
    message = (f'stopped: the front of the first {designs} designs' if cancelled
               else f'exact front of the feasible designs of a grid of {grid.size}')
    result = front_result(FrontMethod.GRID, grid, objectives, front, designs * n_points,
                          designs, seconds, cancelled, message)
    return result.measured() if result.members else result


def cluster_front(cluster: Any, grid: DesignGrid, params: ModelParams,
                  objectives: Sequence[Objective], chunk_evaluations: int,
                  on_progress: FrontProgressCallback,
                  should_stop: StopRequest) -> tuple[FrontSet, int, bool]:
    """Return (front, designs, cancelled) of `grid` from tasks on a SweepCluster."""
    n_points = len(criterion_sites(params.criterion))
    ranges = cluster.ranges(grid.size, n_points)
    tasks = [(grid, params, tuple(objectives), start, stop, chunk_evaluations)
             for start, stop in ranges]
    front, designs, done = FrontSet.empty(), 0, 0
    for task_front, task_designs, _ in cluster.task_results(range_front, tasks, should_stop):
        front = front.merged(task_front, objectives)
        designs += task_designs
        done += 1
        on_progress(FrontProgress(FrontMethod.GRID, designs * n_points, designs, grid.size,
                                  len(front), done))
    return front, designs, done < len(ranges)


def front_result(method: FrontMethod, grid: Any, objectives: Sequence[Objective],
                 front: FrontSet, evaluations: int, designs: int, seconds: float,
                 cancelled: bool, message: str,
                 extra: dict[str, Any] | None = None) -> ParetoFront:
    """Return the ParetoFront of a FrontSet (unmeasured: no hypervolume yet)."""
    members = []
    for position in range(len(front)):
        xi_full = front.xi[position]
        table = front.table
        members.append(FrontMember(
            index=int(front.index[position]) if method is FrontMethod.GRID else -1,
            xi=tuple(xi_full[list(grid.indices)].tolist()), xi_full=tuple(xi_full.tolist()),
            tau_max=float(table.tau_max[position]),
            moving_mass=float(table.moving_mass[position]),
            min_margin=float(table.min_margin[position]),
            feasible=bool(table.feasible[position])))
    return ParetoFront(method=method, objectives=tuple(objectives), names=grid.names,
                       members=tuple(members), evaluations=int(evaluations),
                       designs=int(designs), seconds=float(seconds), cancelled=cancelled,
                       message=message, extra=dict(extra or {}))


def design_front(xi: Any, params: ModelParams,
                 objectives: Sequence[Any] | None = None) -> FrontSet:
    """Return the front of the feasible designs among xi, shape (K, 5), in one pass.

    The designs' keys are their positions in xi; for checking the grid front and for
    small sets of designs.
    """
    objectives = parse_objectives(objectives)
    xi = np.asarray(xi, dtype=float).reshape(-1, 5)
    every = FrontSet(np.arange(len(xi)), xi, evaluate_designs(xi, params))
    return FrontSet.empty().merged(every, objectives)
