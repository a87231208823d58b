"""The browser view's state, without a server: bodies, infeasible designs, clock, URDF."""

import numpy as np
import pytest

from manip_design.errors import InputError
from manip_design.model.params import Design, ModelParams
from manip_design.model.urdf import robot_description
from manip_design.motion.trajectory import load_trajectory_config
from manip_design.optimise.settings import load_optimise_config
from manip_design.view.state import (
    BODIES, body_edges, design_from_description, design_view, EDGES, grid_optimum,
    numbers_markdown, Playback)

OPTIMUM_XI = (0.62, 0.46, 0.28, 0.15, -0.1)


@pytest.fixture(scope='module')
def nominal():
    return design_view(ModelParams(), load_trajectory_config())


def test_every_body_of_both_chains_is_drawn(nominal):
    assert {body.name for body in BODIES} == {
        'ground', 'link1', 'link2', 'link3', 'link4', 'link5', 'link6'}
    # Two rods for links 1, 2, 4, 5 and the base offset, three for each plate.
    assert len(EDGES) == 5 + 3 + 3
    edges = body_edges(nominal.geometry, 0)
    assert edges.shape == (len(EDGES), 2, 2) and np.all(np.isfinite(edges))


def test_rigid_bodies_keep_their_lengths_and_the_parallelogram_its_shape(nominal):
    design = nominal.params.design
    lengths = np.linalg.norm(np.diff(np.array(
        [body_edges(nominal.geometry, k) for k in range(len(nominal.t_s))]), axis=2)[:, :, 0],
        axis=2)
    assert np.ptp(lengths, axis=0).max() < 1e-9
    named = {f'{body.name}:{a}-{b}': lengths[0, i] for i, (body, (a, b)) in enumerate(EDGES)}
    assert named['link1:O0-O1'] == pytest.approx(design.L1)
    assert named['link4:O1-O2'] == pytest.approx(design.L2)
    assert named['link2:p0-P'] == pytest.approx(design.L1)
    assert named['link5:Q-R'] == pytest.approx(design.L2)
    assert named['ground:O0-p0'] == pytest.approx(design.l)
    # Link 2 stays parallel to link 1 and link 5 to link 4 (the parallelogram).
    geometry = nominal.geometry
    for (a, b), (c, d) in ((('O0', 'O1'), ('p0', 'P')), (('O1', 'O2'), ('Q', 'R'))):
        u = getattr(geometry, b) - getattr(geometry, a)
        v = getattr(geometry, d) - getattr(geometry, c)
        assert np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]).max() < 1e-9


def test_the_drawn_end_effector_follows_the_path(nominal):
    assert np.abs(nominal.geometry.O3 - nominal.path).max() < 1e-9
    # The path's own ends: the first and last points of the demo trajectory.
    assert nominal.path[0] == pytest.approx(nominal.stops[0])
    assert nominal.path[-1] == pytest.approx(nominal.stops[-1])
    assert nominal.feasible and nominal.problem == ''
    # The criterion's published worst-case bound of the nominal design.
    assert nominal.evaluation.tau_max == pytest.approx(749.05, abs=0.01)


def test_a_design_outside_the_angle_limits_is_drawn_and_flagged():
    # alpha far from the report's: the path leaves the parallelogram angle limits.
    view = design_view(ModelParams(design=Design(0.6, 0.5, 0.2, 0.15, 0.6)),
                       load_trajectory_config())
    assert not view.feasible and 'angle limits' in view.problem
    assert np.all(view.drawable) and not np.all(view.within_limits)
    assert np.all(np.isfinite(view.tau_nm))


def test_a_design_that_cannot_reach_the_path_is_drawn_where_it_can():
    view = design_view(ModelParams(design=Design(0.35, 0.3, 0.2, 0.15, 0.0)),
                       load_trajectory_config())
    assert not view.feasible and 'reach' in view.problem
    assert np.any(view.drawable) and not np.all(view.drawable)
    assert np.all(np.isnan(view.geometry.O3[~view.drawable]))
    reached = view.drawable
    assert np.abs(view.geometry.O3[reached] - view.path[reached]).max() < 1e-9
    assert np.all(np.isnan(view.tau_nm)) and np.all(np.isnan(view.peak_tau_nm()))
    assert view.evaluation.tau_max == np.inf
    assert '**NO**' in numbers_markdown({'x': view})


def test_the_grid_optimum_is_the_report_s():
    params = ModelParams()
    optimum = grid_optimum(params, load_optimise_config())
    assert optimum.xi == pytest.approx(OPTIMUM_XI, abs=1e-12)
    view = design_view(params.with_design(optimum), load_trajectory_config())
    assert view.evaluation.tau_max == pytest.approx(676.73, abs=0.01)
    table = numbers_markdown({'grid optimum': view})
    assert '676.73' in table and '0.620 0.460 0.280' in table


def test_playback_loops_pauses_and_scales():
    clock = Playback(duration_s=4.0, now_s=100.0)
    assert clock.time_at(101.0) == pytest.approx(1.0)
    clock.speed = 2.0
    assert clock.time_at(102.0) == pytest.approx(3.0)
    assert clock.time_at(103.0) == pytest.approx(1.0)  # past the end: the next cycle
    clock.playing = False
    assert clock.time_at(110.0) == pytest.approx(1.0)
    clock.playing = True
    assert clock.time_at(110.5) == pytest.approx(2.0)


def test_index_at_takes_the_sample_at_or_before(nominal):
    assert nominal.index_at(-1.0) == 0
    assert nominal.index_at(nominal.t_s[5] + 1e-6) == 5
    assert nominal.index_at(1e9) == len(nominal.t_s) - 1


@pytest.mark.parametrize('xi', [(0.6, 0.5, 0.2, 0.15, 0.0), OPTIMUM_XI,
                                (0.5852, 0.4246, 0.3084, 0.15, -0.1857)])
def test_the_design_is_read_back_from_its_robot_description(xi):
    params = ModelParams(design=Design.from_xi(xi))
    text = robot_description(params.design, params.mass, params.criterion)
    assert design_from_description(text).xi == pytest.approx(xi, abs=1e-12)


@pytest.mark.parametrize('text', ['not xml <', '<robot name="x"><joint name="q2"/></robot>'])
def test_a_foreign_robot_description_is_refused(text):
    with pytest.raises(InputError):
        design_from_description(text)
