"""The objectives of the design trade-offs, by name, for designs given as vectors or grid indices.

Three objectives, any two or more of them (`parse_objectives`):

- `tau_max` (minimised): the chosen criterion's value 1 / J(xi), N m for the torque criteria
  (N^2 m^2 for effort); any criterion of the family, with its force, payloads and aggregate.
- `moving_mass` (minimised, kg): every moving body's mass but the payload's, from the mass
  model of the dynamics (model.mass_properties); for the pallet loader links 1-6 and the
  carried motor Mmot.
- `min_margin` (maximised): the smallest angle margin over the criterion's sites,
  min over the points of min(|sin(q1 - alpha)|, |cos(q1 + q2 - alpha)|) - sin(gamma_min),
  the DesignSummary's min_margin; NaN where a point is out of reach.

A design is feasible as domain.feasible says: every point reachable, regular and within the
angle limits (J_pen = 0). Two evaluators give the same numbers to the bit:
`evaluate_designs` (design vectors xi, shape (K, 5), through criterion.point_values: any
criterion, and the NSGA-II of the box) and `GridObjectives` (grid indices: the grid kernel
for the report's criterion, point_values for the others).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import enum
from typing import Any, Sequence

import numpy as np

from .grid import DesignGrid
from .grid_matrix import GridMatrix
from ..criteria.criterion import criterion_sites, point_values, PointValues
from ..criteria.grid_kernel import BLOCK_EVALUATIONS, KinematicTable, penalised, table_minima
from ..errors import ParameterError
from ..model import domain
from ..model.kinematics import design_xi
from ..model.mass_properties import link_inertias
from ..model.params import MassModel, ModelParams


# Angles within this of the one nearest a zero of the sine get their sine computed (rad): far
# more than the rounding of the distance (about 1e-15 rad), far less than the points' spread.
ZERO_DISTANCE_WINDOW = 1e-6


class Objective(str, enum.Enum):
    """An objective of the trade-offs, by its name in the JSON outputs."""

    TAU_MAX = 'tau_max'
    MOVING_MASS = 'moving_mass'
    MIN_MARGIN = 'min_margin'

    @property
    def maximised(self) -> bool:
        """Whether larger is better (min_margin); the others are minimised."""
        return self is Objective.MIN_MARGIN

    def unit(self, params: ModelParams) -> str:
        """Return the objective's unit under the criterion of `params`."""
        if self is Objective.TAU_MAX:
            return params.criterion.name.unit
        return 'kg' if self is Objective.MOVING_MASS else '1'


DEFAULT_OBJECTIVES = (Objective.TAU_MAX, Objective.MOVING_MASS)


def parse_objectives(names: Sequence[Any] | None) -> tuple[Objective, ...]:
    """Return the objectives named, in the order given; None: tau_max and moving_mass.

    Raises
    ------
    ParameterError
        If fewer than two are named, a name is unknown, or one is repeated.
    """
    if names is None:
        return DEFAULT_OBJECTIVES
    if isinstance(names, (str, bytes)):
        names = [names]
    known = ' '.join(objective.value for objective in Objective)
    objectives = []
    for name in names:
        try:
            objectives.append(Objective(name))
        except ValueError:
            raise ParameterError(f'unknown objective {name!r}; choose from {known}') from None
    if len(set(objectives)) != len(objectives):
        raise ParameterError(f'objectives repeated in {" ".join(o.value for o in objectives)}')
    if len(objectives) < 2:
        raise ParameterError(f'a trade-off needs at least two objectives, got '
                             f'{len(objectives)}; choose from {known}')
    return tuple(objectives)


@dataclass(frozen=True)
class ObjectiveTable:
    """The objectives of K designs, arrays of shape (K,).

    Attributes
    ----------
    tau_max : ndarray
        1 / J(xi) (N m); inf where some point fails.
    moving_mass : ndarray
        Moving mass without the payload (kg).
    min_margin : ndarray
        Smallest angle margin over the sites; NaN where a point is out of reach.
    feasible : ndarray of bool
    """

    tau_max: np.ndarray
    moving_mass: np.ndarray
    min_margin: np.ndarray
    feasible: np.ndarray

    def __len__(self) -> int:
        return len(self.feasible)

    def column(self, objective: Objective) -> np.ndarray:
        """Return one objective's values, shape (K,), in its own sense and unit."""
        return getattr(self, objective.value)

    def minimised(self, objectives: Sequence[Objective]) -> np.ndarray:
        """Return the objectives as costs to minimise, shape (K, n): maximised ones negated."""
        return np.stack([-self.column(o) if o.maximised else self.column(o)
                         for o in objectives], axis=-1)

    def take(self, index: Any) -> ObjectiveTable:
        """Return the table of designs `index` (a mask or positions)."""
        return ObjectiveTable(**{name: value[index] for name, value in vars(self).items()})

    @classmethod
    def concatenate(cls, tables: Sequence[ObjectiveTable]) -> ObjectiveTable:
        """Return the tables one after the other."""
        return cls(**{name: np.concatenate([vars(table)[name] for table in tables])
                      for name in cls.__dataclass_fields__})


def moving_mass(xi: Any, mass_model: MassModel) -> np.ndarray:
    """Return the mass of every moving body but the payload, shape (...) (kg).

    Parameters
    ----------
    xi : array-like, shape (..., 5)
        Designs [L1 L2 L3 l alpha] (m, rad).
    mass_model : MassModel
        The mass model of the dynamics; its payload M rides on the last link and is left
        out, the carried motor Mmot is in.
    """
    links = link_inertias(np.asarray(xi, dtype=float), mass_model).values()
    return np.sum([link.mass for link in links], axis=0) - mass_model.M


def evaluate_designs(xi: Any, params: ModelParams) -> ObjectiveTable:
    """Return the objectives of designs xi, shape (K, 5), at the criterion's sites.

    Designs outside the physical domain are infeasible (tau_max inf, min_margin NaN).
    """
    return evaluate_with_violation(xi, params)[0]


def evaluate_with_violation(xi: Any, params: ModelParams) -> tuple[ObjectiveTable, np.ndarray]:
    """Return the objectives of designs xi, shape (K, 5), and their constraint violation.

    Returns
    -------
    table : ObjectiveTable
    violation : ndarray, shape (K,)
        0 exactly for the feasible designs; else the number of points out of reach or
        singular plus J_pen summed over the others, over the largest penalty weight: a
        measure of how far a design is from feasible, for NSGA-II's constraint.
    """
    xi = design_xi(xi).reshape(-1, 5)
    values = point_values(criterion_sites(params.criterion), xi[:, None, :], params.mass,
                          params.criterion)
    criterion = values.design_values()
    with np.errstate(divide='ignore'):
        tau_max = np.where(criterion > 0.0, 1.0 / criterion, np.inf)
    feasible = domain.feasible(values.reachable, values.J_pen, values.J_obj)
    table = ObjectiveTable(tau_max=tau_max, moving_mass=moving_mass(xi, params.mass),
                           min_margin=design_margins(values), feasible=feasible)
    return table, _violation(values, feasible, params)


def design_margins(values: PointValues) -> np.ndarray:
    """Return each design's smallest margin, shape (K,), as summary_of: NaN if a point fails.

    `values` holds arrays of shape (K, P).
    """
    margins = np.min(np.where(values.reachable, values.margin, np.inf), axis=-1)
    return np.where(np.all(values.reachable, axis=-1), margins, np.nan)


def _violation(values: PointValues, feasible: np.ndarray, params: ModelParams) -> np.ndarray:
    settings = params.criterion
    weights = [settings.K2, settings.K3]
    if settings.joint_range is not None:
        weights.append(settings.joint_range.K_q)
    return violation(values, feasible, max(weights))


def violation(values: PointValues, feasible: np.ndarray, largest_weight: float) -> np.ndarray:
    """Return the constraint violation of K designs, shape (K,), for NSGA-II's constraint.

    0 exactly for the feasible designs; else the number of points out of reach or singular
    plus J_pen summed over the others over `largest_weight` (the largest penalty weight).
    `values` holds arrays of shape (K, P).
    """
    with np.errstate(invalid='ignore'):
        usable = values.reachable & np.isfinite(values.J_obj)
    scale = largest_weight or 1.0
    measure = (np.sum(~usable, axis=-1)
               + np.sum(np.where(usable, values.J_pen, 0.0), axis=-1) / scale)
    # A design infeasible by a margin too small to register still counts as violating.
    return np.where(feasible, 0.0, np.maximum(measure, np.finfo(float).tiny))


class GridObjectives:
    """The objectives of a grid's designs by flat index, as `evaluate_designs` gives them.

    For the report's criterion (with both angle penalties weighted) the torque comes from
    the grid kernel (GridMatrix.minima, brute force's own numbers) and the margins from one
    IGM per kinematic design: a margin depends on L1, L2, L3 and alpha only, so it is
    computed once per such combination and point, and shared by every l. Any other
    criterion goes through `evaluate_designs`.

    Parameters
    ----------
    grid : DesignGrid
    params : ModelParams
    """

    def __init__(self, grid: DesignGrid, params: ModelParams) -> None:
        self.grid = grid
        self.params = params
        settings = params.criterion
        self.n_points = len(criterion_sites(settings))
        self._matrix = None
        if settings.is_report_criterion and settings.K2 > 0.0 and settings.K3 > 0.0:
            self._matrix = GridMatrix(grid, params)

    @property
    def fast(self) -> bool:
        """Whether the grid kernel computes the torque."""
        return self._matrix is not None

    def evaluate(self, design_index: Any, xi: Any = None,
                 margins: bool = True) -> ObjectiveTable:
        """Return the objectives of designs `design_index`, shape (K,).

        Parameters
        ----------
        design_index : array-like of int, shape (K,)
        xi : ndarray, shape (K, 5), optional
            Their designs, if the caller has them (grid.designs).
        margins : bool
            False: leave min_margin NaN where the grid kernel runs (feasibility does not
            need it there: the kernel's penalty screen decides J_pen = 0), for searches
            that do not rank by it; `complete` fills it in for the designs kept.
        """
        design_index = np.asarray(design_index, dtype=np.int64).reshape(-1)
        xi = self.grid.designs(design_index) if xi is None else xi
        if self._matrix is None:
            return evaluate_designs(xi, self.params)
        settings = self.params.criterion
        kin, columns, terms = self._matrix.parts(design_index)
        criterion = table_minima(kin, columns, terms, settings)
        with np.errstate(divide='ignore'):
            tau_max = np.where(criterion > 0.0, 1.0 / criterion, np.inf)
        # J > 0 at every point: all reachable and regular; then J_pen = 0 is feasible.
        if margins:
            min_margin = self._margins(kin, columns, xi)
            feasible = (criterion > 0.0) & (min_margin >= 0.0)
        else:
            min_margin = np.full(len(xi), np.nan)
            feasible = (criterion > 0.0) & ~penalised(kin, columns, terms, settings)
        return ObjectiveTable(tau_max=tau_max, moving_mass=moving_mass(xi, self.params.mass),
                              min_margin=min_margin, feasible=feasible)

    def complete(self, xi: np.ndarray, table: ObjectiveTable) -> ObjectiveTable:
        """Return `table` of designs xi, shape (K, 5), with the margins left out filled in."""
        if not np.any(np.isnan(table.min_margin)):
            return table
        return replace(table, min_margin=evaluate_designs(xi, self.params).min_margin)

    def _margins(self, kin: KinematicTable, columns: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """Return the designs' smallest angle margins; one per (kinematics, alpha) computed."""
        alphas, alpha_index = np.unique(xi[:, 4], return_inverse=True)
        pairs, inverse = np.unique(columns * len(alphas) + alpha_index.reshape(-1),
                                   return_inverse=True)
        column, alpha = pairs // len(alphas), alphas[pairs % len(alphas)]
        limit = np.sin(self.params.criterion.gamma_min)
        smallest = np.empty(len(pairs))
        per_block = max(1, BLOCK_EVALUATIONS // kin.q1.shape[0])
        with np.errstate(invalid='ignore'):
            # criterion.angle_margins' angles, NaN where out of reach, in blocks that stay
            # in a core's cache.
            for start in range(0, len(pairs), per_block):
                block = slice(start, start + per_block)
                base = smallest_abs_sine(kin.q1[:, column[block]] - alpha[block], 0.0)
                elbow = smallest_abs_sine(kin.q12[:, column[block]] - alpha[block],
                                          0.5 * np.pi)
                smallest[block] = np.minimum(base, elbow)
        # Subtracting the limit rounds monotonically, so it can come after the minima:
        # min(a - s, b - s) = min(a, b) - s in floating point too.
        margins = (smallest - limit)[inverse.reshape(-1)]
        return np.where(domain.design_in_domain(xi), margins, np.nan)


def smallest_abs_sine(angles: np.ndarray, phase: float) -> np.ndarray:
    """Return min over axis 0 of |sin(angles)| (phase 0) or |cos(angles)| (phase pi/2).

    Parameters
    ----------
    angles : ndarray, shape (P, C)
        Angles (rad); a column holding NaN gives NaN.
    phase : float
        0 or pi/2.

    Returns
    -------
    ndarray, shape (C,)
        Equal to np.abs(np.sin(angles)).min(axis=0) (or cos), to the bit: |sin| grows with
        the distance of the angle from the nearest zero, so only the angles within
        ZERO_DISTANCE_WINDOW of each column's nearest get their sine computed.
    """
    shifted = angles - phase
    distance = shifted / np.pi
    np.rint(distance, out=distance)
    distance *= np.pi
    np.subtract(shifted, distance, out=distance)
    np.abs(distance, out=distance)
    nearest = distance.min(axis=0)
    point, column = np.nonzero(distance <= nearest + ZERO_DISTANCE_WINDOW)
    trig = np.cos if phase else np.sin
    values = np.abs(trig(angles[point, column]))
    smallest = np.full(angles.shape[1], np.inf)
    np.minimum.at(smallest, column, values)
    return np.where(np.isnan(nearest), np.nan, smallest)
