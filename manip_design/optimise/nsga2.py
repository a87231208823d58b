"""NSGA-II over the continuous box of a design grid (pymoo), feasibility as a constraint.

The box is the grid's [lower, upper] per optimised parameter; the other parameters keep the
grid's base design. Each generation's designs are evaluated by objectives.evaluate_designs
(the criterion's own point_values, any criterion of the family); the constraint is the
violation measure of objectives.evaluate_with_violation (<= 0 exactly for the feasible
designs). The front returned is the non-dominated set of every feasible design the run
evaluated (an external archive, as pareto.FrontSet merges it), not only the last
population's: a stop returns the front of the generations done. Runs are reproducible:
pymoo draws from a generator seeded with `seed`, and the objectives are deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import time
from typing import Any, Callable, Sequence

import numpy as np

from .grid import DesignGrid
from .objectives import evaluate_with_violation, Objective, parse_objectives
from .pareto import (DEFAULT_CHUNK_EVALUATIONS, front_result, FrontMethod, FrontProgress,
                     FrontProgressCallback, FrontSet, grid_front, ParetoFront)
from .results import ignore_progress, never_stop, StopRequest
from ..criteria.criterion import criterion_sites
from ..errors import ParameterError
from ..model.params import ModelParams
from ..validation import whole_number

# What pymoo's survival sees in place of an infeasible design's non-finite objective: its
# constraint violation ranks it, this value only keeps the arithmetic finite.
INFEASIBLE_COST = 1.0e12
# The largest run one request may ask for (designs evaluated).
MAX_NSGA2_DESIGNS = 1_000_000


@dataclass(frozen=True)
class Nsga2Settings:
    """NSGA-II's settings.

    Attributes
    ----------
    population : int
        Designs per generation (pymoo's pop_size; also its offspring count).
    generations : int
        Generations, the first (random) one included.
    seed : int
        The seed of pymoo's random draws.
    """

    population: int = 100
    generations: int = 200
    seed: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, 'population',
                           whole_number('population', self.population, minimum=4))
        object.__setattr__(self, 'generations',
                           whole_number('generations', self.generations, minimum=1))
        object.__setattr__(self, 'seed', whole_number('seed', self.seed))
        if self.population * self.generations > MAX_NSGA2_DESIGNS:
            raise ParameterError(f'population x generations must be at most '
                                 f'{MAX_NSGA2_DESIGNS}, got {self.population * self.generations}')

    @property
    def designs(self) -> int:
        """Designs the run evaluates."""
        return self.population * self.generations


class _Archive:
    """The non-dominated set of every feasible design evaluated, and their count."""

    def __init__(self, objectives: Sequence[Objective], width: int) -> None:
        self.objectives = objectives
        self.front = FrontSet.empty(width)
        self.designs = 0

    def add(self, xi: np.ndarray, table: Any) -> None:
        index = np.arange(self.designs, self.designs + len(xi))
        self.front = self.front.merged(FrontSet(index, xi, table), self.objectives)
        self.designs += len(xi)


# The objectives and the constraint violation of full designs, shape (K, p).
BoxEvaluator = Callable[[np.ndarray], tuple[Any, np.ndarray]]


def nsga2_front(grid: DesignGrid, params: ModelParams,
                objectives: Sequence[Any] | None = None,
                settings: Nsga2Settings | None = None,
                on_progress: FrontProgressCallback | None = None,
                should_stop: StopRequest | None = None) -> ParetoFront:
    """Run NSGA-II over the box of `grid` and return its front.

    Parameters
    ----------
    grid : DesignGrid
        Supplies the box [lower, upper] of the optimised parameters and the base design.
    params : ModelParams
    objectives : sequence of str or Objective, optional
        Two or more; default tau_max and moving_mass.
    settings : Nsga2Settings, optional
    on_progress : callable(FrontProgress), optional
        Called after every generation.
    should_stop : callable() -> bool, optional
        Asked before every generation; once True the front so far is returned.

    Returns
    -------
    ParetoFront
        Unmeasured (no hypervolume): measure it from the reference point of the comparison.
    """
    def evaluate(xi: np.ndarray) -> tuple[Any, np.ndarray]:
        return evaluate_with_violation(xi, params)

    return box_front(grid, evaluate, len(criterion_sites(params.criterion)), objectives,
                     settings, on_progress, should_stop)


def box_front(grid: Any, evaluate: BoxEvaluator, n_points: int,
              objectives: Sequence[Any] | None = None,
              settings: Nsga2Settings | None = None,
              on_progress: FrontProgressCallback | None = None,
              should_stop: StopRequest | None = None) -> ParetoFront:
    """Run NSGA-II over the box of any grid with `evaluate`'s objectives (see nsga2_front).

    `grid` (DesignGrid or a mechanism's MechanismGrid) gives names, lower, upper and
    full_xi; `evaluate` the ObjectiveTable and violation of full designs; `n_points` the
    points per design, for the evaluation count.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem

    chosen = parse_objectives(objectives)
    settings = settings or Nsga2Settings()
    on_progress = on_progress or ignore_progress
    should_stop = should_stop or never_stop
    archive = _Archive(chosen, len(grid.base_xi))

    class BoxProblem(Problem):
        """The grid's box; every design evaluated joins the archive."""

        def _evaluate(self, x: np.ndarray, out: dict[str, Any], *args: Any,
                      **kwargs: Any) -> None:
            xi = grid.full_xi(x)
            table, violation = evaluate(xi)
            costs = table.minimised(chosen)
            out['F'] = np.where(np.isfinite(costs), costs, INFEASIBLE_COST)
            out['G'] = violation[:, None]
            archive.add(xi, table)

    started = time.perf_counter()
    problem = BoxProblem(n_var=len(grid.names), n_obj=len(chosen), n_ieq_constr=1,
                         xl=grid.lower, xu=grid.upper)
    algorithm = NSGA2(pop_size=settings.population)
    algorithm.setup(problem, termination=('n_gen', settings.generations), seed=settings.seed,
                    verbose=False)
    cancelled = False
    generation = 0
    while algorithm.has_next():
        if should_stop():
            cancelled = True
            break
        algorithm.next()
        generation += 1
        on_progress(FrontProgress(FrontMethod.NSGA2, archive.designs * n_points,
                                  archive.designs, settings.designs, len(archive.front),
                                  generation))
    seconds = time.perf_counter() - started
    message = (f'stopped after {generation} generations: the front so far' if cancelled
               else f'NSGA-II: {generation} generations of {settings.population}, seed '
                    f'{settings.seed}')
    return front_result(FrontMethod.NSGA2, grid, chosen, archive.front,
                        archive.designs * n_points, archive.designs, seconds, cancelled,
                        message, extra={'nsga2': {'population': settings.population,
                                                  'generations': generation,
                                                  'seed': settings.seed}})


def measured_beside_grid(front: ParetoFront, grid: DesignGrid, params: ModelParams,
                         chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                         reference: Sequence[float] | None = None,
                         should_stop: StopRequest | None = None) -> ParetoFront:
    """Return NSGA-II's `front` measured from the exact grid front's reference point.

    The exact front of `grid` (the same objectives) gives the reference point, and its
    hypervolume is kept beside in `extra` (grid_hypervolume, grid_front_size,
    hypervolume_ratio). A given `reference` is used instead, with no grid front. A front
    that was stopped, or a grid front stopped or empty, is measured from its own reference
    point; an empty front is returned as it is.
    """
    def exact_front() -> ParetoFront:
        return grid_front(grid, params, front.objectives, chunk_evaluations,
                          should_stop=should_stop)

    return measured_beside(front, exact_front, reference)


def measured_beside(front: ParetoFront, exact_front: Callable[[], ParetoFront],
                    reference: Sequence[float] | None = None) -> ParetoFront:
    """Return NSGA-II's `front` measured beside the exact grid front `exact_front()` gives.

    As measured_beside_grid says, for any grid: `exact_front` is called only when the
    comparison is made (no `reference`, a front neither empty nor stopped).
    """
    if reference is not None:
        return front.measured(reference)
    if not front.members:
        return front
    exact = None if front.cancelled else exact_front()
    if exact is None or exact.cancelled or not exact.members:
        return front.measured()
    measured = front.measured(exact.reference_point)
    ratio = measured.hypervolume / exact.hypervolume if exact.hypervolume > 0.0 else None
    return replace(measured, extra={
        **measured.extra, 'grid_hypervolume': exact.hypervolume,
        'grid_front_size': len(exact.members), 'hypervolume_ratio': ratio})
