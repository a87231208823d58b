"""The view in a real browser: headless Chromium renders the page, the tests read its pixels.

Each test fails on a blank canvas: it counts the pixels off the background, finds the
end-effector dot (the only magenta on the page) and compares where it is with the camera's
projection of the end effector the viewer drew or the suite streamed. The server binds
127.0.0.1 on a free port; the browser reaches loopback only; every wait has a deadline.
"""

import os
import re
import tempfile
import time

import numpy as np
from PIL import Image
import pytest
from view_browser import (
    Browser, centroid, CHROMIUM, free_port, magenta, off_background, project, screenshot,
    ViewerThread, wait_for)

from manip_design.model.params import Design, ModelParams
from manip_design.motion.trajectory import load_trajectory_config
from manip_design.optimise.settings import load_optimise_config

pytest.importorskip('playwright.sync_api')
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason='no chromium: scripts/setup.sh')]

# Software rendering on a machine loaded by other jobs can take a few seconds a frame.
RENDER_DEADLINE_S = 120.0
UPDATE_DEADLINE_S = 20.0
# Enough drawn pixels for the arm, the grid and the path; a blank canvas has none.
MIN_DRAWN_PIXELS = 5000
# Pixels of each body colour (the actuated rods' blue, the parallelogram's orange).
MIN_BODY_PIXELS = 400
MIN_CHANGED_PIXELS = 300
# The dot drawn against the camera's projection of the point (px).
DOT_TOLERANCE_PX = 4.0
# The screenshot of a failed wait, for a person to look at.
FAILED_SHOT = os.path.join(tempfile.gettempdir(), 'view_failed.png')
# The viewer's frame period (s).
FRAME_S = 0.05
# A world box around the arm and its workspace (m, F0): the part of the page compared.
REGION_M = ((-1.2, -0.25), (0.25, 1.0))


@pytest.fixture(scope='module')
def browser():
    chromium = Browser()
    yield chromium
    chromium.close()
    assert chromium.refused == [], 'the page asked for something beyond loopback'


@pytest.fixture(scope='module')
def demo():
    from manip_design.view.server import ArmViewer
    viewer = ArmViewer(ModelParams(), load_trajectory_config(), load_optimise_config(),
                       host='127.0.0.1', port=free_port())
    running = ViewerThread(viewer)
    yield running
    running.close()


@pytest.fixture(scope='module')
def page(browser, demo):
    shown = browser.open(demo.url)
    wait_for(lambda: len(demo.viewer.server.get_clients()) > 0, RENDER_DEADLINE_S, 'no client')
    wait_for(lambda: off_background(screenshot(shown)).sum() > MIN_DRAWN_PIXELS,
             RENDER_DEADLINE_S, 'the page stayed blank')
    yield shown
    shown.close()


@pytest.fixture()
def demo_page(page, demo):
    """The page with the grid optimum playing, as a new visitor sees it."""
    demo.viewer.select('grid optimum', playing=True)
    wait_for(lambda: demo.viewer.view.params.design == demo.viewer.references[
        'grid optimum'].params.design, UPDATE_DEADLINE_S, 'the optimum is not shown')
    wait_for(lambda: magenta(screenshot(page)).any(), RENDER_DEADLINE_S,
             'no end-effector dot on the page')
    return page


def camera(viewer):
    return next(iter(viewer.server.get_clients().values())).camera


def region(viewer):
    """Return the page's [column, row] box of REGION_M, as slices."""
    (x0, y0), (x1, y1) = REGION_M
    corners = project(camera(viewer), [(x0, y0, 0.0), (x1, y1, 0.0)])
    low, high = np.floor(corners.min(axis=0)).astype(int), np.ceil(corners.max(axis=0))
    return slice(max(low[1], 0), int(high[1])), slice(max(low[0], 0), int(high[0]))


def dot(image, viewer):
    """Return where the end-effector dot is in a screenshot (px)."""
    rows, columns = region(viewer)
    found = centroid(magenta(image[rows, columns]))
    assert found is not None, 'no end-effector dot on the page'
    return found + (columns.start, rows.start)


def expected_dot(viewer, point_f0):
    return project(camera(viewer), [(point_f0[0], point_f0[1], viewer.end_effector_z_m)])[0]


def drag_slider(page, label, value):
    """Drag the thumb of the GUI slider labelled `label` to `value` (not its value now).

    Returns the value the slider took (the nearest of its steps to where the thumb landed).
    """
    target = page.locator('label').filter(
        has_text=re.compile(f'^{re.escape(label)}$')).first.get_attribute('for')
    root = page.locator(f'[id="{target}"]')
    thumb = root.locator('[role=slider]')
    low, high = (float(thumb.get_attribute(name)) for name in ('aria-valuemin', 'aria-valuemax'))
    # The panel scrolls: the mouse reaches only what is in the page's view.
    thumb.scroll_into_view_if_needed()
    track = root.locator('.mantine-Slider-track').bounding_box()
    start = thumb.bounding_box()
    before = thumb.get_attribute('aria-valuenow')
    y = track['y'] + 0.5 * track['height']
    page.mouse.move(start['x'] + 0.5 * start['width'], start['y'] + 0.5 * start['height'])
    page.mouse.down()
    page.mouse.move(track['x'] + track['width'] * (value - low) / (high - low), y, steps=8)
    page.mouse.up()
    return float(wait_for(lambda: (lambda now: now if now != before else None)(
        thumb.get_attribute('aria-valuenow')), UPDATE_DEADLINE_S, f'{label} did not move'))


def showing_drawn_end_effector(page, viewer):
    """Return a screenshot whose dot is where the (paused) viewer drew the end effector.

    Software rendering on a loaded machine may draw a frame a second: the browser shows a
    paused scene once it has caught up with what was sent before. Fails after the deadline.
    """
    seen = []

    def caught_up():
        image = screenshot(page)
        # The camera as the browser reports it now.
        seen.append((centroid(magenta(image)), expected_dot(viewer, viewer.drawn_end_effector)))
        found, expected = seen[-1]
        return image if found is not None and np.linalg.norm(found - expected) \
            < DOT_TOLERANCE_PX else None

    try:
        return wait_for(caught_up, RENDER_DEADLINE_S, 'the dot never showed the drawn end '
                        f'effector {viewer.drawn_end_effector}')
    except AssertionError as error:
        Image.fromarray(screenshot(page)).save(FAILED_SHOT)
        raise AssertionError(f'{error}; (seen, expected) {seen[-3:]} px ({FAILED_SHOT})') from None


def pause(page, viewer):
    """Untick Play in the browser; return a screenshot of the paused scene."""
    page.get_by_label('Play').click()
    wait_for(lambda: not viewer.playing, UPDATE_DEADLINE_S, 'the pause did not arrive')
    time.sleep(2 * FRAME_S)
    return showing_drawn_end_effector(page, viewer)


def test_the_page_draws_every_body_and_the_numbers(demo_page, demo):
    image = screenshot(demo_page)
    rows, columns = region(demo.viewer)
    arm = image[rows, columns].astype(int)
    r, g, b = arm[..., 0], arm[..., 1], arm[..., 2]
    assert off_background(arm).sum() > MIN_DRAWN_PIXELS
    # Links 1 and 4 (blue) and the parallelogram's links 2 and 5 (orange), lit or not.
    assert ((b > r + 60) & (b > 150)).sum() > MIN_BODY_PIXELS
    assert ((r > 170) & (g > 100) & (g < 190) & (b < 120)).sum() > MIN_BODY_PIXELS
    assert magenta(arm).sum() > 20
    text = demo_page.inner_text('body')
    # The worst-case torque bounds of the nominal design and the grid optimum (Table 3).
    assert '749.05' in text and '676.73' in text
    assert 'design feasible' in text


def test_two_frames_a_moment_apart_differ(demo_page, demo):
    rows, columns = region(demo.viewer)
    first = screenshot(demo_page)
    frames = []

    def moved():
        time.sleep(0.5)
        frames.append(screenshot(demo_page))
        return np.any(frames[-1][rows, columns] != first[rows, columns], axis=-1).sum() \
            > MIN_CHANGED_PIXELS

    # However slowly the browser draws, a later frame shows the arm elsewhere.
    wait_for(moved, RENDER_DEADLINE_S, 'the arm does not move')
    assert np.linalg.norm(dot(frames[-1], demo.viewer) - dot(first, demo.viewer)) > 3.0


def test_the_dot_is_where_the_viewer_drew_the_end_effector(demo_page, demo):
    image = pause(demo_page, demo.viewer)
    drawn = demo.viewer.drawn_end_effector.copy()
    assert np.linalg.norm(dot(image, demo.viewer) - expected_dot(demo.viewer, drawn)) \
        < DOT_TOLERANCE_PX
    # The drawn end effector is on the demo path.
    assert np.min(np.linalg.norm(demo.viewer.view.path - drawn, axis=1)) < 1e-9


def test_a_slider_moves_the_arm_but_not_the_end_effector(demo_page, demo):
    before = pause(demo_page, demo.viewer)
    drawn = demo.viewer.drawn_end_effector.copy()
    # L1 0.62 -> 0.72 m (the nearest step to where the thumb lands).
    l1 = drag_slider(demo_page, 'L1 (m)', 0.72)
    assert l1 == pytest.approx(0.72, abs=0.011)
    wait_for(lambda: f'{l1:.3f} 0.460 0.280' in demo_page.inner_text('body'), UPDATE_DEADLINE_S,
             'the numbers did not follow the slider')
    assert demo.viewer.view.params.design.L1 == pytest.approx(l1)
    rows, columns = region(demo.viewer)

    def arm_changed():
        image = showing_drawn_end_effector(demo_page, demo.viewer)
        return np.any(image[rows, columns] != before[rows, columns], axis=-1).sum() \
            > MIN_CHANGED_PIXELS

    wait_for(arm_changed, RENDER_DEADLINE_S, 'the arm did not change with the design')
    # Paused, the new design holds the end effector on the same point of the path.
    np.testing.assert_allclose(demo.viewer.drawn_end_effector, drawn, atol=1e-9)
    # The numbers table has the slider's design beside the nominal design and the optimum.
    assert 'shown' in demo_page.inner_text('body')


def test_an_infeasible_design_is_shown_as_such(demo_page, demo):
    # alpha = 0.6 rad: the path leaves the parallelogram angle limits.
    alpha = drag_slider(demo_page, 'alpha (rad)', 0.6)
    assert alpha == pytest.approx(0.6)
    # The drag passes other designs on its way (the viewer solves one a frame), infeasible
    # ones among them for other reasons: the page is read once it shows the last.
    wait_for(lambda: demo.viewer.view.params.design.alpha == pytest.approx(alpha),
             UPDATE_DEADLINE_S, "the viewer did not take the slider's last design")
    wait_for(lambda: all(words in demo_page.inner_text('body')
                         for words in ('INFEASIBLE', 'angle limits')),
             UPDATE_DEADLINE_S, 'the infeasible design is not flagged with its reason')
    assert not demo.viewer.view.feasible


# --- --follow: the view of a running suite -----------------------------------------------

START_DEADLINE_S = 30.0
CALL_DEADLINE_S = 10.0
STOP_DEADLINE_S = 10.0
# Longer than one cycle of the demo path (4.75 s) with the start of the stream.
CYCLE_DEADLINE_S = 12.0


@pytest.fixture(scope='module')
def suite(private_ros_domain, tmp_path_factory):
    """The trajectory node as a process, unconfigured until `activate`; a client of it.

    Once active it streams one cycle, then one per restart.
    """
    import subprocess

    from manip_design.ros.client import Kind, RosClient
    from ros_processes import start_node, stop_processes
    log_path = tmp_path_factory.mktemp('view_follow') / 'trajectory.log'
    with open(log_path, 'wb') as log:
        process = start_node('trajectory', {'autostart': False, 'loop': False}, stdout=log,
                             stderr=subprocess.STDOUT)
    client = None
    try:
        client = RosClient()
        client.find('restart_trajectory', [Kind.SERVICE], START_DEADLINE_S)
        yield client
    finally:
        if client is not None:
            client.close()
        assert stop_processes([process], STOP_DEADLINE_S) == [0], log_path.read_text()


@pytest.fixture()
def follow(suite, browser):
    """A viewer following the suite in this process, and its page."""
    from manip_design.view.follow import SuiteFollower
    from manip_design.view.server import ArmViewer
    follower = SuiteFollower('manip_design')
    viewer = ArmViewer(ModelParams(), load_trajectory_config(), load_optimise_config(),
                       host='127.0.0.1', port=free_port(), source=follower)
    running = ViewerThread(viewer)
    shown = None
    try:
        shown = browser.open(running.url)
        wait_for(lambda: len(viewer.server.get_clients()) > 0, RENDER_DEADLINE_S, 'no client')
        yield viewer, shown
    finally:
        if shown is not None:
            shown.close()
        running.close()
        follower.close()


def activate(client):
    """Configure and activate the suite's managed trajectory node."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
        request = ChangeState.Request(transition=Transition(id=transition))
        assert client.call(ChangeState, 'trajectory/change_state', request,
                           CALL_DEADLINE_S).success, transition


def stream_one_cycle(client):
    """Restart the trajectory; return the end-effector points streamed (m, F0)."""
    from std_srvs.srv import Trigger
    points = []
    assert client.call(Trigger, 'restart_trajectory', Trigger.Request(), CALL_DEADLINE_S).success
    client.echo('end_effector', lambda msg: points.append((msg.point.x, msg.point.y)),
                timeout_s=CYCLE_DEADLINE_S)
    assert points, 'nothing streamed on end_effector'
    return np.array(points)


def showing_point(page, viewer, point_f0):
    """Return a screenshot whose dot is on the projection of point_f0; fail after a deadline."""
    expected = expected_dot(viewer, point_f0)

    def caught_up():
        found = centroid(magenta(screenshot(page)))
        return found if found is not None and np.linalg.norm(found - expected) \
            < DOT_TOLERANCE_PX else None

    return wait_for(caught_up, RENDER_DEADLINE_S,
                    f'the drawn end effector never reached the streamed {point_f0}')


def test_follow_draws_the_streamed_pose_and_the_design_switch(suite, follow):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    viewer, page = follow
    wait_for(lambda: 'waiting for its joint states' in page.inner_text('body'),
             UPDATE_DEADLINE_S, 'the page does not say it waits for the suite')
    assert not magenta(screenshot(page)).any()

    activate(suite)
    streamed = stream_one_cycle(suite)
    # The stream ends at rest on the path's last point, far from where it started.
    stops = load_trajectory_config().points
    np.testing.assert_allclose(streamed[-1], stops[-1], atol=1e-9)
    showing_point(page, viewer, streamed[-1])
    assert viewer.view.params.design == ModelParams().design
    assert 'following the suite' in page.inner_text('body')
    assert '749.05' in page.inner_text('body')

    # A design switch: the suite streams the grid optimum from its next cycle, and says
    # so on robot_description.
    optimum = Design(0.62, 0.46, 0.28, 0.15, -0.1)
    request = SetParameters.Request(parameters=[
        Parameter(f'design.{name}', value=value).to_parameter_msg()
        for name, value in (('l1', 0.62), ('l2', 0.46), ('l3', 0.28), ('alpha', -0.1))])
    results = suite.call(SetParameters, 'trajectory/set_parameters', request,
                         CALL_DEADLINE_S).results
    assert all(result.successful for result in results), results
    streamed = stream_one_cycle(suite)
    wait_for(lambda: '676.73' in page.inner_text('body'), UPDATE_DEADLINE_S,
             'the page did not switch to the new design')
    np.testing.assert_allclose(viewer.view.params.design.xi, optimum.xi, atol=1e-12)
    showing_point(page, viewer, streamed[-1])
