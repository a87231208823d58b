"""The design criterion of section 5.1: J(X, xi) at every point and a design's J(xi).

At each point X the criterion is J = 1 / (J_pen + J_obj) (eq. 66) with

    J_pen = K2 P2 + K3 P3 [+ K_q P_q], or +inf where X is unreachable (K1 = inf),
    P2 = max(0, sin(gamma_min) - |sin(q1 - alpha)|),
    P3 = max(0, sin(gamma_min) - |cos(q1 + q2 - alpha)|),
    P_q = sum_i max(0, |q_i - q_i0| - range_i)  (Example 1 for rotary actuators; off
          unless a joint range is configured),

q = IGM(X, xi) on the report's branch, and J_obj the torque measure the criterion is
named for (criteria.costs): by default the report's bound of eq. (65),

    J_obj = sigma_max(B(q) J_man^-1(q)) a_nom + ||G(q) + J_man^T(q) F||  (N m).

A design's J(xi) aggregates its points (criterion_settings.Aggregate): the minimum (the report's
max-min problem, eq. 67), or 1 / the mean or RMS of J_pen + J_obj. With a payload set the
criterion is the worst case over it: per point J = min over the payloads (J_pen does not
depend on them), and J(xi) = min over the payloads of each payload's aggregate.

The workspace criteria are evaluated at the workspace grid, the path criteria at the
samples of a task path (criteria.sites). Everything broadcasts: designs xi of shape
(N, 1, 5) against P points give values of shape (N, P).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np

from .costs import kinematic_terms, point_cost, torque_bound
from .sites import criterion_sites, rest_sites, Sites
from ..errors import ParameterError
from ..model import domain
from ..model.criterion_settings import Aggregate, CriterionSettings
from ..model.dynamics import build_model
from ..model.kinematics import Branch, design_xi, igm
from ..model.margins import angle_margin_point, angle_margins
from ..model.params import Design, MassModel

__all__ = ['aggregate_totals', 'angle_margin_point', 'angle_margins', 'criterion_sites',
           'DesignEvaluation', 'DesignSummary', 'evaluate_design', 'min_criterion', 'point_values',
           'PointValues', 'Sites', 'Summarised', 'summary_of', 'torque_bound']


@dataclass(frozen=True)
class PointValues:
    """The criterion's parts at each (design, point) pair; every array of shape (...).

    Attributes
    ----------
    J : ndarray
        Criterion value (1/(N m); 1/(N^2 m^2) for effort); 0 where the point is
        unreachable or singular. With a payload set, the worst payload's.
    J_obj : ndarray
        The criterion's torque measure (N m; N^2 m^2 for effort); NaN where unreachable,
        inf where singular. With a payload set, the largest over it.
    J_pen : ndarray
        Penalty; inf where unreachable.
    reachable : ndarray of bool
        Whether the IGM has a solution.
    margin : ndarray
        Smallest of the two angle margins |sin(q1 - alpha)| - sin(gamma_min) and
        |cos(q1 + q2 - alpha)| - sin(gamma_min); negative where a limit is violated,
        NaN where unreachable.
    q_active : ndarray, shape (..., 2)
        The IGM solution (rad).
    aggregate : Aggregate
        How `design_values` combines the points (the last axis).
    payload_costs : ndarray, shape (n_payloads, ...), or None
        J_obj per payload (NaN where unreachable), kept for a payload set or an aggregate
        other than MIN; None otherwise (then it is J_obj itself, see `costs_by_payload`).
    """

    J: np.ndarray
    J_obj: np.ndarray
    J_pen: np.ndarray
    reachable: np.ndarray
    margin: np.ndarray
    q_active: np.ndarray
    aggregate: Aggregate = Aggregate.MIN
    payload_costs: np.ndarray | None = None

    def costs_by_payload(self) -> np.ndarray:
        """Return J_obj per payload, shape (n_payloads, ...)."""
        return self.J_obj[None] if self.payload_costs is None else self.payload_costs

    def design_values(self) -> np.ndarray:
        """Return each design's criterion J(xi), aggregated over the last axis, shape (...)."""
        if self.aggregate is Aggregate.MIN:
            return self.J.min(axis=-1)
        with np.errstate(invalid='ignore', over='ignore'):
            totals = self.J_pen + self.costs_by_payload()
            totals = np.where(self.reachable & np.isfinite(totals), totals, np.inf)
        return aggregate_totals(totals, self.aggregate)


def aggregate_totals(totals: np.ndarray, aggregate: Aggregate) -> np.ndarray:
    """Return J(xi) = 1 / the worst payload's MEAN or RMS of J_pen + J_obj over the points.

    Parameters
    ----------
    totals : ndarray, shape (n_payloads, ..., P)
        J_pen + J_obj per payload and point (N m); inf where a point fails.
    aggregate : Aggregate
        MEAN or RMS.

    Returns
    -------
    ndarray, shape (...)
        1/(N m); 0 where a point fails.
    """
    with np.errstate(invalid='ignore', over='ignore'):
        if aggregate is Aggregate.MEAN:
            cost = totals.mean(axis=-1)
        else:
            cost = np.sqrt((totals ** 2).mean(axis=-1))
        # The worst payload; a failed point (inf) fails the design.
        worst = cost.max(axis=0)
        return np.where(np.isfinite(worst) & (worst > 0.0), 1.0 / worst, 0.0)


def range_margins(q_active: np.ndarray, joint_range: Any) -> tuple[np.ndarray, np.ndarray]:
    """Return range_i - |q_i - q_i0| for both actuators, each shape (...) (rad).

    Negative where a joint lies outside its configured range (Example 1).
    """
    return tuple(joint_range.range[i] - np.abs(q_active[..., i] - joint_range.center[i])
                 for i in range(2))


def point_values(points: Any, xi: Any, mass_model: MassModel,
                 settings: CriterionSettings) -> PointValues:
    """Evaluate the criterion at every (design, point) pair.

    Parameters
    ----------
    points : Sites or array-like, shape (..., 2)
        Where: the criterion's sites (criterion_sites), or workspace points X (m, F0) at
        rest for the workspace criteria.
    xi : array-like, shape (..., 5)
        Designs [L1 L2 L3 l alpha], broadcast against the points.
    mass_model : MassModel
    settings : CriterionSettings

    Returns
    -------
    PointValues
        Designs outside the physical domain (domain.design_in_domain) get J = 0
        everywhere.

    Raises
    ------
    ParameterError
        If a path criterion is given points without their motion.
    """
    sites = points if isinstance(points, Sites) else rest_sites(points)
    if settings.name.on_path and not sites.on_path:
        raise ParameterError(f'the {settings.name.value} criterion needs the samples of its '
                             'path (criterion_sites), not points at rest')
    xi = design_xi(xi)
    solution = igm(sites.positions, xi, Branch.REPORT)
    q_active = solution.q_active
    reachable = solution.reachable & domain.design_in_domain(xi)
    aggregate = settings.criterion_aggregate
    with np.errstate(invalid='ignore'):
        margin2, margin3 = angle_margins(q_active, xi, settings.gamma_min)
        penalty = (settings.K2 * np.maximum(0.0, -margin2)
                   + settings.K3 * np.maximum(0.0, -margin3))
        if settings.joint_range is not None:
            range1, range2 = range_margins(q_active, settings.joint_range)
            penalty = penalty + settings.joint_range.K_q * (
                np.maximum(0.0, -range1) + np.maximum(0.0, -range2))
        kin = kinematic_terms(q_active, xi)
        costs = [point_cost(kin, build_model(xi, payload_model), settings, sites)
                 for payload_model in _payload_models(mass_model, settings)]
        j_obj = costs[0] if len(costs) == 1 else np.maximum.reduce(costs)
        total = penalty + j_obj
        value = np.where(reachable & np.isfinite(total), 1.0 / total, 0.0)
        payload_costs = None
        if len(costs) > 1 or aggregate is not Aggregate.MIN:
            payload_costs = np.where(reachable, np.stack(np.broadcast_arrays(*costs)), np.nan)
    return PointValues(
        J=value,
        J_obj=np.where(reachable, j_obj, np.nan),
        J_pen=np.where(reachable, penalty, np.inf),
        reachable=reachable,
        margin=np.where(reachable, np.minimum(margin2, margin3), np.nan),
        q_active=q_active,
        aggregate=aggregate,
        payload_costs=payload_costs,
    )


def _payload_models(mass_model: MassModel, settings: CriterionSettings) -> list[MassModel]:
    if not settings.payloads:
        return [mass_model]
    return [mass_model if payload == mass_model.M else replace(mass_model, M=payload)
            for payload in settings.payloads]


def min_criterion(xi: Any, mass_model: MassModel, settings: CriterionSettings,
                  points: Any = None) -> np.ndarray:
    """Return the design criterion J(xi) for designs xi of shape (N, 5), shape (N,).

    The objective of the design problem: with the MIN aggregate, min over the workspace of
    J (the max-min of eq. 67). `points` default to the criterion's sites.
    """
    if points is None:
        points = criterion_sites(settings)
    xi = design_xi(xi)
    return point_values(points, xi[..., None, :], mass_model, settings).design_values()


@dataclass(frozen=True)
class DesignSummary:
    """The criterion of one design over the workspace, in a few numbers.

    Every result about a design (DesignEvaluation, OptimisationResult, a row of Table 3 or
    of the report) holds one, and shows its fields through `Summarised`.

    Attributes
    ----------
    min_J : float
        The design's criterion J(xi) (1/(N m)): with the report's MIN aggregate the
        smallest J over the points, otherwise 1 / the mean or RMS cost.
    tau_max : float
        1 / min_J, the aggregated torque measure (N m; N^2 m^2 for effort): with the
        report's criterion the worst-case torque bound; inf if some point fails.
    feasible : bool
        Every point reachable, regular (a finite torque bound) and within the angle limits
        (J_pen = 0): domain.feasible.
    min_margin : float
        Smallest angle margin over the workspace (negative if a limit is violated, NaN if a
        point is unreachable).
    """

    min_J: float
    tau_max: float
    feasible: bool
    min_margin: float

    def as_dict(self) -> dict[str, Any]:
        """Return the four numbers by name, in the order of the JSON outputs."""
        return {'min_J': self.min_J, 'tau_max': self.tau_max, 'feasible': self.feasible,
                'min_margin': self.min_margin}


class Summarised:
    """A result holding a DesignSummary `summary`; its numbers read as attributes."""

    summary: DesignSummary

    @property
    def min_J(self) -> float:
        """The design's criterion J(xi) (1/(N m)); see DesignSummary."""
        return self.summary.min_J

    @property
    def tau_max(self) -> float:
        """1 / min_J, the worst-case torque bound by default (N m); see DesignSummary."""
        return self.summary.tau_max

    @property
    def feasible(self) -> bool:
        """Whether the design is feasible over the workspace; see DesignSummary."""
        return self.summary.feasible

    @property
    def min_margin(self) -> float:
        """Smallest angle margin over the workspace; see DesignSummary."""
        return self.summary.min_margin


def summary_of(values: PointValues) -> DesignSummary:
    """Return the DesignSummary of one design's PointValues (arrays of shape (M,) or (1, M))."""
    min_j = float(np.min(values.design_values()))
    all_reachable = bool(np.all(values.reachable))
    return DesignSummary(
        min_J=min_j,
        tau_max=1.0 / min_j if min_j > 0.0 else math.inf,
        feasible=bool(domain.feasible(values.reachable, values.J_pen, values.J_obj,
                                      axis=None)),
        min_margin=float(np.min(values.margin)) if all_reachable else math.nan,
    )


@dataclass(frozen=True)
class DesignEvaluation(Summarised):
    """The criterion of one design over the workspace.

    Attributes
    ----------
    design : Design
    points : ndarray, shape (M, 2)
        The points evaluated (m, F0): the workspace grid, or a path's samples.
    values : PointValues
        Per-point values, arrays of shape (M,).
    summary : DesignSummary
        min_J, tau_max, feasible, min_margin.
    worst_index : int
        Index of the point where J is smallest (the first of ties).
    sites : Sites
        The sites evaluated (with the path's motion for the path criteria).
    """

    design: Design
    points: np.ndarray
    values: PointValues
    summary: DesignSummary
    worst_index: int
    sites: Sites | None = None

    @property
    def worst_point(self) -> np.ndarray:
        """Return the workspace point where J is smallest, shape (2,) (m)."""
        return self.points[self.worst_index]


def evaluate_design(design: Design, mass_model: MassModel,
                    settings: CriterionSettings) -> DesignEvaluation:
    """Evaluate the criterion of one design at its sites (workspace grid or path samples).

    Parameters
    ----------
    design : Design
    mass_model : MassModel
    settings : CriterionSettings

    Returns
    -------
    DesignEvaluation
    """
    sites = criterion_sites(settings)
    values = point_values(sites, design.xi, mass_model, settings)
    return DesignEvaluation(design=design, points=sites.positions, values=values,
                            summary=summary_of(values), worst_index=int(np.argmin(values.J)),
                            sites=sites)
