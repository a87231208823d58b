"""The view in a real browser: headless Chromium renders the page, the tests read its pixels.

Each test fails on a blank canvas: it counts the pixels off the background, finds the
end-effector dot (the only magenta on the page) and compares where it is with the camera's
projection of the end effector the viewer drew or the suite streamed. The server binds
127.0.0.1 on a free port; the browser reaches loopback only; every wait has a deadline.
"""

import re
import time

import numpy as np
import pytest

from manip_design.model.params import ModelParams
from manip_design.motion.trajectory import load_trajectory_config
from manip_design.optimise.settings import load_optimise_config
from view_browser import (
    Browser, centroid, CHROMIUM, free_port, magenta, off_background, project, screenshot,
    settled, ViewerThread, wait_for)

pytest.importorskip('playwright.sync_api')
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason='no chromium: scripts/setup.sh')]

RENDER_DEADLINE_S = 60.0
UPDATE_DEADLINE_S = 20.0
# Enough drawn pixels for the arm, the grid and the path; a blank canvas has none.
MIN_DRAWN_PIXELS = 5000
# Pixels of each body colour (the actuated rods' blue, the parallelogram's orange).
MIN_BODY_PIXELS = 400
MIN_CHANGED_PIXELS = 300
# The dot drawn against the camera's projection of the point (px).
DOT_TOLERANCE_PX = 4.0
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


def slider_thumb(page, label):
    """Return the thumb of the GUI slider labelled `label` (keys move it by its step)."""
    target = page.locator('label').filter(
        has_text=re.compile(f'^{re.escape(label)}$')).first.get_attribute('for')
    return page.locator(f'[id="{target}"] [role=slider]')


def showing_drawn_end_effector(page, viewer):
    """Return a screenshot whose dot is where the (paused) viewer drew the end effector.

    Software rendering on a loaded machine may draw a frame a second: the browser shows a
    paused scene once it has caught up with what was sent before. Fails after the deadline.
    """
    expected = expected_dot(viewer, viewer.drawn_end_effector)

    def caught_up():
        image = screenshot(page)
        found = centroid(magenta(image))
        return image if found is not None and np.linalg.norm(found - expected) \
            < DOT_TOLERANCE_PX else None

    return wait_for(caught_up, RENDER_DEADLINE_S, 'the dot never showed the drawn end effector')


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
    thumb = slider_thumb(demo_page, 'L1 (m)')
    thumb.focus()
    for _ in range(20):  # 20 steps of 5 mm
        thumb.press('ArrowRight')
    wait_for(lambda: '0.720 0.460 0.280' in demo_page.inner_text('body'), UPDATE_DEADLINE_S,
             'the numbers did not follow the slider')
    assert demo.viewer.view.params.design.L1 == pytest.approx(0.72)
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
    thumb = slider_thumb(demo_page, 'alpha (rad)')
    thumb.focus()
    thumb.press('End')  # alpha = 0.6 rad: the path leaves the parallelogram angle limits
    wait_for(lambda: 'INFEASIBLE' in demo_page.inner_text('body'), UPDATE_DEADLINE_S,
             'the infeasible design is not flagged')
    assert 'angle limits' in demo_page.inner_text('body')
    assert not demo.viewer.view.feasible
