"""The animated GIF of the arm along the demo path: frames, their poses and torques."""

from conftest import random_designs
import numpy as np
from PIL import Image
import pytest

from manip_design.errors import InputError
from manip_design.model.kinematics import dgm
from manip_design.model.params import Design
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.report import animation

FRAMES = 6


@pytest.fixture(scope='module')
def runs(report_params):
    config = load_trajectory_config()
    optimum = Design(0.62, 0.46, 0.28, 0.15, -0.1)
    return config, [(label, design, sample_trajectory(config.plan(),
                                                      report_params.with_design(design),
                                                      config.rate_hz))
                    for label, design in (('nominal', report_params.design),
                                          ('grid optimum', optimum))]


def test_frames_follow_the_trajectory_in_step(tmp_path, report_params, runs):
    config, designs = runs
    gif, still = tmp_path / 'arm.gif', tmp_path / 'frame.png'
    data = animation.arm_animation(designs, report_params.criterion.workspace, config.points,
                                   gif, 'the arm', frame_count=FRAMES, still_path=still)
    with Image.open(gif) as image:
        assert image.format == 'GIF' and image.n_frames == FRAMES
        assert image.size == tuple(int(round(side * animation.DPI))
                                   for side in animation.FIGURE_SIZE_IN)
    with Image.open(still) as image:
        assert image.format == 'PNG'
    samples = designs[0][2]
    # Evenly spread over the path, first and last sample included, the same in both.
    np.testing.assert_allclose(data.frame_times_s, np.linspace(0.0, samples.t_s[-1], FRAMES))
    assert data.frame_indices[0] == 0 and data.frame_indices[-1] == len(samples.t_s) - 1
    for column, (_, design, run) in enumerate(designs):
        np.testing.assert_allclose(data.end_points[column], run.x_ee[data.frame_indices],
                                   atol=1e-12)
        np.testing.assert_allclose(data.end_points[column],
                                   dgm(run.q_active[data.frame_indices], design), atol=1e-12)
        np.testing.assert_array_equal(data.tau_nm[column], run.tau_nm[data.frame_indices])
    # The two designs need different torques for the same motion.
    assert np.min(np.abs(data.tau_nm[1] - data.tau_nm[0])) > 1.0


def test_frames_differ_as_the_arm_moves(tmp_path, report_params, runs):
    config, designs = runs
    gif = tmp_path / 'arm.gif'
    animation.arm_animation(designs[:1], report_params.criterion.workspace, config.points,
                            gif, 'the arm', frame_count=3)
    with Image.open(gif) as image:
        pixels = []
        for frame in range(image.n_frames):
            image.seek(frame)
            pixels.append(np.asarray(image.convert('RGB'), dtype=int))
    assert np.count_nonzero(np.any(pixels[0] != pixels[-1], axis=-1)) > 500


def test_animation_refuses_what_it_cannot_draw(tmp_path, report_params, runs, rng):
    config, designs = runs
    workspace = report_params.criterion.workspace
    with pytest.raises(InputError, match='at least one design'):
        animation.arm_animation([], workspace, config.points, tmp_path / 'a.gif', 'x')
    with pytest.raises(InputError, match='at least 2 frames'):
        animation.arm_animation(designs, workspace, config.points, tmp_path / 'a.gif', 'x',
                                frame_count=1)
    other = Design.from_xi(random_designs(rng, 1)[0])
    slow = sample_trajectory(config.plan(), report_params.with_design(other), 50.0)
    with pytest.raises(InputError, match='share their sample times'):
        animation.arm_animation([designs[0], ('other', other, slow)], workspace,
                                config.points, tmp_path / 'a.gif', 'x')
    assert not (tmp_path / 'a.gif').exists()
