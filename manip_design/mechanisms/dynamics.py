"""Dynamics of a declared mechanism: the IDM by chain cutting, and the DDM from it (eqs. 42-50).

Two paths compute the same torques tau = H^T tau_chains + J_man^T F, F being the force the
end effector exerts (its reaction -F acts on the end effector's link):

- `pinocchio_idm`, the report's method for one configuration: every open chain becomes a
  Pinocchio model (revolute joints about z, the declared masses on their links), the
  chains' joints move with qd_chains = H qd_A and qdd_chains = H qdd_A + Hdot qd_A, and
  recursive Newton-Euler (pin.rnea) gives each chain's joint torques; the cut constraints do
  no virtual work, so tau = H^T tau_chains (eq. 47).
- `idm` and its parts, vectorised over configurations with numpy: the same virtual-work
  projection written for planar rigid bodies, tau = sum_b H^T (J_b^T m_b (a_b + g y0) +
  J_w,b^T Izz_b alpha_b), with a_b and alpha_b the bodies' accelerations on the cut chains.
  B(q) and G(q) of eq. (44) come from the same Jacobians; the criterion uses them.

The DDM (eq. 43) follows from the IDM: qdd = B^-1 (tau - IDM(q, qd, 0)). Torques in N m,
masses in kg, gravity along -y0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .linalg import solve
from .solver import Frames, Mechanism


@dataclass(frozen=True)
class Bodies:
    """The declared mass elements evaluated for a batch, arrays of shape (N,) each.

    Attributes
    ----------
    joint : tuple of int
        The joint whose link carries each element.
    mass, u, v, izz : tuple of ndarray
        Mass (kg), centre of mass in the joint's frame (m) and inertia about it (kg m^2).
    """

    joint: tuple[int, ...]
    mass: tuple[np.ndarray, ...]
    u: tuple[np.ndarray, ...]
    v: tuple[np.ndarray, ...]
    izz: tuple[np.ndarray, ...]


def bodies(mechanism: Mechanism, values: Mapping[str, Any], batch: int) -> Bodies:
    """Evaluate the mass elements of the file (cylinder, point, rigid) for a batch."""
    joints, masses, us, vs, izzs = [], [], [], [], []
    for element in mechanism.spec.masses:
        e = {key: np.broadcast_to(np.asarray(expr(values), dtype=float), (batch,))
             for key, expr in element.values.items()}
        if element.kind == 'cylinder':
            length = np.hypot(e['x1'] - e['x0'], e['y1'] - e['y0'])
            mass = e['density'] * np.pi * e['radius'] ** 2 * length
            u, v = 0.5 * (e['x0'] + e['x1']), 0.5 * (e['y0'] + e['y1'])
            izz = mass * (e['radius'] ** 2 / 4.0 + length ** 2 / 12.0)
        else:
            mass, u, v = e['mass'], e['x'], e['y']
            izz = e['izz'] if element.kind == 'rigid' else np.zeros(batch)
        joints.append(element.joint)
        masses.append(mass)
        us.append(u)
        vs.append(v)
        izzs.append(izz)
    return Bodies(tuple(joints), tuple(masses), tuple(us), tuple(vs), tuple(izzs))


def take_bodies(elements: Bodies, index: np.ndarray) -> Bodies:
    """Return per-design mass elements (arrays (K,)) taken at each pair's design `index`."""
    def take(arrays):
        return tuple(np.take(array, index) for array in arrays)

    return Bodies(elements.joint, take(elements.mass), take(elements.u), take(elements.v),
                  take(elements.izz))


@dataclass(frozen=True)
class DynamicsTerms:
    """The terms of eq. (44) at a batch of configurations.

    Attributes
    ----------
    B : ndarray, shape (2, 2, N)
        Mass matrix (kg m^2).
    G : ndarray, shape (2, N)
        Gravity torques (N m).
    C_qd : ndarray, shape (2, N)
        Centrifugal and Coriolis torques (N m), zero without joint rates.
    """

    B: np.ndarray
    G: np.ndarray
    C_qd: np.ndarray


def dynamics_terms(mechanism: Mechanism, values: Mapping[str, Any], q: np.ndarray,
                   h: np.ndarray, qd_active: np.ndarray | None = None,
                   frames: Frames | None = None,
                   elements: Bodies | None = None) -> DynamicsTerms:
    """Return B, G and C qd at configurations q (n, N) with velocity maps H (n, 2, N).

    Parameters
    ----------
    mechanism : Mechanism
    values : mapping
        The geometric names of the designs (Mechanism.values).
    q : ndarray, shape (n, N)
    h : ndarray, shape (n, 2, N)
    qd_active : ndarray, shape (2, N), optional
        Active joint rates (rad/s); default zero.
    frames : Frames, optional
        Those of q, if known.
    elements : Bodies, optional
        The mass elements of the batch, if known.
    """
    batch = q.shape[-1]
    geometry = mechanism.geometry(values, batch) if frames is None or qd_active is not None \
        else {}
    frames = mechanism.frames(geometry, q) if frames is None else frames
    elements = bodies(mechanism, values, batch) if elements is None else elements
    gravity = mechanism.spec.gravity
    inertia = np.zeros((2, 2, batch))
    weight = np.zeros((2, batch))
    velocity = np.zeros((2, batch))
    if qd_active is not None:
        qd = np.einsum('kaN,aN->kN', h, qd_active)
        qdd_bias = mechanism.velocity_bias(values, geometry, q, qd_active, h)
        pivots = mechanism.pivot_velocities(frames, qd)
    turning: dict[int, np.ndarray] = {}
    for joint, mass, u, v, izz in zip(elements.joint, elements.mass, elements.u, elements.v,
                                      elements.izz):
        x, y = mechanism.point(frames, joint, u, v)
        moving = mechanism.moving[joint].tolist()
        if joint not in turning:
            turning[joint] = _sum_rows([h[k] for k in moving])
        # The CoM's Jacobian over the active joints, row by row (only the joints that move
        # it), and the link's angular rate per active rate. Sums and products in a fixed
        # order, without (moving, 2, N) temporaries: the grid searches' ties between mirror
        # designs stay broken as before.
        jv_x = _sum_rows([(frames.py[k] - y) * h[k] for k in moving])
        jv_y = _sum_rows([(x - frames.px[k]) * h[k] for k in moving])
        jw_a = turning[joint]
        for a in range(2):
            for b in range(2):
                inertia[a, b] += (mass * (jv_x[a] * jv_x[b] + jv_y[a] * jv_y[b])
                                  + izz * jw_a[a] * jw_a[b])
        weight += mass * gravity * jv_y
        if qd_active is not None:
            jv = mechanism.point_jacobian(frames, joint, x, y)
            acc = (np.einsum('ikN,kN->iN', jv, qdd_bias)
                   + mechanism.point_bias(frames, joint, x, y, qd, pivots))
            alpha = mechanism.S[joint] @ qdd_bias
            velocity += (mass * np.einsum('iaN,iN->aN', np.stack([jv_x, jv_y]), acc)
                         + izz * alpha * jw_a)
    return DynamicsTerms(B=inertia, G=weight, C_qd=velocity)


def _sum_rows(rows: list[np.ndarray]) -> np.ndarray:
    """Return rows[0] + rows[1] + ... in that order (an axis-0 sum's order)."""
    total = rows[0]
    for row in rows[1:]:
        total = total + row
    return total


def force_torques(jacobian: np.ndarray, f_ee_n: np.ndarray) -> np.ndarray:
    """Return J_man^T F (2, N) for J_man (2, 2, N) and forces F (2, N) (N m)."""
    return np.einsum('iaN,iN->aN', jacobian, f_ee_n)


def idm(mechanism: Mechanism, values: Mapping[str, Any], q: np.ndarray, h: np.ndarray,
        jacobian: np.ndarray, qd_active: np.ndarray, qdd_active: np.ndarray,
        f_ee_n: np.ndarray | None = None) -> tuple[np.ndarray, DynamicsTerms]:
    """Return tau = B qdd + C qd + G + J_man^T F (2, N) and its terms."""
    terms = dynamics_terms(mechanism, values, q, h, qd_active)
    tau = np.einsum('abN,bN->aN', terms.B, qdd_active) + terms.C_qd + terms.G
    if f_ee_n is not None:
        tau = tau + force_torques(jacobian, f_ee_n)
    return tau, terms


def ddm(mechanism: Mechanism, values: Mapping[str, Any], q: np.ndarray, h: np.ndarray,
        jacobian: np.ndarray, qd_active: np.ndarray, tau: np.ndarray,
        f_ee_n: np.ndarray | None = None) -> np.ndarray:
    """Return the DDM of eq. (43), qdd = B^-1 (tau - IDM(q, qd, 0)), shape (2, N) (rad/s^2)."""
    bias, terms = idm(mechanism, values, q, h, jacobian, qd_active, np.zeros_like(qd_active),
                      f_ee_n)
    return solve(terms.B, tau - bias)


def pinocchio_idm(mechanism: Mechanism, values: Mapping[str, Any], q: np.ndarray,
                  h: np.ndarray, qd_active: np.ndarray, qdd_active: np.ndarray,
                  f_ee_n: np.ndarray | None = None) -> np.ndarray:
    """Return tau (2,) of one configuration by the report's chain cutting on Pinocchio.

    Parameters
    ----------
    mechanism : Mechanism
    values : mapping
        The geometric names of one design (arrays of shape (1,)).
    q : ndarray, shape (n, 1)
    h : ndarray, shape (n, 2, 1)
    qd_active, qdd_active : ndarray, shape (2,)
    f_ee_n : ndarray, shape (2,), optional
        The force the end effector exerts (N, F0).
    """
    import pinocchio as pin  # only this path needs it

    geometry = mechanism.geometry(values, 1)
    qd_tree = h[..., 0] @ qd_active
    qdd_tree = h[..., 0] @ qdd_active + mechanism.velocity_bias(
        values, geometry, q, qd_active[:, None], h)[:, 0]
    elements = bodies(mechanism, values, 1)
    tau_tree = np.zeros(mechanism.n)
    ee_joint, ee_u, ee_v, _ = mechanism.attachment(mechanism.spec.end_effector, values, 1)
    for chain in mechanism.spec.chains:
        index = list(chain.joints)
        model = _chain_model(pin, mechanism, geometry, elements, index)
        data = model.createData()
        arguments = [model, data, q[index, 0], qd_tree[index], qdd_tree[index]]
        if f_ee_n is not None and ee_joint in index:
            arguments.append(_reaction(pin, model, data, q[index, 0], index.index(ee_joint),
                                       geometry['length'][ee_joint, 0] + ee_u[0], ee_v[0],
                                       f_ee_n))
        tau_tree[index] = pin.rnea(*arguments)
    return h[..., 0].T @ tau_tree


def _chain_model(pin: Any, mechanism: Mechanism, geometry: Mapping[str, np.ndarray],
                 elements: Bodies, index: list[int]) -> Any:
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -mechanism.spec.gravity, 0.0]), np.zeros(3))
    first = index[0]
    placement = _planar(pin, geometry['bx'][first, 0], geometry['by'][first, 0],
                        geometry['ba'][first, 0] + geometry['offset'][first, 0])
    parent = 0
    for position, joint in enumerate(index):
        if position:
            previous = index[position - 1]
            placement = _planar(pin, geometry['length'][previous, 0], 0.0,
                                geometry['offset'][joint, 0])
        parent = model.addJoint(parent, pin.JointModelRZ(), placement,
                                mechanism.spec.joints[joint].name)
        # The joint frame sits at the pivot; the link's frame F_i, where the file's local
        # coordinates are given, at Trans(x, length) from it.
        length = geometry['length'][joint, 0]
        for body, mass, u, v, izz in zip(elements.joint, elements.mass, elements.u,
                                         elements.v, elements.izz):
            if body == joint:
                model.appendBodyToJoint(parent, pin.Inertia(
                    float(mass[0]), np.array([length + u[0], v[0], 0.0]),
                    np.diag([izz[0], izz[0], izz[0]])), pin.SE3.Identity())
    return model


def _planar(pin: Any, x: float, y: float, angle: float) -> Any:
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return pin.SE3(rotation, np.array([x, y, 0.0]))


def _reaction(pin: Any, model: Any, data: Any, q_chain: np.ndarray, joint: int, u: float,
              v: float, f_ee_n: np.ndarray) -> list[Any]:
    """Return the chain's external forces: -F at the end effector, in its joint's frame."""
    pin.forwardKinematics(model, data, q_chain)
    rotation = data.oMi[joint + 1].rotation
    linear = rotation.T @ np.array([-f_ee_n[0], -f_ee_n[1], 0.0])
    forces = [pin.Force.Zero() for _ in range(model.njoints)]
    forces[joint + 1] = pin.Force(linear, np.cross(np.array([u, v, 0.0]), linear))
    return forces
