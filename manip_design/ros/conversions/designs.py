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
from ...errors import ParameterError
from ...model.params import Design, DESIGN_NAMES, MassModel, parse_inertia_reading
from ...optimise.grid import MAX_SEARCH_GRID_DESIGNS

BASE_FRAME_ID = 'base'
# The node's own limit on a goal's grid, below the core's MAX_SEARCH_GRID_DESIGNS: 41^4,
# for which a culling run needs well under 1 GiB in a process that keeps serving.
DEFAULT_MAX_GOAL_DESIGNS = 3_000_000
MAX_GOAL_DESIGNS_LIMIT = MAX_SEARCH_GRID_DESIGNS
NANOSECONDS_PER_SECOND = 1_000_000_000
# The pallet loader's name in its mechanism file (mechanisms.registry.PALLET_LOADER).
PALLET_LOADER_NAME = 'pallet-loader'
# The named fields' defaults in msg/Design.msg (the nominal design).
NAMED_DEFAULTS = [0.6, 0.5, 0.2, 0.15, 0.0]
# The longest text a choice field (method, branch, inertia, bounds) can sensibly hold.
MAX_CHOICE_CHARS = 32

Number = Union[int, float]
Pair = Tuple[float, float]


# --- designs, mass models, joint vectors -------------------------------------------------


def design_from_msg(msg: DesignMsg, field: str = 'design') -> Design:
    """Return the pallet loader's Design of a manip_design/Design message.

    Its xi if given (then its names, if given, are the file's [L1 L2 L3 l alpha] or their
    lowercase), else its named fields l1 .. alpha; its mechanism '' or the pallet loader.

    Raises
    ------
    ParameterError
        Naming the field (`field`.l1, ...) outside the physical domain, the rule of
        assembly the design breaks, or a design of another mechanism.
    """
    _require_pallet_loader(msg, field)
    if not (len(msg.xi) or len(msg.names)):
        return Design.from_xi(legacy_xi(msg, field))
    design = _design_of_xi(msg, field)
    named = [getattr(msg, ros_design_name(name)) for name in DESIGN_NAMES]
    if named != NAMED_DEFAULTS:
        # Both given (an answer's design with a field edited): they must agree.
        if legacy_xi(msg, field).tolist() != design.xi.tolist():
            raise ParameterError(f'{field}.xi and the named fields {field}.l1 .. alpha '
                                 'disagree: give xi, or empty xi and the named fields')
    return design


def legacy_xi(msg: DesignMsg, field: str = 'design') -> np.ndarray:
    """Return xi of a Design message's named fields l1 .. alpha, checked in the domain."""
    for name in DESIGN_NAMES:
        ros_name = ros_design_name(name)
        require_in_domain(f'{field}.{ros_name}', getattr(msg, ros_name), DOMAIN[name])
    return np.array([getattr(msg, ros_design_name(name)) for name in DESIGN_NAMES], dtype=float)


def _require_pallet_loader(msg: DesignMsg, field: str) -> None:
    name = msg.mechanism
    if name and name != PALLET_LOADER_NAME:
        raise ParameterError(f'{field} is a design of {name!r:.64}; this node serves '
                             f'{PALLET_LOADER_NAME}: give its design, or mechanism empty')


def _design_of_xi(msg: DesignMsg, field: str) -> Design:
    if len(msg.xi) != len(DESIGN_NAMES):
        raise ParameterError(f'{field}.xi takes {len(DESIGN_NAMES)} values for '
                             f'{PALLET_LOADER_NAME} [{" ".join(DESIGN_NAMES)}], got '
                             f'{len(msg.xi)}')
    names = [str(name)[:65] for name in msg.names]
    if names and names not in (list(DESIGN_NAMES), [ros_design_name(n) for n in DESIGN_NAMES]):
        raise ParameterError(f'{field}.names must be empty or the parameters of '
                             f'{PALLET_LOADER_NAME} in their order, [{" ".join(DESIGN_NAMES)}]')
    values = [float(v) for v in msg.xi]
    for name, value in zip(DESIGN_NAMES, values):
        require_in_domain(f'{field}.xi {name}', value, DOMAIN[name])
    return Design.from_xi(values)


def design_to_msg(design: Union[Design, Sequence[float], np.ndarray]) -> DesignMsg:
    """Return the manip_design/Design message of a Design or of xi, shape (5,).

    The named fields and xi, names and mechanism (the pallet loader's).
    """
    xi = design.xi if isinstance(design, Design) else np.asarray(design, dtype=float)
    values = [float(value) for value in xi]
    return DesignMsg(mechanism=PALLET_LOADER_NAME, xi=values, names=list(DESIGN_NAMES),
                     **{ros_design_name(name): value
                        for name, value in zip(DESIGN_NAMES, values)})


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
