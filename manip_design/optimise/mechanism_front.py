"""The design trade-offs of a declared mechanism (config/mechanisms/*.yaml), on the generic path.

The same three objectives as for the pallet loader (objectives.Objective), from the
mechanism's file:

- `tau_max` (minimised): 1 / J(xi) of the mechanism's criterion over its workspace
  (mechanisms.criterion.point_values), in the criterion's unit (N m for the torques);
- `moving_mass` (minimised, kg): the sum of the file's mass elements with the payload left
  out. The payload is the file's constant `M` (the shipped files' convention: a point mass
  at the end effector, or folded into a link's derived mass): the elements are evaluated
  with M = 0. A file without a constant M has no payload to leave out: every element counts;
- `min_margin` (maximised): the smallest of the file's declared margins over the
  workspace, NaN where a point is out of reach (as `criterion --mechanism` prints it).

Feasible as for the pallet loader (domain.feasible): every point reachable, regular and
with J_pen = 0. The exact grid front is pareto's chunked non-dominated merge with
MechanismObjectives as its evaluator; NSGA-II runs nsga2.box_front over the grid's box,
with the violation of objectives.violation over the file's largest margin weight.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from .nsga2 import box_front, measured_beside, Nsga2Settings
from .objectives import design_margins, ObjectiveTable, parse_objectives, violation
from .pareto import DEFAULT_CHUNK_EVALUATIONS, evaluator_front, FrontProgressCallback, ParetoFront
from .results import StopRequest
from ..mechanisms.criterion import MechanismCriterion, MechanismGrid, point_values
from ..mechanisms.dynamics import bodies
from ..mechanisms.solver import Mechanism
from ..model import domain

# The constant of a mechanism file that holds the payload's mass (kg).
PAYLOAD_CONSTANT = 'M'


def moving_mass(mechanism: Mechanism, xi: Any) -> np.ndarray:
    """Return the mass of every moving body but the payload of designs xi, shape (K,) (kg).

    Parameters
    ----------
    mechanism : Mechanism
    xi : array-like, shape (K, p)
        Designs in the file's parameter order.
    """
    spec = mechanism.spec
    if PAYLOAD_CONSTANT in spec.constants:
        unloaded = Mechanism(replace(spec, constants={**spec.constants, PAYLOAD_CONSTANT: 0.0}))
    else:
        unloaded = mechanism
    designs = unloaded.design_batch(xi)
    elements = bodies(unloaded, unloaded.values(designs), len(designs))
    return np.sum(elements.mass, axis=0).reshape(len(designs))


def evaluate_mechanism(mechanism: Mechanism, xi: Any,
                       criterion: MechanismCriterion) -> tuple[ObjectiveTable, np.ndarray]:
    """Return the objectives of designs xi, shape (K, p), and their constraint violation.

    Parameters
    ----------
    mechanism : Mechanism
    xi : array-like, shape (K, p)
    criterion : MechanismCriterion

    Returns
    -------
    table : ObjectiveTable
        Shape (K,); designs outside the parameters' intervals are infeasible.
    violation : ndarray, shape (K,)
        0 exactly for the feasible designs (objectives.violation, over the file's largest
        margin weight).
    """
    designs = mechanism.design_batch(xi)
    values = point_values(mechanism, designs, mechanism.spec.workspace.points(), criterion)
    value = values.design_values()
    with np.errstate(divide='ignore'):
        tau_max = np.where(value > 0.0, 1.0 / value, np.inf)
    feasible = np.asarray(domain.feasible(values.reachable, values.J_pen, values.J_obj),
                          dtype=bool)
    table = ObjectiveTable(tau_max=tau_max, moving_mass=moving_mass(mechanism, designs),
                           min_margin=design_margins(values), feasible=feasible)
    weights = [margin.weight for margin in mechanism.spec.margins]
    return table, violation(values, feasible, max(weights, default=1.0))


class MechanismObjectives:
    """The objectives of a mechanism grid's designs by flat index (pareto.DesignEvaluator).

    Parameters
    ----------
    mechanism : Mechanism
    grid : MechanismGrid
    criterion : MechanismCriterion
    """

    def __init__(self, mechanism: Mechanism, grid: MechanismGrid,
                 criterion: MechanismCriterion) -> None:
        self.mechanism = mechanism
        self.grid = grid
        self.criterion = criterion
        self.n_points = len(mechanism.spec.workspace.points())

    def evaluate(self, design_index: Any, xi: Any = None,
                 margins: bool = True) -> ObjectiveTable:
        """Return the objectives of designs `design_index`, shape (K,).

        The generic path computes the margins with the criterion, so `margins` changes
        nothing.
        """
        xi = self.grid.designs(np.asarray(design_index).reshape(-1)) if xi is None else xi
        return evaluate_mechanism(self.mechanism, xi, self.criterion)[0]

    def complete(self, xi: np.ndarray, table: ObjectiveTable) -> ObjectiveTable:
        """Return `table`: its margins are all there."""
        return table


def mechanism_grid_front(mechanism: Mechanism, grid: MechanismGrid,
                         criterion: MechanismCriterion,
                         objectives: Sequence[Any] | None = None,
                         chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                         on_progress: FrontProgressCallback | None = None,
                         should_stop: StopRequest | None = None) -> ParetoFront:
    """Return the exact Pareto front of the feasible designs of a mechanism's grid.

    As pareto.grid_front (the same chunked merge, tie order and measure), in this process.
    Members' xi are the grid's parameters, xi_full the file's, in its order.
    """
    return evaluator_front(MechanismObjectives(mechanism, grid, criterion), grid,
                           parse_objectives(objectives), chunk_evaluations, on_progress,
                           should_stop)


def mechanism_nsga2_front(mechanism: Mechanism, grid: MechanismGrid,
                          criterion: MechanismCriterion,
                          objectives: Sequence[Any] | None = None,
                          settings: Nsga2Settings | None = None,
                          on_progress: FrontProgressCallback | None = None,
                          should_stop: StopRequest | None = None) -> ParetoFront:
    """Run NSGA-II over the box of a mechanism's grid (nsga2.box_front); unmeasured."""
    def evaluate(xi: np.ndarray) -> tuple[ObjectiveTable, np.ndarray]:
        return evaluate_mechanism(mechanism, xi, criterion)

    return box_front(grid, evaluate, len(mechanism.spec.workspace.points()), objectives,
                     settings, on_progress, should_stop)


def mechanism_measured_beside_grid(front: ParetoFront, mechanism: Mechanism,
                                   grid: MechanismGrid, criterion: MechanismCriterion,
                                   chunk_evaluations: int = DEFAULT_CHUNK_EVALUATIONS,
                                   reference: Sequence[float] | None = None,
                                   should_stop: StopRequest | None = None) -> ParetoFront:
    """Return NSGA-II's `front` measured beside the exact front of the mechanism's grid."""
    def exact_front() -> ParetoFront:
        return mechanism_grid_front(mechanism, grid, criterion, front.objectives,
                                    chunk_evaluations, should_stop=should_stop)

    return measured_beside(front, exact_front, reference)
