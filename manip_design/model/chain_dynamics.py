"""The report's inverse dynamics (eqs. 42-50): cut the loops, run each chain with Pinocchio.

The mechanism is cut at joints q4b and q2 into Chain 1 (links 1, 4, 6) and Chain 2
(links 2, 3, 5 and the massless cut link). Each chain's recursive Newton-Euler inverse
dynamics runs on the chain coordinates q_chains = H q_active (positions from eq. 20),
and the principle of virtual work maps the chain torques to the actuators,
tau = H^T tau_chains (eq. 47). H is constant for this mechanism, so qdd_chains =
H qdd_active exactly. The force F = [Fx Fy] (N, F0) the end effector exerts acts, as its
reaction -F, on the end point O3 of link 6, the last link of Chain 1 (the report's remark
after eq. 50: external forces enter the chain that holds the end effector); eq. (47) then
carries it to the actuators as J_man^T F (eq. 44). As in Pinocchio, a `ChainModels` is the
constant model and a `ChainData` the workspace each algorithm writes into; one data per
thread.

Joints in rad, torques in N m, gravity along -y0 of the base frame F0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from .chains import ACTIVE_COUNT, CHAIN1_JOINTS, chain_1, chain_2, dh_transform
from .domain import (
    bounded_vectors, Interval, JOINT_ACCELERATION_RAD_S2, JOINT_POSITION_RAD, JOINT_RATE_RAD_S,
    JOINT_TORQUE_NM, solve_regular_one)
from .kinematics import (
    CHAIN1_JOINT_NAMES, CHAIN2_JOINT_NAMES, CHAIN_JACOBIAN, end_effector_forces, passive_joints,
    passive_joints_point)
from .mass_properties import link_inertias
from .params import Design, MassModel
from ..errors import InputError

CHAIN1_LINKS = ('link1', 'link4', 'link6')
# The cut link between joint q4b and F3 carries no mass.
CHAIN2_LINKS = ('link2', 'link3', 'link5', None)
# The frame of Chain 1's model at the end point O3 of link 6: where F acts.
END_EFFECTOR_FRAME = 'O3'
# The chains' accelerations of the bias torques C qd + G (+ J^T F): none.
_AT_REST = np.zeros(len(CHAIN_JACOBIAN))


@dataclass(frozen=True)
class ChainModels:
    """Pinocchio models of both open chains of one design (constant; build once).

    Attributes
    ----------
    design : Design
    mass_model : MassModel
    chain1 : pinocchio.Model
        Chain 1: joints q1, q2, q3 carrying links 1, 4, 6, and the frame
        END_EFFECTOR_FRAME at O3.
    chain2 : pinocchio.Model
        Chain 2: joints q1b .. q4b carrying links 2, 3, 5 and the massless cut link.
    """

    design: Design
    mass_model: MassModel
    chain1: pin.Model
    chain2: pin.Model


@dataclass(frozen=True)
class ChainData:
    """Per-call workspace of both chains (pinocchio.Data, written by every algorithm)."""

    chain1: pin.Data
    chain2: pin.Data


def build_model(design: Design, mass_model: MassModel) -> ChainModels:
    """Build the Pinocchio models of Chain 1 and Chain 2.

    Parameters
    ----------
    design : Design
    mass_model : MassModel
        Masses, centres of mass and inertias come from `link_inertias`, each expressed in
        its link's D-H frame; gravity is [0, -mass_model.gravity, 0] in F0.

    Returns
    -------
    ChainModels
    """
    if not isinstance(design, Design):
        raise InputError(f'design must be a Design, got {type(design).__name__}')
    if not isinstance(mass_model, MassModel):
        raise InputError(f'mass_model must be a MassModel, got {type(mass_model).__name__}')
    links = link_inertias(design.xi, mass_model)
    gravity = pin.Motion(np.array([0.0, -mass_model.gravity, 0.0]), np.zeros(3))
    chain = chain_1(design)
    chain1 = _chain_model(chain, CHAIN1_JOINT_NAMES, [links[name] for name in CHAIN1_LINKS],
                          gravity)
    # O3 is the origin of Chain 1's last D-H frame F3, seen from the joint frame of q3.
    last = chain.joint_count - 1
    chain1.addFrame(pin.Frame(
        END_EFFECTOR_FRAME, chain1.njoints - 1,
        pin.SE3(dh_transform(0.0, chain.a[last], chain.d[last], chain.alpha[last])),
        pin.FrameType.OP_FRAME))
    return ChainModels(
        design=design, mass_model=mass_model, chain1=chain1,
        chain2=_chain_model(chain_2(design), CHAIN2_JOINT_NAMES,
                            [links[name] if name else None for name in CHAIN2_LINKS], gravity))


def _chain_model(chain, joint_names, bodies, gravity):
    model = pin.Model()
    model.name = '_'.join(joint_names)
    model.gravity = gravity
    parent, placement = 0, pin.SE3(chain.base)
    for joint, (name, body) in enumerate(zip(joint_names, bodies)):
        joint_id = model.addJoint(parent, pin.JointModelRZ(), placement, name)
        # The joint frame is F_{i-1} turned by q_i; the link's D-H frame F_i sits at
        # Trans(z, d) Trans(x, a) Rot(x, alpha) from it (eq. 6 with theta = 0).
        link_frame = pin.SE3(dh_transform(0.0, chain.a[joint], chain.d[joint],
                                          chain.alpha[joint]))
        model.appendBodyToJoint(joint_id, _body_inertia(body), link_frame)
        parent, placement = joint_id, link_frame
    return model


def _body_inertia(body):
    if body is None:
        return pin.Inertia.Zero()
    return pin.Inertia(float(body.mass), np.asarray(body.com, dtype=float),
                       np.diag(body.inertia_diag))


def create_data(models: ChainModels) -> ChainData:
    """Return a fresh ChainData workspace for `models`."""
    return ChainData(chain1=models.chain1.createData(), chain2=models.chain2.createData())


def _one_configuration(name: str, value: Any, interval: Interval) -> np.ndarray:
    array = bounded_vectors(name, value, ACTIVE_COUNT, interval)
    if array.ndim != 1:
        raise InputError(f'{name} must have shape (2,), got shape {array.shape}')
    return array


def chain_motion(models: ChainModels, q_active: npt.ArrayLike, qd_active: npt.ArrayLike,
                 qdd_active: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Expand the active motion to both chains' joints (eqs. 20, 37, 38).

    Parameters
    ----------
    models : ChainModels
    q_active, qd_active, qdd_active : array-like, shape (2,)
        Active joint positions (rad), rates (rad/s) and accelerations (rad/s^2).

    Returns
    -------
    q_chains, qd_chains, qdd_chains : ndarray, shape (7,)
        [q1 q2 q3 | q1b q2b q3b q4b] and their rates and accelerations.
    """
    q_active, qd_active, qdd_active = _active_motion(q_active, qd_active, qdd_active)
    q_chains = np.concatenate([q_active, passive_joints(q_active, models.design)])
    return q_chains, CHAIN_JACOBIAN @ qd_active, CHAIN_JACOBIAN @ qdd_active


def _active_motion(q_active, qd_active, qdd_active):
    return (_one_configuration('q_active', q_active, JOINT_POSITION_RAD),
            _one_configuration('qd_active', qd_active, JOINT_RATE_RAD_S),
            _one_configuration('qdd_active', qdd_active, JOINT_ACCELERATION_RAD_S2))


def _split_rnea(models, data, q_chains, qd_chains, qdd_chains, f_ee_n=None):
    split = CHAIN1_JOINTS
    chain1 = (models.chain1, data.chain1, q_chains[:split], qd_chains[:split],
              qdd_chains[:split])
    return np.concatenate([
        pin.rnea(*chain1) if f_ee_n is None else pin.rnea(
            *chain1, _reaction_on_link6(models.chain1, data.chain1, q_chains[:split], f_ee_n)),
        pin.rnea(models.chain2, data.chain2, q_chains[split:], qd_chains[split:],
                 qdd_chains[split:]),
    ])


def _reaction_on_link6(model, data, q_chain1, f_ee_n):
    """Return Chain 1's external forces: -F at O3 on link 6, in its joint frame (pin.Force)."""
    pin.forwardKinematics(model, data, q_chain1)
    frame = model.frames[model.getFrameId(END_EFFECTOR_FRAME)]
    world_to_frame = (data.oMi[frame.parentJoint] * frame.placement).rotation.T
    reaction = world_to_frame @ np.array([-f_ee_n[0], -f_ee_n[1], 0.0])
    forces = [pin.Force.Zero() for _ in range(model.njoints)]
    forces[frame.parentJoint] = frame.placement.act(pin.Force(reaction, np.zeros(3)))
    return forces


def _reduced_mass_matrix(models, data, q_chains):
    split = CHAIN1_JOINTS
    inertia_1 = pin.crba(models.chain1, data.chain1, q_chains[:split])
    inertia_2 = pin.crba(models.chain2, data.chain2, q_chains[split:])
    h_1, h_2 = CHAIN_JACOBIAN[:split], CHAIN_JACOBIAN[split:]
    return h_1.T @ inertia_1 @ h_1 + h_2.T @ inertia_2 @ h_2


def _one_force(f_ee_n: npt.ArrayLike | None) -> np.ndarray | None:
    if f_ee_n is None:
        return None
    force = end_effector_forces('f_ee_n', f_ee_n)
    if force.ndim != 1:
        raise InputError(f'f_ee_n must have shape (2,), got shape {force.shape}')
    return force


def chain_torques(models: ChainModels, data: ChainData, q_active: npt.ArrayLike,
                  qd_active: npt.ArrayLike, qdd_active: npt.ArrayLike,
                  f_ee_n: npt.ArrayLike | None = None) -> np.ndarray:
    """Return the torques of every joint of the cut chains, tau_chains, shape (7,) (N m).

    Recursive Newton-Euler on each chain, gravity included, and Chain 1 loaded at O3 by
    the reaction -F of the force F = [Fx Fy] (N, F0) the end effector exerts, if given.
    """
    return _split_rnea(models, data, *chain_motion(models, q_active, qd_active, qdd_active),
                       _one_force(f_ee_n))


def inverse_dynamics(models: ChainModels, data: ChainData, q_active: npt.ArrayLike,
                     qd_active: npt.ArrayLike, qdd_active: npt.ArrayLike,
                     f_ee_n: npt.ArrayLike | None = None) -> np.ndarray:
    """Return the actuator torques tau = H^T tau_chains of eq. (47), shape (2,) (N m).

    Parameters
    ----------
    models : ChainModels
    data : ChainData
    q_active, qd_active, qdd_active : array-like, shape (2,)
        Active joint positions (rad), rates (rad/s) and accelerations (rad/s^2).
    f_ee_n : array-like, shape (2,), optional
        The force F = [Fx Fy] the end effector exerts on its surroundings (N, F0), within
        domain.FORCE_N. Default: none (F = 0).
    """
    return CHAIN_JACOBIAN.T @ chain_torques(models, data, q_active, qd_active, qdd_active,
                                            f_ee_n)


def force_torques(models: ChainModels, data: ChainData, q_active: npt.ArrayLike,
                  f_ee_n: npt.ArrayLike) -> np.ndarray:
    """Return the actuator torques that let the end effector exert F, shape (2,) (N m).

    The difference of the chains' IDM at rest with and without F: J_man^T F of eq. (44),
    found through Pinocchio without the closed-form Jacobian.
    """
    zero = np.zeros(ACTIVE_COUNT)
    return (inverse_dynamics(models, data, q_active, zero, zero, f_ee_n)
            - gravity_torques(models, data, q_active))


def gravity_torques(models: ChainModels, data: ChainData, q_active: npt.ArrayLike) -> np.ndarray:
    """Return G(q_active) of eq. (44), the IDM at rest, shape (2,) (N m)."""
    zero = np.zeros(ACTIVE_COUNT)
    return inverse_dynamics(models, data, q_active, zero, zero)


def velocity_torques(models: ChainModels, data: ChainData, q_active: npt.ArrayLike,
                     qd_active: npt.ArrayLike) -> np.ndarray:
    """Return C(q_active, qd_active) qd_active of eq. (44), shape (2,) (N m)."""
    zero = np.zeros(ACTIVE_COUNT)
    return (inverse_dynamics(models, data, q_active, qd_active, zero)
            - gravity_torques(models, data, q_active))


def mass_matrix(models: ChainModels, data: ChainData, q_active: npt.ArrayLike) -> np.ndarray:
    """Return B(q_active) = H^T diag(M_chain1, M_chain2) H, shape (2, 2) (kg m^2).

    M_chain are the chains' joint-space inertia matrices from the composite rigid body
    algorithm; H maps active to chain accelerations.
    """
    zero = np.zeros(ACTIVE_COUNT)
    q_chains, _, _ = chain_motion(models, q_active, zero, zero)
    return _reduced_mass_matrix(models, data, q_chains)


def forward_dynamics(models: ChainModels, data: ChainData, q_active: npt.ArrayLike,
                     qd_active: npt.ArrayLike, tau: npt.ArrayLike,
                     f_ee_n: npt.ArrayLike | None = None) -> np.ndarray:
    """Return the DDM of eq. (43): qdd = B^-1 (tau - C qd - G - J_man^T F), shape (2,).

    Joint accelerations in rad/s^2.

    Parameters
    ----------
    models : ChainModels
    data : ChainData
    q_active, qd_active : array-like, shape (2,)
        Active joint positions (rad) and rates (rad/s).
    tau : array-like, shape (2,)
        Actuator torques (N m).
    f_ee_n : array-like, shape (2,), optional
        The force F = [Fx Fy] the end effector exerts (N, F0). Default: none (F = 0).
    """
    tau = _one_configuration('tau', tau, JOINT_TORQUE_NM)
    q, qd, _ = _active_motion(q_active, qd_active, np.zeros(ACTIVE_COUNT))
    return forward_dynamics_checked(models, data, q, qd, tau, _one_force(f_ee_n))


def forward_dynamics_checked(models: ChainModels, data: ChainData, q_active: np.ndarray,
                             qd_active: np.ndarray, tau: np.ndarray,
                             f_ee_n: np.ndarray | None = None) -> np.ndarray:
    """Return the DDM of `forward_dynamics` for inputs the caller has already checked.

    The integrator's hot path (`simulate`): the same arithmetic as `forward_dynamics`,
    without converting and checking its arguments at every evaluation.

    Parameters
    ----------
    models : ChainModels
    data : ChainData
    q_active, qd_active, tau : ndarray, shape (2,)
        Float arrays inside the domain: positions (rad), rates (rad/s), torques (N m).
    f_ee_n : ndarray, shape (2,), optional
        A checked force F the end effector exerts (N, F0).

    Returns
    -------
    ndarray, shape (2,)
        Joint accelerations (rad/s^2).
    """
    q_chains = np.array((q_active[0], q_active[1],
                         *passive_joints_point(q_active[0], q_active[1], models.design)))
    bias = CHAIN_JACOBIAN.T @ _split_rnea(models, data, q_chains, CHAIN_JACOBIAN @ qd_active,
                                          _AT_REST, f_ee_n)
    return solve_regular_one(_reduced_mass_matrix(models, data, q_chains), tau - bias,
                             'the mass matrix B(q)')
