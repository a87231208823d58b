"""J_obj, the torque measure of each criterion of the family, at (design, point) pairs.

Every criterion starts from the report's dynamics at the point (eq. 44 with the
end-effector force F, frame F0, N):

    tau = B(q) qdd + C(q, qd) qd + G(q) + J_man^T(q) F,

and the static part s = G + J_man^T F (the torques that hold the end effector at rest
while it exerts F, eq. 57). At rest, an end-effector acceleration Xdd maps to
qdd = J_man^-1 Xdd (eq. 59), so tau = A Xdd + s with A = B J_man^-1 (kg m). Per point:

- torque-bound (eq. 65, the report's): sigma_max(A) a_nom + ||s|| (N m), the triangle-
  inequality bound on ||tau|| over every direction of ||Xdd|| = a_nom;
- worst-case: max over ||Xdd|| = a_nom of ||A Xdd + s|| (N m), the exact value the bound
  over-estimates (criteria.worst_case: never above it, equal where s = 0);
- static (eq. 57): ||s|| (N m);
- effort (Example 2, eq. 53): tau1^2 + tau2^2 in the worst direction, i.e. the maximum of
  ||A Xdd + s||^2 over ||Xdd|| = a_nom, the square of worst-case (N^2 m^2);
- path-peak, path-rms: ||tau|| of the full inverse dynamics at a path sample, from its
  position, velocity and acceleration through the IGM and the IIK (N m).

The 2 x 2 algebra is written out so that it vectorises over designs and points; a singular
J_man (domain.singular) makes every measure infinite there, as the bound's sigma_max is.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any, TYPE_CHECKING

import numpy as np

from .worst_case import worst_case_norm, worst_case_norm_sq
from ..errors import ParameterError
from ..model import domain
from ..model.criterion_settings import CriterionName, CriterionSettings
from ..model.dynamics import (
    ArmModel, build_model, gravity_entries, inertia_entries, velocity_entries)
from ..model.kinematics import ARRAY_MATH
from ..model.params import MassModel

if TYPE_CHECKING:
    from .sites import Sites

# The entries of a 2 x 2 matrix or of a vector of 2, each an array of shape (...).
Entries = tuple[np.ndarray, ...]


def kinematic_terms(q_active: np.ndarray, xi: np.ndarray) -> SimpleNamespace:
    """Return the trigonometry and J_man at configurations q_active, shape (...) each.

    Parameters
    ----------
    q_active : ndarray, shape (..., 2)
        [q1 q2] (rad), NaN where a point is unreachable.
    xi : ndarray, shape (..., 5)
        Designs, broadcast against q_active.

    Returns
    -------
    SimpleNamespace
        q1, q2, c1, s1, c12, s12; det = det J_man = L1 L2 sin q2 (m^2); j11, j12, j21,
        j22 the entries of J_man (m/rad); singular (bool).
    """
    L1, L2 = xi[..., 0], xi[..., 1]
    q1, q2 = q_active[..., 0], q_active[..., 1]
    q12 = q1 + q2
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    return SimpleNamespace(
        L1=L1, L2=L2, q1=q1, q2=q2, s1=s1, c1=c1, s12=s12, c12=c12,
        det=L1 * L2 * np.sin(q2),
        j11=-L1 * s1 - L2 * s12, j12=-L2 * s12, j21=L1 * c1 + L2 * c12, j22=L2 * c12,
        singular=domain.singular(q2))


def inertia_over_jacobian(kin: SimpleNamespace, coef: ArmModel) -> Entries:
    """Return the entries (a11, a12, a21, a22) of A = B J_man^-1 (kg m)."""
    b11, b12, b22 = inertia_entries(kin.q2, coef, ARRAY_MATH)
    # J_man^-1 = adj(J_man) / det.
    det = kin.det
    return ((b11 * kin.j22 - b12 * kin.j21) / det, (-b11 * kin.j12 + b12 * kin.j11) / det,
            (b12 * kin.j22 - b22 * kin.j21) / det, (-b12 * kin.j12 + b22 * kin.j11) / det)


def largest_singular_value(a11: Any, a12: Any, a21: Any, a22: Any) -> Any:
    """Return sigma_max of the 2 x 2 matrices [[a11, a12], [a21, a22]], elementwise."""
    frobenius_sq = a11 ** 2 + a12 ** 2 + a21 ** 2 + a22 ** 2
    det_a = a11 * a22 - a12 * a21
    discriminant = np.sqrt(np.maximum(frobenius_sq ** 2 - 4.0 * det_a ** 2, 0.0))
    return np.sqrt(0.5 * (frobenius_sq + discriminant))


def static_torques(kin: SimpleNamespace, coef: ArmModel,
                   force: tuple[float, float]) -> Entries:
    """Return s = G + J_man^T F, two arrays (N m); F = (Fx, Fy) (N, F0)."""
    # G of dynamics.gravity_entries, from the cosines the Jacobian already needed.
    g1 = coef.g1 * kin.c1 + coef.g2 * kin.c12
    g2 = coef.g2 * kin.c12
    if force[0] == 0.0 and force[1] == 0.0:
        return g1, g2
    fx, fy = force
    return g1 + (kin.j11 * fx + kin.j21 * fy), g2 + (kin.j12 * fx + kin.j22 * fy)


def torque_bound(q_active: np.ndarray, xi: np.ndarray, mass_model: MassModel, a_nom: float,
                 force: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Return J_obj = sigma_max(B J_man^-1) a_nom + ||G + J_man^T F|| of eq. (65) (N m).

    Shape (...); inf where J_man is singular. F = (Fx, Fy) (N, F0); with F = 0 the
    arithmetic is the report's criterion's, operation for operation.
    """
    kin = kinematic_terms(q_active, xi)
    coef = build_model(xi, mass_model)
    with np.errstate(divide='ignore', invalid='ignore'):
        return _torque_bound(kin, coef, a_nom, force)


def _torque_bound(kin: SimpleNamespace, coef: ArmModel, a_nom: float,
                  force: tuple[float, float]) -> np.ndarray:
    sigma_max = largest_singular_value(*inertia_over_jacobian(kin, coef))
    # The same test of singularity as the IIK's: there the bound is infinite.
    sigma_max = np.where(kin.singular, np.inf, sigma_max)
    return sigma_max * a_nom + np.hypot(*static_torques(kin, coef, force))


def point_cost(kin: SimpleNamespace, coef: ArmModel, settings: CriterionSettings,
               sites: Sites | None = None) -> np.ndarray:
    """Return J_obj of the criterion `settings.name` at every (design, point) pair.

    Parameters
    ----------
    kin : SimpleNamespace
        kinematic_terms at the pairs.
    coef : ArmModel
        The dynamics coefficients of the designs (one payload).
    settings : CriterionSettings
    sites : Sites, optional
        The velocities and accelerations of the path criteria.

    Returns
    -------
    ndarray, shape (...)
        N m (N^2 m^2 for effort); inf where J_man is singular, NaN where unreachable.
    """
    name = settings.name
    a_nom, force = settings.a_nom, settings.force
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        if name is CriterionName.TORQUE_BOUND:
            return _torque_bound(kin, coef, a_nom, force)
        if name.on_path:
            if sites is None:
                raise ParameterError(f'the {name.value} criterion needs the samples of a path')
            cost = np.hypot(*path_torques(kin, coef, sites, force))
        elif name is CriterionName.STATIC:
            cost = np.hypot(*static_torques(kin, coef, force))
        else:
            cost = _worst_direction(kin, coef, a_nom, force, squared=name is CriterionName.EFFORT)
        return np.where(kin.singular, np.inf, cost)


def _worst_direction(kin: SimpleNamespace, coef: ArmModel, a_nom: float,
                     force: tuple[float, float], squared: bool) -> np.ndarray:
    a11, a12, a21, a22 = (a_nom * entry for entry in inertia_over_jacobian(kin, coef))
    s1, s2 = static_torques(kin, coef, force)
    bound = largest_singular_value(a11, a12, a21, a22) + np.hypot(s1, s2)
    if squared:
        value = worst_case_norm_sq(a11, a12, a21, a22, s1, s2)
        return np.where(value > bound * bound, bound * bound, value)
    return worst_case_norm(a11, a12, a21, a22, s1, s2, bound)


def path_torques(kin: SimpleNamespace, coef: ArmModel, sites: Sites,
                 force: tuple[float, float]) -> Entries:
    """Return tau = B qdd + C qd + G + J^T F at path samples, two arrays (N m).

    qd = J_man^-1 Xdot and qdd = J_man^-1 (Xddot - Jdot_man qd) (eq. 41), as the trajectory
    computes them, written out for the 2 x 2 case so that they vectorise over designs.

    Raises
    ------
    ParameterError
        If `sites` are points at rest, without a path's motion.
    """
    velocities, accelerations = sites.velocities, sites.accelerations
    if velocities is None or accelerations is None:
        raise ParameterError('the path criteria need the samples of a path, not points at rest')
    xd, yd = velocities[..., 0], velocities[..., 1]
    xdd, ydd = accelerations[..., 0], accelerations[..., 1]
    det = kin.det
    qd1 = (kin.j22 * xd - kin.j12 * yd) / det
    qd2 = (-kin.j21 * xd + kin.j11 * yd) / det
    w1, w12 = qd1, qd1 + qd2
    # Jdot_man qd, from kinematics.jacobian_dot.
    r1 = xdd - ((-kin.L1 * kin.c1 * w1 - kin.L2 * kin.c12 * w12) * qd1
                + (-kin.L2 * kin.c12 * w12) * qd2)
    r2 = ydd - ((-kin.L1 * kin.s1 * w1 - kin.L2 * kin.s12 * w12) * qd1
                + (-kin.L2 * kin.s12 * w12) * qd2)
    qdd1 = (kin.j22 * r1 - kin.j12 * r2) / det
    qdd2 = (-kin.j21 * r1 + kin.j11 * r2) / det
    b11, b12, b22 = inertia_entries(kin.q2, coef, ARRAY_MATH)
    v1, v2 = velocity_entries(kin.q2, qd1, qd2, coef, ARRAY_MATH)
    g1, g2 = gravity_entries(kin.q1, kin.q2, coef, ARRAY_MATH)
    tau1 = b11 * qdd1 + b12 * qdd2 + v1 + g1
    tau2 = b12 * qdd1 + b22 * qdd2 + v2 + g2
    if force[0] == 0.0 and force[1] == 0.0:
        return tau1, tau2
    fx, fy = force
    return tau1 + (kin.j11 * fx + kin.j21 * fy), tau2 + (kin.j12 * fx + kin.j22 * fy)
