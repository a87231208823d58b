"""The demo trajectory on any declared mechanism, by the generic solver (section 6).

The same plan as motion.trajectory (straight segments, trapezoidal speed profiles, the
force per segment); the joint motion by the generic IGM in the file's declared working and
assembly modes and the IIK (eq. 41), the torques by the generic IDM with J_man^T F
(eq. 44), and the file's constraint margins at every sample. motion.trajectory stays the
pallet loader's fast path; on the pallet loader the two agree (the tests hold them to
1e-9).

Times in s, positions in m in F0, joints in rad, torques in N m, forces in N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import numpy.typing as npt

from .trajectory import as_times, path_state, TrajectoryPlan, TrajectorySamples
from ..errors import AngleLimitError, SegmentUnreachableError
from ..mechanisms.dynamics import idm
from ..mechanisms.solver import Configuration, iik, Mechanism

# Samples per batch of the generic solver (a few MB of work arrays each).
CHUNK_SAMPLES = 4096


@dataclass(frozen=True)
class MechanismSamples:
    """A declared mechanism's motion along a plan, K samples.

    Attributes
    ----------
    samples : TrajectorySamples
        q_active (K, 2) in the file's order of the active joints, q_passive (K, n - 2) in
        its order of the passive ones, each continuous along the path from a first sample
        in [-pi, pi); angle_margin (K,) is the smallest declared margin.
    margin_names : tuple of str
        The file's margins, in order.
    margins : ndarray, shape (K, m)
        Each declared margin at each sample (negative: the constraint is violated).
    qd_passive : ndarray, shape (K, n - 2), or None
        The passive joints' rates H qd (rad/s), in the file's order of the passive joints.
    """

    samples: TrajectorySamples
    margin_names: tuple[str, ...]
    margins: np.ndarray
    qd_passive: np.ndarray | None = None

    @property
    def feasible(self) -> bool:
        """Whether every declared margin holds at every sample."""
        return bool(np.all(self.margins >= 0.0))

    def smallest_margins(self) -> dict[str, float]:
        """Return each margin's smallest value along the path."""
        return {name: float(np.min(self.margins[:, k]))
                for k, name in enumerate(self.margin_names)}


def mechanism_trajectory_at(mechanism: Mechanism, xi: npt.ArrayLike, plan: TrajectoryPlan,
                            t_s: npt.ArrayLike) -> MechanismSamples:
    """Return the path and the mechanism's motion, torques and margins at times `t_s`.

    Parameters
    ----------
    mechanism : Mechanism
    xi : array-like, shape (p,)
        The design in the file's parameter order.
    plan : TrajectoryPlan
    t_s : array-like, shape (K,)
        Times within [0, plan.duration_s] (s).

    Returns
    -------
    MechanismSamples

    Raises
    ------
    UnreachableError
        If a point of the plan, or a position between two points, is out of reach or
        only reachable outside the declared modes.
    SingularityError
        If the path passes through a singular configuration (J_man not invertible).
    """
    design = np.asarray(xi, dtype=float)
    _require_points(mechanism, design, plan.points)
    t_s = as_times(t_s)
    segment_index, x_ee, xd_ee, xdd_ee = path_state(plan, t_s)
    f_ee_n = plan.forces_n[segment_index]
    # In chunks: the generic solver's work arrays grow with the batch.
    parts = [_motion(mechanism, design, segment_index[chunk], x_ee[chunk], xd_ee[chunk],
                     xdd_ee[chunk], f_ee_n[chunk])
             for chunk in (slice(start, start + CHUNK_SAMPLES)
                           for start in range(0, len(t_s), CHUNK_SAMPLES))]
    q, qd, qdd, tau, qd_tree = (np.concatenate([part[k] for part in parts], axis=1)
                                for k in (0, 1, 2, 3, 5))
    margins = np.concatenate([part[4] for part in parts])
    # The IGM wraps each sample's angles into [-pi, pi); along a path they are continuous.
    q = np.unwrap(q, axis=1)
    samples = TrajectorySamples(
        t_s=t_s, segment_index=segment_index, x_ee=x_ee, xd_ee=xd_ee, xdd_ee=xdd_ee,
        q_active=q[mechanism.active].T, qd_active=qd.T, qdd_active=qdd.T,
        q_passive=q[mechanism.passive].T, f_ee_n=f_ee_n, tau_nm=tau.T,
        angle_margin=np.min(margins, axis=1, initial=np.inf))
    return MechanismSamples(samples, tuple(item.name for item in mechanism.spec.margins),
                            margins, qd_tree[mechanism.passive].T)


def _motion(mechanism: Mechanism, design: np.ndarray, segment_index: np.ndarray,
            x_ee: np.ndarray, xd_ee: np.ndarray, xdd_ee: np.ndarray,
            f_ee_n: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return q (n, K), qd, qdd, tau (2, K), the margins (K, m) and H qd (n, K) of K samples."""
    designs = np.repeat(design[None], len(x_ee), axis=0)
    configuration = mechanism.solve_inverse(designs, x_ee.T)
    if not np.all(configuration.ok):
        first = int(np.flatnonzero(~configuration.ok)[0])
        raise SegmentUnreachableError(
            f'segment {segment_index[first] + 1} of the path leaves the reach of '
            f'{mechanism.spec.name} at {design.tolist()} (in its declared modes) at '
            f'{x_ee[first].tolist()} m', int(segment_index[first]) + 1)
    values = mechanism.values(designs)
    qd, qdd = iik(mechanism, values, configuration, xd_ee.T, xdd_ee.T)
    tau, _ = idm(mechanism, values, configuration.q, configuration.H, configuration.jacobian,
                 qd, qdd, f_ee_n.T if np.any(f_ee_n) else None)
    qd_tree = np.einsum('naK,aK->nK', configuration.H, qd)
    return (configuration.q, qd, qdd, tau, declared_margins(mechanism, values, configuration),
            qd_tree)


def _require_points(mechanism: Mechanism, design: np.ndarray, points: np.ndarray) -> None:
    """Raise UnreachableError naming the first of `points` (N, 2) out of reach."""
    configuration = mechanism.solve_inverse(np.repeat(design[None], len(points), axis=0),
                                            points.T)
    unreachable = np.flatnonzero(~configuration.ok)
    if unreachable.size:
        index = unreachable[0]
        raise SegmentUnreachableError(
            f'point {index + 1} of the path, {points[index].tolist()} m, lies outside the '
            f'reach of {mechanism.spec.name} at {design.tolist()} in its declared modes',
            max(int(index), 1))


def declared_margins(mechanism: Mechanism, values: Mapping[str, Any],
                     configuration: Configuration) -> np.ndarray:
    """Return the file's margins at solved configurations (batch K), shape (K, m)."""
    batch = configuration.q.shape[-1]
    names = configuration.names or mechanism.motion_names(
        values, None, configuration.q, batch, configuration.frames)
    columns = [np.broadcast_to(np.asarray(item.expr(names), dtype=float), (batch,))
               for item in mechanism.spec.margins]
    return np.stack(columns, axis=1) if columns else np.zeros((batch, 0))


def checked_mechanism_trajectory(mechanism: Mechanism, xi: npt.ArrayLike, plan: TrajectoryPlan,
                                 rate_hz: float) -> MechanismSamples:
    """Sample a plan at `rate_hz` and check that the mechanism follows it within its margins.

    As motion.planning.checked_trajectory for the pallet loader: the samples, and the path
    between them at points planning.PATH_CHECK_STEP_M apart, must be in reach in the
    declared modes and keep every declared margin.

    Raises
    ------
    SegmentUnreachableError
        Naming the first segment out of reach (or only reachable in another mode).
    AngleLimitError
        Naming the first segment where a declared margin is violated.
    ParameterError
        If `rate_hz` is not a positive finite number within the sampling limits.
    """
    from .planning import path_check_points
    from .trajectory import sample_times

    design = np.asarray(xi, dtype=float)
    motion = mechanism_trajectory_at(mechanism, design, plan, sample_times(plan, rate_hz))
    samples = motion.samples
    outside = samples.angle_margin < 0.0
    if np.any(outside):
        first = int(np.flatnonzero(outside)[0])
        raise AngleLimitError(
            f'segment {samples.segment_index[first] + 1} of the path leaves a declared margin '
            f'of {mechanism.spec.name} at {design.tolist()} at {samples.x_ee[first].tolist()} '
            f'm (t = {samples.t_s[first]:.3f} s, margin {samples.angle_margin[first]:.3g})',
            int(samples.segment_index[first]) + 1)
    points, segments = path_check_points(plan)
    designs = np.repeat(design[None], len(points), axis=0)
    configuration = mechanism.solve_inverse(designs, points.T)
    if not np.all(configuration.ok):
        first = int(np.flatnonzero(~configuration.ok)[0])
        raise SegmentUnreachableError(
            f'segment {segments[first] + 1} of the path leaves the reach of '
            f'{mechanism.spec.name} at {design.tolist()} between the samples, at '
            f'{points[first].tolist()} m', int(segments[first]) + 1)
    margins = np.min(declared_margins(mechanism, mechanism.values(designs), configuration),
                     axis=1, initial=np.inf)
    if np.any(margins < 0.0):
        first = int(np.flatnonzero(margins < 0.0)[0])
        raise AngleLimitError(
            f'segment {segments[first] + 1} of the path leaves a declared margin of '
            f'{mechanism.spec.name} at {design.tolist()} between the samples, at '
            f'{points[first].tolist()} m (margin {margins[first]:.3g})',
            int(segments[first]) + 1)
    return motion
