"""Closed-form dynamics of the parallelogram arm, vectorised for the hot paths.

Every moving link's centre of mass follows p = const + a e(q1) + b e(q1 + q2), with
e(t) = [cos t, sin t], and the link either turns with q1, turns with q1 + q2, or only
translates (links 3 and 6). Summing the links' kinetic and potential energies gives the
equations of motion of eq. (44),

    B(q) qdd + C(q, qd) qd + G(q) + J_man^T(q) F = tau,

with the force F = [Fx Fy] (N, F0) the end effector exerts adding J_man^T F to the left
side (eq. 44; zero unless given), in five lumped coefficients, the same form as a serial
two-link arm:

    B11 = k0 + 2 k1 cos q2,  B12 = k2 + k1 cos q2,  B22 = k2,
    G1 = g1 cos q1 + g2 cos(q1 + q2),  G2 = g2 cos(q1 + q2).

This is a derivation independent of the chain-cutting method of `chain_dynamics`; the two
are cross-checked in the tests, and share its calling convention (Pinocchio's): an
`ArmModel` is the constant model of a design (or of an array of designs) and its mass model,
built once by `build_model`; an `ArmData` from `create_data` is the per-call workspace each
algorithm writes its results into; the algorithms are free functions f(model, data, q, ...).
Joint torques in N m, joints in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from typing import Any, Sequence

import numpy as np

from .domain import (
    bounded_floats, FORCE_N, JOINT_ACCELERATION_RAD_S2, JOINT_POSITION_RAD, JOINT_RATE_RAD_S,
    JOINT_TORQUE_NM, solve_regular)
from .kinematics import (
    ARRAY_MATH, design_xi, force_entries, force_torques as _statics, joint_accelerations,
    joint_positions, joint_rates, SCALAR_MATH)
from .mass_properties import link_inertias
from .params import Design, MassModel
from ..validation import as_vectors


@dataclass(frozen=True)
class ArmModel:
    """The constant model of the closed-form dynamics: the lumped coefficients.

    Each coefficient is a float for one Design, or an array of shape (...) for designs xi
    of shape (..., 5).

    Attributes
    ----------
    xi : ndarray, shape (..., 5)
        The design(s) [L1 L2 L3 l alpha] (m, rad).
    mass_model : MassModel
    k0, k1, k2 : float or ndarray
        Inertia coefficients (kg m^2).
    g1, g2 : float or ndarray
        Gravity coefficients (N m).
    """

    xi: np.ndarray
    mass_model: MassModel
    k0: Any
    k1: Any
    k2: Any
    g1: Any
    g2: Any


@dataclass
class ArmData:
    """The per-call workspace: what the last algorithms computed, like pinocchio.Data.

    Attributes
    ----------
    mass_matrix : ndarray, shape (..., 2, 2), or nested tuples
        B(q) (kg m^2).
    velocity_torques : ndarray, shape (..., 2), or a tuple
        C(q, qd) qd (N m).
    gravity_torques : ndarray, shape (..., 2), or a tuple
        G(q) (N m).
    force_torques : ndarray, shape (..., 2), or a tuple
        J_man^T F of the last inverse or forward dynamics (N m); zeros without a force.
    tau : ndarray, shape (..., 2), or a tuple
        Actuator torques of the last inverse dynamics (N m).
    qdd : ndarray, shape (..., 2)
        Joint accelerations of the last forward dynamics (rad/s^2).
    """

    mass_matrix: Any = None
    velocity_torques: Any = None
    gravity_torques: Any = None
    force_torques: Any = None
    tau: Any = None
    qdd: Any = None


def build_model(design: Design | Any, mass_model: MassModel) -> ArmModel:
    """Return the ArmModel of a Design, or of designs xi of shape (..., 5)."""
    if isinstance(design, Design):
        # One design is asked for again and again (services, trajectories): build it once.
        return _design_model(design, mass_model)
    return _model(design_xi(design), mass_model)


def create_data(model: ArmModel) -> ArmData:
    """Return a fresh workspace for `model`."""
    return ArmData()


@functools.lru_cache(maxsize=64)
def _design_model(design: Design, mass_model: MassModel) -> ArmModel:
    model = _model(design.xi, mass_model)
    return ArmModel(design.xi, mass_model,
                    *(float(getattr(model, name)) for name in ('k0', 'k1', 'k2', 'g1', 'g2')))


def _model(xi: np.ndarray, mass_model: MassModel) -> ArmModel:
    L1, L2 = xi[..., 0], xi[..., 1]
    links = link_inertias(xi, mass_model)
    izz = {name: link.inertia_diag[..., 2] for name, link in links.items()}
    # (link, a, b): the CoM's lever arms along e(q1) and e(q1 + q2).
    levers = (
        ('link1', L1 + links['link1'].com[..., 0], 0.0),
        ('link2', L1 + links['link2'].com[..., 0], 0.0),
        ('link3', L1, 0.0),
        ('link4', L1, L2 + links['link4'].com[..., 0]),
        ('link5', L1, L2 + links['link5'].com[..., 0]),
        ('link6', L1, L2),
    )
    k0 = izz['link1'] + izz['link2'] + izz['link4'] + izz['link5']
    k2 = izz['link4'] + izz['link5']
    k1: Any = 0.0
    g1: Any = 0.0
    g2: Any = 0.0
    for name, a, b in levers:
        mass = links[name].mass
        k0 = k0 + mass * (a ** 2 + b ** 2)
        k1 = k1 + mass * a * b
        k2 = k2 + mass * b ** 2
        g1 = g1 + mass * a
        g2 = g2 + mass * b
    gravity = mass_model.gravity
    return ArmModel(xi, mass_model, k0=k0, k1=k1, k2=k2, g1=gravity * g1, g2=gravity * g2)


def inertia_entries(q2: Any, model: ArmModel, ops: Any) -> tuple[Any, Any, Any]:
    """Return (B11, B12, B22) at elbow angles q2 (kg m^2).

    `ops` is kinematics.ARRAY_MATH for arrays or SCALAR_MATH for plain floats.
    """
    coupling = model.k1 * ops.cos(q2)
    return model.k0 + 2.0 * coupling, model.k2 + coupling, model.k2


def velocity_entries(q2: Any, qd1: Any, qd2: Any, model: ArmModel,
                     ops: Any) -> tuple[Any, Any]:
    """Return the two entries of C(q, qd) qd (N m); `ops` as for inertia_entries."""
    h = model.k1 * ops.sin(q2)
    return -h * (2.0 * qd1 * qd2 + qd2 ** 2), h * qd1 ** 2


def gravity_entries(q1: Any, q2: Any, model: ArmModel, ops: Any) -> tuple[Any, Any]:
    """Return the two entries of G(q) (N m); `ops` as for inertia_entries."""
    c12 = ops.cos(q1 + q2)
    return model.g1 * ops.cos(q1) + model.g2 * c12, model.g2 * c12


def _mass_matrix(model: ArmModel, q_active: np.ndarray) -> np.ndarray:
    b11, b12, b22 = np.broadcast_arrays(*inertia_entries(q_active[..., 1], model, ARRAY_MATH))
    return np.stack([np.stack([b11, b12], axis=-1), np.stack([b12, b22], axis=-1)], axis=-2)


def _velocity_torques(model: ArmModel, q_active: np.ndarray,
                      qd_active: np.ndarray) -> np.ndarray:
    return np.stack(np.broadcast_arrays(*velocity_entries(
        q_active[..., 1], qd_active[..., 0], qd_active[..., 1], model, ARRAY_MATH)), axis=-1)


def _gravity_torques(model: ArmModel, q_active: np.ndarray) -> np.ndarray:
    return np.stack(np.broadcast_arrays(*gravity_entries(
        q_active[..., 0], q_active[..., 1], model, ARRAY_MATH)), axis=-1)


def mass_matrix(model: ArmModel, data: ArmData, q_active: Any) -> np.ndarray:
    """Return the joint-space inertia matrix B(q), shape (..., 2, 2) (kg m^2)."""
    data.mass_matrix = _mass_matrix(model, joint_positions('q_active', q_active))
    return data.mass_matrix


def velocity_torques(model: ArmModel, data: ArmData, q_active: Any,
                     qd_active: Any) -> np.ndarray:
    """Return the centrifugal and Coriolis torques C(q, qd) qd, shape (..., 2) (N m)."""
    data.velocity_torques = _velocity_torques(model, joint_positions('q_active', q_active),
                                              joint_rates('qd_active', qd_active))
    return data.velocity_torques


def gravity_torques(model: ArmModel, data: ArmData, q_active: Any) -> np.ndarray:
    """Return the gravity torques G(q), shape (..., 2) (N m)."""
    data.gravity_torques = _gravity_torques(model, joint_positions('q_active', q_active))
    return data.gravity_torques


def force_torques(model: ArmModel, data: ArmData, q_active: Any, f_ee_n: Any) -> np.ndarray:
    """Return J_man^T(q) F, the torques with which the end effector exerts F, shape (..., 2).

    The force's part of eq. (44) (N m), see kinematics.force_torques; left in `data`.

    Parameters
    ----------
    model : ArmModel
    data : ArmData
    q_active : array-like, shape (..., 2)
        Active joint positions (rad).
    f_ee_n : array-like, shape (..., 2)
        Force F = [Fx Fy] the end effector exerts (N, F0).
    """
    data.force_torques = _statics(q_active, f_ee_n, model.xi)
    return data.force_torques


def inverse_dynamics(model: ArmModel, data: ArmData, q_active: Any, qd_active: Any,
                     qdd_active: Any, f_ee_n: Any = None) -> np.ndarray:
    """Return the actuator torques tau = B qdd + C qd + G + J_man^T F, shape (..., 2) (N m).

    B, C qd, G and J_man^T F are left in `data` beside tau.

    Parameters
    ----------
    model : ArmModel
    data : ArmData
    q_active, qd_active, qdd_active : array-like, shape (..., 2)
        Active joint positions (rad), rates (rad/s) and accelerations (rad/s^2), inside
        the domain (`domain`).
    f_ee_n : array-like, shape (..., 2), optional
        The force F = [Fx Fy] the end effector exerts on its surroundings (N, F0), within
        domain.FORCE_N. Default: none (F = 0).
    """
    q_active = joint_positions('q_active', q_active)
    qd_active = joint_rates('qd_active', qd_active)
    qdd_active = joint_accelerations('qdd_active', qdd_active)
    data.mass_matrix = _mass_matrix(model, q_active)
    data.velocity_torques = _velocity_torques(model, q_active, qd_active)
    data.gravity_torques = _gravity_torques(model, q_active)
    data.tau = (np.einsum('...ij,...j->...i', data.mass_matrix, qdd_active)
                + data.velocity_torques + data.gravity_torques)
    data.force_torques = _force_part(model, q_active, f_ee_n, data.tau)
    if f_ee_n is not None:
        data.tau = data.tau + data.force_torques
    return data.tau


def _force_part(model: ArmModel, q_active: np.ndarray, f_ee_n: Any,
                like: np.ndarray) -> np.ndarray:
    # Without a force the torques are exactly those of F = 0: nothing is added.
    if f_ee_n is None:
        return np.zeros_like(like)
    return _statics(q_active, f_ee_n, model.xi)


def inverse_dynamics_point(model: ArmModel, data: ArmData, q: Sequence[float],
                           qd: Sequence[float], qdd: Sequence[float],
                           f_ee_n: Sequence[float] | None = None) -> tuple[float, float]:
    """Return tau at one state given as plain floats (the services' path).

    B, C qd, G and J_man^T F are left in `data` as nested tuples of floats.

    Parameters
    ----------
    model : ArmModel
        The model of one Design.
    data : ArmData
    q, qd, qdd : sequence of 2 floats
        Active joint positions (rad), rates (rad/s), accelerations (rad/s^2).
    f_ee_n : sequence of 2 floats, optional
        The force F = [Fx Fy] the end effector exerts (N, F0). Default: none (F = 0).

    Returns
    -------
    tau_nm : tuple of 2 floats
        Actuator torques (N m).

    Raises
    ------
    InputError
        If a value is not a finite number inside the domain.
    """
    q, qd, qdd = _point_motion(q, qd, qdd)
    b11, b12, b22 = inertia_entries(q[1], model, SCALAR_MATH)
    velocity = velocity_entries(q[1], qd[0], qd[1], model, SCALAR_MATH)
    gravity = gravity_entries(q[0], q[1], model, SCALAR_MATH)
    tau_nm = (b11 * qdd[0] + b12 * qdd[1] + velocity[0] + gravity[0],
              b12 * qdd[0] + b22 * qdd[1] + velocity[1] + gravity[1])
    force = (0.0, 0.0)
    if f_ee_n is not None:
        fx, fy = bounded_floats('f_ee_n', f_ee_n, 2, FORCE_N)
        force = force_entries(q[0], q[1], fx, fy, float(model.xi[0]), float(model.xi[1]),
                              SCALAR_MATH)
        tau_nm = (tau_nm[0] + force[0], tau_nm[1] + force[1])
    data.mass_matrix = ((b11, b12), (b12, b22))
    data.velocity_torques, data.gravity_torques, data.tau = velocity, gravity, tau_nm
    data.force_torques = force
    return tau_nm


_POINT_INTERVALS = (('q', JOINT_POSITION_RAD), ('qd', JOINT_RATE_RAD_S),
                    ('qdd', JOINT_ACCELERATION_RAD_S2))


def _point_motion(*vectors: Sequence[float]) -> tuple[Sequence[float], ...]:
    # The common case costs a few comparisons; anything else gets the full check, which
    # converts what it can and names what it cannot.
    try:
        if all(len(values) == 2 and interval.contains(values[0])
               and interval.contains(values[1])
               for values, (_, interval) in zip(vectors, _POINT_INTERVALS)):
            return vectors
    except TypeError:
        pass
    return tuple(bounded_floats(name, values, 2, interval)
                 for values, (name, interval) in zip(vectors, _POINT_INTERVALS))


def forward_dynamics(model: ArmModel, data: ArmData, q_active: Any, qd_active: Any,
                     tau: Any, f_ee_n: Any = None) -> np.ndarray:
    """Return the DDM of eq. (43): qdd = B^-1 (tau - C qd - G - J_man^T F), shape (..., 2).

    Joint accelerations in rad/s^2; J_man^T F is left in `data`.

    Parameters
    ----------
    model : ArmModel
    data : ArmData
    q_active, qd_active : array-like, shape (..., 2)
        Active joint positions (rad) and rates (rad/s).
    tau : array-like, shape (..., 2)
        Actuator torques (N m).
    f_ee_n : array-like, shape (..., 2), optional
        The force F = [Fx Fy] the end effector exerts (N, F0). Default: none (F = 0).

    Raises
    ------
    SingularityError
        If B(q) is singular in floating point (see domain.solve_regular).
    """
    q_active = joint_positions('q_active', q_active)
    qd_active = joint_rates('qd_active', qd_active)
    tau = JOINT_TORQUE_NM.check_array('tau', as_vectors('tau', tau, 2))
    bias = _velocity_torques(model, q_active, qd_active) + _gravity_torques(model, q_active)
    data.force_torques = _force_part(model, q_active, f_ee_n, bias)
    if f_ee_n is not None:
        bias = bias + data.force_torques
    data.qdd = solve_regular(_mass_matrix(model, q_active), (tau - bias)[..., None],
                             'the mass matrix B(q)')[..., 0]
    return data.qdd


def kinetic_energy(model: ArmModel, data: ArmData, q_active: Any, qd_active: Any) -> Any:
    """Return the kinetic energy 0.5 qd^T B qd, shape (...) (J)."""
    qd_active = joint_rates('qd_active', qd_active)
    inertia = mass_matrix(model, data, q_active)
    return 0.5 * np.einsum('...i,...ij,...j->...', qd_active, inertia, qd_active)


def potential_energy(model: ArmModel, data: ArmData, q_active: Any) -> Any:
    """Return the gravitational potential energy, zero with every link at y = 0 (J).

    Constant offsets (the base offset of Chain 2, the CoMs of the translating links)
    are left out: only differences of potential energy have meaning.
    """
    q_active = joint_positions('q_active', q_active)
    return (model.g1 * np.sin(q_active[..., 0])
            + model.g2 * np.sin(q_active[..., 0] + q_active[..., 1]))
