"""The design criterion of section 5.1: J(X, xi) over the workspace and its minimum.

At each workspace point X the criterion is J = 1 / (J_pen + J_obj) (eq. 66) with

    J_obj = sigma_max(B(q) J_man^-1(q)) a_nom + ||G(q)||        (eq. 65, N m)
    J_pen = K2 P2 + K3 P3, or +inf where X is unreachable (K1 = inf),
    P2 = max(0, sin(gamma_min) - |sin(q1 - alpha)|),
    P3 = max(0, sin(gamma_min) - |cos(q1 + q2 - alpha)|),

q = IGM(X, xi) on the report's branch. J_obj bounds the actuator torque norm when the end
effector, at rest, accelerates at a_nom in any direction. Everything broadcasts: designs
xi of shape (N, 1, 5) against points of shape (M, 2) give values of shape (N, M).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from ..model import domain
from ..model.dynamics import build_model, inertia_entries
from ..model.kinematics import ARRAY_MATH, Branch, design_xi, igm, SCALAR_MATH
from ..model.params import CriterionSettings, Design, MassModel
from ..validation import as_vectors


@dataclass(frozen=True)
class PointValues:
    """The criterion's parts at each (design, point) pair; every array of shape (...).

    Attributes
    ----------
    J : ndarray
        Criterion value (1/(N m)); 0 where the point is unreachable or singular.
    J_obj : ndarray
        Torque bound of eq. (65) (N m); NaN where unreachable, inf where singular.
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
    """

    J: np.ndarray
    J_obj: np.ndarray
    J_pen: np.ndarray
    reachable: np.ndarray
    margin: np.ndarray
    q_active: np.ndarray


def torque_bound(q_active: np.ndarray, xi: np.ndarray, mass_model: MassModel,
                 a_nom: float) -> np.ndarray:
    """Return J_obj = sigma_max(B J_man^-1) a_nom + ||G|| of eq. (65), shape (...) (N m).

    Inf where J_man is singular. The 2 x 2 algebra is written out so that it
    vectorises over any number of designs and points.
    """
    L1, L2 = xi[..., 0], xi[..., 1]
    q1, q2 = q_active[..., 0], q_active[..., 1]
    q12 = q1 + q2
    coef = build_model(xi, mass_model)
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    b11, b12, b22 = inertia_entries(q2, coef, ARRAY_MATH)
    # J_man^-1 = adj(J_man) / det, det = L1 L2 sin q2.
    det = L1 * L2 * np.sin(q2)
    j11, j12 = -L1 * s1 - L2 * s12, -L2 * s12
    j21, j22 = L1 * c1 + L2 * c12, L2 * c12
    with np.errstate(divide='ignore', invalid='ignore'):
        a11 = (b11 * j22 - b12 * j21) / det
        a12 = (-b11 * j12 + b12 * j11) / det
        a21 = (b12 * j22 - b22 * j21) / det
        a22 = (-b12 * j12 + b22 * j11) / det
        frobenius_sq = a11 ** 2 + a12 ** 2 + a21 ** 2 + a22 ** 2
        det_a = a11 * a22 - a12 * a21
        discriminant = np.sqrt(np.maximum(frobenius_sq ** 2 - 4.0 * det_a ** 2, 0.0))
        sigma_max = np.sqrt(0.5 * (frobenius_sq + discriminant))
    # The same test of singularity as the IIK's: there the bound is infinite.
    sigma_max = np.where(domain.singular(q2), np.inf, sigma_max)
    # G of dynamics.gravity_entries, from the cosines the Jacobian already needed.
    gravity_norm = np.hypot(coef.g1 * c1 + coef.g2 * c12, coef.g2 * c12)
    return sigma_max * a_nom + gravity_norm


def angle_margins(q_active: np.ndarray, xi: np.ndarray,
                  gamma_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the margins of the two parallelogram angle limits (eq. 55), each shape (...).

    |sin(q1 - alpha)| - sin(gamma_min) for the base parallelogram and
    |cos(q1 + q2 - alpha)| - sin(gamma_min) for the elbow one: negative where the
    parallelogram is flatter than gamma_min allows.
    """
    return _margins(q_active[..., 0], q_active[..., 1], xi[..., 4], gamma_min, ARRAY_MATH)


def angle_margin_point(q1: float, q2: float, design: Design, gamma_min: float) -> float:
    """Return the smaller angle margin of one configuration, a float (see angle_margins)."""
    return min(_margins(q1, q2, design.alpha, gamma_min, SCALAR_MATH))


def _margins(q1: Any, q2: Any, alpha: Any, gamma_min: float, ops: Any) -> tuple[Any, Any]:
    limit = ops.sin(gamma_min)
    return ops.abs(ops.sin(q1 - alpha)) - limit, ops.abs(ops.cos(q1 + q2 - alpha)) - limit


def point_values(points: Any, xi: Any, mass_model: MassModel,
                 settings: CriterionSettings) -> PointValues:
    """Evaluate the criterion at every (design, point) pair.

    Parameters
    ----------
    points : array-like, shape (..., 2)
        Workspace points X (m, F0).
    xi : array-like, shape (..., 5)
        Designs [L1 L2 L3 l alpha], broadcast against `points`.
    mass_model : MassModel
    settings : CriterionSettings

    Returns
    -------
    PointValues
        Designs outside the physical domain (domain.design_in_domain) get J = 0
        everywhere.
    """
    points = as_vectors('points', points, 2)
    xi = design_xi(xi)
    solution = igm(points, xi, Branch.REPORT)
    q_active = solution.q_active
    reachable = solution.reachable & domain.design_in_domain(xi)
    with np.errstate(invalid='ignore'):
        margin2, margin3 = angle_margins(q_active, xi, settings.gamma_min)
        penalty = (settings.K2 * np.maximum(0.0, -margin2)
                   + settings.K3 * np.maximum(0.0, -margin3))
        j_obj = torque_bound(q_active, xi, mass_model, settings.a_nom)
        total = penalty + j_obj
        value = np.where(reachable & np.isfinite(total), 1.0 / total, 0.0)
    return PointValues(
        J=value,
        J_obj=np.where(reachable, j_obj, np.nan),
        J_pen=np.where(reachable, penalty, np.inf),
        reachable=reachable,
        margin=np.where(reachable, np.minimum(margin2, margin3), np.nan),
        q_active=q_active,
    )


def min_criterion(xi: Any, mass_model: MassModel, settings: CriterionSettings,
                  points: Any = None) -> np.ndarray:
    """Return min over the workspace of J for designs xi of shape (N, 5), shape (N,).

    This is the objective of the max-min design problem (eq. 67).
    """
    if points is None:
        points = settings.workspace.points()
    xi = design_xi(xi)
    return point_values(points, xi[..., None, :], mass_model, settings).J.min(axis=-1)


@dataclass(frozen=True)
class DesignSummary:
    """The criterion of one design over the workspace, in a few numbers.

    Every result about a design (DesignEvaluation, OptimisationResult, a row of Table 3 or
    of the report) holds one, and shows its fields through `Summarised`.

    Attributes
    ----------
    min_J : float
        Smallest J over the workspace (1/(N m)).
    tau_max : float
        1 / min_J, the worst-case torque bound (N m); inf if some point fails.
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
    def min_J(self) -> float:  # noqa: N802 (the report's name)
        """Smallest J over the workspace (1/(N m)); see DesignSummary."""
        return self.summary.min_J

    @property
    def tau_max(self) -> float:
        """The worst-case torque bound 1 / min_J (N m); see DesignSummary."""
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
    min_j = float(np.min(values.J))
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
        Workspace points (m, F0).
    values : PointValues
        Per-point values, arrays of shape (M,).
    summary : DesignSummary
        min_J, tau_max, feasible, min_margin.
    worst_index : int
        Index of the point where J is smallest (the first of ties).
    """

    design: Design
    points: np.ndarray
    values: PointValues
    summary: DesignSummary
    worst_index: int

    @property
    def worst_point(self) -> np.ndarray:
        """Return the workspace point where J is smallest, shape (2,) (m)."""
        return self.points[self.worst_index]


def evaluate_design(design: Design, mass_model: MassModel,
                    settings: CriterionSettings) -> DesignEvaluation:
    """Evaluate the criterion of one design over its workspace grid.

    Parameters
    ----------
    design : Design
    mass_model : MassModel
    settings : CriterionSettings

    Returns
    -------
    DesignEvaluation
    """
    points = settings.workspace.points()
    values = point_values(points, design.xi, mass_model, settings)
    return DesignEvaluation(design=design, points=points, values=values,
                            summary=summary_of(values), worst_index=int(np.argmin(values.J)))
