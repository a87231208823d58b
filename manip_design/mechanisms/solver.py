"""The report's general method for a declared planar mechanism (sections 2-3, eqs. 15-41).

The mechanism is its open chains (spec.MechanismSpec) with the joint vector q_tree =
[every chain's joints], active and passive. The cuts give the loop-closure equations
Phi(q_tree) = 0, one per passive joint. Then, everything vectorised over a batch of
configurations (designs and points; the batch axis is the last one throughout):

- DGM: given the active joints, the passive ones by Newton on Phi = 0 (eqs. 27-36);
- IGM: given the end-effector point X, all joints by Newton on [Phi; X(q) - X] = 0;
- both start from the file's reference configuration at the nominal design and follow
  the design and the target there in `steps` (continuation), so that Newton stays in the
  declared working and assembly modes; the modes are then checked, and a configuration
  that did not converge or left them is NaN (the criterion's J = 0 there);
- J_PA = -Phi_P^-1 Phi_A by the implicit-function theorem, H = [I; J_PA] (eq. 50), and
  Hdot qd_A = [0; -Phi_P^-1 (Phidot qd)] from the closure's second derivative;
- J_man = (dX/dq_tree) H, Jdot_man qd, DIK and IIK (eqs. 39-41).

Lengths in m, angles in rad, frames: the base frame F0 (y up) and each joint's frame F_i
at the end of its link. Gravity acts along -y0.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import itertools
from typing import Any, Mapping

import numpy as np

from .linalg import solve
from .spec import Attachment, MechanismSpec
from ..errors import InputError, MechanismFileError, SingularityError
from ..validation import as_vectors

# |det J_man| below this times ||J_man||_F^2 counts as singular, as the pallet loader's
# |sin q2| < 1e-9.
SINGULARITY_TOLERANCE = 1e-9
# The DGM's continuation moves the active joints at most this far per stage (rad).
MAX_JOINT_STAGE_RAD = 0.05
# Newton iterations more for the IGM's columns still above SLOW_FRACTION of the tolerance
# but within SLOW_NEAR (m or rad) after the continuation: singular configurations, where
# Newton converges linearly (points out of reach stay far and are left alone).
SLOW_ITERATIONS = 40
SLOW_FRACTION = 1e-2
SLOW_NEAR = 1e-3
# Bound of the IGM blocks' kept solutions (BlockStore), bytes.
STORE_BYTES = 32 * 2 ** 20
# IGM columns a block's Newton solves together: the few hundred temporary arrays of a pass
# are then reused from the heap, not fresh memory from the system (whose page faults cost
# more than the arithmetic on it).
SOLVE_COLUMNS = 16384
# A block's row left above this many tolerances at its solution fails the configuration for
# sure: a configuration passes only with its closure rows and its distance to the target
# below one tolerance, and each block row is a closure row, an end-effector row (the target
# the continuation reaches, within an ulp) or the target against a cut's other side, so
# below two; the rest covers the ulps of the continuation's last stage.
CERTAIN_FAILURE = 4.0


def wrap(angle: Any) -> Any:
    """Return angles wrapped into [-pi, pi): (angle + pi) mod 2 pi - pi."""
    shifted = np.asarray(angle) + np.pi
    period = 2.0 * np.pi
    if np.ndim(shifted) == 0:
        return shifted % period - np.pi
    # The remainder costs tens of additions; where shifted lies in [0, 2 pi) already
    # (nearly everywhere) it is shifted itself, bit for bit.
    outside = ~((shifted >= 0.0) & (shifted < period))
    if np.any(outside):
        shifted[outside] %= period
    return shifted - np.pi


@dataclass(frozen=True)
class Frames:
    """The joints' frames at a batch of configurations, arrays of shape (n, N).

    Attributes
    ----------
    phi : absolute angle of each joint's link in F0 (rad).
    ox, oy : origin of each joint's frame F_i, the end of its link (m, F0).
    px, py : each joint's pivot, the origin of F_{i-1} (m, F0).
    cos, sin : cos(phi) and sin(phi).
    """

    phi: np.ndarray
    ox: np.ndarray
    oy: np.ndarray
    px: np.ndarray
    py: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    NAMES = ('phi', 'ox', 'oy', 'px', 'py', 'cos', 'sin')


@dataclass(frozen=True)
class Configuration:
    """Solved configurations of a batch, with their velocity maps.

    Attributes
    ----------
    q : ndarray, shape (n, N)
        Every joint (rad); NaN where the solver failed or left the declared modes.
    ok : ndarray of bool, shape (N,)
    H : ndarray, shape (n, 2, N)
        dq_tree / dq_active (eq. 50).
    jacobian : ndarray, shape (2, 2, N)
        J_man = dX / dq_active (m/rad).
    frames : Frames
        The joints' frames at q.
    names : dict
        What modes and margins read at q (Mechanism.motion_names), if computed.
    """

    q: np.ndarray
    ok: np.ndarray
    H: np.ndarray
    jacobian: np.ndarray
    frames: Frames
    names: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class BlockSolution:
    """One IGM block solved at points for one value of its parameters.

    Attributes
    ----------
    q : ndarray, shape (u, P)
        The block's unknowns (rad).
    fails : ndarray of bool, shape (P,)
        Where no configuration through this solution can pass the checks (a block row
        stays above CERTAIN_FAILURE tolerances, or is not finite): out of reach for sure.
    """

    q: np.ndarray
    fails: np.ndarray


@dataclass(frozen=True)
class BlockTable:
    """One IGM block's solutions for a batch of K designs at P points.

    Attributes
    ----------
    block : int
        Its index in Mechanism.blocks.
    q : ndarray, shape (u, D, P)
        Its unknowns per distinct value of its parameters (D of them) and point (rad).
    fails : ndarray of bool, shape (D, P)
        BlockSolution.fails.
    first : ndarray of int, shape (D,)
        A design of each distinct value.
    inverse : ndarray of int, shape (K,)
        Each design's distinct value.
    """

    block: int
    q: np.ndarray
    fails: np.ndarray
    first: np.ndarray
    inverse: np.ndarray

    def columns(self, pairs: np.ndarray) -> np.ndarray:
        """Return the table's columns d P + j (flat (D, P)) of design-major pairs k P + j."""
        count = self.fails.shape[1]
        return self.inverse[pairs // count] * count + pairs % count


@dataclass(frozen=True)
class SharedFrames:
    """Frames and the end effector's check computed once per block value and point.

    Where every chain's joints come from one block whose parameters decide the chain's
    geometry (the five-bar's legs), a chain's frames at a pair are those of its block's
    solution at the pair's point: computed on the tables (Mechanism.shared_frames) and
    taken at the pairs, bit for bit what the pairs' own computation gives.

    Attributes
    ----------
    tables : tuple of BlockTable
    frames : dict of int to Frames
        Per block used, the frames at its table's columns (n, D P); the rows of its chains
        are meaningful.
    chains : tuple of (block, joints)
        Each chain's block and joint rows.
    on_target : tuple of (block, ndarray) or None
        The end effector within the tolerance of the point, per table column (D P,).
    """

    tables: tuple[BlockTable, ...]
    frames: dict[int, Frames]
    chains: tuple[tuple[int, np.ndarray], ...]
    on_target: tuple[int, np.ndarray] | None

    def at(self, pairs: np.ndarray) -> tuple[Frames, np.ndarray | None]:
        """Return the frames (n, M) at design-major pairs (M,) and their on-target check."""
        columns = {block: self.tables[block].columns(pairs) for block in self.frames}
        joints = next(iter(self.frames.values())).phi.shape[0]
        parts = {name: np.empty((joints, len(pairs))) for name in Frames.NAMES}
        for block, rows in self.chains:
            source = self.frames[block]
            for name in Frames.NAMES:
                # Row by row: a 1-D take is several times faster than a 2-D fancy index.
                for row in rows:
                    np.take(getattr(source, name)[row], columns[block],
                            out=parts[name][row])
        on_target = None
        if self.on_target is not None:
            block, table = self.on_target
            on_target = table[columns[block]]
        return Frames(**parts), on_target


class BlockStore:
    """IGM blocks' solutions already computed, for the calls of one grid search to share.

    A grid search asks for its designs a slice at a time, and the slices share their blocks
    (the five-bar's legs). Keys are (block index, the block's parameter values, the points)
    as bytes; values the block's unknowns at those points, shape (u, P), and where they
    certainly fail (BlockSolution). A kept solution is the one a new solve would give (every
    column is solved on its own); the store only spares the work. Past STORE_BYTES it keeps
    no more. `shared`: whether a grid's shared blocks were put in (Mechanism.share_blocks).
    """

    def __init__(self) -> None:
        self._solved: dict[tuple[int, bytes, bytes], BlockSolution] = {}
        self._bytes = 0
        self.shared = False

    def get(self, key: tuple[int, bytes, bytes]) -> BlockSolution | None:
        """Return a kept solution, or None."""
        return self._solved.get(key)

    def add(self, new: Mapping[tuple[int, bytes, bytes], BlockSolution]) -> None:
        """Keep new solutions, within the bound."""
        size = sum(value.q.nbytes + value.fails.nbytes for value in new.values())
        if self._bytes + size <= STORE_BYTES:
            self._solved.update(new)
            self._bytes += size


class Mechanism:
    """A declared mechanism with its generic solver.

    Parameters
    ----------
    spec : MechanismSpec

    Raises
    ------
    MechanismFileError
        If the loops do not close at the nominal design from the reference configuration,
        or the reference lies outside the declared modes.
    """

    def __init__(self, spec: MechanismSpec) -> None:
        self.spec = spec
        joints = spec.joints
        n = len(joints)
        self.n = n
        self.active = np.array(spec.active, dtype=int)
        self.passive = np.array(spec.passive, dtype=int)
        chain = np.array([joint.chain for joint in joints])
        order = np.arange(n)
        # S[j, k]: joint k turns the link of joint j (same chain, k <= j).
        self.S = ((chain[:, None] == chain[None, :]) & (order[None, :] <= order[:, None])
                  ).astype(float)
        self.before = self.S * (order[None, :] < order[:, None])
        self.moving = [np.flatnonzero(row) for row in self.S]
        self.chain_of = chain
        self.nominal = np.array(spec.nominal)
        self.q_ref = np.array([spec.reference[joint.name] for joint in joints])
        self.blocks = inverse_blocks(self)
        self.chain_blocks, self.effector_block = _shared_sources(self)
        self._close_reference()

    # Geometry.

    def values(self, xi: np.ndarray) -> dict[str, Any]:
        """Return every geometric name (parameters, constants, derived) for designs (N, p)."""
        values: dict[str, Any] = dict(self.spec.constants)
        for index, name in enumerate(self.spec.parameter_names):
            values[name] = xi[:, index]
        for name, expression in self.spec.derived:
            values[name] = expression(values)
        return values

    def design_batch(self, xi: Any) -> np.ndarray:
        """Return designs as an array of shape (N, p), checked finite."""
        xi = as_vectors('xi', xi, len(self.spec.parameters))
        return xi.reshape(-1, xi.shape[-1])

    def in_domain(self, xi: np.ndarray) -> np.ndarray:
        """Return where designs (N, p) lie within every parameter's interval, shape (N,)."""
        low = np.array([p.interval[0] for p in self.spec.parameters])
        high = np.array([p.interval[1] for p in self.spec.parameters])
        return np.all((xi >= low) & (xi <= high), axis=-1)

    def geometry(self, values: Mapping[str, Any], batch: int) -> dict[str, np.ndarray]:
        """Return the chains' geometry per joint, arrays of shape (n, N)."""
        def full(expression):
            return np.broadcast_to(np.asarray(expression(values), dtype=float), (batch,))

        chains = self.spec.chains
        return {
            'length': np.stack([full(joint.length) for joint in self.spec.joints]),
            'offset': np.stack([full(joint.offset) for joint in self.spec.joints]),
            'bx': np.stack([full(chains[c].x) for c in self.chain_of]),
            'by': np.stack([full(chains[c].y) for c in self.chain_of]),
            'ba': np.stack([full(chains[c].angle) for c in self.chain_of]),
        }

    def attachment(self, attachment: Attachment, values: Mapping[str, Any],
                   batch: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Return (joint, u, v, angle) of an attachment, arrays of shape (N,)."""
        u, v, angle = (np.broadcast_to(np.asarray(e(values), dtype=float), (batch,))
                       for e in (attachment.x, attachment.y, attachment.angle))
        return attachment.joint, u, v, angle

    # Kinematics of the open chains.

    def frames(self, geometry: Mapping[str, np.ndarray], q: np.ndarray) -> Frames:
        """Return the frames of every joint at configurations q (n, N)."""
        phi = geometry['ba'] + self._along_chains(q + geometry['offset'])
        length = geometry['length']
        cos, sin = np.cos(phi), np.sin(phi)
        step_x, step_y = length * cos, length * sin
        ox = geometry['bx'] + self._along_chains(step_x)
        oy = geometry['by'] + self._along_chains(step_y)
        return Frames(phi=phi, ox=ox, oy=oy, px=ox - step_x, py=oy - step_y, cos=cos,
                      sin=sin)

    def _along_chains(self, values: np.ndarray) -> np.ndarray:
        # Running sums along each chain (S @ values, without a matrix product: BLAS is
        # slow on these short, wide arrays).
        # np.cumsum along the short first axis is strided and slower than the adds.
        out = np.empty_like(values)
        for chain in self.spec.chains:
            out[chain.joints[0]] = values[chain.joints[0]]
            for previous, joint in zip(chain.joints, chain.joints[1:]):
                np.add(out[previous], values[joint], out=out[joint])
        return out

    @staticmethod
    def point(frames: Frames, joint: int, u: np.ndarray,
              v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the point at local (u, v) of joint `joint`'s frame in F0, two (N,)."""
        c, s = frames.cos[joint], frames.sin[joint]
        return frames.ox[joint] + c * u - s * v, frames.oy[joint] + s * u + c * v

    def point_jacobian(self, frames: Frames, joint: int, x: np.ndarray,
                       y: np.ndarray) -> np.ndarray:
        """Return d(point)/dq_tree of a point (x, y) moving with `joint`, shape (2, n, N)."""
        jacobian = np.zeros((2,) + frames.px.shape)
        moving = self.moving[joint]
        jacobian[0, moving] = frames.py[moving] - y
        jacobian[1, moving] = x - frames.px[moving]
        return jacobian

    def pivot_velocities(self, frames: Frames, qd: np.ndarray) -> np.ndarray:
        """Return every pivot's velocity for joint rates qd (n, N), shape (2, n, N)."""
        dx = frames.px[:, None, :] - frames.px[None, :, :]
        dy = frames.py[:, None, :] - frames.py[None, :, :]
        weight = self.before[:, :, None] * qd[None, :, :]
        return np.stack([-(dy * weight).sum(axis=1), (dx * weight).sum(axis=1)])

    def point_bias(self, frames: Frames, joint: int, x: np.ndarray, y: np.ndarray,
                   qd: np.ndarray, pivots: np.ndarray) -> np.ndarray:
        """Return the point's acceleration at qdd = 0 (Jdot qd), shape (2, N) (m/s^2)."""
        mask = self.S[joint][:, None] * qd
        vx = (-(y - frames.py) * mask).sum(axis=0)
        vy = ((x - frames.px) * mask).sum(axis=0)
        rel_x, rel_y = vx - pivots[0], vy - pivots[1]
        return np.stack([(-rel_y * mask).sum(axis=0), (rel_x * mask).sum(axis=0)])

    # Loop closure.

    def closure(self, values: Mapping[str, Any], geometry: Mapping[str, np.ndarray],
                q: np.ndarray, batch: int, qd: np.ndarray | None = None,
                frames: Frames | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return Phi (m, N), dPhi/dq_tree (m, n, N) and Phidot qd (m, N) (zeros without qd).

        Position rows are (first point - second point) (m); angle rows the wrapped
        difference of the attached angles (rad). `frames`: those of q, if known.
        """
        frames = self.frames(geometry, q) if frames is None else frames
        pivots = None if qd is None else self.pivot_velocities(frames, qd)
        residual, jacobian, bias = [], [], []
        for cut in self.spec.cuts:
            sides = []
            for attachment in (cut.first, cut.second):
                joint, u, v, angle = self.attachment(attachment, values, batch)
                x, y = self.point(frames, joint, u, v)
                sides.append((joint, x, y, angle))
            (j1, x1, y1, a1), (j2, x2, y2, a2) = sides
            residual += [x1 - x2, y1 - y2]
            difference = (self.point_jacobian(frames, j1, x1, y1)
                          - self.point_jacobian(frames, j2, x2, y2))
            jacobian += [difference[0], difference[1]]
            if qd is not None and pivots is not None:
                acc = (self.point_bias(frames, j1, x1, y1, qd, pivots)
                       - self.point_bias(frames, j2, x2, y2, qd, pivots))
                bias += [acc[0], acc[1]]
            if cut.angle:
                residual.append(wrap(frames.phi[j1] + a1 - frames.phi[j2] - a2))
                jacobian.append(np.broadcast_to((self.S[j1] - self.S[j2])[:, None],
                                                (self.n, batch)))
                if qd is not None:
                    bias.append(np.zeros(batch))
        if not residual:  # an open chain: nothing to close
            return np.zeros((0, batch)), np.zeros((0, self.n, batch)), np.zeros((0, batch))
        zeros = np.zeros((len(residual), batch))
        return np.stack(residual), np.stack(jacobian), np.stack(bias) if bias else zeros

    def end_effector(self, values: Mapping[str, Any], frames: Frames,
                     batch: int) -> tuple[int, np.ndarray, np.ndarray]:
        """Return (joint, x, y) of the end-effector point X in F0, arrays (N,)."""
        joint, u, v, _ = self.attachment(self.spec.end_effector, values, batch)
        x, y = self.point(frames, joint, u, v)
        return joint, x, y

    # Newton with continuation from the reference configuration.

    def _close_reference(self) -> None:
        xi = self.nominal[None, :]
        values = self.values(xi)
        geometry = self.geometry(values, 1)
        q = self.q_ref[:, None].copy()
        for _ in range(4 * self.spec.solver.polish_iterations):
            q = self._passive_step(values, geometry, q, 1)
        residual = self.closure(values, geometry, q, 1)[0]
        if not np.all(np.abs(residual) < self.spec.solver.tolerance):
            raise MechanismFileError(
                f'{self.spec.name}: reference: the loops cannot close at the nominal design '
                f'from the reference configuration (residual {np.max(np.abs(residual)):.3g})')
        if not np.all(self.in_modes(values, geometry, q, 1)):
            raise MechanismFileError(f'{self.spec.name}: modes: the reference configuration '
                                     'lies outside the declared modes')
        self.q_ref = q[:, 0]
        frames = self.frames(geometry, q)
        _, x, y = self.end_effector(values, frames, 1)
        self.x_ref = np.array([x[0], y[0]])

    def _passive_step(self, values, geometry, q, batch):
        residual, jacobian, _ = self.closure(values, geometry, q, batch)
        step = solve(jacobian[:, self.passive, :], residual)
        q = q.copy()
        q[self.passive] -= step
        return q

    def _continuation(self, xi, step, finish, stages):
        """Follow the design from the nominal one to xi (N, p), `step` at each stage."""
        batch = len(xi)
        settings = self.spec.solver
        q = np.repeat(self.q_ref[:, None], batch, axis=1)
        for stage in range(1, stages + 1):
            s = stage / stages
            values = self.values(self.nominal + s * (xi - self.nominal))
            geometry = self.geometry(values, batch)
            iterations = settings.iterations_per_step + (
                settings.polish_iterations if stage == stages else 0)
            for _ in range(iterations):
                q = step(values, geometry, q, s, batch)
        return finish(values, geometry, q, batch)

    def solve_passive(self, xi: np.ndarray, q_active: np.ndarray) -> Configuration:
        """DGM of the passive joints: q_active (2, N) for designs xi (N, p)."""
        start = self.q_ref[self.active][:, None]
        travel = wrap(q_active - start)
        # Stages of at most MAX_JOINT_STAGE_RAD of the active joints: past a singularity of
        # the loops (a flat parallelogram) the stages stay short enough to keep the branch.
        stages = max(self.spec.solver.steps,
                     int(np.ceil(np.max(np.abs(travel), initial=0.0) / MAX_JOINT_STAGE_RAD)))

        def step(values, geometry, q, s, batch):
            q = q.copy()
            target = start + s * travel
            if np.any(q[self.active] != target):
                # Tangent predictor, dq_P = J_PA dq_A (eq. 37), then Newton corrects: past a
                # bifurcation of the loops it keeps the branch it came on.
                jacobian = self.closure(values, geometry, q, batch)[1]
                j_pa = -solve(jacobian[:, self.passive, :], jacobian[:, self.active, :])
                q[self.passive] += np.einsum('paN,aN->pN', j_pa, target - q[self.active])
                q[self.active] = target
            return self._passive_step(values, geometry, q, batch)

        def finish(values, geometry, q, batch):
            q = q.copy()
            q[self.active] = q_active
            q = self._passive_step(values, geometry, q, batch)
            return self._configuration(values, geometry, q, batch)

        return self._continuation(xi, step, finish, stages)

    def solve_inverse(self, xi: np.ndarray, x_ee: np.ndarray) -> Configuration:
        """IGM: every joint for end-effector points x_ee (2, N) of designs xi (N, p).

        Block by block (`inverse_blocks`), each on the distinct values of the parameters
        and points it depends on, then checked as a whole (closure, target, modes).
        """
        return self._inverse(xi, x_ee, lambda block: _distinct(
            np.column_stack([xi[:, list(block.parameters)], x_ee.T])))

    def solve_inverse_grid(self, xi: np.ndarray, points: np.ndarray,
                           store: BlockStore | None = None) -> Configuration:
        """IGM at every (design, point) pair of designs xi (K, p) and points (P, 2).

        The batch is design-major (pair k P + j); each block is solved once per distinct
        value of its parameters and per point, as the pallet loader's grid kernel shares
        its IGM between designs of the same lengths; `store` keeps the solutions for the
        next calls of a grid search (default: none kept).
        """
        store = BlockStore() if store is None else store
        tables = self.block_tables(xi, points, store)
        pairs = np.arange(len(xi) * len(points))
        return self.checked_pairs(xi, points, self.pairs_q(tables, pairs), pairs)

    def checked_pairs(self, xi: np.ndarray, points: np.ndarray, q: np.ndarray,
                      pairs: np.ndarray, values: Mapping[str, Any] | None = None,
                      geometry: Mapping[str, np.ndarray] | None = None,
                      shared: SharedFrames | None = None) -> Configuration:
        """Return the configurations of some (design, point) pairs from the blocks' solutions.

        Parameters
        ----------
        xi : ndarray, shape (K, p)
        points : ndarray, shape (P, 2)
        q : ndarray, shape (n, M)
            The blocks' solutions at the pairs (pairs_q).
        pairs : ndarray of int, shape (M,)
            Design-major indices k P + j of the pairs.
        values, geometry : mapping, optional
            The designs' geometric names (Mechanism.values(xi)) and their geometry
            (Mechanism.geometry), if known.
        shared : SharedFrames, optional
            The frames computed on the blocks' tables (shared_frames), if any.

        Returns
        -------
        Configuration
            Checked whole (closure, target, modes), batch of M.
        """
        count = len(points)
        values = self.values(xi) if values is None else values
        designs = pairs // count
        pair_values = take_values(values, len(xi), designs)
        x_ee = points[pairs % count].T
        if shared is not None:
            frames, on_target = shared.at(pairs)
            return self._checked(pair_values, {}, q, x_ee, frames, on_target)
        geometry = self.geometry(values, len(xi)) if geometry is None else geometry
        return self._checked(pair_values, take_values(geometry, len(xi), designs), q, x_ee)

    def block_tables(self, xi: np.ndarray, points: np.ndarray, store: BlockStore,
                     blocks: tuple[Block, ...] | None = None) -> tuple[BlockTable, ...]:
        """Return the tables of the given blocks (default all) at designs xi (K, p), points.

        Each block is solved once per distinct value of its parameters, only where `store`
        has no solution yet, SOLVE_COLUMNS columns at a time; the new solutions go into
        `store`.
        """
        count = len(points)
        at_points = np.ascontiguousarray(points, dtype=float).tobytes()
        spread = np.arange(count)
        tables: list[BlockTable] = []
        for block in self.blocks if blocks is None else blocks:
            index = self.blocks.index(block)
            rows = list(block.unknowns)
            first, inverse = _distinct(xi[:, list(block.parameters)])
            keys = [(index, row.tobytes(), at_points)
                    for row in xi[first][:, list(block.parameters)]]
            found = {key: value for key in keys if (value := store.get(key)) is not None}
            missing = [position for position, key in enumerate(keys) if key not in found]
            step = max(1, SOLVE_COLUMNS // count)
            for start in range(0, len(missing), step):
                part = missing[start:start + step]
                designs = first[part]
                known = self.pairs_q(tuple(tables),
                                     (designs[:, None] * count + spread).reshape(-1))
                solved, failed = self._solve_block(
                    block, np.repeat(xi[designs], count, axis=0),
                    np.tile(points, (len(part), 1)).T, known)
                new = {keys[at]: BlockSolution(
                    q=solved[rows, position * count:(position + 1) * count].copy(),
                    fails=failed[position * count:(position + 1) * count].copy())
                    for position, at in enumerate(part)}
                store.add(new)
                found.update(new)
            tables.append(BlockTable(
                block=index, q=np.stack([found[key].q for key in keys], axis=1),
                fails=np.stack([found[key].fails for key in keys]), first=first,
                inverse=inverse))
        return tuple(tables)

    def pairs_q(self, tables: tuple[BlockTable, ...], pairs: np.ndarray) -> np.ndarray:
        """Return the joints (n, M) the tables give at design-major pairs (M,).

        Joints of no table keep the reference configuration.
        """
        q = np.repeat(self.q_ref[:, None], len(pairs), axis=1)
        for table in tables:
            rows = list(self.blocks[table.block].unknowns)
            q[rows] = table.q.reshape(len(rows), -1)[:, table.columns(pairs)]
        return q

    @staticmethod
    def pairs_fail(tables: tuple[BlockTable, ...], designs: int) -> np.ndarray:
        """Return where a table's solution fails for sure (K, P) (BlockSolution.fails)."""
        fails = np.zeros((designs, tables[0].fails.shape[1]) if tables else (designs, 0),
                         dtype=bool)
        for table in tables:
            fails |= table.fails[table.inverse]
        return fails

    def shared_frames(self, tables: tuple[BlockTable, ...], xi: np.ndarray,
                      points: np.ndarray, values: Mapping[str, Any],
                      geometry: Mapping[str, np.ndarray],
                      pairs: int) -> SharedFrames | None:
        """Return the frames on the tables (SharedFrames), or None where they do not pay.

        They pay where every chain takes its joints and geometry from one block
        (chain_blocks) and the tables hold at most half as many columns as the `pairs`.
        """
        sources = [block for block in self.chain_blocks if block is not None]
        if len(sources) < len(self.chain_blocks):
            return None
        used = sorted(set(sources))
        count = len(points)
        if sum(tables[block].q.shape[1] for block in used) * count * 2 > pairs:
            return None
        frames: dict[int, Frames] = {}
        on_target = None
        for block in used:
            table = tables[block]
            designs = np.repeat(table.first, count)
            rows = list(self.blocks[block].unknowns)
            q = np.repeat(self.q_ref[:, None], len(designs), axis=1)
            q[rows] = table.q.reshape(len(rows), -1)
            q = np.where(np.isfinite(q), q, np.nan)
            q[self.active] = wrap(q[self.active])
            frames[block] = self.frames(take_values(geometry, len(xi), designs), q)
            if self.effector_block == block:
                on_target = (block, self._on_target(
                    take_values(values, len(xi), designs), frames[block],
                    np.tile(points, (len(table.first), 1)).T))
        chains = tuple((block, np.array(chain.joints))
                       for block, chain in zip(sources, self.spec.chains))
        return SharedFrames(tables=tables, frames=frames, chains=chains, on_target=on_target)

    def share_blocks(self, xi: np.ndarray, points: np.ndarray, store: BlockStore,
                     limit: int) -> None:
        """Solve the blocks a grid shares into `store`, once for all its designs xi (K, p).

        Those are the first blocks with at most `limit` distinct values of their parameters
        over xi (the five-bar's legs over its grid): the grid search's slices then find
        them solved.
        """
        for position, block in enumerate(self.blocks):
            first, _ = _distinct(xi[:, list(block.parameters)])
            if len(first) > limit:
                return
            self.block_tables(xi[first], points, store, self.blocks[:position + 1])

    def _inverse(self, xi, x_ee, distinct):
        q = np.repeat(self.q_ref[:, None], len(xi), axis=1)
        for block in self.blocks:
            first, inverse = distinct(block)
            solved, _ = self._solve_block(block, xi[first], x_ee[:, first], q[:, first])
            rows = list(block.unknowns)
            q[rows] = solved[rows][:, inverse]
        values = self.values(xi)
        return self._checked(values, self.geometry(values, len(xi)), q, x_ee)

    def _checked(self, values, geometry, q, x_ee, frames=None, on_target=None):
        """Return the configuration of the blocks' solutions q, checked whole (on target).

        `frames` and `on_target`: those of q, if known (SharedFrames).
        """
        batch = q.shape[-1]
        configuration = self._configuration(values, geometry, q, batch, frames)
        if on_target is None:
            on_target = self._on_target(values, configuration.frames, x_ee)
        return self._masked(configuration, configuration.ok & on_target)

    def _on_target(self, values: Mapping[str, Any], frames: Frames,
                   x_ee: np.ndarray) -> np.ndarray:
        """Return where the end effector lies within the tolerance of x_ee (2, N)."""
        _, x, y = self.end_effector(values, frames, x_ee.shape[-1])
        return np.hypot(x - x_ee[0], y - x_ee[1]) < self.spec.solver.tolerance

    def _solve_block(self, block: Block, xi: np.ndarray, x_ee: np.ndarray,
                     known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Newton with continuation on one block's unknowns; earlier blocks' joints follow.

        Returns q (n, N) and where it certainly fails (N,) (BlockSolution.fails).
        """
        batch = len(xi)
        settings = self.spec.solver
        q = np.repeat(self.q_ref[:, None], batch, axis=1)
        earlier = [j for j in range(self.n) if j in block.earlier]
        start_x = self.x_ref[:, None]
        travel = wrap(known[earlier] - q[earlier])
        rows = list(block.unknowns)
        for stage in range(1, settings.steps + 1):
            s = stage / settings.steps
            values = self.values(self.nominal + s * (xi - self.nominal))
            geometry = self.geometry(values, batch)
            q[earlier] = self.q_ref[earlier, None] + s * travel
            target = start_x + s * (x_ee - start_x)
            iterations = settings.iterations_per_step + (
                settings.polish_iterations if stage == settings.steps else 0)
            for _ in range(iterations):
                residual, jacobian = self._block_rows(block, values, geometry, q, target,
                                                      batch)
                q[rows] -= solve(jacobian[:, rows, :], residual)
        self._finish_slow_columns(block, xi, target, q)
        residual, _ = self._block_rows(block, values, geometry, q, target, batch)
        with np.errstate(invalid='ignore'):
            fails = ~(np.max(np.abs(residual), axis=0)
                      < CERTAIN_FAILURE * settings.tolerance)
        return q, fails

    def _finish_slow_columns(self, block: Block, xi: np.ndarray, target: np.ndarray,
                             q: np.ndarray) -> None:
        """Iterate on where Newton has not converged yet (q in place), SLOW_ITERATIONS at most.

        At a singular configuration (a leg stretched or folded flat) Newton converges only
        linearly; the few columns there get more iterations, the others none.
        """
        rows = list(block.unknowns)
        columns = np.arange(len(xi))
        for _ in range(SLOW_ITERATIONS):
            values = self.values(xi[columns])
            geometry = self.geometry(values, len(columns))
            residual, jacobian = self._block_rows(block, values, geometry, q[:, columns],
                                                  target[:, columns], len(columns))
            with np.errstate(invalid='ignore'):
                size = np.max(np.abs(residual), axis=0)
                slow = (size >= SLOW_FRACTION * self.spec.solver.tolerance) & (size < SLOW_NEAR)
            if not slow.any():
                return
            step = solve(jacobian[:, rows][..., slow], residual[:, slow])
            columns = columns[slow]
            q[np.ix_(rows, columns)] -= step

    def _block_rows(self, block: Block, values: Mapping[str, Any],
                    geometry: Mapping[str, np.ndarray], q: np.ndarray, target: np.ndarray,
                    batch: int) -> tuple[np.ndarray, np.ndarray]:
        """Return a block's residual (r, N) and its Jacobian over q_tree (r, n, N)."""
        frames = self.frames(geometry, q)
        residual, jacobian = [], []
        for group in block.groups:
            if group.cut is None:
                sides = [self.spec.end_effector, None]
                angle = False
            else:
                cut = self.spec.cuts[group.cut]
                sides = [cut.first, cut.second]
                if group.substituted is not None:
                    sides[group.substituted] = None
                angle = cut.angle
            points: list[tuple[int | None, Any, Any, Any]] = []
            for attachment in sides:
                if attachment is None:
                    points.append((None, target[0], target[1], 0.0))
                    continue
                joint, u, v, local = self.attachment(attachment, values, batch)
                x, y = self.point(frames, joint, u, v)
                points.append((joint, x, y, local))
            (j1, x1, y1, a1), (j2, x2, y2, a2) = points
            residual += [x1 - x2, y1 - y2]
            difference = np.zeros((2, self.n, batch))
            if j1 is not None:
                difference = difference + self.point_jacobian(frames, j1, x1, y1)
            if j2 is not None:
                difference = difference - self.point_jacobian(frames, j2, x2, y2)
            jacobian += [difference[0], difference[1]]
            if angle:
                residual.append(wrap(frames.phi[j1] + a1 - frames.phi[j2] - a2))
                jacobian.append(np.broadcast_to((self.S[j1] - self.S[j2])[:, None],
                                                (self.n, batch)))
        return np.stack(residual), np.stack(jacobian)

    def _configuration(self, values: Mapping[str, Any], geometry: Mapping[str, np.ndarray],
                       q: np.ndarray, batch: int,
                       frames: Frames | None = None) -> Configuration:
        q = np.where(np.isfinite(q), q, np.nan)
        q[self.active] = wrap(q[self.active])
        if frames is None:
            frames = self.frames(geometry, q)
        residual, jacobian, _ = self.closure(values, geometry, q, batch, frames=frames)
        closed = np.all(np.abs(residual) < self.spec.solver.tolerance, axis=0)
        names = self.motion_names(values, geometry, q, batch, frames)
        ok = closed & self._modes_hold(names, batch)
        h = self.velocity_map(jacobian)
        joint, x, y = self.end_effector(values, frames, batch)
        moving = self.moving[joint]
        columns = h[moving]
        jac = np.stack([((frames.py[moving] - y)[:, None] * columns).sum(axis=0),
                        ((x - frames.px[moving])[:, None] * columns).sum(axis=0)])
        return self._masked(Configuration(q=q, ok=ok, H=h, jacobian=jac, frames=frames,
                                          names=names), ok)

    @staticmethod
    def _masked(configuration: Configuration, ok: np.ndarray) -> Configuration:
        # In place: the arrays are the configuration's own, and few columns fail.
        failed = ~ok
        if np.any(failed):
            configuration.q[:, failed] = np.nan
            configuration.H[..., failed] = np.nan
            configuration.jacobian[..., failed] = np.nan
        return Configuration(q=configuration.q, ok=ok, H=configuration.H,
                             jacobian=configuration.jacobian, frames=configuration.frames,
                             names=configuration.names)

    def velocity_map(self, jacobian: np.ndarray) -> np.ndarray:
        """Return H = dq_tree/dq_active (n, 2, N) from dPhi/dq_tree (m, n, N)."""
        batch = jacobian.shape[-1]
        j_pa = -solve(jacobian[:, self.passive, :], jacobian[:, self.active, :])
        h = np.zeros((self.n, len(self.active), batch))
        h[self.active] = np.eye(len(self.active))[:, :, None]
        h[self.passive] = j_pa
        return h

    def in_modes(self, values: Mapping[str, Any], geometry: Mapping[str, np.ndarray],
                 q: np.ndarray, batch: int, frames: Frames | None = None) -> np.ndarray:
        """Return where every declared mode holds at configurations q (n, N), shape (N,)."""
        if not self.spec.modes:
            return np.ones(batch, dtype=bool)
        return self._modes_hold(self.motion_names(values, geometry, q, batch, frames), batch)

    def _modes_hold(self, names: Mapping[str, Any], batch: int) -> np.ndarray:
        ok = np.ones(batch, dtype=bool)
        for mode in self.spec.modes:
            ok &= mode.sign * np.asarray(mode.expr(names)) > 0.0
        return ok

    def motion_names(self, values: Mapping[str, Any], geometry: Mapping[str, np.ndarray] | None,
                     q: np.ndarray, batch: int, frames: Frames | None = None) -> dict[str, Any]:
        """Return the names modes and margins read: geometry, joints, points' x and y."""
        names = dict(values)
        names.update(zip(self.spec.joint_names, q))
        names['gamma_min'] = self.spec.gamma_min
        if frames is None:
            assert geometry is not None
            frames = self.frames(geometry, q)
        for name, attachment in self.spec.points.items():
            joint, u, v, _ = self.attachment(attachment, values, batch)
            names[f'{name}_x'], names[f'{name}_y'] = self.point(frames, joint, u, v)
        return names

    # Velocities and accelerations.

    def velocity_bias(self, values: Mapping[str, Any], geometry: Mapping[str, np.ndarray],
                      q: np.ndarray, qd_active: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Return Hdot qd_active, shape (n, N): the chains' accelerations at qdd_active = 0."""
        batch = q.shape[-1]
        qd = np.einsum('kaN,aN->kN', h, qd_active)
        _, jacobian, bias = self.closure(values, geometry, q, batch, qd)
        out = np.zeros((self.n, batch))
        out[self.passive] = -solve(jacobian[:, self.passive, :], bias)
        return out


@functools.lru_cache(maxsize=16)
def _cached(spec: MechanismSpec) -> Mechanism:
    return Mechanism(spec)


def mechanism_of(spec: MechanismSpec) -> Mechanism:
    """Return the (cached) solver of a spec."""
    return _cached(spec)


def require_regular(jacobian: np.ndarray) -> None:
    """Raise SingularityError where J_man (2, 2, N) cannot be inverted."""
    if np.any(singular(jacobian)):
        raise SingularityError('J_man is singular here: the end effector cannot move in every '
                               'direction')


def singular(jacobian: np.ndarray) -> np.ndarray:
    """Return where the Jacobians (shape (2, 2, N)) are singular or NaN, shape (N,)."""
    det = jacobian[0, 0] * jacobian[1, 1] - jacobian[0, 1] * jacobian[1, 0]
    scale = np.sum(jacobian ** 2, axis=(0, 1))
    with np.errstate(invalid='ignore'):
        return ~(np.abs(det) >= SINGULARITY_TOLERANCE * scale)


def require_batch(name: str, value: Any, size: int) -> np.ndarray:
    """Return `value` as shape (N, size), checked finite (InputError otherwise)."""
    array = as_vectors(name, value, size)
    if array.ndim > 2:
        raise InputError(f'{name} must have shape (N, {size}) or ({size},)')
    return array.reshape(-1, size)


@dataclass(frozen=True)
class Group:
    """Rows of the IGM: the end effector on its target (cut None) or one cut.

    Attributes
    ----------
    cut : int or None
    substituted : int or None
        The side of the cut that is the end-effector attachment itself: its position is
        the target X, so the rows read only the other side's joints.
    rows : int
    joints : frozenset of int
        The joints the rows read.
    names : frozenset of str
        The geometric names the rows read.
    """

    cut: int | None
    substituted: int | None
    rows: int
    joints: frozenset[int]
    names: frozenset[str]


@dataclass(frozen=True)
class Block:
    """A square subsystem of the IGM, solved after the blocks before it.

    Attributes
    ----------
    groups : tuple of Group
    unknowns : tuple of int
        The joints it solves for.
    earlier : frozenset of int
        Joints of earlier blocks that its rows read.
    parameters : tuple of int
        The design parameters its solution depends on (its own and its earlier blocks').
    """

    groups: tuple[Group, ...]
    unknowns: tuple[int, ...]
    earlier: frozenset[int]
    parameters: tuple[int, ...]


def inverse_blocks(mechanism: Mechanism) -> tuple[Block, ...]:
    """Split the IGM [Phi; X(q) - X] = 0 into square blocks solved one after the other.

    The smallest sets of row groups (the end effector, each cut) whose rows equal the
    joints they add are taken first: the five-bar's legs are two blocks (each leg reaches
    X), the pallet loader's loops one. Each block's solution depends only on the parameters
    its rows read (through the derived quantities): the criterion solves it once per
    distinct value of those, as the pallet loader's grid kernel shares its IGM.

    Raises
    ------
    MechanismFileError
        If the equations do not determine every joint (a loop that cannot close).
    """
    spec = mechanism.spec
    groups = _groups(mechanism)
    depends = _dependencies(spec)
    remaining = list(groups)
    solved: set[int] = set()
    blocks: list[Block] = []
    parameter_sets: dict[int, set[int]] = {}
    while remaining:
        chosen = _smallest_square(remaining, solved)
        if chosen is None:
            raise MechanismFileError(
                f'{spec.name}: cuts: the closure equations do not determine every joint '
                '(a loop cannot close or a joint is in no loop)')
        unknowns = set().union(*(g.joints for g in chosen)) - solved
        earlier = frozenset(set().union(*(g.joints for g in chosen)) & solved)
        names = set().union(*(g.names for g in chosen))
        parameters = {spec.parameter_names.index(p) for name in names
                      for p in depends.get(name, ())}
        for joint in earlier:
            parameters |= parameter_sets[joint]
        for joint in unknowns:
            parameter_sets[joint] = parameters
        blocks.append(Block(groups=tuple(chosen), unknowns=tuple(sorted(unknowns)),
                            earlier=earlier, parameters=tuple(sorted(parameters))))
        solved |= unknowns
        remaining = [g for g in remaining if g not in chosen]
    return tuple(blocks)


def _shared_sources(mechanism: Mechanism) -> tuple[tuple[int | None, ...], int | None]:
    """Return each chain's source block (or None) and the end effector's (or None).

    A chain's source is the block that solves all its joints, if the block's parameters
    decide the chain's geometry (its base and joints' expressions): then the chain's frames
    depend on the block's solution alone. The end effector's source is its chain's, if the
    block's parameters also decide its attachment.
    """
    spec = mechanism.spec
    depends = _dependencies(spec)

    def decided(names: set[str], block: Block) -> bool:
        parameters = {spec.parameter_names[p] for p in block.parameters}
        return all(depends.get(name, set()) <= parameters for name in names)

    sources: list[int | None] = []
    for chain in spec.chains:
        names = set(chain.x.names | chain.y.names | chain.angle.names)
        for joint in chain.joints:
            names |= spec.joints[joint].length.names | spec.joints[joint].offset.names
        source = None
        for index, block in enumerate(mechanism.blocks):
            if set(chain.joints) <= set(block.unknowns) and decided(names, block):
                source = index
        sources.append(source)
    effector = spec.end_effector
    source = sources[spec.joints[effector.joint].chain]
    if source is not None and not decided(
            set(effector.x.names | effector.y.names | effector.angle.names),
            mechanism.blocks[source]):
        source = None
    return tuple(sources), source


def _smallest_square(groups: list[Group], solved: set[int]) -> tuple[Group, ...] | None:
    for size in range(1, len(groups) + 1):
        for combination in itertools.combinations(groups, size):
            unknowns = set().union(*(g.joints for g in combination)) - solved
            if unknowns and sum(g.rows for g in combination) == len(unknowns):
                return combination
    return None


def _groups(mechanism: Mechanism) -> list[Group]:
    spec = mechanism.spec
    effector = spec.end_effector

    def reads(attachment: Attachment) -> tuple[set[int], set[str]]:
        joints = set(np.flatnonzero(mechanism.S[attachment.joint]).tolist())
        names = set(attachment.x.names | attachment.y.names | attachment.angle.names)
        for joint in joints:
            item = spec.joints[joint]
            chain = spec.chains[item.chain]
            names |= item.length.names | item.offset.names
            names |= chain.x.names | chain.y.names | chain.angle.names
        return joints, names

    joints, names = reads(effector)
    groups = [Group(None, None, 2, frozenset(joints), frozenset(names))]
    for index, cut in enumerate(spec.cuts):
        sides = [cut.first, cut.second]
        same = [_same_point(side, effector) for side in sides]
        substituted = same.index(True) if any(same) and not cut.angle else None
        joints, names = set(), set()
        for position, side in enumerate(sides):
            if position != substituted:
                side_joints, side_names = reads(side)
                joints |= side_joints
                names |= side_names
        groups.append(Group(index, substituted, cut.rows, frozenset(joints), frozenset(names)))
    return groups


def _same_point(first: Attachment, second: Attachment) -> bool:
    return (first.joint == second.joint and first.x.text == second.x.text
            and first.y.text == second.y.text)


def _dependencies(spec: MechanismSpec) -> dict[str, set[str]]:
    """Return the design parameters each geometric name depends on."""
    depends: dict[str, set[str]] = {name: {name} for name in spec.parameter_names}
    for name, expression in spec.derived:
        depends[name] = set().union(*(depends.get(n, set()) for n in expression.names))
    return depends


def _distinct(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (first, inverse): a row index per distinct row of key (N, k), and each row's.

    np.unique(key, axis=0, return_index=True, return_inverse=True)'s, in its order (rows
    sorted by value, the first of equal rows), at a fifth of its cost.
    """
    key = np.asarray(key)
    count = len(key)
    if key.shape[1] == 0:
        return np.zeros(min(count, 1), dtype=np.intp), np.zeros(count, dtype=np.intp)
    # A stable sort on the columns, the first the primary key: equal rows keep their order.
    order = np.lexsort(key.T[::-1])
    ordered = key[order]
    starts = np.ones(count, dtype=bool)
    starts[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    inverse = np.empty(count, dtype=np.intp)
    inverse[order] = np.cumsum(starts) - 1
    return order[starts], inverse


def end_effector_bias(mechanism: Mechanism, values: Mapping[str, Any],
                      configuration: Configuration, qd_active: np.ndarray) -> np.ndarray:
    """Return Jdot_man qd_active (2, N) (m/s^2): the end effector's acceleration at qdd = 0."""
    batch = configuration.q.shape[-1]
    geometry = mechanism.geometry(values, batch)
    frames = configuration.frames
    h = configuration.H
    qd = np.einsum('kaN,aN->kN', h, qd_active)
    qdd = mechanism.velocity_bias(values, geometry, configuration.q, qd_active, h)
    joint, x, y = mechanism.end_effector(values, frames, batch)
    return (np.einsum('ikN,kN->iN', mechanism.point_jacobian(frames, joint, x, y), qdd)
            + mechanism.point_bias(frames, joint, x, y, qd,
                                   mechanism.pivot_velocities(frames, qd)))


def dik(mechanism: Mechanism, values: Mapping[str, Any], configuration: Configuration,
        qd_active: np.ndarray, qdd_active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DIK (eqs. 39, 40): end-effector velocity and acceleration (2, N) of joint motions."""
    jacobian = configuration.jacobian
    xd = np.einsum('iaN,aN->iN', jacobian, qd_active)
    xdd = (np.einsum('iaN,aN->iN', jacobian, qdd_active)
           + end_effector_bias(mechanism, values, configuration, qd_active))
    return xd, xdd


def iik(mechanism: Mechanism, values: Mapping[str, Any], configuration: Configuration,
        xd_ee: np.ndarray, xdd_ee: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """IIK (eq. 41): joint rates and accelerations (2, N) of end-effector motions.

    Raises
    ------
    SingularityError
        Where J_man is singular.
    """
    require_regular(configuration.jacobian)
    qd = solve(configuration.jacobian, xd_ee)
    bias = end_effector_bias(mechanism, values, configuration, qd)
    return qd, solve(configuration.jacobian, xdd_ee - bias)


def take_values(values: Mapping[str, Any], designs: int, index: np.ndarray) -> dict[str, Any]:
    """Return per-design values (arrays whose last axis is `designs`) taken at `index`.

    `index` gives each pair's design; other values (constants) are kept as they are. What
    depends on the design only is computed once per design and spread over its pairs.
    """
    out: dict[str, Any] = {}
    for name, value in values.items():
        array = np.asarray(value)
        out[name] = (np.take(array, index, axis=-1)
                     if array.ndim and array.shape[-1] == designs else value)
    return out
