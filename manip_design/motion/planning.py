"""Checked trajectories: the path sampled, each sample reachable, regular and within limits.

`checked_trajectory` is `trajectory.sample_trajectory` with every requirement of a motion
that a controller may execute checked first, and a failure that names the segment: the
service that plans trajectories for given points answers with it. Positions in m in the
base frame F0, times in s.

The requirements hold along the whole path, not only at the sample times: the path's
straight segments are also checked at points PATH_CHECK_STEP_M apart, whatever the sampling
rate (at 1 Hz a path could leave the angle limits by 0.19 between two samples and pass).
"""

from __future__ import annotations

import numpy as np

from .trajectory import (path_state, sample_times, trajectory_at, TrajectoryPlan,
                         TrajectorySamples)
from ..criteria.criterion import angle_margins
from ..errors import AngleLimitError, SegmentUnreachableError
from ..model import domain
from ..model.kinematics import Branch, igm
from ..model.params import ModelParams

# The spacing of the points checked along each segment (m): the angle margins change with
# the position by at most a few 0.1 rad per mm near the limits, so a dip between two checked
# points is far below the margins' digits. At most MAX_CHECKS_PER_SEGMENT per segment.
PATH_CHECK_STEP_M = 1e-3
MAX_CHECKS_PER_SEGMENT = 5000


def checked_trajectory(plan: TrajectoryPlan, params: ModelParams,
                       rate_hz: float) -> TrajectorySamples:
    """Sample a plan at `rate_hz` and check that the arm can follow it within its limits.

    Parameters
    ----------
    plan : trajectory.TrajectoryPlan
    params : ModelParams
        The design, mass model and the criterion's gamma_min (the angle limits).
    rate_hz : float
        Sampling rate (Hz).

    Returns
    -------
    trajectory.TrajectorySamples

    Raises
    ------
    SegmentUnreachableError
        Naming the first segment with a point out of reach or singular (links 1 and 4
        aligned, where the IIK has no solution). The plan's own points are checked as well
        as the samples between them.
    AngleLimitError
        Naming the first segment with a sample outside the parallelogram angle limits.
    ParameterError
        If `rate_hz` is not a positive finite number within the sampling limits.
    """
    design = params.design
    # The path's own points first: a point far out of reach is named as such, before its
    # segments' durations are sampled.
    reachable = igm(plan.points, design, Branch.REPORT).reachable
    if not np.all(reachable):
        point = int(np.flatnonzero(~reachable)[0])
        segment = max(point - 1, 0)
        raise SegmentUnreachableError(
            f'{_segment_text(plan, segment)} leaves the reach of the design '
            f'{design.xi.tolist()}: point {point + 1}, X = {_point_text(plan.points[point])} '
            'm, is out of reach', segment + 1)
    times = sample_times(plan, rate_hz)
    # The stops themselves, which the sampling grid may step over, belong to the segment
    # that arrives there (the first point to the first segment).
    check_times = np.concatenate([plan.stop_times_s, times])
    segment_index, x_ee, _, _ = path_state(plan, check_times)
    stop_segments = np.maximum(np.arange(len(plan.points)) - 1, 0)
    segment_index[:len(plan.points)] = stop_segments
    solution = igm(x_ee, design, Branch.REPORT)
    with np.errstate(invalid='ignore'):
        singular = domain.singular(solution.q_active[:, 1])
    failing = ~solution.reachable | singular
    if np.any(failing):
        # The first failure in time: where the path leaves the reach.
        first = next(index for index in np.argsort(check_times, kind='stable')
                     if failing[index])
        reason = 'leaves the reach of' if not solution.reachable[first] else (
            'meets the singular boundary (links 1 and 4 aligned) of')
        raise SegmentUnreachableError(
            f'{_segment_text(plan, segment_index[first])} {reason} the design '
            f'{design.xi.tolist()} at X = {_point_text(x_ee[first])} m',
            segment_index[first] + 1)
    samples = trajectory_at(plan, times, params)
    outside = samples.angle_margin < 0.0
    if np.any(outside):
        first = int(np.flatnonzero(outside)[0])
        segment = int(samples.segment_index[first])
        raise AngleLimitError(
            f'{_segment_text(plan, segment)} leaves the parallelogram angle limits of the '
            f'design {design.xi.tolist()} at X = {_point_text(samples.x_ee[first])} m '
            f'(t = {samples.t_s[first]:.3f} s, margin {samples.angle_margin[first]:.3g})',
            segment + 1)
    # What the samples did not catch: the path between them.
    _check_between_samples(plan, params)
    return samples


def path_check_points(plan: TrajectoryPlan) -> tuple[np.ndarray, np.ndarray]:
    """Return points along the path's segments, PATH_CHECK_STEP_M apart or closer.

    Returns
    -------
    points : ndarray, shape (K, 2)
        In path order, each segment's start and end included (m, F0).
    segment : ndarray of int, shape (K,)
        The segment of each point, from 0.
    """
    chunks, owners = [], []
    for index, (start, end) in enumerate(zip(plan.points[:-1], plan.points[1:])):
        length = float(np.linalg.norm(end - start))
        count = min(max(int(np.ceil(length / PATH_CHECK_STEP_M)) + 1, 2), MAX_CHECKS_PER_SEGMENT)
        fraction = np.linspace(0.0, 1.0, count)[:, None]
        chunks.append(start + fraction * (end - start))
        owners.append(np.full(count, index))
    return np.concatenate(chunks), np.concatenate(owners)


def _check_between_samples(plan: TrajectoryPlan, params: ModelParams) -> None:
    """Raise the error of the first point of the path, in path order, that fails."""
    design = params.design
    points, segments = path_check_points(plan)
    solution = igm(points, design, Branch.REPORT)
    with np.errstate(invalid='ignore'):
        singular = domain.singular(solution.q_active[:, 1])
        margin = np.minimum(*angle_margins(solution.q_active, design.xi,
                                           params.criterion.gamma_min))
    failing = ~solution.reachable | singular
    if np.any(failing):
        first = int(np.flatnonzero(failing)[0])
        reason = 'leaves the reach of' if not solution.reachable[first] else (
            'meets the singular boundary (links 1 and 4 aligned) of')
        raise SegmentUnreachableError(
            f'{_segment_text(plan, segments[first])} {reason} the design '
            f'{design.xi.tolist()} at X = {_point_text(points[first])} m', segments[first] + 1)
    outside = margin < 0.0
    if np.any(outside):
        first = int(np.flatnonzero(outside)[0])
        raise AngleLimitError(
            f'{_segment_text(plan, segments[first])} leaves the parallelogram angle limits of '
            f'the design {design.xi.tolist()} at X = {_point_text(points[first])} m '
            f'(margin {float(np.min(margin[segments == segments[first]])):.3g} on the segment)',
            int(segments[first]) + 1)


def _segment_text(plan, index):
    segment = plan.segments[index]
    return (f'segment {index + 1}, from {_point_text(segment.start)} to '
            f'{_point_text(segment.end)} m,')


def _point_text(point):
    return '[' + ', '.join(f'{value:.4g}' for value in point) + ']'
