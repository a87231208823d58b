"""The design criterion over many designs at once, for the grid searches (the hot path).

`grid_values` returns the same J(X, xi) as `criterion.point_values`, and `grid_minima` the
same min over the points as `criterion.min_criterion`, to the bit, at a fraction of the
cost, because each piece of work is done only as often as its inputs change:

- The IGM, the Jacobian J_man and every sine and cosine of the joint angles depend on the
  lengths L1, L2, L3 and the point only, not on l, alpha or the mass model: one
  `KinematicTable` per kinematic design and point serves all the designs that share those
  lengths (11 of them on the report's grid, 121 on the 5-parameter one).
- The masses and lumped coefficients of B(q) and G(q) are computed once per design
  (`DesignTerms`), as point_values does.
- The angle margins need no trigonometric function per (design, point) pair: for each
  kinematic design and point, interval arithmetic on q1 - alpha and q1 + q2 - alpha over the
  range of alpha of its designs shows whether any margin can come near its limit (within
  SCREEN_PAD_RAD). Only where one can (a few % of the pairs) is the margin computed, exactly
  as point_values computes it; elsewhere both penalties are exactly zero.
- For a minimum over the points, ||G|| = hypot(a, b), the costliest function of the rest,
  is first taken as sqrt(a^2 + b^2) (within 2 ulp of hypot). Only the points whose value
  comes within MINIMUM_WINDOW of a design's worst are evaluated again with hypot, far more
  than the approximation's error: min_j 1 / t_j = 1 / max_j t_j, and the largest t_j is
  among them.

Whatever is computed per (design, point) pair is point_values' own arithmetic, operation
by operation in the same order (B adj(J_man) / det, its largest singular value, ||G||,
1 / (J_pen + J_obj)), so IEEE arithmetic rounds every intermediate alike and the values
are equal to the bit: unreachable points, singular configurations, violated angle limits
and designs that cannot be assembled included (the tests check it on random designs).
Where J = 0 whatever the numbers (unreachable or singular points, designs that cannot be
assembled) the inputs are NaN, so that J_pen + J_obj is not finite exactly there. Arrays
are laid out points x designs, so that every operation runs over one contiguous row of
designs, in blocks of BLOCK_EVALUATIONS pairs that stay in a core's cache; the caller
bounds the memory by the number of designs it asks for at a time.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable

import numpy as np

from ..errors import InputError
from ..model import domain
from ..model.dynamics import build_model
from ..model.kinematics import Branch, igm
from ..model.params import CriterionSettings, MassModel
from ..validation import as_vectors

# An angle within this of a limit gets its margin computed exactly (rad); it dwarfs the
# rounding of q1 - alpha and of the interval bounds (about 1e-15 rad).
SCREEN_PAD_RAD = 1e-9
# Relative window of the candidates for a design's largest J_pen + J_obj; the
# approximation of hypot is good to 2 ulp, the sums after it to 3 more (about 1e-15).
MINIMUM_WINDOW = 1e-12
# (point, design) pairs computed together: the dozen arrays of a block stay in a core's
# cache, and each stays below glibc's threshold for mmap (128 KiB), which a Dask worker's
# threads would otherwise pay in page faults.
BLOCK_EVALUATIONS = 14000


@dataclass(frozen=True)
class KinematicTable:
    """What the criterion needs of the IGM at every (point, kinematic design), shape (P, U).

    Where the point is out of reach or J_man singular, J = 0 whatever the design: there
    `det` is NaN (and out of reach every angle too).

    Attributes
    ----------
    q1, q12 : ndarray
        q1 and q1 + q2 on the report's IGM branch (rad), for the angle margins.
    c1, c12 : ndarray
        cos q1 and cos(q1 + q2), for G.
    cos_q2 : ndarray
        cos q2, for the inertia entries B11 and B12.
    det : ndarray
        det J_man = L1 L2 sin q2 (m^2).
    j11, j12, j21, j22 : ndarray
        The entries of J_man (m/rad).
    """

    q1: np.ndarray
    q12: np.ndarray
    c1: np.ndarray
    c12: np.ndarray
    cos_q2: np.ndarray
    det: np.ndarray
    j11: np.ndarray
    j12: np.ndarray
    j21: np.ndarray
    j22: np.ndarray

    @property
    def usable(self) -> np.ndarray:
        """Where the point is reachable and J_man regular, shape (P, U)."""
        return ~np.isnan(self.det)

    def columns(self, start: int, stop: int) -> KinematicTable:
        """Return the table of kinematic designs start .. stop - 1 (views)."""
        return KinematicTable(**{name: value[:, start:stop]
                                 for name, value in vars(self).items()})


def kinematic_table(lengths: Any, points: Any) -> KinematicTable:
    """Solve the IGM and its trigonometry at every (point, kinematic design) pair.

    Parameters
    ----------
    lengths : array-like, shape (U, 3)
        [L1 L2 L3] of each kinematic design (m).
    points : array-like, shape (P, 2)
        Workspace points X (m, F0).

    Returns
    -------
    KinematicTable
        Arrays of shape (P, U).
    """
    lengths = as_vectors('lengths', lengths, 3).reshape(-1, 3)
    points = as_vectors('points', points, 2).reshape(-1, 2)
    L1, L2 = lengths[:, 0], lengths[:, 1]
    # igm reads only L1, L2, L3 of a design: l and alpha are filler here.
    xi = np.concatenate([lengths, np.ones((len(lengths), 1)), np.zeros((len(lengths), 1))],
                        axis=1)
    solution = igm(points[:, None, :], xi[None, :, :], Branch.REPORT)
    q1, q2 = solution.q_active[..., 0], solution.q_active[..., 1]
    with np.errstate(invalid='ignore'):
        # The expressions of criterion.torque_bound, operation for operation.
        q12 = q1 + q2
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        sin_q2 = np.sin(q2)
        det = L1 * L2 * sin_q2
        # The IIK's test of singularity: there the torque bound is infinite, J = 0.
        det[domain.singular(q2)] = np.nan
        return KinematicTable(
            q1=q1, q12=q12, c1=c1, c12=c12, cos_q2=np.cos(q2), det=det,
            j11=-L1 * s1 - L2 * s12, j12=-L2 * s12, j21=L1 * c1 + L2 * c12, j22=L2 * c12)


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


@dataclass(frozen=True)
class _Block:
    """J_pen + J_obj at a block of (point, design) pairs, shape (P, K), and its parts."""

    # J_pen + J_obj (with the approximate ||G|| if asked for); not finite where J = 0.
    total: np.ndarray
    sigma: np.ndarray          # sigma_max(B J_man^-1) a_nom
    gravity: tuple[np.ndarray, np.ndarray]   # (a, b): ||G|| = hypot(a, b)
    penalty: _Penalties | None               # J_pen where it may be nonzero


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


def grid_values(xi: Any, points: Any, mass_model: MassModel, settings: CriterionSettings,
                group: Any = None) -> np.ndarray:
    """Return J at every (design, point) pair, designs sharing their kinematics.

    Parameters
    ----------
    xi : array-like, shape (K, 5)
        Designs [L1 L2 L3 l alpha] (m, rad).
    points : array-like, shape (P, 2)
        Workspace points X (m, F0).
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
    kin, inverse, terms = _prepare(xi, points, mass_model, group)
    return table_values(kin, inverse, terms, settings)


def grid_minima(xi: Any, points: Any, mass_model: MassModel, settings: CriterionSettings,
                group: Any = None) -> np.ndarray:
    """Return the smallest J over the points of each design, shape (K,).

    Parameters are those of `grid_values`; the result equals
    criterion.min_criterion(xi, mass_model, settings, points), to the bit.
    """
    kin, inverse, terms = _prepare(xi, points, mass_model, group)
    return table_minima(kin, inverse, terms, settings)


def table_values(kin: KinematicTable, inverse: np.ndarray, terms: DesignTerms,
                 settings: CriterionSettings) -> np.ndarray:
    """Return J at every (design, point) pair from the parts, shape (K, P).

    Parameters
    ----------
    kin : KinematicTable
        Of shape (P, U): the points and the distinct kinematic designs.
    inverse : ndarray of int, shape (K,)
        The kinematic design (column of `kin`) of each design.
    terms : DesignTerms
        Of shape (K,).
    settings : CriterionSettings
    """
    values = np.empty((len(inverse), kin.q1.shape[0]))
    for rows, block in _blocks(kin, inverse, terms, settings, exact_gravity=True):
        with np.errstate(invalid='ignore'):
            usable = np.isfinite(block.total)
        values[rows] = np.divide(1.0, block.total, out=np.zeros(block.total.shape),
                                 where=usable).T
    return values


def table_minima(kin: KinematicTable, inverse: np.ndarray, terms: DesignTerms,
                 settings: CriterionSettings) -> np.ndarray:
    """Return min over the points of J for each design from the parts, shape (K,).

    Parameters are those of `table_values`.
    """
    minima = np.zeros(len(inverse))
    for rows, block in _blocks(kin, inverse, terms, settings, exact_gravity=False):
        minima[rows] = _block_minima(block)
    return minima


def penalised(kin: KinematicTable, inverse: np.ndarray, terms: DesignTerms,
              settings: CriterionSettings) -> np.ndarray:
    """Return where a design's J_pen is nonzero at some usable point, shape (K,) of bool.

    Parameters are those of `table_values`. The same screen and arithmetic as the minima
    (J_pen is exactly zero wherever the screen clears a pair): with every point usable
    (J > 0 throughout) a design is feasible exactly where this is False.
    """
    found = np.zeros(len(inverse), dtype=bool)
    penalties = _penalties(kin, inverse, terms, settings)
    if penalties is not None:
        found[penalties.design[penalties.value > 0.0]] = True
    return found


def _block_minima(block: _Block) -> np.ndarray:
    total = block.total
    with np.errstate(invalid='ignore'):
        # 1 / t rounds monotonically, so min_j 1 / t_j = 1 / max_j t_j; the largest
        # exact t_j is among the candidates near the largest approximate one. The maximum
        # is NaN or inf where some t_j is: there J = 0 is the minimum.
        largest = np.max(total, axis=0)
        whole = np.isfinite(largest)
        near = total >= largest * (1.0 - MINIMUM_WINDOW)
    point, design = np.divmod(np.flatnonzero(near), total.shape[1])
    exact = block.sigma[point, design] + np.hypot(block.gravity[0][point, design],
                                                  block.gravity[1][point, design])
    if block.penalty is not None:
        penalty, held = block.penalty.at(point, design, total.shape[0])
        exact[held] = penalty[held] + exact[held]
    worst = np.full(total.shape[1], -math.inf)
    np.maximum.at(worst, design, exact)
    minima = np.zeros(total.shape[1])
    np.divide(1.0, worst, out=minima, where=whole)
    return minima


def _prepare(xi: Any, points: Any, mass_model: MassModel,
             group: Any) -> tuple[KinematicTable, np.ndarray, DesignTerms]:
    """Return the KinematicTable of the distinct kinematics, each design's column, terms."""
    xi = as_vectors('xi', xi, 5).reshape(-1, 5)
    points = as_vectors('points', points, 2).reshape(-1, 2)
    if group is None:
        _, first, inverse = np.unique(xi[:, :3], axis=0, return_index=True,
                                      return_inverse=True)
    else:
        group = np.asarray(group).reshape(-1)
        if group.shape != (len(xi),):
            raise InputError(f'group must have shape ({len(xi)},), got {group.shape}')
        _, first, inverse = np.unique(group, return_index=True, return_inverse=True)
    return (kinematic_table(xi[first, :3], points), inverse.reshape(-1),
            design_terms(xi, mass_model))


def _blocks(kin: KinematicTable, inverse: np.ndarray, terms: DesignTerms,
            settings: CriterionSettings, exact_gravity: bool) -> Any:
    """Yield (design slice, _Block) over blocks of about BLOCK_EVALUATIONS pairs."""
    penalties = _penalties(kin, inverse, terms, settings)
    per_block = max(1, BLOCK_EVALUATIONS // kin.q1.shape[0])
    for start in range(0, len(inverse), per_block):
        rows = slice(start, start + per_block)
        columns = inverse[rows]
        first, last = int(columns.min()), int(columns.max())
        block_penalties = None if penalties is None else penalties.rows(
            start, start + len(columns))
        yield rows, _totals(kin.columns(first, last + 1), columns - first, terms.rows(rows),
                            block_penalties, settings, exact_gravity)


def _totals(kin: KinematicTable, inverse: np.ndarray, terms: DesignTerms,
            penalties: _Penalties | None, settings: CriterionSettings,
            exact_gravity: bool) -> _Block:
    """Return the _Block of the designs whose kinematic design is kin column inverse[k]."""
    spread = _spreader(inverse)
    k0, k1, k2, g1, g2 = terms.k0, terms.k1, terms.k2, terms.g1, terms.g2
    det, j11, j12, j21, j22 = (spread(kin.det), spread(kin.j11), spread(kin.j12),
                               spread(kin.j21), spread(kin.j22))
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        # B = [[b11 b12] [b12 k2]] (dynamics.inertia_entries).
        coupling = k1 * spread(kin.cos_q2)
        b11 = k0 + 2.0 * coupling
        b12 = np.add(k2, coupling, out=coupling)
        # A = B adj(J_man) / det, the entries of criterion.torque_bound, there written
        # -x * y + z: z - x * y is the same IEEE result.
        a11 = b11 * j22
        a11 -= b12 * j21
        a11 /= det
        a12 = b12 * j11
        a12 -= b11 * j12
        a12 /= det
        a21 = np.multiply(b12, j22, out=j22)
        a21 -= np.multiply(k2, j21, out=j21)
        a21 /= det
        a22 = np.multiply(k2, j11, out=j11)
        a22 -= np.multiply(b12, j12, out=j12)
        a22 /= det
        frobenius_sq = np.multiply(a11, a11, out=b11)
        frobenius_sq += np.multiply(a12, a12, out=det)
        frobenius_sq += np.multiply(a21, a21, out=det)
        frobenius_sq += np.multiply(a22, a22, out=det)
        det_a = np.multiply(a11, a22, out=a11)
        det_a -= np.multiply(a12, a21, out=a12)
        discriminant = np.multiply(det_a, det_a, out=det_a)
        discriminant *= 4.0
        np.subtract(np.multiply(frobenius_sq, frobenius_sq, out=det), discriminant,
                    out=discriminant)
        np.maximum(discriminant, 0.0, out=discriminant)
        np.sqrt(discriminant, out=discriminant)
        sigma = np.add(frobenius_sq, discriminant, out=frobenius_sq)
        sigma *= 0.5
        np.sqrt(sigma, out=sigma)
        if settings.a_nom != 1.0:
            sigma *= settings.a_nom
        # ||G|| = hypot(g1 c1 + g2 c12, g2 c12), as criterion.torque_bound.
        gravity_b = np.multiply(g2, spread(kin.c12), out=a22)
        gravity_a = np.multiply(g1, spread(kin.c1), out=a21)
        gravity_a += gravity_b
        if exact_gravity:
            total = np.hypot(gravity_a, gravity_b, out=discriminant)
        else:
            total = np.multiply(gravity_a, gravity_a, out=discriminant)
            total += np.multiply(gravity_b, gravity_b, out=det)
            np.sqrt(total, out=total)
        total += sigma
        if penalties is not None:
            where = (penalties.point, penalties.design)
            total[where] = penalties.value + total[where]
    return _Block(total=total, sigma=sigma, gravity=(gravity_a, gravity_b), penalty=penalties)


def _spreader(inverse: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Return f(table) = table[:, inverse]: the rows of designs of a (P, U) table."""
    # One contiguous row of designs per point: every operation of _totals is a plain loop.
    if _in_runs(inverse):
        # Designs in runs of equal kinematics (a grid's order): repeating is cheaper.
        counts = np.bincount(inverse, minlength=inverse[-1] + 1)
        return lambda table: np.repeat(table, counts, axis=1)
    return lambda table: np.take(table, inverse, axis=1)


def _penalties(kin: KinematicTable, inverse: np.ndarray, terms: DesignTerms,
               settings: CriterionSettings) -> _Penalties | None:
    """Return the _Penalties of all the designs, or None where J_pen is zero throughout.

    J_pen = K2 max(0, -margin2) + K3 max(0, -margin3) is zero wherever both margins are
    non-negative: where |sin(q1 - alpha)| and |cos(q1 + q2 - alpha)| stay at least
    sin(gamma_min), i.e. q1 - alpha and q1 + q2 - alpha + pi/2 stay at least gamma_min away
    from every multiple of pi. That is decided per (point, kinematic design), over the
    range of alpha of its designs; the margins are computed only where it fails.
    """
    if not len(inverse):
        return None
    alpha_low, alpha_high = _ranges(terms.alpha, inverse, kin.q1.shape[1])
    gamma = settings.gamma_min + SCREEN_PAD_RAD
    with np.errstate(invalid='ignore'):
        clear = (_clear_of_multiples_of_pi(kin.q1 - alpha_high, kin.q1 - alpha_low, gamma)
                 & _clear_of_multiples_of_pi(kin.q12 + (0.5 * math.pi - alpha_high),
                                             kin.q12 + (0.5 * math.pi - alpha_low), gamma))
    # Where J = 0 anyway (unusable points) the penalty does not matter.
    suspect = ~clear & kin.usable
    if not suspect.any():
        return None
    # Ordered by design, then point.
    design, point = np.divmod(np.flatnonzero(_spreader(inverse)(suspect).T),
                              kin.q1.shape[0])
    alpha = terms.alpha[design]
    pair = point * kin.q1.shape[1] + inverse[design]
    # criterion._margins and the penalty of point_values, exactly.
    limit = np.sin(settings.gamma_min)
    margin2 = np.abs(np.sin(kin.q1.ravel()[pair] - alpha)) - limit
    margin3 = np.abs(np.cos(kin.q12.ravel()[pair] - alpha)) - limit
    value = (settings.K2 * np.maximum(0.0, -margin2)
             + settings.K3 * np.maximum(0.0, -margin3))
    return _Penalties(point=point, design=design, value=value)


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
