"""The report's general method: D-H chains, loop closure and constraint systems (eqs. 1-19, 27-36).

The closed mechanism is cut into two open chains that share the base frame F0 and the
end-effector frame F3:

- Chain 1 (Table 1): links 1, 4, 6 on joints [q1 q2 q3], a = [L1 L2 L3].
- Chain 2 (Table 2): links 2, 3, 5 and a massless cut link on joints [q1b q2b q3b q4b],
  a = [L1 l sqrt(2) L2 L], with the base offset Trans(l cos alpha, l sin alpha) and the
  end correction Rot(z, -beta) of eq. (4), read as a rotation (the printed matrix is not one).

Two loops close them (Figure 4): loop 1 makes both chains' F3 coincide (position and
angle, eq. 17); loop 2 puts the elbow O1 of Chain 1 on the vertex of link 3 given by
Rot(z, 3 pi/4) Trans(x, l) in F2bar (eq. 19). Joint vectors of the cut mechanism are
ordered as q_chains = [q1 q2 q3 | q1b q2b q3b q4b], like H of eq. (50). Everything here
is numeric and general: it does not use the closed form of eq. (20), which the tests
check it against. Lengths in m, angles in rad, frames as named in the report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .kinematics import design_xi
from .params import cut_link_angle, cut_link_length, Design
from ..errors import ConvergenceError
from ..validation import as_vectors

ACTIVE_COUNT = 2
PASSIVE_COUNT = 5
CHAIN1_JOINTS = 3
CHAIN2_JOINTS = 4
# Columns of q_chains = [q1 q2 q3 q1b q2b q3b q4b] that hold active and passive joints.
ACTIVE_COLUMNS = (0, 1)
PASSIVE_COLUMNS = (2, 3, 4, 5, 6)
# Chain 1's elbow O1 is the origin of F1; link 3's vertex hangs on F2bar of Chain 2.
ELBOW_FRAME = 1
VERTEX_FRAME = 2
VERTEX_ANGLE = 0.75 * np.pi
# Residual below which the loops count as closed (m for positions, rad for the angle).
CLOSURE_TOLERANCE = 1e-12
MAX_NEWTON_ITERATIONS = 30
MAX_STEP_HALVINGS = 20
PLANAR_ROWS = (0, 1, 5)  # x, y and the rotation about z of a [v; omega] twist


@dataclass(frozen=True)
class SerialChain:
    """An open chain of revolute D-H joints between a base and an end transform.

    Attributes
    ----------
    base : ndarray, shape (..., 4, 4)
        Placement of the chain's frame 0 in F0.
    a, d, alpha : ndarray, shape (..., n)
        D-H parameters of the n joints (m, m, rad); theta_i is the joint variable.
    end : ndarray, shape (..., 4, 4)
        Constant transform from the last D-H frame to the chain's end frame.
    """

    base: np.ndarray
    a: np.ndarray
    d: np.ndarray
    alpha: np.ndarray
    end: np.ndarray

    @property
    def joint_count(self) -> int:
        """Number n of joints."""
        return self.a.shape[-1]


def dh_transform(theta: npt.ArrayLike, a: npt.ArrayLike, d: npt.ArrayLike = 0.0,
                 alpha: npt.ArrayLike = 0.0) -> np.ndarray:
    """Return T_i^{i-1} = Rot(z, theta) Trans(z, d) Trans(x, a) Rot(x, alpha) of eq. (6).

    Parameters
    ----------
    theta, a, d, alpha : array-like, broadcast to shape (...)
        Joint angle (rad), link length (m), offset (m) and twist (rad).

    Returns
    -------
    T : ndarray, shape (..., 4, 4)
        Homogeneous transform from frame i to frame i-1.
    """
    theta, a, d, alpha = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                               for x in (theta, a, d, alpha)))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    zero, one = np.zeros_like(theta), np.ones_like(theta)
    rows = [
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [zero, sa, ca, d],
        [zero, zero, zero, one],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def planar_transform(angle: npt.ArrayLike = 0.0, x: npt.ArrayLike = 0.0,
                     y: npt.ArrayLike = 0.0) -> np.ndarray:
    """Return Trans(x, y) Rot(z, angle) as a homogeneous transform, shape (..., 4, 4)."""
    transform = dh_transform(angle, 0.0)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    transform = transform + np.zeros(x.shape + (1, 1))
    transform[..., 0, 3] = x
    transform[..., 1, 3] = y
    return transform


def chain_1(design: Design | npt.ArrayLike) -> SerialChain:
    """Return Chain 1 of Table 1 for a Design or designs xi of shape (..., 5)."""
    xi = design_xi(design)
    lengths = xi[..., :3]
    identity = planar_transform(np.zeros(xi.shape[:-1]))
    return SerialChain(base=identity, a=lengths, d=np.zeros_like(lengths),
                       alpha=np.zeros_like(lengths), end=identity)


def chain_2(design: Design | npt.ArrayLike) -> SerialChain:
    """Return Chain 2 of Table 2 with its base offset and end correction, eqs. (3, 4)."""
    xi = design_xi(design)
    L1, L2, l, alpha = xi[..., 0], xi[..., 1], xi[..., 3], xi[..., 4]  # noqa: E741
    lengths = np.stack([L1, np.sqrt(2.0) * l, L2, cut_link_length(xi)], axis=-1)
    return SerialChain(
        base=planar_transform(0.0, l * np.cos(alpha), l * np.sin(alpha)),
        a=lengths, d=np.zeros_like(lengths), alpha=np.zeros_like(lengths),
        end=planar_transform(-cut_link_angle(xi)))


def loop2_vertex(design: Design | npt.ArrayLike) -> np.ndarray:
    """Return T_1pos^2bar = Rot(z, 3 pi/4) Trans(x, l): link 3's vertex in F2bar, (..., 4, 4)."""
    xi = design_xi(design)
    return dh_transform(VERTEX_ANGLE, xi[..., 3])


def chain_frames(chain: SerialChain, q_chain: npt.ArrayLike) -> np.ndarray:
    """Return the D-H frames of a chain in F0.

    Parameters
    ----------
    chain : SerialChain
    q_chain : array-like, shape (..., n)
        Joint angles (rad).

    Returns
    -------
    frames : ndarray, shape (..., n + 1, 4, 4)
        T_0^0 (the base), T_1^0, ..., T_n^0. Joint i + 1 turns about the z axis of
        frames[..., i, :, :].
    """
    q_chain = as_vectors('q_chain', q_chain, chain.joint_count)
    links = dh_transform(q_chain, chain.a, chain.d, chain.alpha)
    frame = np.broadcast_to(chain.base, links.shape[:-3] + (4, 4))
    frames = [frame]
    for joint in range(chain.joint_count):
        frame = frame @ links[..., joint, :, :]
        frames.append(frame)
    return np.stack(frames, axis=-3)


def end_frame(chain: SerialChain, q_chain: npt.ArrayLike) -> np.ndarray:
    """Return the chain's end frame T_3^0 in F0, shape (..., 4, 4)."""
    return chain_frames(chain, q_chain)[..., -1, :, :] @ chain.end


def point_jacobian(frames: np.ndarray, point: np.ndarray, joint_count: int) -> np.ndarray:
    """Return the geometric Jacobian of a point moving with frame `joint_count`.

    Parameters
    ----------
    frames : ndarray, shape (..., n + 1, 4, 4)
        The chain's frames from `chain_frames`.
    point : ndarray, shape (..., 3)
        The point in F0 (m).
    joint_count : int
        How many of the chain's joints move the point.

    Returns
    -------
    jacobian : ndarray, shape (..., 6, n)
        Rows [v; omega] of the point's linear and the body's angular velocity in F0 per
        unit joint rate; columns past `joint_count` are zero.
    """
    axes, origins = frames[..., :-1, :3, 2], frames[..., :-1, :3, 3]
    moves = np.arange(axes.shape[-2]) < joint_count
    linear = np.cross(axes, point[..., None, :] - origins) * moves[:, None]
    angular = axes * moves[:, None]
    return np.swapaxes(np.concatenate([linear, angular], axis=-1), -1, -2)


def point_jacobian_dot(frames: np.ndarray, point: np.ndarray, joint_count: int,
                       qd_chain: np.ndarray) -> np.ndarray:
    """Return the time derivative of `point_jacobian` for joint rates qd_chain (..., n).

    With z_j and o_j the axis and origin of joint j + 1, omega_j and od_j the angular
    velocity and origin velocity of its frame, and pd the point's velocity:
    d/dt (z_j x (p - o_j)) = (omega_j x z_j) x (p - o_j) + z_j x (pd - od_j) and
    d/dt z_j = omega_j x z_j. Shape (..., 6, n).
    """
    axes, origins = frames[..., :-1, :3, 2], frames[..., :-1, :3, 3]
    joints = axes.shape[-2]
    moves = np.arange(joints) < joint_count
    rates = qd_chain[..., :, None]
    # Frame j moves with joints 0 .. j-1 only: a strictly lower triangle.
    before = np.tril(np.ones((joints, joints)), -1)
    omega = np.einsum('jk,...kc->...jc', before, axes * rates)
    origin_rate = np.einsum(
        'jk,...jkc->...jc', before,
        np.cross(axes[..., None, :, :], origins[..., :, None, :] - origins[..., None, :, :])
        * rates[..., None, :, :])
    point_rate = np.sum(np.cross(axes, point[..., None, :] - origins) * rates
                        * moves[:, None], axis=-2)
    axis_rate = np.cross(omega, axes)
    linear = (np.cross(axis_rate, point[..., None, :] - origins)
              + np.cross(axes, point_rate[..., None, :] - origin_rate)) * moves[:, None]
    angular = axis_rate * moves[:, None]
    return np.swapaxes(np.concatenate([linear, angular], axis=-1), -1, -2)


def chain_coordinates(q_active: npt.ArrayLike, q_passive: npt.ArrayLike) -> np.ndarray:
    """Return q_chains = [q1 q2 q3 q1b q2b q3b q4b] from [q1 q2] and the passive joints.

    Parameters
    ----------
    q_active : array-like, shape (..., 2)
    q_passive : array-like, shape (..., 5)
        [q3 q1b q2b q3b q4b] (rad).

    Returns
    -------
    q_chains : ndarray, shape (..., 7)
    """
    q_active = as_vectors('q_active', q_active, ACTIVE_COUNT)
    q_passive = as_vectors('q_passive', q_passive, PASSIVE_COUNT)
    q_active, q_passive = _broadcast_last(q_active, q_passive)
    return np.concatenate([q_active, q_passive], axis=-1)


def _broadcast_last(*arrays):
    shape = np.broadcast_shapes(*(array.shape[:-1] for array in arrays))
    return [np.broadcast_to(array, shape + array.shape[-1:]) for array in arrays]


@dataclass(frozen=True)
class LoopGeometry:
    """The frames and loop points of both chains at one set of chain coordinates.

    Attributes
    ----------
    frames_1 : ndarray, shape (..., 4, 4, 4)
        Chain 1's frames T_0^0 .. T_3^0.
    frames_2 : ndarray, shape (..., 5, 4, 4)
        Chain 2's frames T_0bar^0 .. T_4bar^0.
    end_1, end_2 : ndarray, shape (..., 4, 4)
        F3 reached through Chain 1 and through Chain 2.
    elbow : ndarray, shape (..., 3)
        The elbow O1 from Chain 1 (m, F0).
    vertex : ndarray, shape (..., 3)
        Link 3's vertex from Chain 2 (m, F0).
    """

    frames_1: np.ndarray
    frames_2: np.ndarray
    end_1: np.ndarray
    end_2: np.ndarray
    elbow: np.ndarray
    vertex: np.ndarray


def loop_geometry(q_chains: np.ndarray, design: Design | npt.ArrayLike) -> LoopGeometry:
    """Return the LoopGeometry of both chains for q_chains of shape (..., 7)."""
    q_chains = as_vectors('q_chains', q_chains, CHAIN1_JOINTS + CHAIN2_JOINTS)
    first, second = chain_1(design), chain_2(design)
    frames_1 = chain_frames(first, q_chains[..., :CHAIN1_JOINTS])
    frames_2 = chain_frames(second, q_chains[..., CHAIN1_JOINTS:])
    vertex = frames_2[..., VERTEX_FRAME, :, :] @ loop2_vertex(design)
    return LoopGeometry(
        frames_1=frames_1, frames_2=frames_2,
        end_1=frames_1[..., -1, :, :] @ first.end, end_2=frames_2[..., -1, :, :] @ second.end,
        elbow=frames_1[..., ELBOW_FRAME, :3, 3], vertex=vertex[..., :3, 3])


def loop_residuals(q_active: npt.ArrayLike, q_passive: npt.ArrayLike,
                   design: Design | npt.ArrayLike) -> np.ndarray:
    """Return the loop-closure residuals f1..f5 of eqs. (17, 19), shape (..., 5).

    f1, f2: x and y of O3 through Chain 1 minus through Chain 2 (m); f3: the angle of F3
    through Chain 1 minus through Chain 2, wrapped to (-pi, pi] (rad); f4, f5: x and y of
    the elbow O1 minus link 3's vertex (m). All vanish where the mechanism is assembled.
    """
    geometry = loop_geometry(chain_coordinates(q_active, q_passive), design)
    relative = np.swapaxes(geometry.end_2[..., :3, :3], -1, -2) @ geometry.end_1[..., :3, :3]
    return np.concatenate([
        geometry.end_1[..., :2, 3] - geometry.end_2[..., :2, 3],
        np.arctan2(relative[..., 1, 0], relative[..., 0, 0])[..., None],
        geometry.elbow[..., :2] - geometry.vertex[..., :2],
    ], axis=-1)


def _constraint_blocks(geometry, qd_chains=None):
    # Rows 0-2: loop 1 (eq. 28), rows 3-4: loop 2 (eq. 30); columns q_chains.
    # With qd_chains given, returns the time derivative of the matrix instead.
    def jac(frames, point, count, rates):
        if rates is None:
            return point_jacobian(frames, point, count)
        return point_jacobian_dot(frames, point, count, rates)

    rates_1 = None if qd_chains is None else qd_chains[..., :CHAIN1_JOINTS]
    rates_2 = None if qd_chains is None else qd_chains[..., CHAIN1_JOINTS:]
    end_1 = jac(geometry.frames_1, geometry.end_1[..., :3, 3], CHAIN1_JOINTS, rates_1)
    end_2 = jac(geometry.frames_2, geometry.end_2[..., :3, 3], CHAIN2_JOINTS, rates_2)
    elbow = jac(geometry.frames_1, geometry.elbow, ELBOW_FRAME, rates_1)
    vertex = jac(geometry.frames_2, geometry.vertex, VERTEX_FRAME, rates_2)
    loop_1 = np.concatenate([end_1[..., PLANAR_ROWS, :], -end_2[..., PLANAR_ROWS, :]], axis=-1)
    loop_2 = np.concatenate([elbow[..., :2, :], -vertex[..., :2, :]], axis=-1)
    return np.concatenate([loop_1, loop_2], axis=-2)


def constraint_jacobian(q_active: npt.ArrayLike, q_passive: npt.ArrayLike,
                        design: Design | npt.ArrayLike) -> np.ndarray:
    """Return Phi = d(f1..f5)/d q_chains, the velocity constraint matrix of eqs. (29, 31).

    The closed mechanism moves with Phi qd_chains = 0. Shape (..., 5, 7), columns
    [q1 q2 q3 q1b q2b q3b q4b].
    """
    q_chains = chain_coordinates(q_active, q_passive)
    return _constraint_blocks(loop_geometry(q_chains, design))


def constraint_jacobian_dot(q_active: npt.ArrayLike, q_passive: npt.ArrayLike,
                            qd_active: npt.ArrayLike, qd_passive: npt.ArrayLike,
                            design: Design | npt.ArrayLike) -> np.ndarray:
    """Return dPhi/dt for chain rates [qd_active qd_passive], shape (..., 5, 7)."""
    q_chains = chain_coordinates(q_active, q_passive)
    qd_chains = chain_coordinates(qd_active, qd_passive)
    return _constraint_blocks(loop_geometry(q_chains, design), qd_chains)


def _split(phi):
    # A qd_passive = b qd_active of eq. (32).
    return phi[..., PASSIVE_COLUMNS], -phi[..., ACTIVE_COLUMNS]


def solve_passive_joints(q_active: npt.ArrayLike, design: Design | npt.ArrayLike,
                         q_passive_guess: npt.ArrayLike, tolerance: float = CLOSURE_TOLERANCE,
                         max_iterations: int = MAX_NEWTON_ITERATIONS) -> np.ndarray:
    """Solve the loop-closure equations (17, 19) for the passive joints by Newton's method.

    Parameters
    ----------
    q_active : array-like, shape (..., 2)
        [q1 q2] (rad).
    design : Design or array-like, shape (..., 5)
    q_passive_guess : array-like, shape (..., 5)
        Initial guess of [q3 q1b q2b q3b q4b] (rad). Each parallelogram also closes
        in a crossed (mirror) mode, which near the 15 deg angle limits lies only about
        0.5 rad away; a guess within a few hundredths of a radian, such as the previous
        sample of a motion, keeps the guess's mode.
    tolerance : float
        Largest residual accepted, in m and rad.
    max_iterations : int

    Returns
    -------
    q_passive : ndarray, shape (..., 5)
        Passive joints (rad), not wrapped.

    Raises
    ------
    ConvergenceError
        If the residuals are not below `tolerance` after `max_iterations` steps, or the
        constraint matrix A is singular on the way.
    """
    q_active = as_vectors('q_active', q_active, ACTIVE_COUNT)
    q_passive = as_vectors('q_passive_guess', q_passive_guess, PASSIVE_COUNT)
    q_active, q_passive = _broadcast_last(q_active, q_passive)
    residual = loop_residuals(q_active, q_passive, design)
    for _ in range(max_iterations):
        if np.max(np.abs(residual), initial=0.0) < tolerance:
            return q_passive
        a_matrix, _ = _split(constraint_jacobian(q_active, q_passive, design))
        try:
            step = np.linalg.solve(a_matrix, residual[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise ConvergenceError(
                'the loop-closure matrix A is singular: the mechanism is at a '
                'constraint singularity') from None
        q_passive, residual = _damped_step(q_active, q_passive, residual, step, design)
    worst = np.max(np.abs(residual), initial=0.0)
    if worst < tolerance:
        return q_passive
    raise ConvergenceError(
        f'loop closure did not converge in {max_iterations} Newton steps: largest '
        f'residual {worst:.3g} > tolerance {tolerance:.3g}; start from a closer guess')


def _damped_step(q_active, q_passive, residual, step, design):
    # Full Newton steps can jump to another assembly mode; halving a step until the
    # residual norm decreases keeps the iteration on the guess's mode.
    norm = np.linalg.norm(residual, axis=-1)
    scale = np.ones(norm.shape)
    for _ in range(MAX_STEP_HALVINGS):
        trial = q_passive - scale[..., None] * step
        trial_residual = loop_residuals(q_active, trial, design)
        worse = np.linalg.norm(trial_residual, axis=-1) >= norm
        if not np.any(worse & (norm > 0.0)):
            break
        scale = np.where(worse, 0.5 * scale, scale)
    return trial, trial_residual


def passive_jacobian(q_active: npt.ArrayLike, q_passive: npt.ArrayLike,
                     design: Design | npt.ArrayLike) -> np.ndarray:
    """Return J_PA = A^-1 b of eq. (32): qd_passive = J_PA qd_active, shape (..., 5, 2)."""
    a_matrix, b_matrix = _split(constraint_jacobian(q_active, q_passive, design))
    return np.linalg.solve(a_matrix, b_matrix)


def passive_acceleration_bias(q_active: npt.ArrayLike, q_passive: npt.ArrayLike,
                              qd_active: npt.ArrayLike,
                              design: Design | npt.ArrayLike) -> np.ndarray:
    """Return dJ_PA/dt qd_active of eq. (36), shape (..., 5) (rad/s^2).

    From d/dt (Phi qd_chains) = 0: A qdd_passive = b qdd_active + c with
    c = -dPhi/dt qd_chains, so the bias is A^-1 c.
    """
    qd_active = as_vectors('qd_active', qd_active, ACTIVE_COUNT)
    phi = constraint_jacobian(q_active, q_passive, design)
    a_matrix, b_matrix = _split(phi)
    qd_passive = np.einsum('...ij,...j->...i', np.linalg.solve(a_matrix, b_matrix), qd_active)
    phi_dot = constraint_jacobian_dot(q_active, q_passive, qd_active, qd_passive, design)
    c_vector = -np.einsum('...ij,...j->...i', phi_dot, chain_coordinates(qd_active, qd_passive))
    return np.linalg.solve(a_matrix, c_vector[..., None])[..., 0]


def passive_motion(q_active: npt.ArrayLike, q_passive: npt.ArrayLike, qd_active: npt.ArrayLike,
                   qdd_active: npt.ArrayLike,
                   design: Design | npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Return the passive joints' rates and accelerations, eqs. (25, 26).

    Parameters
    ----------
    q_active, qd_active, qdd_active : array-like, shape (..., 2)
        Active joint positions (rad), rates (rad/s), accelerations (rad/s^2).
    q_passive : array-like, shape (..., 5)
        Passive joints that close the loops, e.g. from `solve_passive_joints`.
    design : Design or array-like, shape (..., 5)

    Returns
    -------
    qd_passive, qdd_passive : ndarray, shape (..., 5)
    """
    qd_active = as_vectors('qd_active', qd_active, ACTIVE_COUNT)
    qdd_active = as_vectors('qdd_active', qdd_active, ACTIVE_COUNT)
    j_pa = passive_jacobian(q_active, q_passive, design)
    qd_passive = np.einsum('...ij,...j->...i', j_pa, qd_active)
    qdd_passive = (np.einsum('...ij,...j->...i', j_pa, qdd_active)
                   + passive_acceleration_bias(q_active, q_passive, qd_active, design))
    return qd_passive, qdd_passive
