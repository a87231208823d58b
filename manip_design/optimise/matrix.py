"""The matrix J_val of eq. (70): the criterion at every (design, point) pair.

The grid searches read it through `values(design_index, point_index)`, which computes only
the block asked for, and `design_values(design_index)`, each design's criterion J(xi) over
all its points; they never hold the whole matrix. Here it is stored designs x points (the
transpose of the report's J_val, whose columns are designs). The points are the
criterion's sites: the workspace grid, or a task path's samples for the path criteria.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .grid import DesignGrid
from ..criteria.criterion import criterion_sites, point_values
from ..criteria.sites import Sites
from ..errors import InputError
from ..model.criterion_settings import Aggregate
from ..model.params import ModelParams


class JMatrix(Protocol):
    """What the grid searches read: a J matrix of shape (N designs, M points).

    A matrix may also have `aggregate` (Aggregate; MIN if absent) and
    `design_values(design_index)`, each design's criterion over all its points (the
    minimum of its row if absent).
    """

    @property
    def shape(self) -> tuple[int, int]:
        """(number of designs N, number of points M)."""

    def values(self, design_index: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        """Return J at every pair of the given designs and points, shape (K, P)."""

    def design(self, design_index: int) -> tuple[float, ...]:
        """Return what identifies design `design_index` in progress reports."""


@dataclass(frozen=True)
class CriterionMatrix:
    """J(X_j, xi_i) for the designs of a grid and the workspace points of the model.

    Attributes
    ----------
    grid : DesignGrid
    params : ModelParams
        Mass model and criterion settings; its design is not used (the grid supplies it).
    sites : Sites
        The criterion's sites, M of them.
    points : ndarray, shape (M, 2)
        Their positions (m, F0).
    """

    grid: DesignGrid
    params: ModelParams
    sites: Sites = field(init=False, repr=False)
    points: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, 'sites', criterion_sites(self.params.criterion))
        object.__setattr__(self, 'points', self.sites.positions)

    @property
    def shape(self) -> tuple[int, int]:
        """(number of designs N, number of points M)."""
        return (self.grid.size, len(self.points))

    @property
    def aggregate(self) -> Aggregate:
        """How a design's points make its criterion."""
        return self.params.criterion.criterion_aggregate

    def values(self, design_index: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        """Return J at every pair of the given designs and points.

        Parameters
        ----------
        design_index : ndarray of int, shape (K,)
        point_index : ndarray of int, shape (P,)

        Returns
        -------
        ndarray, shape (K, P)
            J (1/(N m)).
        """
        xi = self.grid.designs(design_index)
        return point_values(self.sites.take(point_index), xi[:, None, :], self.params.mass,
                            self.params.criterion).J

    def design_values(self, design_index: np.ndarray) -> np.ndarray:
        """Return the criterion J(xi) of the given designs over all the points, shape (K,)."""
        xi = self.grid.designs(design_index)
        return point_values(self.sites, xi[:, None, :], self.params.mass,
                            self.params.criterion).design_values()

    def design(self, design_index: int) -> tuple[float, ...]:
        """Return the optimised parameters of design `design_index` as a tuple."""
        return tuple(self.grid.optimised_values(design_index).tolist())


@dataclass(frozen=True)
class ArrayMatrix:
    """A J matrix given in full, shape (N designs, M points): for studying the searches.

    Attributes
    ----------
    table : ndarray, shape (N, M)
        Finite criterion values.
    """

    table: np.ndarray
    aggregate = Aggregate.MIN

    def __post_init__(self):
        try:
            table = np.array(self.table, dtype=float)
        except (TypeError, ValueError):
            raise InputError('table must be a numeric array of shape (N, M)') from None
        if table.ndim != 2 or 0 in table.shape:
            raise InputError(f'table must have shape (N, M) with N, M >= 1, got {table.shape}')
        if not np.all(np.isfinite(table)):
            raise InputError('table must be finite')
        table.setflags(write=False)
        object.__setattr__(self, 'table', table)

    @property
    def shape(self) -> tuple[int, int]:
        """(number of designs N, number of points M)."""
        return self.table.shape

    def values(self, design_index: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        """Return the block table[design_index][:, point_index], shape (K, P)."""
        return self.table[np.ix_(design_index, point_index)]

    def design(self, design_index: int) -> tuple[float, ...]:
        """Return the column index itself as a one-element tuple."""
        return (int(design_index),)
