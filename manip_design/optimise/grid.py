"""The discrete set of admissible designs Xi of eq. (69).

Each optimised parameter i takes the values xi_C[i] + step[i] * k, k = -n_min[i] .. n_max[i]
(asymmetric intervals allowed); the grid is their Cartesian product. The parameters not
optimised keep the values of a base design. Designs are numbered by a flat index in C order
over the optimised parameters taken in the order [L1 L2 L3 l alpha]: the last parameter
varies fastest. Lengths in m, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from ..errors import ParameterError
from ..model.domain import DESIGN_INTERVALS
from ..model.params import DESIGN_NAMES
from ..validation import finite_number, positive_number, whole_number

# A search keeps a few bytes per design (culling: its running minimum and status): this
# bounds the memory of any search of the core to a few hundred MB. Callers that must keep
# a process responsive (the ROS optimiser node) set a lower limit of their own.
MAX_SEARCH_GRID_DESIGNS = 20_000_000


@dataclass(frozen=True)
class DesignGrid:
    """A grid of designs over a subset of xi = [L1 L2 L3 l alpha].

    Attributes
    ----------
    names : tuple of str
        The optimised parameters, in the order of DESIGN_NAMES.
    center, step : tuple of float
        Centre xi_C and step of each optimised parameter (m or rad).
    n_min, n_max : tuple of int
        Number of values below and above the centre, per optimised parameter.
    base_xi : tuple of float
        The full design [L1 L2 L3 l alpha] that supplies the parameters not optimised.
    """

    names: tuple[str, ...]
    center: tuple[float, ...]
    step: tuple[float, ...]
    n_min: tuple[int, ...]
    n_max: tuple[int, ...]
    base_xi: tuple[float, ...]

    def __post_init__(self):
        names = tuple(self.names)
        if not names:
            raise ParameterError('empty grid: no parameter to optimise')
        unknown = [name for name in names if name not in DESIGN_NAMES]
        if unknown:
            raise ParameterError(
                f'unknown design parameter(s) {", ".join(map(repr, unknown))}; '
                f'choose from {" ".join(DESIGN_NAMES)}')
        if len(set(names)) != len(names):
            raise ParameterError(f'design parameters repeated in {" ".join(names)}')
        names = tuple(sorted(names, key=DESIGN_NAMES.index))
        object.__setattr__(self, 'names', names)
        object.__setattr__(self, 'center', _per_name('center', self.center, names, finite_number))
        object.__setattr__(self, 'step', _per_name('step', self.step, names, positive_number))
        for side in ('n_min', 'n_max'):
            object.__setattr__(self, side,
                               _per_name(side, getattr(self, side), names, whole_number))
        base = tuple(finite_number(f'base_xi[{i}]', value) for i, value in enumerate(self.base_xi))
        if len(base) != len(DESIGN_NAMES):
            raise ParameterError(f'base_xi must hold {len(DESIGN_NAMES)} numbers, got {len(base)}')
        object.__setattr__(self, 'base_xi', base)
        require_grid_size(self.shape)
        self._require_physical_box()

    def _require_physical_box(self):
        # Designs inside the box may still fail to close their loop (they get J = 0), but
        # every parameter value must exist.
        for name, low, high in zip(self.names, self.lower, self.upper):
            interval = DESIGN_INTERVALS[name]
            if not (interval.contains(low) and interval.contains(high)):
                raise ParameterError(f'the grid of {name} spans [{low:g}, {high:g}], beyond '
                                     f'its domain {interval}')

    @property
    def indices(self) -> tuple[int, ...]:
        """Positions of the optimised parameters in xi, a tuple of int."""
        return tuple(DESIGN_NAMES.index(name) for name in self.names)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values N_i = n_min + n_max + 1 per optimised parameter."""
        return tuple(low + high + 1 for low, high in zip(self.n_min, self.n_max))

    @property
    def size(self) -> int:
        """Number of designs N = N_1 N_2 ... N_m."""
        return math.prod(self.shape)

    @property
    def center_index(self) -> int:
        """Flat index of the design at the centre xi_C."""
        return int(np.ravel_multi_index(self.n_min, self.shape))

    @property
    def lower(self) -> np.ndarray:
        """Smallest value of each optimised parameter, shape (m,)."""
        return np.array(self.center) - np.array(self.step) * np.array(self.n_min)

    @property
    def upper(self) -> np.ndarray:
        """Largest value of each optimised parameter, shape (m,)."""
        return np.array(self.center) + np.array(self.step) * np.array(self.n_max)

    def axis_values(self, axis: int) -> np.ndarray:
        """Return the values of the optimised parameter number `axis`, shape (N_axis,)."""
        offsets = np.arange(-self.n_min[axis], self.n_max[axis] + 1)
        return self.center[axis] + self.step[axis] * offsets

    def optimised_values(self, flat_index: npt.ArrayLike) -> np.ndarray:
        """Return the optimised parameters of designs, shape (..., m).

        Parameters
        ----------
        flat_index : int or array-like of int, shape (...)
            Flat indices into the grid, each in [0, size).
        """
        flat_index = np.asarray(flat_index)
        if np.any((flat_index < 0) | (flat_index >= self.size)):
            raise ParameterError(f'grid index out of range [0, {self.size})')
        offsets = np.stack(np.unravel_index(flat_index, self.shape), axis=-1)
        steps, lows = np.array(self.step), np.array(self.n_min)
        return np.array(self.center) + steps * (offsets - lows)

    def full_xi(self, optimised: npt.ArrayLike) -> np.ndarray:
        """Return the full designs [L1 L2 L3 l alpha], shape (..., 5), from shape (..., m)."""
        optimised = np.asarray(optimised, dtype=float)
        xi = np.broadcast_to(np.array(self.base_xi), optimised.shape[:-1] + (5,)).copy()
        xi[..., list(self.indices)] = optimised
        return xi

    def designs(self, flat_index: npt.ArrayLike) -> np.ndarray:
        """Return the full designs of grid indices, shape (..., 5)."""
        return self.full_xi(self.optimised_values(flat_index))

    def optimised_part(self, xi_full: npt.ArrayLike) -> np.ndarray:
        """Return the optimised parameters of full designs, shape (..., m)."""
        return np.asarray(xi_full, dtype=float)[..., list(self.indices)]


def require_grid_size(shape: Sequence[int]) -> int:
    """Raise ParameterError if a grid of `shape` (values per parameter) is too large to search.

    The limit is MAX_SEARCH_GRID_DESIGNS; the size is computed without building the grid.
    """
    size = math.prod(shape)
    if size > MAX_SEARCH_GRID_DESIGNS:
        raise ParameterError(f'the grid holds {size:.4g} designs ({" x ".join(map(str, shape))}), '
                             f'more than the {MAX_SEARCH_GRID_DESIGNS} a search keeps in memory')
    return size


def make_grid(names: Sequence[str], base_xi: npt.ArrayLike, center: Any = None, step: Any = None,
              n_min: Any = None, n_max: Any = None, count: Any = None) -> DesignGrid:
    """Build a DesignGrid from values given per optimised parameter or for all at once.

    Parameters
    ----------
    names : sequence of str
        Optimised parameters, a subset of DESIGN_NAMES (any order).
    base_xi : array-like, shape (5,)
        Design supplying the parameters not optimised, and the centre where `center` is None.
    center : sequence of float, optional
        One value per optimised parameter, in the order of DESIGN_NAMES.
    step : float or sequence of float
        Steps (m or rad).
    n_min, n_max : int or sequence of int, optional
        Values below and above the centre (eq. 69).
    count : int or sequence of int, optional
        Instead of n_min and n_max: an odd number of values centred on xi_C.

    Raises
    ------
    ParameterError
        If a value is not finite, a step is not positive, a count is not a positive odd
        integer, or the grid is empty.
    """
    ordered = tuple(sorted(names, key=lambda name: DESIGN_NAMES.index(name)
                           if name in DESIGN_NAMES else -1))
    base_xi = tuple(np.asarray(base_xi, dtype=float).tolist())
    if center is None and all(name in DESIGN_NAMES for name in ordered):
        center = tuple(base_xi[DESIGN_NAMES.index(name)] for name in ordered)
    if count is not None:
        if n_min is not None or n_max is not None:
            raise ParameterError('give either count or n_min and n_max, not both')
        sides = tuple(_half_count(name, value) for name, value in zip(
            ordered, _broadcast('count', count, len(ordered))))
        n_min = n_max = sides
    if step is None or n_min is None or n_max is None:
        raise ParameterError('a grid needs a step and either count or n_min and n_max')
    return DesignGrid(
        names=ordered, center=center, step=_broadcast('step', step, len(ordered)),
        n_min=_broadcast('n_min', n_min, len(ordered)),
        n_max=_broadcast('n_max', n_max, len(ordered)), base_xi=base_xi)


def _half_count(name, value):
    number = whole_number(f'count of {name}', value)
    if number < 1:
        raise ParameterError(f'empty grid: count of {name} is {number}, it must be at least 1')
    if number % 2 == 0:
        raise ParameterError(
            f'count of {name} is {number}: a grid centred on xi_C has an odd count; '
            f'give n_min and n_max for an asymmetric grid')
    return (number - 1) // 2


def _broadcast(label, value, size):
    if isinstance(value, (str, bytes)):
        raise ParameterError(f'{label} must be a number or a list of numbers, got {value!r}')
    if isinstance(value, (list, tuple, np.ndarray)):
        values = tuple(value)
        if len(values) == 1:
            return values * size
        return values
    return (value,) * size


def _per_name(label, values, names, check):
    values = _broadcast(label, values, len(names))
    if len(values) != len(names):
        raise ParameterError(
            f'{label} needs one value per optimised parameter ({" ".join(names)}), '
            f'got {len(values)}')
    return tuple(check(f'{label} of {name}', value) for name, value in zip(names, values))
