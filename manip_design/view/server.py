"""The browser view: a viser server drawing the arm, its path, torques and numbers.

`ArmViewer` owns the viser server and a frame loop (`run`). Standalone it plays the demo
path of each design in a loop on its own clock (state.Playback); with a `source` (the
follow mode's subscriber) it draws the joint states and designs of a running suite. The
GUI's callbacks, which viser runs on its own threads, only record what was asked; the
frame loop does the work (a new design's view, the scene's nodes), so a slider dragged
fast costs one re-solve per frame, not one per event.

The scene is F0 itself: x along the chambers, y up, the arm's plane z = 0 (m). Every body is
a rigid group of rods (cylinders) moved by one pose per frame; the end effector is a flat
magenta dot (unlit, so that its colour is exact on screen).
"""

from __future__ import annotations

from collections import deque
import math
import threading
import time
from typing import Any, Callable, Sequence

import numpy as np
import viser

from .state import (
    BODIES, BODY_RGBA, design_view, DesignView, end_effector, FollowedState, grid_optimum,
    numbers_markdown, Playback)
from ..errors import ManipDesignError
from ..model.params import Design, DESIGN_NAMES, ModelParams
from ..model.urdf import load_actuator_limits
from ..motion.trajectory import TrajectoryConfig
from ..optimise.settings import OptimiseConfig
from ..report.scene import arm_geometry, ArmGeometry

FRAME_PERIOD_S = 1.0 / 20.0
# The torque plot and the trace are redrawn at a lower rate than the arm: each redraw
# sends the whole series.
PLOT_PERIOD_S = 0.25
PLOT_WINDOW_S = 6.0
# Consecutive points of the trace farther apart than this are not joined (m): the jump back
# to the path's start is 0.67 m, while at v_max = 0.25 m/s even a frame loop slowed to
# 2 Hz moves 0.125 m between points.
TRACE_GAP_M = 0.2
END_EFFECTOR_RGB = (255, 0, 255)
END_EFFECTOR_SIZE_M = 0.03
GHOST_OPACITY = 0.3
PATH_RGB = (40, 160, 40)
TRACE_RGB = (255, 140, 0)
RECTANGLE_RGB = (90, 90, 90)
INFEASIBLE_RGB = (220, 30, 30)
GRID_POINT_SIZE_M = 0.018
# Faces around each rod: round enough, and cheap for a browser without a GPU.
ROD_SEGMENTS = 16
# What each design slider spans (m, rad) and its step; l and alpha as the report's grid
# does not vary l, but a designer may.
SLIDERS = {'L1': (0.3, 0.9, 0.005), 'L2': (0.25, 0.8, 0.005), 'L3': (0.05, 0.5, 0.005),
           'l': (0.05, 0.3, 0.005), 'alpha': (-0.6, 0.6, 0.005)}
NOMINAL = 'nominal'
OPTIMUM = 'grid optimum'
CUSTOM = 'custom'
# Looking at the arm's plane from +z, the arm (x from -0.97 to 0.1 m) left of the centre:
# the GUI panel is on the right.
CAMERA_POSITION = (0.05, 0.3, 1.6)
CAMERA_LOOK_AT = (0.05, 0.3, 0.0)
# The end-effector dot sits this far in front of the thickest rod, so that none hides it.
END_EFFECTOR_CLEARANCE_M = 0.02


def _rgb(rgba: Sequence[float]) -> tuple[int, int, int]:
    red, green, blue = (int(round(255 * channel)) for channel in rgba[:3])
    return red, green, blue


def _quaternion_z(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * angle), 0.0, 0.0, math.sin(0.5 * angle))


def _along(start: np.ndarray, end: np.ndarray
           ) -> tuple[tuple[float, float, float], tuple[float, ...], float]:
    """Return the centre, orientation (wxyz) and length of a cylinder from start to end.

    A viser cylinder's axis is its local z: turn it by pi/2 about y onto x, then about z
    onto the rod.
    """
    delta = np.asarray(end) - np.asarray(start)
    yaw = math.atan2(delta[1], delta[0])
    half = 0.25 * math.pi
    about_y = (math.cos(half), 0.0, math.sin(half), 0.0)
    about_z = _quaternion_z(yaw)
    w1, x1, y1, z1 = about_z
    w2, x2, y2, z2 = about_y
    wxyz = (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)
    centre = 0.5 * (np.asarray(start) + np.asarray(end))
    return (float(centre[0]), float(centre[1]), 0.0), wxyz, float(np.linalg.norm(delta))


class ArmDrawing:
    """One arm in the scene: a frame per body with its rods, moved as a rigid whole.

    Parameters
    ----------
    scene : viser.SceneApi
    name : str
        The scene node under which its bodies go.
    view : DesignView
        The design; its first drawable sample sets the bodies' shapes.
    opacity : float or None
        None: opaque.
    """

    def __init__(self, scene: Any, name: str, view: DesignView,
                 opacity: float | None = None) -> None:
        self._frames: dict[str, Any] = {}
        self._anchors: dict[str, float] = {}
        self._drawn: np.ndarray | None = None
        first = int(np.flatnonzero(view.drawable)[0]) if np.any(view.drawable) else None
        radii = {'r1': view.params.mass.r1, 'r2': view.params.mass.r2}
        self._root = scene.add_frame(name, show_axes=False)
        for body in BODIES:
            frame = scene.add_frame(f'{name}/{body.name}', show_axes=False)
            self._frames[body.name] = frame
            if first is None:
                continue
            corners = {c: getattr(view.geometry, c)[first] for c in body.corners}
            origin, angle = self._pose(corners, body)
            self._anchors[body.name] = angle
            turn = np.array([[math.cos(angle), math.sin(angle)],
                             [-math.sin(angle), math.cos(angle)]])
            for number, (start, end) in enumerate(body.edges):
                local = [turn @ (corners[c] - origin) for c in (start, end)]
                centre, wxyz, length = _along(*local)
                scene.add_cylinder(
                    f'{name}/{body.name}/rod{number}', radius=radii[body.radius],
                    height=length, color=_rgb(BODY_RGBA[body.name]), opacity=opacity,
                    radial_segments=ROD_SEGMENTS,
                    wxyz=wxyz, position=centre, cast_shadow=False, receive_shadow=False)
        self.view = view
        self.show(first if first is not None else 0)

    @staticmethod
    def _pose(corners, body):
        origin = corners[body.corners[0]]
        delta = corners[body.corners[1]] - origin
        return origin, math.atan2(delta[1], delta[0])

    def show_geometry(self, geometry: ArmGeometry, index: int, visible: bool = True) -> None:
        """Move every body to sample `index` of an ArmGeometry (hidden where NaN)."""
        drawn = visible and bool(np.all(np.isfinite(geometry.O3[index])))
        self._root.visible = drawn and bool(self._anchors)
        pose = np.array([getattr(geometry, name)[index]
                         for name in ArmGeometry.__dataclass_fields__])
        if not drawn or (self._drawn is not None and np.array_equal(pose, self._drawn)):
            # Nothing new to send: a paused or stopped arm costs the browser nothing.
            return
        self._drawn = pose
        for body in BODIES:
            corners = {c: getattr(geometry, c)[index] for c in body.corners}
            origin, angle = self._pose(corners, body)
            frame = self._frames[body.name]
            frame.position = (float(origin[0]), float(origin[1]), 0.0)
            frame.wxyz = _quaternion_z(angle)

    def show(self, index: int, visible: bool = True) -> None:
        """Move every body to sample `index` of its DesignView."""
        self.show_geometry(self.view.geometry, index, visible)

    def remove(self) -> None:
        """Take the arm out of the scene."""
        self._root.remove()


class ArmViewer:
    """The viser server and what it shows.

    Parameters
    ----------
    params : ModelParams
        The nominal design, the mass model and the criterion settings.
    config : trajectory.TrajectoryConfig
        The demo path.
    optimise_config : optimise.settings.OptimiseConfig
        The design grid whose culling optimum is shown beside the nominal design.
    host : str
        Address to bind ('127.0.0.1': this machine only).
    port : int
        Port to bind; viser takes the next free one if it is taken (see `port`).
    source : callable() -> FollowedState or None, optional
        Follow mode: the latest state of a running suite. None: play the demo.
    """

    def __init__(self, params: ModelParams, config: TrajectoryConfig,
                 optimise_config: OptimiseConfig, host: str = '127.0.0.1', port: int = 8080,
                 source: Callable[[], FollowedState | None] | None = None) -> None:
        self._params = params
        self._config = config
        self._source = source
        self._lock = threading.Lock()
        self._wanted: Design | None = None
        self._syncing = False
        self._effort_nm = np.asarray(load_actuator_limits().effort_nm, dtype=float)
        self.references = {NOMINAL: design_view(params, config)}
        if source is None:
            optimum = grid_optimum(params, optimise_config)
            self.references[OPTIMUM] = design_view(params.with_design(optimum), config)
        self.server = viser.ViserServer(host=host, port=port, label='manip_design', verbose=False)
        self.server.gui.configure_theme(control_width='large')
        self.server.scene.set_up_direction('+y')
        # Shadows cost the browser render passes and show nothing here: the arm is planar.
        self.server.scene.configure_default_lights(cast_shadow=False)
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
        # Follow mode: (t, x, y, tau1, tau2) of the states drawn, the last PLOT_WINDOW_S.
        self._history: deque = deque()
        self._last_plot_s = -math.inf
        self._build_gui()
        first = self.references[OPTIMUM if source is None else NOMINAL]
        self.view: DesignView = first
        self._playback = Playback(first.duration_s, time.monotonic())
        self.arm: ArmDrawing | None = None
        self.ghost: ArmDrawing | None = None
        self._static_nodes: list[Any] = []
        self.drawn_end_effector = np.full(2, np.nan)
        self._drawn_t_s = math.nan
        self._first_stamp_s: float | None = None
        self._show_design(first)

    @property
    def end_effector_z_m(self) -> float:
        """Where the end-effector dot is drawn off the arm's plane, towards the camera (m)."""
        mass = self.view.params.mass
        return max(mass.r1, mass.r2) + END_EFFECTOR_CLEARANCE_M

    @property
    def playing(self) -> bool:
        """Whether the Play box is ticked."""
        return bool(self._play.value)

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.get_port())

    # The GUI ---------------------------------------------------------------------------

    def _build_gui(self):
        gui = self.server.gui
        follow = self._source is not None
        # viser's handles, typed Any: its generic property setters confuse mypy.
        self._status: Any = gui.add_markdown('')
        with gui.add_folder('Playback'):
            self._play: Any = gui.add_checkbox('Play', initial_value=True)
            self._speed: Any = gui.add_slider('Speed', 0.1, 3.0, 0.1, 1.0, disabled=follow)
        with gui.add_folder('Numbers'):
            self._numbers = gui.add_markdown('')
        with gui.add_folder('Torques (N m)'):
            self._torque_text = gui.add_markdown('')
            self._bars: list[Any] = [gui.add_progress_bar(0.0, color=colour)
                                     for colour in ('blue', 'teal')]
            self._plot = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1)),
                series=({'label': 't (s)'}, {'label': 'tau1', 'stroke': 'blue', 'width': 2},
                        {'label': 'tau2', 'stroke': 'teal', 'width': 2}),
                scales={'x': {'time': False}}, aspect=2.0)
        with gui.add_folder('Design', visible=not follow):
            self._preset: Any = gui.add_dropdown('Design', (OPTIMUM, NOMINAL, CUSTOM),
                                                 initial_value=OPTIMUM)
            optimum = self.references.get(OPTIMUM, self.references[NOMINAL]).params.design
            self._sliders: dict[str, Any] = {}
            for name in DESIGN_NAMES:
                low, high, step = SLIDERS[name]
                self._sliders[name] = gui.add_slider(
                    f'{name} ({"rad" if name == "alpha" else "m"})', low, high, step,
                    float(getattr(optimum, name)))
                self._sliders[name].on_update(self._on_slider)
            self._beside = gui.add_checkbox('Nominal beside (ghost)', initial_value=True)
            self._preset.on_update(self._on_preset)

    def _on_preset(self, _event):
        label = self._preset.value
        if not self._syncing and label in self.references:
            self._apply(self.references[label].params.design)

    def select(self, label: str, playing: bool = True) -> None:
        """Show a reference design ('nominal' or 'grid optimum'), playing or paused."""
        self._play.value = playing
        self._syncing = True
        try:
            self._preset.value = label
        finally:
            self._syncing = False
        self._apply(self.references[label].params.design)

    def _apply(self, design: Design) -> None:
        # The sliders follow a chosen reference design without asking for it again.
        self._syncing = True
        try:
            for name, slider in self._sliders.items():
                slider.value = float(getattr(design, name))
        finally:
            self._syncing = False
        with self._lock:
            self._wanted = design

    def _on_slider(self, _event):
        if self._syncing:
            return
        values = {name: float(slider.value) for name, slider in self._sliders.items()}
        self._syncing = True
        try:
            self._preset.value = CUSTOM
        finally:
            self._syncing = False
        try:
            design = Design(**values)
        except ManipDesignError as error:
            self._status.content = f'**Design refused**: {error}'
            return
        with self._lock:
            self._wanted = design

    # The scene -------------------------------------------------------------------------

    def _show_design(self, view: DesignView) -> None:
        scene = self.server.scene
        for node in self._static_nodes:
            node.remove()
        for drawing in (self.arm, self.ghost):
            if drawing is not None:
                drawing.remove()
        self.view = view
        self._playback.duration_s = view.duration_s
        self._history.clear()
        self.drawn_end_effector = np.full(2, np.nan)
        self._last_plot_s = -math.inf
        rectangle = np.column_stack([view.rectangle, np.zeros(len(view.rectangle))])
        path = np.column_stack([view.path, np.zeros(len(view.path))])
        self._static_nodes = [
            scene.add_line_segments('/workspace', np.stack([rectangle[:-1], rectangle[1:]], 1),
                                    RECTANGLE_RGB, thickness=0.006),
            scene.add_point_cloud(
                '/criterion_grid',
                np.column_stack([view.evaluation.points, np.zeros(len(view.evaluation.points))]),
                (view.grid_rgba[:, :3] * 255).astype(np.uint8), point_size=GRID_POINT_SIZE_M,
                point_shape='circle', precision='float32'),
            scene.add_line_segments('/path', np.stack([path[:-1], path[1:]], 1), PATH_RGB,
                                    thickness=0.012),
        ]
        # The trace over the path, just in front of it.
        self._trace = scene.add_line_segments('/trace', np.zeros((1, 2, 3)), TRACE_RGB,
                                              thickness=0.005, position=(0.0, 0.0, 0.002),
                                              visible=False)
        self._end_effector = scene.add_point_cloud(
            '/end_effector', np.zeros((1, 3)), END_EFFECTOR_RGB, point_size=END_EFFECTOR_SIZE_M,
            point_shape='circle', point_shading='flat', precision='float32',
            visible=self._source is None)
        self._end_effector_ok = True
        self._static_nodes += [self._trace, self._end_effector]
        self.arm = ArmDrawing(scene, '/arm', view)
        if self._source is not None and self._first_stamp_s is None:
            # Nothing followed yet: no pose to show.
            self.arm.show(0, visible=False)
        nominal = self.references[NOMINAL]
        self.ghost = (ArmDrawing(scene, '/nominal', nominal, GHOST_OPACITY)
                      if self._source is None and view is not nominal else None)
        shown = {'shown': view} if view.params.design not in (
            r.params.design for r in self.references.values()) else {}
        self._numbers.content = numbers_markdown({**shown, **self.references})
        self._status.content = self._status_text(view)

    def _status_text(self, view: DesignView) -> str:
        mode = 'following the suite' if self._source is not None else 'demo loop'
        if self._source is not None and self._first_stamp_s is None:
            mode += ' (waiting for its joint states)'
        if view.feasible:
            return (f'**{mode}**: design feasible, worst-case torque bound '
                    f'**{view.evaluation.tau_max:.2f} N m**')
        reason = view.problem or 'a workspace grid point is infeasible (J = 0 or penalised)'
        return f'**{mode}**: <span style="color:red">**INFEASIBLE**</span>: {reason}'

    # The frame loop ----------------------------------------------------------------------

    def step(self, now_s: float) -> None:
        """Draw one frame at wall time now_s (s, monotonic)."""
        with self._lock:
            wanted, self._wanted = self._wanted, None
        if wanted is not None:
            self._switch(wanted)
        self._playback.playing = bool(self._play.value)
        self._playback.speed = float(self._speed.value)
        if self._source is None:
            self._step_demo(now_s)
        else:
            self._step_follow(now_s)

    def _switch(self, design: Design) -> None:
        known = [view for view in self.references.values() if view.params.design == design]
        if known:
            self._show_design(known[0])
            return
        try:
            view = design_view(self._params.with_design(design), self._config)
        except ManipDesignError as error:
            self._status.content = f'**Design refused**: {error}'
            return
        self._show_design(view)

    def _step_demo(self, now_s: float) -> None:
        view = self.view
        t_s = self._playback.time_at(now_s)
        index = view.index_at(t_s)
        assert self.arm is not None
        self.arm.show(index)
        if self.ghost is not None:
            self.ghost.show(self.ghost.view.index_at(t_s), visible=bool(self._beside.value))

        def cycle_so_far():
            # The design's own samples up to now: the trace and the torques exactly.
            trace = view.geometry.O3[:index + 1]
            return (trace[np.all(np.isfinite(trace), axis=1)],
                    np.column_stack([view.t_s[:index + 1], view.tau_nm[:index + 1]]))

        self._draw_state(view.geometry, index, view.tau_nm[index], t_s, now_s,
                         bool(view.drawable[index] and view.within_limits[index]), cycle_so_far)

    def _step_follow(self, now_s: float) -> None:
        state = self._source() if self._source is not None else None
        if state is None or not self._play.value:
            return
        if state.design is not None and state.design != self.view.params.design:
            self._switch(state.design)
        geometry = arm_geometry(state.q_active[None, :], self.view.params.design)
        assert self.arm is not None
        self.arm.show_geometry(geometry, 0)
        # Times from the first joint state followed (s).
        if self._first_stamp_s is None:
            self._first_stamp_s = state.stamp_s
            self._status.content = self._status_text(self.view)
        t_s = state.stamp_s - self._first_stamp_s
        if not self._history or self._history[-1][0] != t_s:
            self._history.append((t_s, *geometry.O3[0], *state.tau_nm))
        while self._history and self._history[0][0] < t_s - PLOT_WINDOW_S:
            self._history.popleft()

        def received():
            past = np.array(self._history)
            return past[:, 1:3], past[:, [0, 3, 4]]

        self._draw_state(geometry, 0, state.tau_nm, t_s, now_s, True, received)

    def _draw_state(self, geometry: ArmGeometry, index: int, tau_nm: np.ndarray, t_s: float,
                    now_s: float, ok: bool,
                    past: Callable[[], tuple[np.ndarray, np.ndarray]]) -> None:
        point = end_effector(geometry, index)
        if (np.array_equal(point, self.drawn_end_effector, equal_nan=True)
                and t_s == self._drawn_t_s):
            return
        self.drawn_end_effector, self._drawn_t_s = point, t_s
        if np.all(np.isfinite(point)):
            self._end_effector.points = np.array([[point[0], point[1], self.end_effector_z_m]])
            if ok != self._end_effector_ok:
                self._end_effector_ok = ok
                self._end_effector.colors = np.array([END_EFFECTOR_RGB if ok else INFEASIBLE_RGB],
                                                     dtype=np.uint8)
            self._end_effector.visible = True
        else:
            self._end_effector.visible = False
        if now_s - self._last_plot_s >= PLOT_PERIOD_S:
            self._last_plot_s = now_s
            self._redraw_plots(tau_nm, t_s, *past())

    def _redraw_plots(self, tau_nm: np.ndarray, t_s: float, trace: np.ndarray,
                      series: np.ndarray) -> None:
        points = np.column_stack([trace, np.zeros(len(trace))])
        segments = np.stack([points[:-1], points[1:]], 1)
        # A followed stream jumps back to the path's first point between cycles: no line
        # across the jump.
        segments = segments[np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
                            <= TRACE_GAP_M]
        if len(segments):
            self._trace.points = segments
        self._trace.visible = len(segments) > 0
        self._plot.data = (series[:, 0], series[:, 1], series[:, 2])
        finite = np.isfinite(tau_nm)
        self._torque_text.content = (
            f't = {t_s:.2f} s &nbsp; tau1 = **{_value(tau_nm[0])}** &nbsp; '
            f'tau2 = **{_value(tau_nm[1])}** (bars: share of the actuator limits '
            f'{self._effort_nm[0]:.0f}, {self._effort_nm[1]:.0f} N m)')
        for bar, value, limit, known in zip(self._bars, tau_nm, self._effort_nm, finite):
            bar.value = float(min(100.0, 100.0 * abs(value) / limit)) if known else 0.0

    def run(self, should_stop: Callable[[], bool]) -> None:
        """Draw frames every FRAME_PERIOD_S until should_stop() is true."""
        while not should_stop():
            started = time.monotonic()
            self.step(started)
            time.sleep(max(0.0, FRAME_PERIOD_S - (time.monotonic() - started)))

    def stop(self) -> None:
        """Stop the server and close its connections."""
        self.server.stop()


def _value(value: float) -> str:
    return f'{value:.1f}' if np.isfinite(value) else '-'
