"""Closed-form dynamics of the parallelogram arm, vectorised for the hot paths.

Every moving link's centre of mass follows p = const + a e(q1) + b e(q1 + q2), with
e(t) = [cos t, sin t], and the link either turns with q1, turns with q1 + q2, or only
translates (links 3 and 6). Summing the links' kinetic and potential energies gives the
equations of motion of eq. (44),

    B(q) qdd + C(q, qd) qd + G(q) = tau,

in five lumped coefficients, the same form as a serial two-link arm:

    B11 = k0 + 2 k1 cos q2,  B12 = k2 + k1 cos q2,  B22 = k2,
    G1 = g1 cos q1 + g2 cos(q1 + q2),  G2 = g2 cos(q1 + q2).

This is a derivation independent of the chain-cutting method of `chain_dynamics`; the two
are cross-checked in the tests. Joint torques in N m, joints in rad.
"""

from dataclasses import dataclass
import functools

import numpy as np

from .kinematics import ARRAY_MATH, design_xi, SCALAR_MATH
from .mass_properties import link_inertias
from .params import Design
from ..validation import as_vectors


@dataclass(frozen=True)
class ArmCoefficients:
    """Lumped dynamic coefficients of the arm, each of shape (...) over designs.

    Attributes
    ----------
    k0, k1, k2 : ndarray
        Inertia coefficients (kg m^2).
    g1, g2 : ndarray
        Gravity coefficients (N m).
    """

    k0: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    g1: np.ndarray
    g2: np.ndarray


def arm_coefficients(design, mass_model):
    """Return the lumped coefficients for a Design or designs xi of shape (..., 5)."""
    if isinstance(design, Design):
        # One design is asked for again and again (services, trajectories): cache it.
        return _cached_coefficients(design, mass_model)
    return _coefficients(design_xi(design), mass_model)


@functools.lru_cache(maxsize=64)
def _cached_coefficients(design, mass_model):
    coef = _coefficients(design.xi, mass_model)
    return ArmCoefficients(**{name: float(value) for name, value in vars(coef).items()})


def _coefficients(xi, mass_model):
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
    k1 = g1 = g2 = 0.0
    for name, a, b in levers:
        mass = links[name].mass
        k0 = k0 + mass * (a ** 2 + b ** 2)
        k1 = k1 + mass * a * b
        k2 = k2 + mass * b ** 2
        g1 = g1 + mass * a
        g2 = g2 + mass * b
    gravity = mass_model.gravity
    return ArmCoefficients(k0=k0, k1=k1, k2=k2, g1=gravity * g1, g2=gravity * g2)


def mass_matrix(q_active, design, mass_model):
    """Return the joint-space inertia matrix B(q), shape (..., 2, 2) (kg m^2)."""
    q_active = as_vectors('q_active', q_active, 2)
    return _mass_matrix(q_active, arm_coefficients(design, mass_model))


def _mass_matrix(q_active, coef):
    b11, b12, b22 = np.broadcast_arrays(*inertia_entries(q_active[..., 1], coef, ARRAY_MATH))
    return np.stack([np.stack([b11, b12], axis=-1), np.stack([b12, b22], axis=-1)], axis=-2)


def inertia_entries(q2, coef, ops):
    """Return (B11, B12, B22) at elbow angles q2 for coefficients `coef` (kg m^2).

    `ops` is kinematics.ARRAY_MATH for arrays or SCALAR_MATH for plain floats.
    """
    coupling = coef.k1 * ops.cos(q2)
    return coef.k0 + 2.0 * coupling, coef.k2 + coupling, coef.k2


def velocity_torques(q_active, qd_active, design, mass_model):
    """Return the centrifugal and Coriolis torques C(q, qd) qd, shape (..., 2) (N m)."""
    q_active = as_vectors('q_active', q_active, 2)
    qd_active = as_vectors('qd_active', qd_active, 2)
    return _velocity_torques(q_active, qd_active, arm_coefficients(design, mass_model))


def _velocity_torques(q_active, qd_active, coef):
    return np.stack(np.broadcast_arrays(*velocity_entries(
        q_active[..., 1], qd_active[..., 0], qd_active[..., 1], coef, ARRAY_MATH)), axis=-1)


def velocity_entries(q2, qd1, qd2, coef, ops):
    """Return the two entries of C(q, qd) qd (N m); `ops` as for inertia_entries."""
    h = coef.k1 * ops.sin(q2)
    return -h * (2.0 * qd1 * qd2 + qd2 ** 2), h * qd1 ** 2


def gravity_torques(q_active, design, mass_model):
    """Return the gravity torques G(q), shape (..., 2) (N m)."""
    q_active = as_vectors('q_active', q_active, 2)
    return _gravity_torques(q_active, arm_coefficients(design, mass_model))


def _gravity_torques(q_active, coef):
    return np.stack(np.broadcast_arrays(*gravity_entries(
        q_active[..., 0], q_active[..., 1], coef, ARRAY_MATH)), axis=-1)


def gravity_entries(q1, q2, coef, ops):
    """Return the two entries of G(q) (N m); `ops` as for inertia_entries."""
    c12 = ops.cos(q1 + q2)
    return coef.g1 * ops.cos(q1) + coef.g2 * c12, coef.g2 * c12


@dataclass(frozen=True)
class MotionTerms:
    """The terms of eq. (44) at one state, each of shape (...).

    Attributes
    ----------
    mass_matrix : ndarray, shape (..., 2, 2)
        B(q) (kg m^2).
    velocity_torques : ndarray, shape (..., 2)
        C(q, qd) qd (N m).
    gravity_torques : ndarray, shape (..., 2)
        G(q) (N m).
    """

    mass_matrix: np.ndarray
    velocity_torques: np.ndarray
    gravity_torques: np.ndarray

    def torques(self, qdd_active):
        """Return tau = B qdd + C qd + G for accelerations of shape (..., 2) (N m)."""
        return (np.einsum('...ij,...j->...i', self.mass_matrix, qdd_active)
                + self.velocity_torques + self.gravity_torques)


def motion_terms(q_active, qd_active, design, mass_model):
    """Return B, C qd and G at the state (q_active, qd_active) as MotionTerms."""
    q_active = as_vectors('q_active', q_active, 2)
    qd_active = as_vectors('qd_active', qd_active, 2)
    coef = arm_coefficients(design, mass_model)
    return MotionTerms(_mass_matrix(q_active, coef), _velocity_torques(q_active, qd_active, coef),
                       _gravity_torques(q_active, coef))


def inverse_dynamics_point(q, qd, qdd, design, mass_model):
    """Return tau and the MotionTerms at one state given as plain floats (the services' path).

    Parameters
    ----------
    q, qd, qdd : sequence of 2 floats
        Active joint positions (rad), rates (rad/s), accelerations (rad/s^2), finite.
    design : Design
    mass_model : MassModel

    Returns
    -------
    tau_nm : tuple of 2 floats
        Actuator torques (N m).
    terms : MotionTerms
        B, C qd and G as nested tuples of floats.
    """
    coef = arm_coefficients(design, mass_model)
    b11, b12, b22 = inertia_entries(q[1], coef, SCALAR_MATH)
    velocity = velocity_entries(q[1], qd[0], qd[1], coef, SCALAR_MATH)
    gravity = gravity_entries(q[0], q[1], coef, SCALAR_MATH)
    tau_nm = (b11 * qdd[0] + b12 * qdd[1] + velocity[0] + gravity[0],
              b12 * qdd[0] + b22 * qdd[1] + velocity[1] + gravity[1])
    return tau_nm, MotionTerms(((b11, b12), (b12, b22)), velocity, gravity)


def inverse_dynamics(q_active, qd_active, qdd_active, design, mass_model):
    """Return the actuator torques tau = B qdd + C qd + G, shape (..., 2) (N m).

    Parameters
    ----------
    q_active, qd_active, qdd_active : array-like, shape (..., 2)
        Active joint positions (rad), rates (rad/s) and accelerations (rad/s^2).
    design : Design or array-like, shape (..., 5)
    mass_model : MassModel
    """
    qdd_active = as_vectors('qdd_active', qdd_active, 2)
    return motion_terms(q_active, qd_active, design, mass_model).torques(qdd_active)


def forward_dynamics(q_active, qd_active, tau, design, mass_model):
    """Return the joint accelerations qdd = B^-1 (tau - C qd - G), shape (..., 2) (rad/s^2)."""
    q_active = as_vectors('q_active', q_active, 2)
    qd_active = as_vectors('qd_active', qd_active, 2)
    tau = as_vectors('tau', tau, 2)
    coef = arm_coefficients(design, mass_model)
    bias = _velocity_torques(q_active, qd_active, coef) + _gravity_torques(q_active, coef)
    return np.linalg.solve(_mass_matrix(q_active, coef), (tau - bias)[..., None])[..., 0]


def kinetic_energy(q_active, qd_active, design, mass_model):
    """Return the kinetic energy 0.5 qd^T B qd, shape (...) (J)."""
    qd_active = as_vectors('qd_active', qd_active, 2)
    inertia = mass_matrix(q_active, design, mass_model)
    return 0.5 * np.einsum('...i,...ij,...j->...', qd_active, inertia, qd_active)


def potential_energy(q_active, design, mass_model):
    """Return the gravitational potential energy, zero with every link at y = 0 (J).

    Constant offsets (the base offset of Chain 2, the CoMs of the translating links)
    are left out: only differences of potential energy have meaning.
    """
    q_active = as_vectors('q_active', q_active, 2)
    coef = arm_coefficients(design, mass_model)
    return (coef.g1 * np.sin(q_active[..., 0])
            + coef.g2 * np.sin(q_active[..., 0] + q_active[..., 1]))
