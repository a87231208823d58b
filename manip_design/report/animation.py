"""An animated GIF of the arm following the demo path: the moving picture of the report's Fig. 8.

One column per design (the nominal one beside the optimised one), the same instants in
both: above, the arm with its parallelogram in the workspace rectangle and the path; below,
the actuator torques along the path, traced up to the frame's time. matplotlib draws the
frames headless (Agg) the way its animations blit: the still parts once, then only the
moving artists over them each frame; Pillow writes the frames as a looping GIF. Few frames
at a low resolution keep the file small and quick to render. Lengths in m, torques in N m, times in
s; every position in the base frame F0.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from typing import Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle
import numpy as np
import numpy.typing as npt
from PIL import Image

from .scene import arm_pose
from ..errors import InputError
from ..model.criterion_settings import Workspace
from ..model.params import Design
from ..motion.trajectory import TrajectorySamples

FRAME_COUNT = 24
FRAMES_PER_SECOND = 8
DPI = 50
FIGURE_SIZE_IN = (9.0, 6.0)
STILL_FRACTION = 0.4
ARM_COLOUR = 'tab:blue'
PARALLEL_COLOUR = 'tab:orange'
PLATE_ALPHA = 0.35
TAU_COLOURS = ('tab:red', 'tab:purple')
VIEW_MARGIN_M = 0.08
# Extra room above and below the torque traces, as a fraction of their spread.
TORQUE_MARGIN = 0.08
LABEL_SIZE = 9


@dataclass(frozen=True)
class AnimationData:
    """What `arm_animation` drew.

    Attributes
    ----------
    labels : tuple of str
        One per design (column).
    frame_times_s : ndarray, shape (F,)
        The time of each frame (s).
    frame_indices : ndarray of int, shape (F,)
        The sample shown in each frame: the last one at or before its time (the designs'
        samples share their times: the path's timing does not depend on the design).
    end_points : ndarray, shape (D, F, 2)
        The end point O3 of the arm drawn in each frame, per design (m).
    tau_nm : ndarray, shape (D, F, 2)
        The torques at each frame's sample, per design (N m).
    path : str
        The GIF written.
    still : str or None
        The PNG of one frame, if asked for.
    """

    labels: tuple[str, ...]
    frame_times_s: np.ndarray
    frame_indices: np.ndarray
    end_points: np.ndarray
    tau_nm: np.ndarray
    path: str
    still: str | None


def frame_indices(t_s: npt.ArrayLike, frame_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the sample indices of `frame_count` instants evenly spread over t_s, (F,)."""
    t_s = np.asarray(t_s, dtype=float)
    if frame_count < 2:
        raise InputError(f'an animation needs at least 2 frames, got {frame_count}')
    times = np.linspace(t_s[0], t_s[-1], frame_count)
    return times, np.clip(np.searchsorted(t_s, times, side='right') - 1, 0, len(t_s) - 1)


class _Column:
    """The artists of one design's column, updated frame by frame."""

    def __init__(self, figure, grid_spec, column, label, design, samples, workspace, stops):
        self.design, self.samples = design, samples
        arm_ax = figure.add_subplot(grid_spec[0, column])
        self.tau_ax = figure.add_subplot(grid_spec[1, column])
        lower, upper = workspace.lower_left, workspace.upper_right
        arm_ax.add_patch(Rectangle(lower, upper[0] - lower[0], upper[1] - lower[1], fill=False,
                                   edgecolor='0.5', linestyle='--', linewidth=1.0))
        arm_ax.plot(samples.x_ee[:, 0], samples.x_ee[:, 1], '-', color='black', linewidth=1.2)
        arm_ax.plot(stops[:, 0], stops[:, 1], 'ko', markersize=3)
        arm_ax.plot(0.0, 0.0, marker='^', color='black', markersize=8)
        self.links = arm_ax.plot([], [], '-o', color=ARM_COLOUR, linewidth=3.0,
                                 markersize=3)[0]
        self.parallel = arm_ax.plot([], [], '-', color=PARALLEL_COLOUR, linewidth=1.5)[0]
        self.plates = [arm_ax.add_patch(Polygon(np.zeros((3, 2)), closed=True,
                                                facecolor=ARM_COLOUR, alpha=PLATE_ALPHA))
                       for _ in range(2)]
        self.clock = arm_ax.text(0.02, 0.95, '', transform=arm_ax.transAxes, va='top',
                                 fontsize=LABEL_SIZE)
        arm_ax.set_title(label, fontsize=LABEL_SIZE + 1)
        arm_ax.set_aspect('equal')
        arm_ax.tick_params(labelsize=LABEL_SIZE - 1)
        self.arm_ax = arm_ax
        self.traces = [self.tau_ax.plot([], [], '-', color=colour, linewidth=1.5,
                                        label=rf'$\tau_{k + 1}$')[0]
                       for k, colour in enumerate(TAU_COLOURS)]
        self.cursor = self.tau_ax.axvline(0.0, color='0.4', linewidth=0.8)
        self.tau_ax.set_xlim(samples.t_s[0], samples.t_s[-1])
        self.tau_ax.set_xlabel('t (s)', fontsize=LABEL_SIZE)
        self.tau_ax.set_ylabel('torque (N m)', fontsize=LABEL_SIZE)
        self.tau_ax.tick_params(labelsize=LABEL_SIZE - 1)
        self.tau_ax.grid(True, alpha=0.3)
        self.tau_ax.legend(loc='upper right', fontsize=LABEL_SIZE - 1)

    def draw(self, index):
        """Show sample `index`; return the end point O3 drawn (m)."""
        pose = arm_pose(self.samples.q_active[index], self.design)
        self.links.set_data(*np.array([pose.O0, pose.O1, pose.O2, pose.O3]).T)
        # Links 2 and 5 with the base offset, pen lifted between them.
        parallel = np.array([pose.O0, pose.p0, pose.P, [np.nan, np.nan], pose.Q, pose.R])
        self.parallel.set_data(*parallel.T)
        self.plates[0].set_xy(np.array([pose.O1, pose.P, pose.Q]))
        self.plates[1].set_xy(np.array([pose.O2, pose.O3, pose.R]))
        t_s = self.samples.t_s[index]
        self.clock.set_text(f't = {t_s:.2f} s')
        for k, trace in enumerate(self.traces):
            trace.set_data(self.samples.t_s[:index + 1], self.samples.tau_nm[:index + 1, k])
        self.cursor.set_xdata([t_s, t_s])
        return pose.O3

    @property
    def moving(self):
        """The artists that change from frame to frame."""
        return [self.links, self.parallel, *self.plates, self.clock, *self.traces, self.cursor]


def _views(columns, workspace, indices):
    """Give the arm panels one view that holds every frame's arm, the torque panels one range."""
    parts = [np.array([workspace.lower_left, workspace.upper_right]), np.zeros((1, 2))]
    for column in columns:
        for index in indices:
            pose = arm_pose(column.samples.q_active[index], column.design)
            parts.append(np.array([pose.O0, pose.O1, pose.O2, pose.O3, pose.p0, pose.P,
                                   pose.Q, pose.R]))
    points = np.vstack(parts)
    low, high = points.min(axis=0) - VIEW_MARGIN_M, points.max(axis=0) + VIEW_MARGIN_M
    torques = np.concatenate([column.samples.tau_nm.ravel() for column in columns])
    spread = torques.max() - torques.min()
    for column in columns:
        column.arm_ax.set_xlim(low[0], high[0])
        column.arm_ax.set_ylim(low[1], high[1])
        column.tau_ax.set_ylim(torques.min() - TORQUE_MARGIN * spread,
                               torques.max() + TORQUE_MARGIN * spread)


def arm_animation(runs: Sequence[tuple[str, Design, TrajectorySamples]], workspace: Workspace,
                  stops: npt.ArrayLike, path: str | os.PathLike[str], title: str,
                  frame_count: int = FRAME_COUNT,
                  still_path: str | os.PathLike[str] | None = None) -> AnimationData:
    """Write a GIF of the arm following the path, one column per design.

    Parameters
    ----------
    runs : sequence of (str, Design, TrajectorySamples)
        Label, design and demo trajectory of each column; the trajectories must share their
        sample times (the same plan and rate).
    workspace : criterion_settings.Workspace
        The rectangle drawn.
    stops : array-like, shape (N, 2)
        The path's points (m).
    path : str or Path
        The GIF to write.
    title : str
        Figure title.
    frame_count : int
        Number of frames, evenly spread over the path's duration.
    still_path : str or Path, optional
        Also write the frame at STILL_FRACTION of the path's duration as a PNG.

    Returns
    -------
    AnimationData

    Raises
    ------
    InputError
        If there is no run, the runs' sample times differ, or frame_count < 2.
    """
    if not runs:
        raise InputError('arm_animation needs at least one design to draw')
    t_s = runs[0][2].t_s
    if any(len(samples.t_s) != len(t_s) or np.any(samples.t_s != t_s)
           for _, _, samples in runs):
        raise InputError('the designs of an animation must share their sample times')
    times, indices = frame_indices(t_s, frame_count)
    stops = np.asarray(stops, dtype=float)
    figure = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI)
    grid_spec = figure.add_gridspec(2, len(runs), height_ratios=(3.2, 1.8), hspace=0.35,
                                    wspace=0.25, left=0.08, right=0.98, bottom=0.09,
                                    top=0.88)
    columns = [_Column(figure, grid_spec, column, label, design, samples, workspace, stops)
               for column, (label, design, samples) in enumerate(runs)]
    _views(columns, workspace, indices)
    figure.suptitle(title, fontsize=LABEL_SIZE + 2)
    end_points = np.zeros((len(runs), frame_count, 2))
    canvas = FigureCanvasAgg(figure)
    for column in columns:
        for artist in column.moving:
            artist.set_animated(True)
    canvas.draw()
    still_parts = canvas.copy_from_bbox(figure.bbox)
    frames = []
    for frame, index in enumerate(indices):
        canvas.restore_region(still_parts)
        for position, run in enumerate(columns):
            end_points[position, frame] = run.draw(index)
            for artist in run.moving:
                figure.draw_artist(artist)
        frames.append(Image.frombuffer('RGBA', canvas.get_width_height(),
                                       bytes(canvas.buffer_rgba()), 'raw', 'RGBA', 0, 1))
    frames[0].save(path, format='GIF', save_all=True, append_images=frames[1:],
                   duration=int(1000 / FRAMES_PER_SECOND), loop=0)
    if still_path is not None:
        frames[int(round(STILL_FRACTION * (frame_count - 1)))].save(still_path, format='PNG')
    tau = np.array([samples.tau_nm[indices] for _, _, samples in runs])
    return AnimationData(labels=tuple(label for label, _, _ in runs), frame_times_s=times,
                         frame_indices=indices, end_points=end_points, tau_nm=tau,
                         path=str(path), still=None if still_path is None else str(still_path))
