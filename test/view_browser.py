"""A headless Chromium for the view's tests: pages on loopback only, screenshots as arrays.

Debian's chromium (scripts/setup_browser.sh) driven by Playwright, rendering WebGL without a
GPU through SwiftShader. Every request to an address other than loopback is refused and
recorded, and the browser resolves no host name but loopback's.
"""

import io
from pathlib import Path
import shlex
import shutil
import socket
import tempfile
import threading
import time

import numpy as np
from PIL import Image

CHROMIUM = shutil.which('chromium')
CHROMIUM_ARGS = [
    '--no-sandbox', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
    # No host name resolves but loopback's: nothing the page or the browser asks for can
    # leave the machine.
    '--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1, EXCLUDE localhost',
]
VIEWPORT = {'width': 1000, 'height': 700}
# Software rendering draws as many frames as it gets CPU for: viser draws for 250 ms after
# every change, and the demo changes 20 times a second. Under the idle scheduling policy
# (nice values do not hold: Chromium sets its own) the browser draws with what the other
# tests of a parallel run leave, not in their place; a test waits for the frame it needs
# either way.
IDLE_POLICY = ('chrt', '--idle', '0')
LAUNCH_TIMEOUT_MS = 60_000
ACTION_TIMEOUT_MS = 60_000
LOOPBACK_HOSTS = ('127.0.0.1', 'localhost')
# A pixel is off the white background when a channel differs by more than this.
BACKGROUND_TOLERANCE = 30


def free_port():
    """Return a TCP port free on 127.0.0.1 now."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


class ViewerThread:
    """An ArmViewer's frame loop in a thread of this process; `close` stops both."""

    def __init__(self, viewer):
        self.viewer = viewer
        self._stop = threading.Event()
        self._thread = threading.Thread(target=viewer.run, args=(self._stop.is_set,),
                                        daemon=True)
        self._thread.start()

    @property
    def url(self):
        return f'http://127.0.0.1:{self.viewer.port}'

    def close(self):
        self._stop.set()
        self._thread.join(timeout=10.0)
        self.viewer.stop()


class Browser:
    """Playwright's Chromium (Debian's binary); pages that stay on loopback."""

    def __init__(self):
        from playwright.sync_api import sync_playwright
        self._folder = tempfile.TemporaryDirectory(prefix='view_browser_')
        self._playwright = sync_playwright().start()
        try:
            self._browser = self._playwright.chromium.launch(
                executable_path=idle(CHROMIUM, Path(self._folder.name)), args=CHROMIUM_ARGS,
                headless=True, timeout=LAUNCH_TIMEOUT_MS)
        except Exception:
            self._playwright.stop()
            self._folder.cleanup()
            raise
        self.refused = []
        self.errors = []

    def open(self, url):
        """Return a page showing `url`, with its WebGL canvas in place."""
        page = self._browser.new_page(viewport=VIEWPORT)
        page.set_default_timeout(ACTION_TIMEOUT_MS)
        page.route('**/*', self._loopback_only)
        page.on('pageerror', lambda error: self.errors.append(str(error)))
        page.goto(url, timeout=ACTION_TIMEOUT_MS)
        page.wait_for_selector('canvas', timeout=ACTION_TIMEOUT_MS)
        return page

    def _loopback_only(self, route):
        host = route.request.url.split('://', 1)[-1].split('/', 1)[0].rsplit(':', 1)[0]
        if host in LOOPBACK_HOSTS or route.request.url.startswith('data:'):
            route.continue_()
        else:
            self.refused.append(route.request.url)
            route.abort()

    def close(self):
        self._browser.close()
        self._playwright.stop()
        self._folder.cleanup()


def idle(executable, folder):
    """Return a script in `folder` that runs `executable` under IDLE_POLICY.

    Where util-linux's chrt is missing, `executable` itself, at the normal policy.
    """
    if shutil.which(IDLE_POLICY[0]) is None:
        return executable
    script = folder / 'chromium'
    command = shlex.join([*IDLE_POLICY, executable])
    script.write_text(f'#!/bin/sh\nexec {command} "$@"\n', encoding='utf-8')
    script.chmod(0o755)
    return str(script)


def screenshot(page):
    """Return the page as an array of shape (H, W, 3) (uint8 RGB)."""
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert('RGB'))


def off_background(image):
    """Return the mask of pixels off the white background, shape (H, W)."""
    return np.any(np.abs(image.astype(int) - 255) > BACKGROUND_TOLERANCE, axis=-1)


def magenta(image):
    """Return the mask of the end-effector dot's pixels (magenta: red and blue, little green)."""
    r, g, b = (image[..., channel].astype(int) for channel in range(3))
    return (r > 200) & (b > 200) & (g < 130) & (np.abs(r - b) < 40)


def centroid(mask):
    """Return the mean [column, row] of a mask's pixels (px), or None if it has none."""
    rows, columns = np.nonzero(mask)
    return None if rows.size == 0 else np.array([columns.mean(), rows.mean()])


def project(camera, points_world):
    """Return the pixel [column, row] of world points seen by a viser client's camera.

    viser's camera follows OpenCV: p_world = R p_camera + t, +z forward, +y down; its fov
    is vertical and the canvas fills the page.

    Parameters
    ----------
    camera : viser.CameraHandle
    points_world : array-like, shape (N, 3)
        Points (m).

    Returns
    -------
    ndarray, shape (N, 2)
    """
    w, x, y, z = camera.wxyz
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    in_camera = (np.asarray(points_world, dtype=float) - camera.position) @ rotation
    focal = 0.5 * camera.image_height / np.tan(0.5 * camera.fov)
    centre = 0.5 * np.array([camera.image_width, camera.image_height])
    return centre + focal * in_camera[:, :2] / in_camera[:, 2:3]


def settled(page, timeout_s, period_s=0.3):
    """Return a screenshot once two taken period_s apart are equal; fail after timeout_s.

    Software rendering on a loaded machine can draw a frame a second: a paused scene is
    on screen only once the browser has caught up with the messages sent before.
    """
    deadline = time.monotonic() + timeout_s
    last = screenshot(page)
    while True:
        time.sleep(period_s)
        image = screenshot(page)
        if np.array_equal(image, last):
            return image
        assert time.monotonic() < deadline, 'the page did not settle'
        last = image


def wait_for(condition, timeout_s, message, period_s=0.2):
    """Poll condition() until it returns neither None nor a false bool; return that.

    Fails after timeout_s.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value is not None and not (isinstance(value, (bool, np.bool_)) and not value):
            return value
        assert time.monotonic() < deadline, message
        time.sleep(period_s)
