"""The design criterion over many designs at once, for the grid searches (the hot path).

`grid_values` returns the same J(X, xi) as `criterion.point_values`, `grid_minima` the same
min over the points as `criterion.min_criterion` and `grid_design_values` the same J(xi)
for any aggregate, to the bit, for every criterion of the family (criteria.costs: the
torque bound, worst-case, static, effort, path-peak, path-rms), with an end-effector force,
a payload set and a joint range, at a fraction of the cost, because each piece of work is
done only as often as its inputs change:

- The IGM, the Jacobian J_man, every sine and cosine of the joint angles and, for the path
  criteria, the joint velocities and accelerations along the path depend on the lengths
  L1, L2, L3 and the point (or path sample) only, not on l, alpha or the mass model: one
  `KinematicTable` per kinematic design and point serves all the designs that share those
  lengths (11 of them on the report's grid, 121 on the 5-parameter one). So do J_man^T F
  and the joint-range penalty.
- The masses and lumped coefficients of B(q) and G(q) are computed once per design and
  payload (`DesignTerms`, one per payload of a set); everything else is shared by the
  payloads.
- The angle margins need no trigonometric function per (design, point) pair: for each
  kinematic design and point, interval arithmetic on q1 - alpha and q1 + q2 - alpha over the
  range of alpha of its designs shows whether any margin can come near its limit (within
  SCREEN_PAD_RAD). Only where one can (a few % of the pairs) is the margin computed, exactly
  as point_values computes it; elsewhere both penalties are exactly zero.
- For a minimum over the points (the MIN aggregate), each criterion's last step is first
  replaced by cheap bounds at every pair, and done exactly only at the pairs that can hold
  a design's largest J_pen + J_obj: min_j 1 / t_j = 1 / max_j t_j, and the largest t_j is
  among the pairs whose upper bound reaches the largest lower bound of the design. The
  torque bound, static and the path criteria take ||.|| = hypot(a, b) as sqrt(a^2 + b^2)
  (within 2 ulp of hypot, the pairs kept within MINIMUM_WINDOW); worst-case and effort bound
  their secular equation above and below in closed form (`_worst_case_bounds`), which
  leaves some 1-2 pairs of 45 per design to solve.

What decides a value is computed per (design, point) pair by costs.point_cost itself, on
the pairs' own kinematics and coefficients (the same numbers as point_values', gathered
from the tables), then J = 1 / (J_pen + J_obj) and the aggregate as point_values and
criterion.aggregate_totals do: IEEE arithmetic rounds every intermediate alike and the
values are equal to the bit, unreachable points, singular configurations, violated angle
limits and designs that cannot be assembled included (the tests check it on random
designs). Where J = 0 whatever the numbers (unreachable or singular points, designs that
cannot be assembled) the inputs are NaN, so that J_pen + J_obj is not finite exactly there.
Arrays are laid out points x designs, so that every operation runs over one contiguous row
of designs, in blocks of BLOCK_EVALUATIONS pairs that stay in a core's cache; the caller
bounds the memory by the number of designs it asks for at a time.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import functools
import math
from types import SimpleNamespace
from typing import Any, Callable, cast, Iterator

import numpy as np

from .costs import point_cost
from .criterion import aggregate_totals, range_margins
from .sites import rest_sites, Sites
from ..errors import InputError, ParameterError
from ..model import domain
from ..model.criterion_settings import Aggregate, CriterionName, CriterionSettings
from ..model.dynamics import ArmModel, build_model
from ..model.kinematics import Branch, igm
from ..model.params import MassModel
from ..validation import as_vectors

# An angle within this of a limit gets its margin computed exactly (rad); it dwarfs the
# rounding of q1 - alpha and of the interval bounds (about 1e-15 rad).
SCREEN_PAD_RAD = 1e-9
# Relative window of the candidates for a design's largest J_pen + J_obj where it is
# estimated with sqrt(a^2 + b^2) for hypot: good to 2 ulp, the sums after it to 3 more.
MINIMUM_WINDOW = 1e-12
# Relative widening of worst-case's bounds: it covers their rounding (at most about 5e-7
# relative, see _worst_case_bounds) and the bisection's error in the exact value (1e-12).
BOUND_PAD = 1e-5
# The closed-form lower bound along the first singular direction is used where
# sigma_1^2 - sigma_2^2 is at least this share of sigma_1^2 + sigma_2^2 (its rounding
# grows as the two meet; there the other bound is tight).
SPLIT_SHARE = 1e-2
# (point, design) pairs computed together: the dozen arrays of a block stay in a core's
# cache, and each stays below glibc's threshold for mmap (128 KiB), which a Dask worker's
# threads would otherwise pay in page faults.
BLOCK_EVALUATIONS = 14000
# The index of every design of a DesignTerms.
EVERY_DESIGN = slice(None)


@dataclass(frozen=True)
class KinematicTable:
    """What the criterion needs of the IGM at every (point, kinematic design), shape (P, U).

    Where the point is out of reach or J_man singular, J = 0 whatever the design: there
    `det`, `c1` and `c12` are NaN (and out of reach every angle too).

    Attributes
    ----------
    q1, q2, q12 : ndarray
        q1, q2 and q1 + q2 on the report's IGM branch (rad).
    s1, c1, s12, c12 : ndarray
        sin q1, cos q1, sin(q1 + q2), cos(q1 + q2).
    cos_q2, sin_q2 : ndarray
        cos q2 and sin q2, for the inertia entries B11, B12 and C(q, qd) qd.
    det : ndarray
        det J_man = L1 L2 sin q2 (m^2).
    j11, j12, j21, j22 : ndarray
        The entries of J_man (m/rad).
    l1, l2 : ndarray, shape (1, U)
        L1 and L2 (m).
    qdd1, qdd2, vel_a, vel_b : ndarray or None
        Along a path: the joint accelerations (rad/s^2) and the factors 2 qd1 qd2 + qd2^2 and
        qd1^2 of C(q, qd) qd (rad^2/s^2), as costs.path_torques computes them; else None.
    sites : Sites
        The P sites (not sliced by `columns`).
    """

    q1: np.ndarray
    q2: np.ndarray
    q12: np.ndarray
    s1: np.ndarray
    c1: np.ndarray
    s12: np.ndarray
    c12: np.ndarray
    cos_q2: np.ndarray
    sin_q2: np.ndarray
    det: np.ndarray
    j11: np.ndarray
    j12: np.ndarray
    j21: np.ndarray
    j22: np.ndarray
    l1: np.ndarray
    l2: np.ndarray
    sites: Sites
    qdd1: np.ndarray | None = None
    qdd2: np.ndarray | None = None
    vel_a: np.ndarray | None = None
    vel_b: np.ndarray | None = None

    @property
    def usable(self) -> np.ndarray:
        """Where the point is reachable and J_man regular, shape (P, U)."""
        return ~np.isnan(self.det)

    def columns(self, start: int, stop: int) -> KinematicTable:
        """Return the table of kinematic designs start .. stop - 1 (views)."""
        return KinematicTable(**{
            field.name: getattr(self, field.name) if field.name == 'sites'
            or getattr(self, field.name) is None else getattr(self, field.name)[:, start:stop]
            for field in fields(self)})

    def pairs(self, point: np.ndarray, column: np.ndarray) -> SimpleNamespace:
        """Return what costs.kinematic_terms gives, at the given points and columns."""
        return self.terms(lambda table: table[point, column], lambda row: row[0, column])

    def terms(self, take: Callable[[np.ndarray], np.ndarray],
              take_lengths: Callable[[np.ndarray], np.ndarray]) -> SimpleNamespace:
        """Return what costs.kinematic_terms gives, at the pairs take(table) picks.

        take_lengths picks the same pairs' L1 and L2 from rows of shape (1, U).
        """
        kin = SimpleNamespace(
            L1=take_lengths(self.l1), L2=take_lengths(self.l2),
            **{name: take(getattr(self, name))
               for name in ('q1', 'q2', 's1', 'c1', 's12', 'c12', 'det', 'j11', 'j12',
                            'j21', 'j22')})
        # Singular or out of reach: the torque measure is infinite (NaN out of reach).
        kin.singular = np.isnan(kin.det)
        return kin


def kinematic_table(lengths: Any, points: Any) -> KinematicTable:
    """Solve the IGM, its trigonometry and a path's joint motion at every pair.

    Parameters
    ----------
    lengths : array-like, shape (U, 3)
        [L1 L2 L3] of each kinematic design (m).
    points : Sites or array-like, shape (P, 2)
        The criterion's sites, or workspace points X at rest (m, F0).

    Returns
    -------
    KinematicTable
        Arrays of shape (P, U).
    """
    sites = points if isinstance(points, Sites) else rest_sites(points)
    lengths = as_vectors('lengths', lengths, 3).reshape(-1, 3)
    positions = as_vectors('points', sites.positions, 2).reshape(-1, 2)
    L1, L2 = lengths[:, 0], lengths[:, 1]
    # igm reads only L1, L2, L3 of a design: l and alpha are filler here.
    xi = np.concatenate([lengths, np.ones((len(lengths), 1)), np.zeros((len(lengths), 1))],
                        axis=1)
    solution = igm(positions[:, None, :], xi[None, :, :], Branch.REPORT)
    q1, q2 = solution.q_active[..., 0], solution.q_active[..., 1]
    with np.errstate(invalid='ignore'):
        # The expressions of costs.kinematic_terms, operation for operation.
        q12 = q1 + q2
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        sin_q2 = np.sin(q2)
        det = L1 * L2 * sin_q2
        # The IIK's test of singularity: there the torque measure is infinite, J = 0. The
        # cosines of G too, so that static's bounds (no det in them) are NaN there.
        singular = domain.singular(q2)
        det[singular] = np.nan
        c1[singular] = np.nan
        c12[singular] = np.nan
        table = KinematicTable(
            q1=q1, q2=q2, q12=q12, s1=s1, c1=c1, s12=s12, c12=c12, cos_q2=np.cos(q2),
            sin_q2=sin_q2, det=det, j11=-L1 * s1 - L2 * s12, j12=-L2 * s12,
            j21=L1 * c1 + L2 * c12, j22=L2 * c12, l1=L1[None, :], l2=L2[None, :],
            sites=replace(sites, positions=positions))
    if sites.velocities is None or sites.accelerations is None:
        return table
    qdd1, qdd2, vel_a, vel_b = _joint_motion(table, sites.velocities, sites.accelerations)
    return replace(table, qdd1=qdd1, qdd2=qdd2, vel_a=vel_a, vel_b=vel_b)


def _joint_motion(kin: KinematicTable, velocities: np.ndarray,
                  accelerations: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return qdd1, qdd2, vel_a, vel_b of a path (costs.path_torques' expressions)."""
    xd, yd = velocities[:, 0, None], velocities[:, 1, None]
    xdd, ydd = accelerations[:, 0, None], accelerations[:, 1, None]
    det, L1, L2 = kin.det, kin.l1, kin.l2
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        qd1 = (kin.j22 * xd - kin.j12 * yd) / det
        qd2 = (-kin.j21 * xd + kin.j11 * yd) / det
        w1, w12 = qd1, qd1 + qd2
        r1 = xdd - ((-L1 * kin.c1 * w1 - L2 * kin.c12 * w12) * qd1
                    + (-L2 * kin.c12 * w12) * qd2)
        r2 = ydd - ((-L1 * kin.s1 * w1 - L2 * kin.s12 * w12) * qd1
                    + (-L2 * kin.s12 * w12) * qd2)
        return ((kin.j22 * r1 - kin.j12 * r2) / det, (-kin.j21 * r1 + kin.j11 * r2) / det,
                2.0 * qd1 * qd2 + qd2 ** 2, qd1 ** 2)


@dataclass(frozen=True)
class DesignTerms:
    """What the criterion needs of each design besides its kinematics, shape (K,).

    The coefficients of a design outside the physical domain (domain.design_in_domain: one
    that cannot be assembled) are NaN: J = 0 there.

    Attributes
    ----------
    alpha : ndarray
        alpha (rad).
    k0, k1, k2, g1, g2 : ndarray
        The lumped coefficients of B(q) and G(q) (dynamics.ArmModel).
    """

    alpha: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    g1: np.ndarray
    g2: np.ndarray

    def rows(self, index: Any) -> DesignTerms:
        """Return the terms of the designs `index` (a slice: views)."""
        return DesignTerms(**{name: value[index] for name, value in vars(self).items()})

    def model(self, index: Any = EVERY_DESIGN) -> ArmModel:
        """Return the coefficients of designs `index` as costs.point_cost reads them."""
        return cast(ArmModel, SimpleNamespace(
            **{name: getattr(self, name)[index] for name in ('k0', 'k1', 'k2', 'g1', 'g2')}))


def design_terms(xi: Any, mass_model: MassModel) -> DesignTerms:
    """Return the DesignTerms of designs xi [L1 L2 L3 l alpha], shape (K, 5)."""
    xi = as_vectors('xi', xi, 5).reshape(-1, 5)
    coef = build_model(xi, mass_model)
    apart = ~domain.design_in_domain(xi)

    def poisoned(value: Any) -> np.ndarray:
        value = np.array(value, dtype=float)
        value[apart] = np.nan
        return value

    return DesignTerms(alpha=xi[:, 4], k0=poisoned(coef.k0), k1=poisoned(coef.k1),
                       k2=poisoned(coef.k2), g1=poisoned(coef.g1), g2=poisoned(coef.g2))


def payload_models(mass_model: MassModel, settings: CriterionSettings) -> list[MassModel]:
    """Return the mass model of each payload the criterion covers (point_values' order)."""
    return [mass_model if payload == mass_model.M else replace(mass_model, M=payload)
            for payload in settings.payload_masses(mass_model)]


@dataclass(frozen=True)
class _Penalties:
    """J_pen at the (point, design) pairs where it may be nonzero, ordered by design, point."""

    point: np.ndarray
    design: np.ndarray
    value: np.ndarray

    def rows(self, start: int, stop: int) -> _Penalties | None:
        """Return those of designs start .. stop - 1, counted from start; None if none."""
        low, high = np.searchsorted(self.design, [start, stop])
        if low == high:
            return None
        return _Penalties(self.point[low:high], self.design[low:high] - start,
                          self.value[low:high])

    def at(self, point: np.ndarray, design: np.ndarray,
           n_points: int) -> tuple[np.ndarray, np.ndarray]:
        """Return J_pen at the pairs (point, design) where held, and where it is held."""
        keys = self.design * n_points + self.point
        wanted = design * n_points + point
        where = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
        return self.value[where], keys[where] == wanted

    def add_to(self, total: np.ndarray) -> None:
        """Add J_pen to a block's J_obj, shape (P, K), as point_values adds them."""
        where = (self.point, self.design)
        total[where] = self.value + total[where]


def grid_values(xi: Any, points: Any, mass_model: MassModel, settings: CriterionSettings,
                group: Any = None) -> np.ndarray:
    """Return J at every (design, point) pair, designs sharing their kinematics.

    Parameters
    ----------
    xi : array-like, shape (K, 5)
        Designs [L1 L2 L3 l alpha] (m, rad).
    points : Sites or array-like, shape (P, 2)
        The criterion's sites (criterion_sites), or workspace points X at rest (m, F0)
        for the workspace criteria.
    mass_model : MassModel
    settings : CriterionSettings
    group : array-like of int, shape (K,), optional
        Labels, equal for designs with the same L1, L2, L3 (any integers, e.g. a design
        grid's index of the kinematic design); None finds them from xi. Designs in runs of
        equal labels (a grid's order) are the fastest.

    Returns
    -------
    ndarray, shape (K, P)
        J (1/(N m)), equal to point_values(points, xi[:, None, :], ...).J.
    """
    kin, inverse, terms = _prepare(xi, points, mass_model, settings, group)
    return table_values(kin, inverse, terms, settings)


def grid_minima(xi: Any, points: Any, mass_model: MassModel, settings: CriterionSettings,
                group: Any = None) -> np.ndarray:
    """Return the smallest J over the points of each design, shape (K,).

    Parameters are those of `grid_values`; the result equals
    criterion.min_criterion(xi, mass_model, settings, points) under the MIN aggregate
    (the smallest J of point_values whatever the aggregate), to the bit.
    """
    kin, inverse, terms = _prepare(xi, points, mass_model, settings, group)
    return table_minima(kin, inverse, terms, settings)


def grid_design_values(xi: Any, points: Any, mass_model: MassModel,
                       settings: CriterionSettings, group: Any = None) -> np.ndarray:
    """Return each design's criterion J(xi) under the criterion's aggregate, shape (K,).

    Parameters are those of `grid_values`; the result equals
    criterion.min_criterion(xi, mass_model, settings, points), to the bit.
    """
    kin, inverse, terms = _prepare(xi, points, mass_model, settings, group)
    return table_design_values(kin, inverse, terms, settings)


def table_values(kin: KinematicTable, inverse: np.ndarray, terms: Any,
                 settings: CriterionSettings) -> np.ndarray:
    """Return J at every (design, point) pair from the parts, shape (K, P).

    Parameters
    ----------
    kin : KinematicTable
        Of shape (P, U): the points and the distinct kinematic designs.
    inverse : ndarray of int, shape (K,)
        The kinematic design (column of `kin`) of each design.
    terms : DesignTerms, or a sequence of them
        Of shape (K,), one per payload of the criterion (a payload set).
    settings : CriterionSettings
    """
    values = np.empty((len(inverse), kin.q1.shape[0]))
    for rows, costs, penalties in _exact_blocks(kin, inverse, _payloads(terms), settings):
        total = costs[0] if len(costs) == 1 else np.maximum.reduce(costs)
        if penalties is not None:
            penalties.add_to(total)
        with np.errstate(invalid='ignore'):
            usable = np.isfinite(total)
        values[rows] = np.divide(1.0, total, out=np.zeros(total.shape), where=usable).T
    return values


def table_design_values(kin: KinematicTable, inverse: np.ndarray, terms: Any,
                        settings: CriterionSettings) -> np.ndarray:
    """Return each design's criterion J(xi) from the parts, shape (K,).

    Parameters are those of `table_values`: the MIN aggregate is `table_minima`; MEAN and
    RMS need every pair's J_pen + J_obj, per payload.
    """
    aggregate = settings.criterion_aggregate
    if aggregate is Aggregate.MIN:
        return table_minima(kin, inverse, terms, settings)
    values = np.empty(len(inverse))
    for rows, costs, penalties in _exact_blocks(kin, inverse, _payloads(terms), settings):
        for cost in costs:
            if penalties is not None:
                penalties.add_to(cost)
        # Designs x points in C order, as point_values lays them out: the same sums of the
        # mean, in the same order.
        totals = np.empty((len(costs),) + costs[0].T.shape)
        for payload, cost in enumerate(costs):
            totals[payload] = cost.T
        with np.errstate(invalid='ignore'):
            totals[~np.isfinite(totals)] = np.inf
        values[rows] = aggregate_totals(totals, aggregate)
    return values


def table_minima(kin: KinematicTable, inverse: np.ndarray, terms: Any,
                 settings: CriterionSettings) -> np.ndarray:
    """Return min over the points of J for each design from the parts, shape (K,).

    Parameters are those of `table_values`.
    """
    payloads = _payloads(terms)
    penalties = _penalties(kin, inverse, payloads[0].alpha, settings)
    n_points = kin.q1.shape[0]
    whole = np.zeros(len(inverse), dtype=bool)
    found_points, found_designs = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    for rows, upper, floor in _bound_blocks(kin, inverse, payloads, penalties, settings):
        with np.errstate(invalid='ignore'):
            # The floor is NaN or inf where some pair is: there J = 0 is the minimum.
            whole[rows] = np.isfinite(floor)
            near = upper >= floor
        point, design = np.divmod(np.flatnonzero(near), upper.shape[1])
        found_points.append(point)
        found_designs.append(design + rows.start)
    point, design = np.concatenate(found_points), np.concatenate(found_designs)
    exact = _exact_at(kin, inverse, payloads, settings, point, design)
    if penalties is not None and len(point):
        penalty, held = penalties.at(point, design, n_points)
        exact[held] = penalty[held] + exact[held]
    worst = np.full(len(inverse), -math.inf)
    np.maximum.at(worst, design, exact)
    minima = np.zeros(len(inverse))
    with np.errstate(invalid='ignore'):
        np.divide(1.0, worst, out=minima, where=whole & np.isfinite(worst))
    return minima


def penalised(kin: KinematicTable, inverse: np.ndarray, terms: Any,
              settings: CriterionSettings) -> np.ndarray:
    """Return where a design's J_pen is nonzero at some usable point, shape (K,) of bool.

    Parameters are those of `table_values`. The same screen and arithmetic as the minima
    (J_pen is exactly zero wherever the screen clears a pair): with every point usable
    (J > 0 throughout) a design is feasible exactly where this is False.
    """
    found = np.zeros(len(inverse), dtype=bool)
    penalties = _penalties(kin, inverse, _payloads(terms)[0].alpha, settings)
    if penalties is not None:
        found[penalties.design[penalties.value > 0.0]] = True
    return found


def _payloads(terms: Any) -> list[DesignTerms]:
    payloads = [terms] if isinstance(terms, DesignTerms) else list(terms)
    if not payloads:
        raise ParameterError('no payload: give the DesignTerms of at least one')
    return payloads


def _prepare(xi: Any, points: Any, mass_model: MassModel, settings: CriterionSettings,
             group: Any) -> tuple[KinematicTable, np.ndarray, list[DesignTerms]]:
    """Return the KinematicTable of the distinct kinematics, each design's column, terms."""
    xi = as_vectors('xi', xi, 5).reshape(-1, 5)
    if settings.name.on_path and not (isinstance(points, Sites) and points.on_path):
        raise ParameterError(f'the {settings.name.value} criterion needs the samples of its '
                             'path (criterion_sites), not points at rest')
    if group is None:
        _, first, inverse = np.unique(xi[:, :3], axis=0, return_index=True,
                                      return_inverse=True)
    else:
        group = np.asarray(group).reshape(-1)
        if group.shape != (len(xi),):
            raise InputError(f'group must have shape ({len(xi)},), got {group.shape}')
        _, first, inverse = np.unique(group, return_index=True, return_inverse=True)
    return (kinematic_table(xi[first, :3], points), inverse.reshape(-1),
            [design_terms(xi, model) for model in payload_models(mass_model, settings)])


_Block = tuple[slice, KinematicTable, np.ndarray]


def _blocks(kin: KinematicTable, inverse: np.ndarray) -> Iterator[_Block]:
    """Yield (design slice, its kinematics, their columns) in blocks of BLOCK_EVALUATIONS."""
    per_block = max(1, BLOCK_EVALUATIONS // kin.q1.shape[0])
    for start in range(0, len(inverse), per_block):
        rows = slice(start, min(start + per_block, len(inverse)))
        columns = inverse[rows]
        first, last = int(columns.min()), int(columns.max())
        yield rows, kin.columns(first, last + 1), columns - first


def _exact_blocks(kin: KinematicTable, inverse: np.ndarray, payloads: list[DesignTerms],
                  settings: CriterionSettings) -> Iterator[tuple[slice, list[np.ndarray],
                                                                 _Penalties | None]]:
    """Yield (design slice, J_obj per payload at its pairs (P, K), their J_pen)."""
    penalties = _penalties(kin, inverse, payloads[0].alpha, settings)
    for rows, block, columns in _blocks(kin, inverse):
        spread = _spreader(columns)
        with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
            if settings.name.on_path:
                # The table's joint motion serves every design of its kinematics.
                shared = _Shared(block, spread, settings)
                costs = [np.hypot(*_path_torques(shared, terms.rows(rows)))
                         for terms in payloads]
            else:
                pairs = block.terms(spread, spread)
                costs = [np.array(point_cost(pairs, terms.model(rows), settings), dtype=float)
                         for terms in payloads]
        yield rows, costs, None if penalties is None else penalties.rows(rows.start, rows.stop)


def _exact_at(kin: KinematicTable, inverse: np.ndarray, payloads: list[DesignTerms],
              settings: CriterionSettings, point: np.ndarray,
              design: np.ndarray) -> np.ndarray:
    """Return J_obj at the pairs (point, design), shape (n,): point_values' own numbers."""
    pairs = kin.pairs(point, inverse[design])
    sites = _site_pairs(kin.sites, point)
    costs = [point_cost(pairs, terms.model(design), settings, sites) for terms in payloads]
    return np.array(costs[0] if len(costs) == 1 else np.maximum.reduce(costs), dtype=float)


def _site_pairs(sites: Sites, point: np.ndarray) -> Sites | None:
    """Return the sites of the pairs' points (shape of `point`), or None at rest."""
    if sites.velocities is None or sites.accelerations is None:
        return None
    return Sites(sites.positions[point], sites.velocities[point], sites.accelerations[point])


def _bound_blocks(kin: KinematicTable, inverse: np.ndarray, payloads: list[DesignTerms],
                  penalties: _Penalties | None,
                  settings: CriterionSettings) -> Iterator[tuple[slice, np.ndarray, np.ndarray]]:
    """Yield (design slice, upper bound of J_pen + J_obj (P, K), floor (K,)) per block.

    The floor is a lower bound of the design's largest J_pen + J_obj: every pair whose
    upper bound stays below it is not the largest.
    """
    for rows, block, columns in _blocks(kin, inverse):
        shared = _Shared(block, _spreader(columns), settings)
        block_penalties = None if penalties is None else penalties.rows(rows.start, rows.stop)
        with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
            upper, floor = _block_bounds(shared, [terms.rows(rows) for terms in payloads],
                                         block_penalties, settings)
        yield rows, upper, floor


def _block_bounds(shared: _Shared, payloads: list[DesignTerms], penalties: _Penalties | None,
                  settings: CriterionSettings) -> tuple[np.ndarray, np.ndarray]:
    """Return a block's upper bounds of J_pen + J_obj, shape (P, K), and floor, (K,)."""
    bounds = _BOUNDS[settings.name]
    upper, lower = bounds(shared, payloads[0], settings)
    for terms in payloads[1:]:
        # J_obj is the largest over the payloads; so are its bounds.
        high, low = bounds(shared, terms, settings)
        np.maximum(upper, high, out=upper)
        if lower is not None and low is not None:
            np.maximum(lower, low, out=lower)
    if penalties is not None:
        penalties.add_to(upper)
        if lower is not None:
            penalties.add_to(lower)
    if lower is None:
        return upper, np.max(upper, axis=0) * (1.0 - MINIMUM_WINDOW)
    return upper, np.max(lower, axis=0)


class _Shared:
    """The kinematic tables of a block spread to its designs, shape (P, K), each once."""

    def __init__(self, kin: KinematicTable, spread: Callable[[np.ndarray], np.ndarray],
                 settings: CriterionSettings) -> None:
        self.kin, self.spread, self.force = kin, spread, settings.force

    def __getattr__(self, name: str) -> np.ndarray:
        # Spread on first use, then kept (an attribute found is not looked up here again).
        value = self.spread(getattr(self.kin, name))
        setattr(self, name, value)
        return value

    @functools.cached_property
    def force_torques(self) -> tuple[np.ndarray, np.ndarray] | None:
        """J_man^T F at the pairs (N m), or None for F = 0 (costs.static_torques' terms)."""
        fx, fy = self.force
        if fx == 0.0 and fy == 0.0:
            return None
        kin = self.kin
        return (self.spread(kin.j11 * fx + kin.j21 * fy), self.spread(kin.j12 * fx + kin.j22 * fy))


def _static(shared: _Shared, terms: DesignTerms) -> tuple[np.ndarray, np.ndarray]:
    """Return s = G + J_man^T F at the block's pairs (costs.static_torques), (P, K) each."""
    g1 = terms.g1 * shared.c1
    g2 = terms.g2 * shared.c12
    g1 += g2
    force = shared.force_torques
    if force is not None:
        g1 += force[0]
        g2 = g2 + force[1]
    return g1, g2


def _norm_estimate(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return sqrt(a^2 + b^2) (within 2 ulp of hypot(a, b)) in a new array."""
    total = a * a
    total += b * b
    return np.sqrt(total, out=total)


def _inertia_over_jacobian(shared: _Shared, terms: DesignTerms) -> tuple[np.ndarray, ...]:
    """Return the entries of A = B J_man^-1 at the block's pairs (costs' expressions)."""
    k0, k1, k2 = terms.k0, terms.k1, terms.k2
    det, j11, j12, j21, j22 = shared.det, shared.j11, shared.j12, shared.j21, shared.j22
    coupling = k1 * shared.cos_q2
    b11 = k0 + 2.0 * coupling
    b12 = np.add(k2, coupling, out=coupling)
    a11 = b11 * j22
    a11 -= b12 * j21
    a11 /= det
    a12 = b12 * j11
    a12 -= b11 * j12
    a12 /= det
    a21 = b12 * j22
    a21 -= k2 * j21
    a21 /= det
    a22 = np.multiply(k2, j11, out=b11)
    a22 -= np.multiply(b12, j12, out=b12)
    a22 /= det
    return a11, a12, a21, a22


def _singular_values_sq(a11: np.ndarray, a12: np.ndarray, a21: np.ndarray,
                        a22: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (sigma_1^2 + sigma_2^2, sigma_1^2 - sigma_2^2) of the 2 x 2 A (new arrays)."""
    frobenius_sq = a11 * a11
    frobenius_sq += a12 * a12
    frobenius_sq += a21 * a21
    frobenius_sq += a22 * a22
    det_a = a11 * a22
    det_a -= a12 * a21
    # As costs.largest_singular_value: sqrt(max(frobenius^2 - 4 det^2, 0)).
    split = np.multiply(det_a, det_a, out=det_a)
    split *= 4.0
    np.subtract(frobenius_sq * frobenius_sq, split, out=split)
    np.maximum(split, 0.0, out=split)
    return frobenius_sq, np.sqrt(split, out=split)


def _torque_bound_bounds(shared: _Shared, terms: DesignTerms,
                         settings: CriterionSettings) -> tuple[np.ndarray, None]:
    """Return sigma_max(A) a_nom + ||s|| with ||s|| as sqrt(s1^2 + s2^2): an estimate."""
    frobenius_sq, split = _singular_values_sq(*_inertia_over_jacobian(shared, terms))
    sigma = np.add(frobenius_sq, split, out=frobenius_sq)
    sigma *= 0.5
    np.sqrt(sigma, out=sigma)
    if settings.a_nom != 1.0:
        sigma *= settings.a_nom
    sigma += _norm_estimate(*_static(shared, terms))
    return sigma, None


def _static_bounds(shared: _Shared, terms: DesignTerms,
                   settings: CriterionSettings) -> tuple[np.ndarray, None]:
    """Return ||s|| as sqrt(s1^2 + s2^2): an estimate."""
    return _norm_estimate(*_static(shared, terms)), None


def _worst_case_bounds(shared: _Shared, terms: DesignTerms,
                       settings: CriterionSettings) -> tuple[np.ndarray, np.ndarray]:
    """Return bounds above and below of max over ||u|| = 1 of ||C u + s||^2, C = a_nom A.

    With C = U diag(sigma_1, sigma_2) V^T and s'_i = U_i . s (worst_case's notation),
    ||C u + s||^2 = ||C u||^2 + 2 (C^T s) . u + ||s||^2, and ||C^T s||^2 = sigma_1^2 s'_1^2 +
    sigma_2^2 s'_2^2. Above: sigma_1^2 + ||s||^2 + 2 ||C^T s||. Below, the value at two
    directions: u along C^T s gives at least sigma_2^2 + ||s||^2 + 2 ||C^T s||, and u = +-V_1
    (the sign of s'_1) gives sigma_1^2 + ||s||^2 + 2 sigma_1 |s'_1|, with s'_1^2 =
    (||C^T s||^2 - sigma_2^2 ||s||^2) / (sigma_1^2 - sigma_2^2); the first is tight where
    the singular values meet, the second where they differ, and it is used only where
    sigma_1^2 - sigma_2^2 >= SPLIT_SHARE (sigma_1^2 + sigma_2^2): there the rounding of s'_1^2
    stays below about 1e-13 ||s||^2, that of the bound below 5e-7 of it.
    """
    a11, a12, a21, a22 = _inertia_over_jacobian(shared, terms)
    s1, s2 = _static(shared, terms)
    # ||C^T s||^2 / a_nom^2.
    t1 = a11 * s1
    t1 += a21 * s2
    t2 = a12 * s1
    t2 += a22 * s2
    transposed_sq = np.multiply(t1, t1, out=t1)
    transposed_sq += np.multiply(t2, t2, out=t2)
    frobenius_sq, split = _singular_values_sq(a11, a12, a21, a22)
    del a11, a12, a21, a22, t2
    if settings.a_nom != 1.0:
        scale = settings.a_nom * settings.a_nom
        for array in (frobenius_sq, split, transposed_sq):
            array *= scale
    apart = split >= SPLIT_SHARE * frobenius_sq
    transposed = np.sqrt(transposed_sq)
    static_sq = s1 * s1
    static_sq += np.multiply(s2, s2, out=s2)
    sigma1_sq = frobenius_sq + split
    sigma1_sq *= 0.5
    sigma2_sq = np.subtract(frobenius_sq, split, out=frobenius_sq)
    sigma2_sq *= 0.5
    base = sigma1_sq + static_sq
    transposed *= 2.0
    upper = base + transposed
    # Below, along C^T s.
    lower = sigma2_sq + static_sq
    lower += transposed
    # Below, along V_1, where the singular values are apart.
    first_sq = np.multiply(sigma2_sq, static_sq, out=sigma2_sq)
    np.subtract(transposed_sq, first_sq, out=first_sq)
    first_sq /= split
    np.clip(first_sq, 0.0, static_sq, out=first_sq)
    along = np.sqrt(first_sq, out=first_sq)
    along *= np.sqrt(sigma1_sq, out=sigma1_sq)
    along *= 2.0
    along += base
    np.maximum(lower, along, out=lower, where=apart)
    np.sqrt(upper, out=upper)
    np.sqrt(lower, out=lower)
    upper *= 1.0 + BOUND_PAD
    lower *= 1.0 - BOUND_PAD
    return upper, lower


def _effort_bounds(shared: _Shared, terms: DesignTerms,
                   settings: CriterionSettings) -> tuple[np.ndarray, np.ndarray]:
    """Return the squares of _worst_case_bounds (effort is worst-case's square)."""
    upper, lower = _worst_case_bounds(shared, terms, settings)
    return np.square(upper, out=upper), np.square(lower, out=lower)


def _path_bounds(shared: _Shared, terms: DesignTerms,
                 settings: CriterionSettings) -> tuple[np.ndarray, None]:
    """Return ||tau|| along the path with sqrt(tau1^2 + tau2^2): an estimate."""
    return _norm_estimate(*_path_torques(shared, terms)), None


def _path_torques(shared: _Shared, terms: DesignTerms) -> tuple[np.ndarray, np.ndarray]:
    """Return tau = B qdd + C qd + G + J_man^T F at the block's path samples, (P, K) each.

    costs.path_torques' sum, operation for operation, from the table's joint motion (the
    same numbers as there): the same bits.
    """
    k0, k1, k2 = terms.k0, terms.k1, terms.k2
    qdd1, qdd2 = shared.qdd1, shared.qdd2
    coupling = k1 * shared.cos_q2
    b11 = k0 + 2.0 * coupling
    b12 = np.add(k2, coupling, out=coupling)
    h = k1 * shared.sin_q2
    g1, g2 = _gravity(shared, terms)
    tau1 = np.multiply(b11, qdd1, out=b11)
    tau1 += b12 * qdd2
    # + (-h) (2 qd1 qd2 + qd2^2): the same IEEE result.
    tau1 -= h * shared.vel_a
    tau1 += g1
    tau2 = np.multiply(b12, qdd1, out=b12)
    tau2 += k2 * qdd2
    h *= shared.vel_b
    tau2 += h
    tau2 += g2
    force = shared.force_torques
    if force is not None:
        tau1 += force[0]
        tau2 += force[1]
    return tau1, tau2


def _gravity(shared: _Shared, terms: DesignTerms) -> tuple[np.ndarray, np.ndarray]:
    """Return G at the block's pairs (dynamics.gravity_entries), (P, K) each."""
    g2 = terms.g2 * shared.c12
    g1 = terms.g1 * shared.c1
    g1 += g2
    return g1, g2


_BOUNDS = {
    CriterionName.TORQUE_BOUND: _torque_bound_bounds,
    CriterionName.STATIC: _static_bounds,
    CriterionName.WORST_CASE: _worst_case_bounds,
    CriterionName.EFFORT: _effort_bounds,
    CriterionName.PATH_PEAK: _path_bounds,
    CriterionName.PATH_RMS: _path_bounds,
}


def _spreader(inverse: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Return f(table) = table[:, inverse]: the rows of designs of a (P, U) table."""
    # One contiguous row of designs per point: every operation of a block is a plain loop.
    if _in_runs(inverse):
        # Designs in runs of equal kinematics (a grid's order): repeating is cheaper.
        counts = np.bincount(inverse, minlength=inverse[-1] + 1)
        return lambda table: np.repeat(table, counts, axis=1)
    return lambda table: np.take(table, inverse, axis=1)


def _penalties(kin: KinematicTable, inverse: np.ndarray, alpha: np.ndarray,
               settings: CriterionSettings) -> _Penalties | None:
    """Return the _Penalties of all the designs, or None where J_pen is zero throughout.

    J_pen = K2 max(0, -margin2) + K3 max(0, -margin3) is zero wherever both margins are
    non-negative: where |sin(q1 - alpha)| and |cos(q1 + q2 - alpha)| stay at least
    sin(gamma_min), i.e. q1 - alpha and q1 + q2 - alpha + pi/2 stay at least gamma_min away
    from every multiple of pi. That is decided per (point, kinematic design), over the
    range of alpha of its designs; the margins are computed only where it fails. A joint
    range's penalty depends on q only: it is computed per (point, kinematic design) and
    added where positive, as point_values adds it.
    """
    if not len(inverse):
        return None
    alpha_low, alpha_high = _ranges(alpha, inverse, kin.q1.shape[1])
    gamma = settings.gamma_min + SCREEN_PAD_RAD
    with np.errstate(invalid='ignore'):
        clear = (_clear_of_multiples_of_pi(kin.q1 - alpha_high, kin.q1 - alpha_low, gamma)
                 & _clear_of_multiples_of_pi(kin.q12 + (0.5 * math.pi - alpha_high),
                                             kin.q12 + (0.5 * math.pi - alpha_low), gamma))
        joint_range = _joint_range_penalty(kin, settings)
        if joint_range is not None:
            clear &= ~(joint_range > 0.0)
    # Where J = 0 anyway (unusable points) the penalty does not matter.
    suspect = ~clear & kin.usable
    if not suspect.any():
        return None
    # Ordered by design, then point.
    design, point = np.divmod(np.flatnonzero(_spreader(inverse)(suspect).T),
                              kin.q1.shape[0])
    pair = point * kin.q1.shape[1] + inverse[design]
    # criterion._margins and the penalty of point_values, exactly.
    limit = np.sin(settings.gamma_min)
    margin2 = np.abs(np.sin(kin.q1.ravel()[pair] - alpha[design])) - limit
    margin3 = np.abs(np.cos(kin.q12.ravel()[pair] - alpha[design])) - limit
    value = (settings.K2 * np.maximum(0.0, -margin2)
             + settings.K3 * np.maximum(0.0, -margin3))
    if joint_range is not None:
        value = value + joint_range.ravel()[pair]
    return _Penalties(point=point, design=design, value=value)


def _joint_range_penalty(kin: KinematicTable, settings: CriterionSettings) -> np.ndarray | None:
    """Return K_q sum_i max(0, -range margin_i) per (point, kinematic design), or None."""
    joint_range = settings.joint_range
    if joint_range is None:
        return None
    range1, range2 = range_margins(np.stack([kin.q1, kin.q2], axis=-1), joint_range)
    return joint_range.K_q * (np.maximum(0.0, -range1) + np.maximum(0.0, -range2))


def _ranges(values: np.ndarray, inverse: np.ndarray,
            size: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the smallest and largest of `values` by label `inverse`, each shape (size,)."""
    low, high = np.full(size, math.inf), np.full(size, -math.inf)
    if _in_runs(inverse):
        starts = np.flatnonzero(np.diff(inverse, prepend=-1))
        low[inverse[starts]] = np.minimum.reduceat(values, starts)
        high[inverse[starts]] = np.maximum.reduceat(values, starts)
    else:
        np.minimum.at(low, inverse, values)
        np.maximum.at(high, inverse, values)
    return low, high


def _in_runs(inverse: np.ndarray) -> bool:
    return bool(np.all(inverse[1:] >= inverse[:-1]))


def _clear_of_multiples_of_pi(low: np.ndarray, high: np.ndarray,
                              gamma: float) -> np.ndarray:
    """Return where every angle of [low, high] is at least gamma from all k pi (rad)."""
    # The multiple of pi at or below low - gamma; the next one must lie beyond high + gamma.
    below = np.floor((low - gamma) / math.pi) * math.pi
    return (low - gamma >= below) & (high + gamma <= below + math.pi)
