"""The trade-offs action's messages: OptimisePareto feedback, results and ParetoFront.

One conversion for every mechanism: the pallet loader's members carry its named design
fields (design_to_msg), a declared mechanism's its xi (conversions.mechanisms).
"""

from typing import Callable, Optional, Sequence

from manip_design.action import OptimisePareto
from manip_design.msg import Design as DesignMsg, ParetoFront as ParetoFrontMsg, ParetoMember
from .designs import design_to_msg
from ..codes import ResultCode
from ..parameters import ros_design_name
from ...optimise.pareto import FrontProgress, ParetoFront


def pareto_feedback(progress: FrontProgress, seconds: float) -> OptimisePareto.Feedback:
    """Return the OptimisePareto feedback of a FrontProgress, `seconds` since the goal began."""
    # Plain ints: the generated C conversion takes no numpy integers.
    return OptimisePareto.Feedback(
        method=progress.method.value, evaluations=int(progress.evaluations),
        designs=int(progress.designs), total_designs=int(progress.total_designs),
        front_size=int(progress.front_size), generation=int(progress.generation),
        seconds=float(seconds))


def pareto_front_msg(front: ParetoFront, criterion: str,
                     design_msg: Callable[[Sequence[float]], DesignMsg] = design_to_msg,
                     optimised: Optional[Sequence[str]] = None) -> ParetoFrontMsg:
    """Return the ParetoFront message of a core ParetoFront.

    `design_msg` makes a member's Design from its full design (the pallet loader's by
    default); `optimised` names the optimised parameters (default: the pallet loader's
    names as the nodes' parameters spell them).
    """
    grid_hypervolume = front.extra.get('grid_hypervolume') or 0.0
    return ParetoFrontMsg(
        complete=not front.cancelled, method=front.method.value,
        objectives=[objective.value for objective in front.objectives],
        optimised=(list(optimised) if optimised is not None
                   else [ros_design_name(name) for name in front.names]),
        members=[ParetoMember(grid_index=member.index, design=design_msg(member.xi_full),
                              tau_max=member.tau_max, moving_mass=member.moving_mass,
                              min_margin=member.min_margin, feasible=member.feasible)
                 for member in front.members],
        knee=front.knee, reference_point=list(front.reference_point),
        hypervolume=front.hypervolume if front.members else 0.0,
        grid_hypervolume=float(grid_hypervolume), evaluations=front.evaluations,
        designs=front.designs, seconds=front.seconds, criterion=criterion)


def fill_pareto_result(result: OptimisePareto.Result, front: ParetoFront,
                       front_msg: ParetoFrontMsg) -> OptimisePareto.Result:
    """Fill a result message with `front` and its message: SUCCESS, or CANCELED if stopped."""
    result.front = front_msg
    if front.cancelled:
        result.code = int(ResultCode.CANCELED)
        result.message = (f'cancelled: the front of the {front.designs} designs evaluated so '
                          f'far ({len(front.members)} on it)')
    else:
        result.code = int(ResultCode.SUCCESS)
        result.message = front.message + ('' if front.members else '; no feasible design')
    return result


__all__ = ['fill_pareto_result', 'pareto_feedback', 'pareto_front_msg']
