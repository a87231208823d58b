"""The view's server without a browser: frames stepped by hand, a fake suite as the source.

The server binds 127.0.0.1 on a free port; no client connects.
"""

import time

import numpy as np
import pytest
from view_browser import free_port

from manip_design.model.kinematics import dgm
from manip_design.model.params import Design, ModelParams
from manip_design.motion.trajectory import load_trajectory_config
from manip_design.optimise.settings import load_optimise_config

viser = pytest.importorskip('viser')
OPTIMUM = Design(0.62, 0.46, 0.28, 0.15, -0.1)


def viewer(source=None):
    from manip_design.view.server import ArmViewer
    return ArmViewer(ModelParams(), load_trajectory_config(), load_optimise_config(),
                     host='127.0.0.1', port=free_port(), source=source)


@pytest.fixture()
def demo():
    shown = viewer()
    yield shown
    shown.stop()


def test_the_demo_plays_the_optimum_along_its_path(demo):
    assert demo.view.params.design == OPTIMUM
    now = time.monotonic()
    demo.step(now)
    demo.step(now + 1.5)
    view = demo.view
    index = int(np.argmin(np.linalg.norm(view.path - demo.drawn_end_effector, axis=1)))
    # On the path, 1.5 s (and the set-up's fraction of a second) into the cycle.
    np.testing.assert_allclose(demo.drawn_end_effector, view.path[index], atol=1e-9)
    assert 1.5 <= view.t_s[index] < 2.5
    # The drawn pose is the design's: its joint angles give the drawn point by the DGM.
    np.testing.assert_allclose(demo.drawn_end_effector, dgm(_q_at(view, index), OPTIMUM),
                               atol=1e-9)


def _q_at(view, index):
    # The joint angles of a drawn pose, from its elbow and base points.
    elbow = view.geometry.O1[index] - view.geometry.O0[index]
    wrist = view.geometry.O2[index] - view.geometry.O1[index]
    q1 = np.arctan2(elbow[1], elbow[0])
    return np.array([q1, np.arctan2(wrist[1], wrist[0]) - q1])


def test_a_slider_re_solves_the_design_and_a_bad_one_is_flagged(demo):
    now = time.monotonic()
    demo.step(now)
    demo._sliders['L1'].value = 0.72
    demo.step(now + 0.05)
    assert demo.view.params.design.L1 == pytest.approx(0.72)
    assert demo._preset.value == 'custom'
    demo._sliders['alpha'].value = 0.6
    demo.step(now + 0.1)
    assert not demo.view.feasible
    assert 'INFEASIBLE' in demo._status.content and 'angle limits' in demo._status.content
    demo.select('nominal', playing=False)
    demo.step(now + 0.15)
    assert demo.view is demo.references['nominal'] and not demo.playing
    assert [slider.value for slider in demo._sliders.values()] == pytest.approx(
        ModelParams().design.xi)


class FakeSuite:
    """What view.follow.SuiteFollower reports, set by the test."""

    state = None

    def __call__(self):
        return self.state


def test_follow_draws_each_state_with_the_design_of_the_description():
    from manip_design.view.state import FollowedState
    suite = FakeSuite()
    shown = viewer(suite)
    try:
        shown.step(0.0)
        assert np.all(np.isnan(shown.drawn_end_effector))
        assert 'waiting for its joint states' in shown._status.content
        q_active = np.array([2.0, 1.1])
        suite.state = FollowedState(design=OPTIMUM, q_active=q_active,
                                    tau_nm=np.array([100.0, -50.0]), stamp_s=1e9)
        shown.step(0.05)
        assert shown.view.params.design == OPTIMUM
        np.testing.assert_allclose(shown.drawn_end_effector, dgm(q_active, OPTIMUM),
                                   atol=1e-12)
        assert 'following the suite' in shown._status.content
        assert 'tau1 = **100.0**' in shown._torque_text.content
    finally:
        shown.stop()
