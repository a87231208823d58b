"""Closed-form kinematics of the parallelogram arm (eqs. 20-24, 37-41).

Active joints q_active = [q1 q2] (rad); end-effector point X = O3 = [x y] in the base
frame F0 (m); passive joints [q3 q1bar q2bar q3bar q4bar] (rad). Every function
broadcasts over leading axes of its arrays and of the design xi, shape (..., 5).
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from .domain import (
    ACCELERATION_M_S2, bounded_vectors, FORCE_N, JOINT_ACCELERATION_RAD_S2, JOINT_POSITION_RAD,
    JOINT_RATE_RAD_S, POSITION_M, reachable as wrist_reachable, singular, VELOCITY_M_S,
    wrist_reach)
from .params import cut_link_angle, Design
from ..errors import InputError, SingularityError
from ..validation import as_vectors

# The arm's joint names, here once: the actuated ones, the passive ones in the order of
# eq. (20), every joint as the stream and the URDF name it, and the two cut chains' joints.
ACTIVE_JOINT_NAMES = ('q1', 'q2')
PASSIVE_JOINT_NAMES = ('q3', 'q1b', 'q2b', 'q3b', 'q4b')
JOINT_NAMES = ACTIVE_JOINT_NAMES + PASSIVE_JOINT_NAMES
CHAIN1_JOINT_NAMES = ACTIVE_JOINT_NAMES + PASSIVE_JOINT_NAMES[:1]
CHAIN2_JOINT_NAMES = PASSIVE_JOINT_NAMES[1:]
# dQ_passive / dQ_active of eq. (37): constant for this mechanism.
PASSIVE_JACOBIAN = np.array([
    [-1.0, -1.0],
    [1.0, 0.0],
    [-1.0, 0.0],
    [1.0, 1.0],
    [-1.0, -1.0],
])
# H = dQ_chains / dQ_active of eq. (50), rows [q1 q2 q3 | q1b q2b q3b q4b].
CHAIN_JACOBIAN = np.vstack([np.eye(2), PASSIVE_JACOBIAN])
# The formulas below are written once for arrays and for plain floats: one point, as a
# service asks for, costs far less in Python's math than in numpy.
ARRAY_MATH = SimpleNamespace(sqrt=np.sqrt, atan2=np.arctan2, sin=np.sin, cos=np.cos,
                             abs=np.abs, nonnegative=lambda v: np.maximum(v, 0.0))
SCALAR_MATH = SimpleNamespace(sqrt=math.sqrt, atan2=math.atan2, sin=math.sin, cos=math.cos,
                              abs=abs, nonnegative=lambda v: max(v, 0.0))


class Branch(str, enum.Enum):
    """The two solutions of the IGM.

    REPORT takes s2 = +sqrt(1 - c2^2), q2 in (0, pi): the only one that keeps the
    parallelogram angles within limits over the workspace. OTHER is the mirror solution.
    """

    REPORT = 'report'
    OTHER = 'other'


@dataclass(frozen=True)
class IgmSolution:
    """Result of the inverse geometric model.

    Attributes
    ----------
    q_active : ndarray, shape (..., 2)
        [q1 q2] (rad); NaN where the point is unreachable.
    reachable : ndarray of bool, shape (...)
        Whether the wrist point O2 lies within the reach of links 1 and 4.
    """

    q_active: np.ndarray
    reachable: np.ndarray


def design_xi(design: Design | Any) -> np.ndarray:
    """Return xi of shape (..., 5) from a Design or an array of designs."""
    if isinstance(design, Design):
        return design.xi
    return as_vectors('xi', design, 5)


def joint_positions(name: str, value: Any) -> np.ndarray:
    """Return joint positions, shape (..., 2), checked against the domain (rad)."""
    return bounded_vectors(name, value, 2, JOINT_POSITION_RAD)


def joint_rates(name: str, value: Any) -> np.ndarray:
    """Return joint rates, shape (..., 2), checked against the domain (rad/s)."""
    return bounded_vectors(name, value, 2, JOINT_RATE_RAD_S)


def joint_accelerations(name: str, value: Any) -> np.ndarray:
    """Return joint accelerations, shape (..., 2), checked against the domain (rad/s^2)."""
    return bounded_vectors(name, value, 2, JOINT_ACCELERATION_RAD_S2)


def end_effector_forces(name: str, value: Any) -> np.ndarray:
    """Return end-effector forces F = [Fx Fy], shape (..., 2), checked against the domain (N)."""
    return bounded_vectors(name, value, 2, FORCE_N)


def passive_joints(q_active: Any, design: Design | Any) -> np.ndarray:
    """Return the passive joints [q3 q1b q2b q3b q4b] of eq. (20), shape (..., 5) (rad)."""
    q_active = joint_positions('q_active', q_active)
    xi = design_xi(design)
    beta = design.beta if isinstance(design, Design) else cut_link_angle(xi)
    return np.stack(np.broadcast_arrays(
        *_passive_formula(q_active[..., 0], q_active[..., 1], xi[..., 4], beta)), axis=-1)


def passive_joints_point(q1: float, q2: float, design: Design) -> tuple[float, ...]:
    """Return the passive joints of one configuration as a tuple of 5 floats (rad)."""
    return _passive_formula(q1, q2, design.alpha, design.beta)


def _passive_formula(q1: Any, q2: Any, alpha: Any, beta: Any) -> tuple[Any, ...]:
    # Eq. (20): link 6 horizontal, link 2 parallel to link 1, link 3 translating, link 5
    # parallel to link 4.
    return (np.pi - q1 - q2, q1 + 0.0 * q2, 0.75 * np.pi + alpha - q1,
            q1 + q2 - 0.75 * np.pi - alpha, np.pi + beta - q1 - q2)


def dgm(q_active: Any, design: Design | Any) -> np.ndarray:
    """Return the end-effector point X = O3 = [x y] (m, F0) of eq. (21), shape (..., 2)."""
    q_active = joint_positions('q_active', q_active)
    xi = design_xi(design)
    L1, L2, L3 = xi[..., 0], xi[..., 1], xi[..., 2]
    q1, q12 = q_active[..., 0], q_active[..., 0] + q_active[..., 1]
    return np.stack(np.broadcast_arrays(
        L2 * np.cos(q12) + L1 * np.cos(q1) - L3,
        L2 * np.sin(q12) + L1 * np.sin(q1),
    ), axis=-1)


def igm(x_ee: Any, design: Design | Any, branch: Branch | str = Branch.REPORT) -> IgmSolution:
    """Solve the inverse geometric model of eq. (22).

    Parameters
    ----------
    x_ee : array-like, shape (..., 2)
        End-effector points X = [x y] (m, F0).
    design : Design or array-like, shape (..., 5)
        Design(s) xi.
    branch : Branch
        Which of the two solutions.

    Returns
    -------
    IgmSolution
    """
    x_ee = bounded_vectors('x_ee', x_ee, 2, POSITION_M)
    xi = design_xi(design)
    L1, L2, L3 = xi[..., 0], xi[..., 1], xi[..., 2]
    wrist_x, wrist_y = x_ee[..., 0] + L3, x_ee[..., 1]
    reach_sq, c2 = wrist_reach(x_ee[..., 0], wrist_y, L1, L2, L3)
    reachable = wrist_reachable(reach_sq, c2)
    with np.errstate(invalid='ignore', divide='ignore'):
        q1, q2 = _two_link_angles(wrist_x, wrist_y, reach_sq, c2, L1, L2, Branch(branch),
                                  ARRAY_MATH)
    q_active = np.where(reachable[..., None], np.stack([q1, q2], axis=-1), np.nan)
    return IgmSolution(q_active=q_active, reachable=reachable)


def igm_point(x: float, y: float, design: Design,
              branch: Branch | str = Branch.REPORT) -> tuple[float, float] | None:
    """Solve the IGM for one point in plain floats (the services' path).

    Parameters
    ----------
    x, y : float
        End-effector point X (m, F0), finite.
    design : Design
    branch : Branch

    Returns
    -------
    tuple of float or None
        (q1, q2) (rad), or None if X is out of reach.

    Raises
    ------
    InputError
        If x or y is not a finite number within the domain (domain.POSITION_M).
    """
    x, y = (POSITION_M.check(name, value, InputError) for name, value in (('x', x), ('y', y)))
    reach_sq, c2 = wrist_reach(x, y, design.L1, design.L2, design.L3)
    if not wrist_reachable(reach_sq, c2):
        return None
    return _two_link_angles(x + design.L3, y, reach_sq, c2, design.L1, design.L2,
                            Branch(branch), SCALAR_MATH)


def _two_link_angles(wrist_x: Any, wrist_y: Any, reach_sq: Any, c2: Any, L1: Any,
                     L2: Any, branch: Branch, ops: SimpleNamespace) -> tuple[Any, Any]:
    # Eq. (22): the two-link arm of links 1 and 4 reaching the wrist.
    sign = 1.0 if branch is Branch.REPORT else -1.0
    s2 = sign * ops.sqrt(ops.nonnegative(1.0 - c2 ** 2))
    s1 = (c2 * L2 * wrist_y + L1 * wrist_y - wrist_x * s2 * L2) / reach_sq
    c1 = (wrist_y * s2 * L2 + wrist_x * c2 * L2 + wrist_x * L1) / reach_sq
    return ops.atan2(s1, c1), ops.atan2(s2, c2)


def jacobian(q_active: Any, design: Design | Any) -> np.ndarray:
    """Return J_man = dX / dq_active of eq. (39), shape (..., 2, 2) (m/rad)."""
    return _jacobian(joint_positions('q_active', q_active), design_xi(design))


def _jacobian(q_active: np.ndarray, xi: np.ndarray) -> np.ndarray:
    L1, L2 = xi[..., 0], xi[..., 1]
    q1, q12 = q_active[..., 0], q_active[..., 0] + q_active[..., 1]
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    return _matrix(-L1 * s1 - L2 * s12, -L2 * s12, L1 * c1 + L2 * c12, L2 * c12)


def force_torques(q_active: Any, f_ee_n: Any, design: Design | Any) -> np.ndarray:
    """Return J_man^T(q) F, the actuator torques with which the end effector exerts F.

    The static term of eq. (44) and (57): tau = B qdd + C qd + G + J_man^T F, F being the
    force the end effector exerts on its surroundings (the reaction -F acts on the arm).
    By virtual work, tau^T dq = F^T dX for every small motion dq, dX = J_man dq.

    Parameters
    ----------
    q_active : array-like, shape (..., 2)
        Active joint positions [q1 q2] (rad).
    f_ee_n : array-like, shape (..., 2)
        Force F = [Fx Fy] (N) in the base frame F0, within domain.FORCE_N.
    design : Design or array-like, shape (..., 5)

    Returns
    -------
    ndarray, shape (..., 2)
        [tau1 tau2] (N m); the leading axes broadcast.
    """
    q_active = joint_positions('q_active', q_active)
    f_ee_n = end_effector_forces('f_ee_n', f_ee_n)
    xi = design_xi(design)
    return np.stack(np.broadcast_arrays(*force_entries(
        q_active[..., 0], q_active[..., 1], f_ee_n[..., 0], f_ee_n[..., 1], xi[..., 0],
        xi[..., 1], ARRAY_MATH)), axis=-1)


def force_entries(q1: Any, q2: Any, fx: Any, fy: Any, L1: Any, L2: Any,
                  ops: SimpleNamespace) -> tuple[Any, Any]:
    """Return the two entries of J_man^T F (N m) for floats (SCALAR_MATH) or arrays."""
    q12 = q1 + q2
    # Link 6 only translates, so O3 moves with the wrist O2: the transposed Jacobian of the
    # two-link arm of links 1 and 4.
    wrist = L2 * (ops.cos(q12) * fy - ops.sin(q12) * fx)
    return L1 * (ops.cos(q1) * fy - ops.sin(q1) * fx) + wrist, wrist


def jacobian_dot(q_active: Any, qd_active: Any, design: Design | Any) -> np.ndarray:
    """Return dJ_man/dt for joint rates qd_active (rad/s), shape (..., 2, 2) (m/s)."""
    return _jacobian_dot(joint_positions('q_active', q_active),
                         joint_rates('qd_active', qd_active), design_xi(design))


def _jacobian_dot(q_active: np.ndarray, qd_active: np.ndarray, xi: np.ndarray) -> np.ndarray:
    L1, L2 = xi[..., 0], xi[..., 1]
    q1, q12 = q_active[..., 0], q_active[..., 0] + q_active[..., 1]
    w1, w12 = qd_active[..., 0], qd_active[..., 0] + qd_active[..., 1]
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
    return _matrix(
        -L1 * c1 * w1 - L2 * c12 * w12, -L2 * c12 * w12,
        -L1 * s1 * w1 - L2 * s12 * w12, -L2 * s12 * w12)


def _matrix(a11: Any, a12: Any, a21: Any, a22: Any) -> np.ndarray:
    a11, a12, a21, a22 = np.broadcast_arrays(a11, a12, a21, a22)
    return np.stack([np.stack([a11, a12], axis=-1), np.stack([a21, a22], axis=-1)], axis=-2)


def dik(q_active: Any, qd_active: Any, qdd_active: Any,
        design: Design | Any) -> tuple[np.ndarray, np.ndarray]:
    """Direct kinematics of velocities and accelerations, eqs. (39, 40).

    Parameters
    ----------
    q_active, qd_active, qdd_active : array-like, shape (..., 2)
        Joint positions (rad), rates (rad/s) and accelerations (rad/s^2).
    design : Design or array-like, shape (..., 5)

    Returns
    -------
    xd_ee, xdd_ee : ndarray, shape (..., 2)
        End-effector velocity (m/s) and acceleration (m/s^2) in F0.
    """
    q_active = joint_positions('q_active', q_active)
    qd_active = joint_rates('qd_active', qd_active)
    qdd_active = joint_accelerations('qdd_active', qdd_active)
    xi = design_xi(design)
    jac = _jacobian(q_active, xi)
    jac_dot = _jacobian_dot(q_active, qd_active, xi)
    xd_ee = np.einsum('...ij,...j->...i', jac, qd_active)
    xdd_ee = np.einsum('...ij,...j->...i', jac_dot, qd_active) + np.einsum(
        '...ij,...j->...i', jac, qdd_active)
    return xd_ee, xdd_ee


def iik(q_active: Any, xd_ee: Any, xdd_ee: Any,
        design: Design | Any) -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics of velocities and accelerations, eq. (41).

    Parameters
    ----------
    q_active : array-like, shape (..., 2)
        Joint positions (rad), e.g. from `igm`.
    xd_ee, xdd_ee : array-like, shape (..., 2)
        End-effector velocity (m/s) and acceleration (m/s^2) in F0.
    design : Design or array-like, shape (..., 5)

    Returns
    -------
    qd_active, qdd_active : ndarray, shape (..., 2)
        Joint rates (rad/s) and accelerations (rad/s^2).

    Raises
    ------
    SingularityError
        If J_man is singular (links 1 and 4 aligned) at any of the configurations.
    """
    q_active = joint_positions('q_active', q_active)
    xd_ee = bounded_vectors('xd_ee', xd_ee, 2, VELOCITY_M_S)
    xdd_ee = bounded_vectors('xdd_ee', xdd_ee, 2, ACCELERATION_M_S2)
    xi = design_xi(design)
    jac = _jacobian(q_active, xi)
    require_regular(q_active)
    qd_active = np.linalg.solve(jac, xd_ee[..., None])[..., 0]
    jac_dot = _jacobian_dot(q_active, qd_active, xi)
    rhs = xdd_ee - np.einsum('...ij,...j->...i', jac_dot, qd_active)
    qdd_active = np.linalg.solve(jac, rhs[..., None])[..., 0]
    return qd_active, qdd_active


def require_regular(q_active: Any) -> None:
    """Raise SingularityError where |det J_man| = L1 L2 |sin q2| is too small to invert."""
    q_active = joint_positions('q_active', q_active)
    if np.any(singular(q_active[..., 1])):
        raise SingularityError(
            'J_man is singular: links 1 and 4 are aligned (sin q2 = 0), the end effector '
            'cannot move along them')
