"""Forward simulation of the closed-loop arm: the DDM of eq. (43) integrated in time.

The state is [q_active, qd_active]; its rate is [qd_active, DDM(tau, q_active,
qd_active)], with the DDM of `chain_dynamics` (the report's chain-cutting method through
Pinocchio). The integrator is scipy's 8th-order Dormand-Prince pair DOP853, the one
solve_ivp runs, stepped here one accepted step at a time so that progress is reported
and a stop request honoured between steps. Time in s, joints in rad, torques in N m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import numpy.typing as npt
from scipy.integrate import DOP853

from . import chain_dynamics, dynamics
from .chains import ACTIVE_COUNT
from .params import Design, MassModel
from ..errors import ConvergenceError, InputError
from ..validation import as_vectors, positive_number

# Tight enough that the integration error stays far below any physical effect of
# interest (energy drift ~1e-11 of the energy swing over seconds), yet a 2 s fall takes
# only a few hundred steps.
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
RELATIVE_TOLERANCE = 1e-11
ABSOLUTE_TOLERANCE = 1e-12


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
            return _vector('torque', torque(t, q_active, qd_active))
        return checked
    constant = _vector('torque', torque)
    return lambda t, q_active, qd_active: constant


def _check_samples(t_eval, duration):
    samples = np.asarray(t_eval, dtype=float)
    if samples.ndim != 1 or samples.size == 0:
        raise InputError(f't_eval must be a non-empty 1-D array, got shape {samples.shape}')
    if (not np.all(np.isfinite(samples)) or samples[0] < 0.0 or samples[-1] > duration
            or np.any(np.diff(samples) <= 0.0)):
        raise InputError(f't_eval must increase strictly within [0, {duration}] s')
    return samples


def simulate(design: Design, mass_model: MassModel, q0: npt.ArrayLike, qd0: npt.ArrayLike,
             duration: float, torque: npt.ArrayLike | TorqueFunction | None = None,
             t_eval: npt.ArrayLike | None = None, rtol: float = RELATIVE_TOLERANCE,
             atol: float = ABSOLUTE_TOLERANCE,
             on_progress: Callable[[float, float], Any] | None = None,
             should_stop: Callable[[], bool] | None = None) -> Trajectory:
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
    t_eval : array-like, shape (N,), optional
        Sample times, strictly increasing within [0, duration] (s), read from the
        integrator's dense output. Default: the accepted steps, 0 included.
    rtol, atol : float
        The integrator's relative and absolute error tolerances.
    on_progress : callable, optional
        Called as on_progress(t, duration) after every accepted step (s).
    should_stop : callable, optional
        Called after every accepted step; returning True ends the simulation there.

    Returns
    -------
    Trajectory

    Raises
    ------
    ParameterError
        If `duration` is not finite and positive.
    InputError
        If a state, the torque or `t_eval` has the wrong shape or is not finite.
    ConvergenceError
        If the integrator fails.
    """
    duration = positive_number('duration', duration)
    start = np.concatenate([_vector('q0', q0), _vector('qd0', qd0)])
    samples = None if t_eval is None else _check_samples(t_eval, duration)
    tau = torque_function(torque)
    models = chain_dynamics.build_model(design, mass_model)
    data = chain_dynamics.create_data(models)

    def rate(t, state):
        q_active, qd_active = state[:ACTIVE_COUNT], state[ACTIVE_COUNT:]
        qdd_active = chain_dynamics.forward_dynamics(
            models, data, q_active, qd_active, tau(t, q_active, qd_active))
        return np.concatenate([qd_active, qdd_active])

    solver = DOP853(rate, 0.0, start, duration, rtol=rtol, atol=atol)
    record, cancelled = _run(solver, samples, on_progress, should_stop)
    states = np.reshape(record.states, (-1, 2 * ACTIVE_COUNT))
    return Trajectory(t=np.asarray(record.times, dtype=float), q_active=states[:, :ACTIVE_COUNT],
                      qd_active=states[:, ACTIVE_COUNT:], cancelled=cancelled)


def _vector(name, value):
    array = as_vectors(name, value, ACTIVE_COUNT)
    if array.ndim != 1:
        raise InputError(f'{name} must have shape (2,), got shape {array.shape}')
    return array


def _run(solver, samples, on_progress, should_stop):
    record = _StepRecorder(solver, samples)
    cancelled = False
    while solver.status == 'running':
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
