"""Designs, mass models and joint vectors: the fields every request shares.

Each raises RequestError with the code to answer.
"""

from dataclasses import replace
import math
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

from manip_design.msg import Design as DesignMsg
from ..codes import guard, RequestError, ResultCode
from ..parameters import DOMAIN, require_in_domain, ros_design_name
from ...model.params import Design, DESIGN_NAMES, MassModel, parse_inertia_reading
from ...optimise.grid import MAX_SEARCH_GRID_DESIGNS

BASE_FRAME_ID = 'base'
# The node's own limit on a goal's grid, below the core's MAX_SEARCH_GRID_DESIGNS: 41^4,
# for which a culling run needs well under 1 GiB in a process that keeps serving.
DEFAULT_MAX_GOAL_DESIGNS = 3_000_000
MAX_GOAL_DESIGNS_LIMIT = MAX_SEARCH_GRID_DESIGNS
NANOSECONDS_PER_SECOND = 1_000_000_000
# The longest text a choice field (method, branch, inertia, bounds) can sensibly hold.
MAX_CHOICE_CHARS = 32

Number = Union[int, float]
Pair = Tuple[float, float]


# --- designs, mass models, joint vectors -------------------------------------------------


def design_from_msg(msg: DesignMsg, field: str = 'design') -> Design:
    """Return the Design of a manip_design/Design message.

    Raises
    ------
    ParameterError
        Naming the field (`field`.l1, ...) outside the physical domain, or the rule of
        assembly the design breaks.
    """
    for name in DESIGN_NAMES:
        ros_name = ros_design_name(name)
        require_in_domain(f'{field}.{ros_name}', getattr(msg, ros_name), DOMAIN[name])
    return Design(**{name: getattr(msg, ros_design_name(name)) for name in DESIGN_NAMES})


def design_to_msg(design: Union[Design, Sequence[float], np.ndarray]) -> DesignMsg:
    """Return the manip_design/Design message of a Design or of xi, shape (5,)."""
    xi = design.xi if isinstance(design, Design) else np.asarray(design, dtype=float)
    return DesignMsg(**{ros_design_name(name): float(value)
                        for name, value in zip(DESIGN_NAMES, xi)})


def requested_design(request: Any, default: Design) -> Design:
    """Return the request's design override if it asks for one, else `default`."""
    if not request.use_design:
        return default
    return guard(ResultCode.INVALID_DESIGN, design_from_msg, request.design)


def choice_text(name: str, value: str) -> str:
    """Return a choice field's text; refuse one far longer than any choice."""
    if len(value) > MAX_CHOICE_CHARS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} holds {len(value)} characters: it takes a short name')
    return value


def requested_mass(inertia: str, default: MassModel) -> MassModel:
    """Return `default` with the inertia reading `inertia` ('' keeps the default's)."""
    if not choice_text('inertia', inertia):
        return default
    reading = guard(ResultCode.INVALID_INPUT, parse_inertia_reading, inertia)
    return replace(default, inertia=reading)


def joint_vector(name: str, values: Sequence[float], domain_name: Optional[str] = None,
                 empty_means_zero: bool = False) -> Pair:
    """Return a float64[] field as 2 floats, finite and in the domain (raises RequestError).

    The length is checked first: a huge array is refused without being copied.
    """
    if empty_means_zero and len(values) == 0:
        return (0.0, 0.0)
    if len(values) != 2:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} must hold 2 values, got {len(values)}')
    first, second = float(values[0]), float(values[1])
    if not (math.isfinite(first) and math.isfinite(second)):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{name} must be finite, got [{first}, {second}]')
    interval = DOMAIN[domain_name or name]
    if not (interval.contains(first) and interval.contains(second)):
        for index, value in enumerate((first, second)):
            guard(ResultCode.INVALID_INPUT, require_in_domain, f'{name}[{index}]', value,
                  interval)
    return first, second


def require_finite_point(x: float, y: float) -> None:
    if not (math.isfinite(x) and math.isfinite(y)):
        raise RequestError(ResultCode.INVALID_INPUT, f'x and y must be finite, got {x}, {y}')
