"""The optimisation action: OptimiseDesign goals, feedback and results, the latched outcome."""

from dataclasses import dataclass
import math
from typing import Any, Optional, Sequence, Type, Union
import uuid

from manip_design.action import OptimiseDesign
from manip_design.msg import OptimisationResult, RankedDesign as RankedDesignMsg
from .designs import (
    choice_text, DEFAULT_MAX_GOAL_DESIGNS, design_from_msg, design_to_msg, Number,
    requested_mass)
from .services import requested_criterion
from ..codes import fail, guard, RequestError, ResultCode
from ..parameters import core_design_names, DOMAIN, ros_design_name
from ...errors import ParameterError
from ...model.criterion_settings import CriterionSettings
from ...model.params import Design, DESIGN_NAMES, MassModel
from ...optimise import Bounds, DesignGrid, GridSpec, Method, OptimisationResult as CoreResult
from ...optimise.results import Progress, RankedDesign, shortlist_size
from ...validation import parse_choice

# --- the optimisation action ----------------------------------------------------------------


@dataclass(frozen=True)
class OptimiserDefaults:
    """What the empty fields of an OptimiseDesign goal fall back to: the node's settings.

    Attributes
    ----------
    design : Design
        The base design: it supplies the parameters not optimised, and the local methods
        start from it.
    mass : MassModel
    grid : GridSpec
        The configured grid (config/optimise.yaml).
    bounds : Bounds or None
        Bounds of the local method; None keeps those of its configured settings.
    max_designs : int
        The largest grid a goal may ask for: a node must not run out of memory.
    criterion : CriterionSettings or None
        The node's criterion; None: the packaged default.
    """

    design: Design
    mass: MassModel
    grid: GridSpec
    bounds: Optional[Bounds] = None
    max_designs: int = DEFAULT_MAX_GOAL_DESIGNS
    criterion: Optional[CriterionSettings] = None


@dataclass(frozen=True)
class OptimiseRequest:
    """An OptimiseDesign goal in core terms (`bounds` None: the configured ones)."""

    method: Method
    grid: DesignGrid
    base_design: Design
    mass: MassModel
    bounds: Optional[Bounds]
    criterion: CriterionSettings = CriterionSettings()
    top: int = 1


def optimise_request(goal: OptimiseDesign.Goal,
                     defaults: OptimiserDefaults) -> OptimiseRequest:
    """Convert an OptimiseDesign goal (raises RequestError).

    Parameters
    ----------
    goal : OptimiseDesign.Goal
    defaults : OptimiserDefaults
        The node's design, mass model and grid settings that empty fields fall back to.
    """
    method = _choice('method', goal.method or Method.PIPELINE.value, Method)
    bounds = _choice('bounds', goal.bounds, Bounds) if goal.bounds else defaults.bounds
    if len(goal.optimise) > len(DESIGN_NAMES):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'optimise names {len(goal.optimise)} parameters; there are '
                           f'{len(DESIGN_NAMES)}')
    names = (guard(ResultCode.INVALID_INPUT, core_design_names, goal.optimise)
             or defaults.grid.optimise)
    base = (guard(ResultCode.INVALID_DESIGN, design_from_msg, goal.centre, 'centre')
            if goal.use_centre else defaults.design)
    # The goal's centre replaces the configured one; the parameters not optimised keep it.
    center = ([base.xi[DESIGN_NAMES.index(name)] for name in DESIGN_NAMES if name in names]
              if goal.use_centre else None)
    grid = guard(ResultCode.INVALID_GRID, lambda: defaults.grid.grid(
        base.xi, optimise=names, center=center,
        step=_per_parameter('step', goal.step, names),
        n_min=_per_parameter('n_min', goal.n_min, names),
        n_max=_per_parameter('n_max', goal.n_max, names)))
    require_grid_size(grid, defaults.max_designs)
    guard(ResultCode.INVALID_GRID, require_grid_in_domain, grid)
    return OptimiseRequest(
        method=method, grid=grid, base_design=base,
        mass=requested_mass(goal.inertia, defaults.mass), bounds=bounds,
        criterion=requested_criterion(goal, defaults.criterion or CriterionSettings()),
        top=guard(ResultCode.INVALID_INPUT, shortlist_size, goal.top))


def require_grid_size(grid: DesignGrid, max_designs: int) -> None:
    """Raise RequestError (INVALID_GRID) if `grid` holds more than `max_designs` designs."""
    if grid.size > max_designs:
        raise RequestError(ResultCode.INVALID_GRID,
                           f'the grid holds {grid.size} designs, more than the '
                           f'{max_designs} this node accepts (max_grid_designs)')


def require_grid_in_domain(grid: DesignGrid) -> None:
    """Raise ParameterError if the box of `grid` leaves the physical domain."""
    for name, low, high in zip(grid.names, grid.lower, grid.upper):
        if not (DOMAIN[name].contains(low) and DOMAIN[name].contains(high)):
            raise ParameterError(f'the grid of {ros_design_name(name)} spans [{low:g}, '
                                 f'{high:g}], beyond its domain {DOMAIN[name]}')


def _choice(name: str, value: str, enum_type: Type[Any]) -> Any:
    return guard(ResultCode.INVALID_INPUT, parse_choice, name, choice_text(name, value),
                 enum_type)


def _per_parameter(label: str, values: Sequence[Number], names: Sequence[str]
                   ) -> Union[None, Number, list]:
    """Return a goal's per-parameter field for GridSpec.grid: None, one value or a list."""
    if len(values) == 0:
        return None
    if len(values) == 1:
        return values[0]
    if len(values) == len(names):
        return list(values)
    raise RequestError(ResultCode.INVALID_GRID,
                       f'{label}: give one value or {len(names)} (one per parameter), '
                       f'got {len(values)}')


def optimisation_outcome(result: CoreResult) -> OptimisationResult:
    """Return the OptimisationResult message of the core's OptimisationResult."""
    return OptimisationResult(
        complete=not result.cancelled,
        method=result.method.value,
        optimised=[ros_design_name(name) for name in result.names],
        design=design_to_msg(result.xi_full),
        min_j=float(result.min_J),
        tau_max=float(result.tau_max),
        feasible=bool(result.feasible),
        min_margin=float(result.min_margin),
        evaluations=int(result.evaluations),
        seconds=float(result.seconds))


def fill_optimise_result(result_msg: OptimiseDesign.Result,
                         result: CoreResult) -> OptimiseDesign.Result:
    """Fill an OptimiseDesign result with the core's OptimisationResult.

    A complete run whose best design fails a workspace point (every design of the search
    did) has no finite torque bound: it ends UNREACHABLE or SINGULAR, not SUCCESS.
    """
    result_msg.outcome = optimisation_outcome(result)
    result_msg.designs = [ranked_design_msg(entry) for entry in result.designs]
    result_msg.criterion = str(result.criterion.get('name', ''))
    result_msg.message = result.message or ('cancelled' if result.cancelled else 'done')
    if result.cancelled:
        result_msg.code = int(ResultCode.CANCELED)
    elif result.min_J > 0.0:
        result_msg.code = int(ResultCode.SUCCESS)
    else:
        unreachable_point = math.isnan(result.min_margin)
        code = ResultCode.UNREACHABLE if unreachable_point else ResultCode.SINGULAR
        what = 'out of reach of' if unreachable_point else 'singular for'
        fail(result_msg, RequestError(
            code, f'no design found keeps every workspace point regular and in reach: a '
                  f'point is {what} the best one, {list(result.xi_full)}'))
    return result_msg


def ranked_design_msg(entry: RankedDesign) -> RankedDesignMsg:
    """Return the manip_design/RankedDesign message of a shortlist's RankedDesign."""
    return RankedDesignMsg(
        rank=int(entry.rank), grid_index=int(entry.index), design=design_to_msg(entry.xi_full),
        min_j=float(entry.min_J), tau_max=float(entry.tau_max), feasible=bool(entry.feasible),
        min_margin=float(entry.min_margin))


def latch_rank(result_msg: OptimiseDesign.Result) -> int:
    """Return how meaningful a result is to latch: 2 complete, 1 cancelled with a design, 0.

    A complete run (SUCCESS) answers the question asked; a cancelled one is worth keeping
    (or cut short by a limit of the node) only if it had evaluated designs and the best is in
    reach of the whole workspace (min_j > 0);
    anything else (a refusal, a run stopped before its first design) holds nothing.
    """
    if result_msg.code == ResultCode.SUCCESS:
        return 2
    # A run stopped before its first chunk reports its grid's centre, summarised but never
    # evaluated by the run (0 evaluations): nothing to keep.
    if (result_msg.code in (ResultCode.CANCELED, ResultCode.LIMIT_REACHED)
            and result_msg.outcome.min_j > 0.0 and result_msg.outcome.evaluations > 0):
        return 1
    return 0


def optimise_feedback(progress: Progress, grid: DesignGrid,
                      seconds: float) -> OptimiseDesign.Feedback:
    """Return the OptimiseDesign feedback of a Progress report."""
    feedback = OptimiseDesign.Feedback()
    feedback.phase = progress.phase.value
    feedback.evaluations = int(progress.evaluations)
    if len(progress.best_xi) == len(grid.names):
        feedback.best_design = design_to_msg(grid.full_xi(progress.best_xi))
    feedback.best_min_j = max(float(progress.best_value), 0.0)
    feedback.best_tau_max = float(progress.tau_max)
    feedback.seconds = float(seconds)
    return feedback


def goal_name(goal_id: Any) -> str:
    """Return the text form of a goal's unique_identifier_msgs/UUID ('1b4e28ba-2fa1-...')."""
    return str(uuid.UUID(bytes=bytes(goal_id.uuid)))


def busy(running_goal: str, seconds: float) -> RequestError:
    """Return the RequestError refusing a goal while goal `running_goal` runs."""
    return RequestError(ResultCode.BUSY,
                        f'busy: goal {running_goal} has been running for {seconds:.1f} s; '
                        f'one goal at a time, send this one again when it ends')
