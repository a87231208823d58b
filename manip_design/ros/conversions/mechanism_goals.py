"""The optimiser's actions for any declared mechanism: goals, results and feedback.

OptimiseDesign and OptimisePareto goals become a MechanismGrid over the mechanism's
parameters (its file's default grid unless the goal says otherwise: centred, as
mechanisms.criterion grids are), a generic criterion and a method; the core's
MechanismResult and ParetoFront fill the results, designs as xi (conversions.mechanisms).
"""

from dataclasses import dataclass, replace
import math
from typing import Any, Optional, Sequence, Tuple

import numpy as np

from manip_design.action import OptimiseDesign
from manip_design.msg import (
    OptimisationResult, ParetoFront as ParetoFrontMsg, RankedDesign as RankedDesignMsg)
from .designs import choice_text
from .mechanisms import (
    generic_xi_from_msg, MAX_DESIGN_PARAMETERS, mechanism_criterion, mechanism_design_msg,
    Served)
from .tradeoffs import pareto_front_msg
from ..codes import fail, guard, RequestError, ResultCode
from ...errors import ParameterError
from ...mechanisms.criterion import (
    default_grid, MechanismCriterion, MechanismGrid, MechanismResult)
from ...model.criterion_settings import CriterionSettings
from ...optimise.pareto import ParetoFront
from ...optimise.results import Progress, shortlist_size

# The methods of mechanisms.criterion.optimise_mechanism, as OptimiseDesign names them.
GENERIC_METHODS = ('brute', 'culling', 'nelder-mead', 'pipeline')


@dataclass(frozen=True)
class MechanismGoal:
    """An OptimiseDesign goal for a declared mechanism, in core terms."""

    method: str
    grid: MechanismGrid
    criterion: MechanismCriterion
    top: int = 1


def mechanism_goal(goal: Any, served: Served, default: CriterionSettings,
                   max_designs: int) -> MechanismGoal:
    """Convert an OptimiseDesign goal (or a trade-off goal's grid fields); raises RequestError.

    Parameters
    ----------
    goal : OptimiseDesign.Goal
    served : Served
        The node's mechanism and design (the centre unless the goal gives one).
    default : CriterionSettings
        The node's criterion (its name, aggregate and force are the defaults).
    max_designs : int
        The largest grid the node accepts (INVALID_GRID above).
    """
    method = choice_text('method', goal.method) or 'pipeline'
    if method not in GENERIC_METHODS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'method {method!r:.40} is not one for {served.name}: the generic '
                           f'path takes {", ".join(GENERIC_METHODS)} (epigraph belongs to the '
                           'pallet loader)')
    if choice_text('bounds', goal.bounds) not in ('', 'none'):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f"{served.name}'s Nelder-Mead keeps the parameters' intervals "
                           "only: bounds must be '' or 'none'")
    if choice_text('inertia', goal.inertia):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f"inertia is the pallet loader's closed-form reading; {served.name} "
                           'declares its masses in its file: leave it empty')
    # OptimisePareto's goals, which share the grid fields, have no shortlist.
    top = guard(ResultCode.INVALID_INPUT, shortlist_size, getattr(goal, 'top', 1))
    criterion = mechanism_criterion(goal, default, served)
    base = (guard(ResultCode.INVALID_DESIGN, generic_xi_from_msg, goal.centre,
                  served.mechanism, 'centre') if goal.use_centre else served.xi)
    names = _names(goal.optimise, served)
    grid = guard(ResultCode.INVALID_GRID, _grid, served, base, names, goal)
    if grid.size > max_designs:
        raise RequestError(ResultCode.INVALID_GRID,
                           f'the grid holds {grid.size} designs, more than the '
                           f'{max_designs} this node accepts (max_grid_designs)')
    guard(ResultCode.INVALID_GRID, require_box_in_intervals, grid, served)
    return MechanismGoal(method, grid, criterion, top)


def _names(given: Sequence[str], served: Served) -> Optional[Tuple[str, ...]]:
    """Return the optimised parameters in the file's order, None for the file's grid."""
    if len(given) > MAX_DESIGN_PARAMETERS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'optimise names {len(given)} parameters; {served.name} has '
                           f'{len(served.parameter_names)}')
    if not len(given):
        return None
    declared = served.parameter_names
    lowered = {name.lower(): name for name in declared}
    chosen = set()
    for name in given:
        text = str(name)[:65]
        if text in declared:
            chosen.add(text)
        elif len(lowered) == len(declared) and text.lower() in lowered:
            chosen.add(lowered[text.lower()])
        else:
            raise RequestError(ResultCode.INVALID_INPUT,
                               f'unknown parameter {text!r:.40} of {served.name}: use '
                               f'{" ".join(declared)}')
    return tuple(name for name in declared if name in chosen)


def _per_name(label: str, values: Sequence[Any], size: int) -> Optional[list]:
    if len(values) == 0:
        return None
    if len(values) == 1:
        return [values[0]] * size
    if len(values) == size:
        return list(values)
    raise ParameterError(f'{label}: give one value or {size} (one per parameter), got '
                         f'{len(values)}')


def _grid(served: Served, base: np.ndarray, names: Optional[Tuple[str, ...]],
          goal: Any) -> MechanismGrid:
    steps = [float(v) for v in goal.step]
    for value in steps:
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterError(f'a step must be positive and finite, got {value:g}')
    expected = (len(names) if names is not None
                else len(default_grid(served.mechanism, base).names))
    steps_per = _per_name('step', steps, expected)
    try:
        grid = default_grid(served.mechanism, base, names, steps_per)
    except ParameterError as error:
        raise ParameterError(str(error).replace('--step', 'a step')) from None
    size = len(grid.names)
    n_min = _per_name('n_min', [int(v) for v in goal.n_min], size)
    n_max = _per_name('n_max', [int(v) for v in goal.n_max], size)
    count = grid.count
    if n_min is not None or n_max is not None:
        n_min = n_min if n_min is not None else [c // 2 for c in count]
        n_max = n_max if n_max is not None else [c // 2 for c in count]
        if n_min != n_max:
            raise ParameterError(f"{served.name}'s grid is centred: give n_min equal to "
                                 'n_max (or neither)')
        count = tuple(2 * n + 1 for n in n_min)
    return replace(grid, count=count)


def require_box_in_intervals(grid: MechanismGrid, served: Served) -> None:
    """Raise ParameterError if the grid's box leaves a parameter's interval."""
    parameters = {p.name: p for p in served.mechanism.spec.parameters}
    for name, low, high in zip(grid.names, grid.lower, grid.upper):
        lower, upper = parameters[name].interval
        if low < lower or high > upper:
            raise ParameterError(f'the grid of {name} spans [{low:g}, {high:g}], beyond its '
                                 f'interval [{lower:g}, {upper:g}]')


def mechanism_outcome(result: MechanismResult, served: Served) -> OptimisationResult:
    """Return the OptimisationResult message of a MechanismResult."""
    summary = result.summary
    return OptimisationResult(
        complete=not result.cancelled, method=result.method, optimised=list(result.names),
        design=mechanism_design_msg(served.mechanism, result.xi_full),
        min_j=float(summary.min_J), tau_max=float(summary.tau_max),
        feasible=bool(summary.feasible), min_margin=float(summary.min_margin),
        evaluations=int(result.evaluations), seconds=float(result.seconds))


def fill_mechanism_result(result_msg: OptimiseDesign.Result, result: MechanismResult,
                          served: Served, criterion: MechanismCriterion
                          ) -> OptimiseDesign.Result:
    """Fill an OptimiseDesign result with a MechanismResult (codes as the pallet loader's)."""
    result_msg.outcome = mechanism_outcome(result, served)
    result_msg.designs = [
        RankedDesignMsg(rank=entry.rank, grid_index=entry.index,
                        design=mechanism_design_msg(served.mechanism, entry.xi_full),
                        min_j=float(entry.min_J), tau_max=float(entry.tau_max),
                        feasible=bool(entry.feasible), min_margin=float(entry.min_margin))
        for entry in result.designs]
    result_msg.criterion = criterion.name.value
    result_msg.message = result.message or ('cancelled' if result.cancelled else 'done')
    if result.cancelled:
        result_msg.code = int(ResultCode.CANCELED)
    elif result.summary.min_J > 0.0:
        result_msg.code = int(ResultCode.SUCCESS)
    else:
        unreachable_point = math.isnan(result.summary.min_margin)
        code = ResultCode.UNREACHABLE if unreachable_point else ResultCode.SINGULAR
        what = 'out of reach of' if unreachable_point else 'singular for'
        fail(result_msg, RequestError(
            code, f'no design found keeps every workspace point regular and in reach: a '
                  f'point is {what} the best one, {list(result.xi_full)}'))
    return result_msg


def mechanism_feedback(progress: Progress, grid: MechanismGrid, served: Served,
                       seconds: float) -> OptimiseDesign.Feedback:
    """Return the OptimiseDesign feedback of a Progress report over a mechanism's grid."""
    feedback = OptimiseDesign.Feedback()
    feedback.phase = progress.phase.value
    feedback.evaluations = int(progress.evaluations)
    if len(progress.best_xi) == len(grid.names):
        feedback.best_design = mechanism_design_msg(served.mechanism,
                                                    grid.full_xi(progress.best_xi))
    feedback.best_min_j = max(float(progress.best_value), 0.0)
    feedback.best_tau_max = float(progress.tau_max)
    feedback.seconds = float(seconds)
    return feedback


def mechanism_front_msg(front: ParetoFront, criterion: str, served: Served) -> ParetoFrontMsg:
    """Return the ParetoFront message of a declared mechanism's front (members as xi)."""
    return pareto_front_msg(front, criterion,
                            lambda xi: mechanism_design_msg(served.mechanism, xi), front.names)


__all__ = ['fill_mechanism_result', 'GENERIC_METHODS', 'mechanism_feedback',
           'mechanism_front_msg', 'mechanism_goal', 'mechanism_outcome', 'MechanismGoal',
           'require_box_in_intervals']
