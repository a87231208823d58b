"""Forward simulation of any declared mechanism: its generic DDM (eq. 43) integrated in time.

The state is [q_active, qd_active]; at each evaluation the passive joints follow by the
generic DGM in the declared modes (Mechanism.solve_passive) and qdd_active by the DDM of
mechanisms.dynamics, F being the force the end effector exerts. The integrator and its
bounds are model.simulate's. `energy_balance` checks a motion against energies computed
apart from the DDM: T = qd^T B qd / 2 from the bodies' Jacobians and V = sum m g y from the
bodies' positions, so that G = dV/dq and the velocity terms C qd are checked by the balance.

Time in s, joints in rad, torques in N m, forces in N (F0), energies in J.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from .dynamics import bodies, ddm, dynamics_terms
from .linalg import solve
from .solver import Configuration, Mechanism
from ..errors import ConvergenceError
from ..model.simulate import (
    ABSOLUTE_TOLERANCE, checked_options, checked_start, constant_force, constant_torque,
    EnergyBalance, integrate, MAX_STEPS, RELATIVE_TOLERANCE, torque_function, TorqueFunction,
    Trajectory)


def simulate_mechanism(mechanism: Mechanism, xi: npt.ArrayLike, q0: npt.ArrayLike,
                       qd0: npt.ArrayLike, duration: float,
                       torque: npt.ArrayLike | TorqueFunction | None = None,
                       f_ee_n: npt.ArrayLike | None = None,
                       t_eval: npt.ArrayLike | None = None,
                       on_progress: Callable[[float, float], Any] | None = None,
                       should_stop: Callable[[], bool] | None = None,
                       max_steps: int = MAX_STEPS) -> Trajectory:
    """Integrate a declared mechanism's motion from a start state (see model.simulate).

    Parameters
    ----------
    mechanism : Mechanism
    xi : array-like, shape (p,)
        The design in the file's parameter order.
    q0, qd0 : array-like, shape (2,)
        Start positions (rad) and rates (rad/s) of the active joints.
    duration, torque, f_ee_n, t_eval, on_progress, should_stop, max_steps
        As for model.simulate.simulate.

    Returns
    -------
    Trajectory

    Raises
    ------
    ConvergenceError
        If the loops do not close in the declared modes along the motion (it left them),
        or the integrator fails or needs more than `max_steps` steps.
    InputError, ParameterError
        As model.simulate.simulate.
    """
    duration, max_steps, samples = checked_options(duration, max_steps, t_eval)
    start = checked_start(q0, qd0)
    tau = torque_function(torque)
    force = constant_force(f_ee_n)
    design = np.asarray(xi, dtype=float)[None]
    values = mechanism.values(design)
    follower = PassiveFollower(mechanism, design, start[:2])
    force_column = None if force is None else force[:, None]

    def rate(t, state):
        q_active, qd_active = state[:2], state[2:]
        q, h, jacobian = follower.at(q_active, t)
        qdd = ddm(mechanism, values, q, h, jacobian, qd_active[:, None],
                  tau(t, q_active, qd_active)[:, None], force_column)
        return np.concatenate([qd_active, qdd[:, 0]])

    return integrate(rate, start, duration, samples, RELATIVE_TOLERANCE, ABSOLUTE_TOLERANCE,
                     on_progress, should_stop, max_steps)


class PassiveFollower:
    """The passive joints of one design along a motion, by Newton from the last state.

    The integrator asks for configurations close to each other: a tangent predictor
    (dq_P = J_PA dq_A, eq. 37) and a few Newton steps from the last one replace the
    generic DGM's continuation from the reference (Mechanism.solve_passive), which stays
    the fallback and the start.
    """

    NEWTON_STEPS = 8

    def __init__(self, mechanism: Mechanism, design: np.ndarray, q0: np.ndarray) -> None:
        self.mechanism = mechanism
        self.values = mechanism.values(design)
        self.geometry = mechanism.geometry(self.values, 1)
        self.design = design
        self.q = closed(mechanism, design, q0[:, None]).q.copy()

    def at(self, q_active: np.ndarray,
           t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return q_tree (n, 1), H (n, 2, 1) and J_man (2, 2, 1) at q_active (2,)."""
        mechanism = self.mechanism
        active, passive = mechanism.active, mechanism.passive
        q = self.q.copy()
        _, jacobian, _ = mechanism.closure(self.values, self.geometry, q, 1)
        q[passive] += np.einsum('paN,aN->pN', -solve(jacobian[:, passive], jacobian[:, active]),
                                q_active[:, None] - q[active])
        q[active] = q_active[:, None]
        for _ in range(self.NEWTON_STEPS):
            residual, jacobian, _ = mechanism.closure(self.values, self.geometry, q, 1)
            if np.all(np.abs(residual) < mechanism.spec.solver.tolerance):
                break
            q[passive] -= solve(jacobian[:, passive], residual)
        else:
            q = closed(mechanism, self.design, q_active[:, None], t_s).q
            _, jacobian, _ = mechanism.closure(self.values, self.geometry, q, 1)
        if not np.all(mechanism.in_modes(self.values, self.geometry, q, 1)):
            raise ConvergenceError(
                f'{mechanism.spec.name}: the motion left the declared modes at q = '
                f'{q_active.tolist()} rad at t = {t_s:.6g} s')
        self.q = q
        h = mechanism.velocity_map(jacobian)
        frames = mechanism.frames(self.geometry, q)
        joint, x, y = mechanism.end_effector(self.values, frames, 1)
        j_man = np.einsum('ikN,kaN->iaN', mechanism.point_jacobian(frames, joint, x, y), h)
        return q, h, j_man


def closed(mechanism: Mechanism, designs: np.ndarray, q_active: np.ndarray,
           t_s: float | None = None) -> Configuration:
    """Return the configurations of designs (N, p) at q_active (2, N).

    Raises
    ------
    ConvergenceError
        Where the loops do not close in the declared modes.
    """
    configuration = mechanism.solve_passive(designs, q_active)
    if not np.all(configuration.ok):
        first = int(np.flatnonzero(~configuration.ok)[0])
        when = '' if t_s is None else f' at t = {t_s:.6g} s'
        raise ConvergenceError(
            f'{mechanism.spec.name}: the loops do not close in the declared modes at q = '
            f'{q_active[:, first].tolist()} rad{when}: the motion left them')
    return configuration


def energy_balance(mechanism: Mechanism, xi: npt.ArrayLike, trajectory: Trajectory,
                   torque: npt.ArrayLike | None = None,
                   f_ee_n: npt.ArrayLike | None = None) -> EnergyBalance:
    """Return the EnergyBalance of a simulated motion of a declared mechanism.

    Parameters
    ----------
    mechanism : Mechanism
    xi : array-like, shape (p,)
    trajectory : Trajectory
        From `simulate_mechanism` with the same design, torque and force.
    torque, f_ee_n : None or array-like, shape (2,)
        The constant torques (N m) and end-effector force (N, F0); None: zero.
    """
    tau = constant_torque(torque)
    force = np.zeros(2) if f_ee_n is None else constant_force(f_ee_n)
    q_active, qd_active = trajectory.q_active, trajectory.qd_active
    values, configuration = _along(mechanism, xi, q_active)
    terms = dynamics_terms(mechanism, values, configuration.q, configuration.H,
                           frames=configuration.frames)
    kinetic = 0.5 * np.einsum('aN,abN,bN->N', qd_active.T, terms.B, qd_active.T)
    x_ee = end_effector_points(mechanism, values, configuration)
    return EnergyBalance(
        kinetic_j=kinetic, potential_j=potential_energy(mechanism, values, configuration),
        work_torque_j=(q_active - q_active[0]) @ tau,
        work_force_j=-(x_ee - x_ee[0]) @ force)


def potential_energy(mechanism: Mechanism, values: Any,
                     configuration: Configuration) -> np.ndarray:
    """Return V = sum_b m_b g y_b (N,) of the bodies' centres of mass (J; zero at y0 = 0)."""
    batch = configuration.q.shape[-1]
    elements = bodies(mechanism, values, batch)
    energy = np.zeros(batch)
    for joint, mass, u, v in zip(elements.joint, elements.mass, elements.u, elements.v):
        _, y = mechanism.point(configuration.frames, joint, u, v)
        energy += mass * mechanism.spec.gravity * y
    return energy


def end_effector_points(mechanism: Mechanism, values: Any,
                        configuration: Configuration) -> np.ndarray:
    """Return the end effector's positions X (N, 2) of configurations (m, F0)."""
    _, x, y = mechanism.end_effector(values, configuration.frames, configuration.q.shape[-1])
    return np.column_stack([x, y])


def end_effector_path(mechanism: Mechanism, xi: npt.ArrayLike,
                      q_active: np.ndarray) -> np.ndarray:
    """Return the end effector's positions X (N, 2) (m, F0) of one design's q_active (N, 2)."""
    return end_effector_points(mechanism, *_along(mechanism, xi, q_active))


def _along(mechanism: Mechanism, xi: npt.ArrayLike,
           q_active: np.ndarray) -> tuple[dict[str, Any], Configuration]:
    designs = np.repeat(np.asarray(xi, dtype=float)[None], len(q_active), axis=0)
    return mechanism.values(designs), closed(mechanism, designs, q_active.T)
