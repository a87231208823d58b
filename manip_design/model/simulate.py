"""Forward simulation of the closed-loop arm: the DDM of eq. (43) integrated in time.

The state is [q_active, qd_active]; its rate is [qd_active, DDM(tau, F, q_active,
qd_active)], with the DDM of `chain_dynamics` (the report's chain-cutting method through
Pinocchio), F being the force the end effector exerts (eq. 43, 44). The integrator is
scipy's 8th-order Dormand-Prince pair DOP853, the one solve_ivp runs, stepped here one
accepted step at a time so that progress is reported and a stop request honoured between
steps. `energy_balance` checks a motion against the closed-form energies: kinetic plus
potential energy change by the work of the torques and of the surroundings' reaction -F.
Time in s, joints in rad, torques in N m, forces in N (F0), energies in J.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from . import chain_dynamics, dynamics
from .chains import ACTIVE_COUNT
from .domain import bounded_vectors, JOINT_POSITION_RAD, JOINT_RATE_RAD_S, JOINT_TORQUE_NM
from .kinematics import dgm, end_effector_forces
from .params import Design, MassModel
from ..errors import ConvergenceError, InputError, ParameterError
from ..validation import as_vectors, positive_number, whole_number

# Tight enough that the integration error stays far below any physical effect of
# interest (energy drift ~1e-11 of the energy swing over seconds), yet a 2 s fall takes
# only a few hundred steps.
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
RELATIVE_TOLERANCE = 1e-11
ABSOLUTE_TOLERANCE = 1e-12
# Bounds on the work of one call: accepted integrator steps (a few hundred per second of
# motion of the arm; each costs about a millisecond) and requested samples.
MAX_STEPS = 100_000
MAX_SAMPLES = 100_000
# The integrator's longest step (s). The arm's motions take steps of a few tens of ms (a
# fall: 14 ms on average, 44 ms at most); only a motion at rest would take longer ones. The
# cap makes the work of a duration known in advance: at least duration / MAX_STEP_S steps,
# so a duration beyond max_steps * MAX_STEP_S is refused before any integration.
MAX_STEP_S = 0.1


@dataclass(frozen=True)
class Trajectory:
    """A simulated motion of the active joints.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times from 0 (s): the integrator's accepted steps, or the requested sample times.
    q_active : ndarray, shape (N, 2)
        [q1 q2] (rad).
    qd_active : ndarray, shape (N, 2)
        [qd1 qd2] (rad/s).
    cancelled : bool
        Whether `should_stop` ended the simulation before `duration`; the arrays then end
        where it stopped.
    """

    t: np.ndarray
    q_active: np.ndarray
    qd_active: np.ndarray
    cancelled: bool


def torque_function(torque: npt.ArrayLike | TorqueFunction | None) -> TorqueFunction:
    """Return tau(t, q_active, qd_active) -> (2,) for a torque specification.

    Parameters
    ----------
    torque : None, array-like of shape (2,), or callable
        None: the arm is unactuated; an array: constant torques (N m); a callable
        tau(t, q_active, qd_active) returning shape (2,).
    """
    if torque is None:
        torque = np.zeros(ACTIVE_COUNT)
    if callable(torque):
        def checked(t, q_active, qd_active):
            return _torque(torque(t, q_active, qd_active))
        return checked
    constant = _torque(torque)
    return lambda t, q_active, qd_active: constant


def _torque(value):
    return JOINT_TORQUE_NM.check_array('tau', _vector('torque', value))


def _check_samples(t_eval, duration):
    samples = np.asarray(t_eval, dtype=float)
    if samples.ndim != 1 or samples.size == 0:
        raise InputError(f't_eval must be a non-empty 1-D array, got shape {samples.shape}')
    if samples.size > MAX_SAMPLES:
        raise InputError(f't_eval holds {samples.size} times, more than {MAX_SAMPLES}')
    if (not np.all(np.isfinite(samples)) or samples[0] < 0.0 or samples[-1] > duration
            or np.any(np.diff(samples) <= 0.0)):
        raise InputError(f't_eval must increase strictly within [0, {duration}] s')
    return samples


def simulate(design: Design, mass_model: MassModel, q0: npt.ArrayLike, qd0: npt.ArrayLike,
             duration: float, torque: npt.ArrayLike | TorqueFunction | None = None,
             f_ee_n: npt.ArrayLike | None = None, t_eval: npt.ArrayLike | None = None,
             rtol: float = RELATIVE_TOLERANCE, atol: float = ABSOLUTE_TOLERANCE,
             on_progress: Callable[[float, float], Any] | None = None,
             should_stop: Callable[[], bool] | None = None,
             max_steps: int = MAX_STEPS) -> Trajectory:
    """Integrate the closed-loop motion from a start state under given torques.

    Parameters
    ----------
    design : Design
    mass_model : MassModel
    q0, qd0 : array-like, shape (2,)
        Start positions (rad) and rates (rad/s) of the active joints.
    duration : float
        Simulated time (s), finite and positive.
    torque : None, array-like of shape (2,), or callable, optional
        Actuator torques: see `torque_function`. Default: unactuated.
    f_ee_n : array-like, shape (2,), optional
        A constant force F = [Fx Fy] the end effector exerts on its surroundings (N, F0):
        their reaction -F acts on the arm. Default: none (F = 0).
    t_eval : array-like, shape (N,), optional
        At most MAX_SAMPLES sample times, strictly increasing within [0, duration] (s),
        read from the integrator's dense output. Default: the accepted steps, 0 included.
    rtol, atol : float
        The integrator's relative and absolute error tolerances.
    on_progress : callable, optional
        Called as on_progress(t, duration) after every accepted step (s).
    should_stop : callable, optional
        Called after every accepted step; returning True ends the simulation there.
    max_steps : int
        The most accepted steps allowed, from 1 to MAX_STEPS.

    Returns
    -------
    Trajectory

    Raises
    ------
    ParameterError
        If `duration` is not finite and positive, or `max_steps` not a whole number from 1
        to MAX_STEPS.
    InputError
        If a state, the torque, the force or `t_eval` has the wrong shape or is not finite,
        or the state lies outside the domain of joint motion.
    ConvergenceError
        If the integrator fails, or needs more than `max_steps` steps.
    """
    duration, max_steps, samples = checked_options(duration, max_steps, t_eval)
    start = checked_start(q0, qd0)
    tau = torque_function(torque)
    force = constant_force(f_ee_n)
    models = chain_dynamics.build_model(design, mass_model)
    data = chain_dynamics.create_data(models)

    def rate(t, state):
        q_active, qd_active = checked_state(state)
        qdd_active = chain_dynamics.forward_dynamics_checked(
            models, data, q_active, qd_active, tau(t, q_active, qd_active), force)
        return np.concatenate([qd_active, qdd_active])

    return integrate(rate, start, duration, samples, rtol, atol, on_progress, should_stop,
                     max_steps)


def integrate(rate: Callable[[float, np.ndarray], np.ndarray], start: np.ndarray,
              duration: float, samples: np.ndarray | None, rtol: float, atol: float,
              on_progress: Callable[[float, float], Any] | None,
              should_stop: Callable[[], bool] | None, max_steps: int) -> Trajectory:
    """Integrate a state [q_active, qd_active] (4,) by DOP853, step by step (see simulate).

    `rate(t, state)` returns [qd_active, qdd_active]; `samples` are checked sample times
    (s) or None for the accepted steps. Any mechanism's DDM integrates through here.
    """
    # scipy.integrate costs a process 0.2 s to import: only where a motion is integrated.
    from scipy.integrate import DOP853
    solver = DOP853(rate, 0.0, start, duration, rtol=rtol, atol=atol, max_step=MAX_STEP_S)
    record, cancelled = _run(solver, samples, on_progress, should_stop, max_steps)
    states = np.reshape(record.states, (-1, 2 * ACTIVE_COUNT))
    return Trajectory(t=np.asarray(record.times, dtype=float), q_active=states[:, :ACTIVE_COUNT],
                      qd_active=states[:, ACTIVE_COUNT:], cancelled=cancelled)


def checked_start(q0: npt.ArrayLike, qd0: npt.ArrayLike) -> np.ndarray:
    """Return the start state [q0, qd0] (4,), each within the domain of joint motion."""
    return np.concatenate([_vector('q0', q0, JOINT_POSITION_RAD),
                           _vector('qd0', qd0, JOINT_RATE_RAD_S)])


def checked_state(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (q_active, qd_active) of an integrator's state (4,), inside the joint domain.

    A few float comparisons at every evaluation; the full check names what lies outside.

    Raises
    ------
    InputError
        If a position or a rate is not finite or lies outside the domain of joint motion.
    """
    q_active, qd_active = state[:ACTIVE_COUNT], state[ACTIVE_COUNT:]
    # NaN fails every comparison, so it takes the full check too.
    position, rate = JOINT_POSITION_RAD.upper, JOINT_RATE_RAD_S.upper
    if not (abs(q_active[0]) <= position and abs(q_active[1]) <= position
            and abs(qd_active[0]) <= rate and abs(qd_active[1]) <= rate):
        bounded_vectors('q_active', q_active, ACTIVE_COUNT, JOINT_POSITION_RAD)
        bounded_vectors('qd_active', qd_active, ACTIVE_COUNT, JOINT_RATE_RAD_S)
    return q_active, qd_active


def checked_options(duration: float, max_steps: int,
                    t_eval: npt.ArrayLike | None) -> tuple[float, int, np.ndarray | None]:
    """Return (duration, max_steps, samples) checked as `simulate` checks them.

    Raises
    ------
    ParameterError
        Also if the duration needs more than `max_steps` steps of at most MAX_STEP_S.
    """
    duration = positive_number('duration', duration)
    max_steps = _step_limit(max_steps)
    if duration > max_steps * MAX_STEP_S:
        raise ParameterError(
            f'duration {duration:g} s needs at least {duration / MAX_STEP_S:.4g} integrator '
            f'steps of at most {MAX_STEP_S:g} s, more than max_steps = {max_steps}: at most '
            f'{max_steps * MAX_STEP_S:g} s')
    return (duration, max_steps,
            None if t_eval is None else _check_samples(t_eval, duration))


def constant_force(f_ee_n: npt.ArrayLike | None) -> np.ndarray | None:
    """Return a checked constant end-effector force (2,) (N, F0), or None."""
    return None if f_ee_n is None else _force(f_ee_n)


def constant_torque(torque: npt.ArrayLike | TorqueFunction | None) -> np.ndarray:
    """Return the constant torques (2,) an energy balance needs (N m; None: zero)."""
    if callable(torque):
        raise InputError('the energy balance needs constant torques')
    return np.zeros(ACTIVE_COUNT) if torque is None else _vector('torque', torque)


def _vector(name, value, interval=None):
    array = (as_vectors(name, value, ACTIVE_COUNT) if interval is None
             else bounded_vectors(name, value, ACTIVE_COUNT, interval))
    if array.ndim != 1:
        raise InputError(f'{name} must have shape (2,), got shape {array.shape}')
    return array


def _force(f_ee_n):
    force = end_effector_forces('f_ee_n', f_ee_n)
    if force.ndim != 1:
        raise InputError(f'f_ee_n must have shape (2,), got shape {force.shape}')
    return force


def _step_limit(max_steps):
    steps = whole_number('max_steps', max_steps, minimum=1)
    if steps > MAX_STEPS:
        raise ParameterError(f'max_steps must be at most {MAX_STEPS}, got {steps}')
    return steps


def _run(solver, samples, on_progress, should_stop, max_steps):
    record = _StepRecorder(solver, samples)
    cancelled = False
    steps = 0
    while solver.status == 'running':
        if steps == max_steps:
            raise ConvergenceError(f'integration stopped at t = {solver.t:.6g} s: more than '
                                   f'{max_steps} steps (a shorter duration or a higher '
                                   'step limit)')
        steps += 1
        try:
            message = solver.step()
        except InputError as error:
            # A state beyond the domain of joint motion (domain.py): the motion ran away.
            raise ConvergenceError(f'integration failed at t = {solver.t:.6g} s: the state '
                                   f'left the domain, {error}') from None
        if solver.status == 'failed':
            raise ConvergenceError(f'integration failed at t = {solver.t:.6g} s: {message}')
        record.step()
        if on_progress is not None:
            on_progress(solver.t, solver.t_bound)
        if solver.status == 'running' and should_stop is not None and should_stop():
            cancelled = True
            break
    return record, cancelled


class _StepRecorder:
    """Keeps every accepted step, or the sample times the steps have passed."""

    def __init__(self, solver, samples):
        self.solver = solver
        self.pending = samples
        self.times, self.states = [], []
        if samples is None or samples[0] == solver.t:
            self.times.append(solver.t)
            self.states.append(solver.y.copy())
        if samples is not None:
            self.pending = samples[samples > solver.t]

    def step(self):
        if self.pending is None:
            self.times.append(self.solver.t)
            self.states.append(self.solver.y.copy())
            return
        reached = self.pending[self.pending <= self.solver.t]
        if reached.size:
            self.times.extend(reached)
            self.states.extend(self.solver.dense_output()(reached).T)
            self.pending = self.pending[reached.size:]


def total_energy(design: Design | npt.ArrayLike, mass_model: MassModel,
                 q_active: npt.ArrayLike, qd_active: npt.ArrayLike) -> np.ndarray:
    """Return the total mechanical energy, kinetic plus potential, shape (...) (J).

    Parameters
    ----------
    design : Design or array-like, shape (..., 5)
    mass_model : MassModel
    q_active, qd_active : array-like, shape (..., 2)
        Active joint positions (rad) and rates (rad/s).

    Notes
    -----
    Uses the closed-form `dynamics`, a derivation independent of the chain-cutting DDM
    that `simulate` integrates. The potential's zero is arbitrary (see
    `dynamics.potential_energy`); only changes of the total mean anything.
    """
    model = dynamics.build_model(design, mass_model)
    data = dynamics.create_data(model)
    return (dynamics.kinetic_energy(model, data, q_active, qd_active)
            + dynamics.potential_energy(model, data, q_active))


@dataclass(frozen=True)
class EnergyBalance:
    """The energy balance of a simulated motion under constant torques and a constant F.

    From t = 0 to each sample, (T + V) - (T0 + V0) = W_tau + W_F: the change of kinetic
    plus potential energy equals the work of the actuator torques, tau . (q - q0), plus
    that of the surroundings' reaction -F on the end effector, -F . (X - X0).

    Attributes
    ----------
    kinetic_j, potential_j : ndarray, shape (N,)
        T and V at each sample (J); V's zero as in `dynamics.potential_energy`.
    work_torque_j, work_force_j : ndarray, shape (N,)
        W_tau and W_F since t = 0 (J).
    """

    kinetic_j: np.ndarray
    potential_j: np.ndarray
    work_torque_j: np.ndarray
    work_force_j: np.ndarray

    @property
    def residual_j(self) -> np.ndarray:
        """Return (T + V) - (T0 + V0) - W_tau - W_F, shape (N,) (J): zero for exact motion."""
        energy = self.kinetic_j + self.potential_j
        return energy - energy[0] - self.work_torque_j - self.work_force_j

    @property
    def scale_j(self) -> float:
        """Return the largest energy exchanged: max |T - T0|, |V - V0|, |W_tau|, |W_F| (J)."""
        return float(max(np.max(np.abs(self.kinetic_j - self.kinetic_j[0])),
                         np.max(np.abs(self.potential_j - self.potential_j[0])),
                         np.max(np.abs(self.work_torque_j)), np.max(np.abs(self.work_force_j))))

    @property
    def relative_residual(self) -> float:
        """Return max |residual| / scale_j, 0 where nothing moved."""
        scale = self.scale_j
        return float(np.max(np.abs(self.residual_j)) / scale) if scale > 0.0 else 0.0


def energy_balance(design: Design, mass_model: MassModel, trajectory: Trajectory,
                   torque: npt.ArrayLike | TorqueFunction | None = None,
                   f_ee_n: npt.ArrayLike | None = None) -> EnergyBalance:
    """Return the EnergyBalance of a simulated motion.

    Parameters
    ----------
    design : Design
    mass_model : MassModel
    trajectory : Trajectory
        From `simulate` with the same design, mass model, torque and force.
    torque : None or array-like, shape (2,)
        The constant actuator torques (N m); None: unactuated.
    f_ee_n : None or array-like, shape (2,)
        The constant force the end effector exerts (N, F0); None: none.

    Raises
    ------
    InputError
        If the torque is not constant (the work of a varying torque is an integral along
        the motion, which the samples do not hold) or has the wrong shape.
    """
    tau = constant_torque(torque)
    force = np.zeros(ACTIVE_COUNT) if f_ee_n is None else _force(f_ee_n)
    model = dynamics.build_model(design, mass_model)
    data = dynamics.create_data(model)
    q_active, qd_active = trajectory.q_active, trajectory.qd_active
    x_ee = dgm(q_active, design)
    return EnergyBalance(
        kinetic_j=dynamics.kinetic_energy(model, data, q_active, qd_active),
        potential_j=dynamics.potential_energy(model, data, q_active),
        work_torque_j=(q_active - q_active[0]) @ tau,
        work_force_j=-(x_ee - x_ee[0]) @ force)
