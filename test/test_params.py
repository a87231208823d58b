"""Parameters: the packaged defaults are the report's, and invalid values are refused."""

import math

import numpy as np
import pytest

from manip_design.errors import AssemblyError, ParameterError
from manip_design.model.criterion_settings import Workspace
from manip_design.model.params import (
    cut_link_angle, cut_link_length, Design, InertiaReading, load_params, MassModel)


def test_defaults_are_the_reports(report_params):
    np.testing.assert_allclose(report_params.design.xi, [0.6, 0.5, 0.2, 0.15, 0.0])
    np.testing.assert_allclose(report_params.mass.mu, [0.05, 0.03, 2800, 50, 30])
    assert report_params.mass.inertia is InertiaReading.REPORT
    assert report_params.criterion.gamma_min == pytest.approx(math.radians(15))
    assert report_params.criterion.K2 == report_params.criterion.K3 == 1e8


def test_workspace_grid_has_45_points(report_params):
    points = report_params.criterion.workspace.points()
    assert report_params.criterion.workspace.shape == (9, 5)
    assert points.shape == (45, 2)
    np.testing.assert_allclose(points[0], [-0.97, 0.2])
    np.testing.assert_allclose(points[-1], [-0.12, 0.7])


def test_cut_link_closes_the_end_triangle():
    design = Design(0.6, 0.5, 0.25, 0.15, -0.2)
    length, beta = cut_link_length(design.xi), cut_link_angle(design.xi)
    # From the wrist side of link 6: L [cos beta, sin beta] = [L3 - l sin a, l cos a].
    np.testing.assert_allclose(
        length * np.array([np.cos(beta), np.sin(beta)]),
        [design.L3 - design.l * np.sin(design.alpha), design.l * np.cos(design.alpha)])


@pytest.mark.parametrize('field, value', [
    ('L1', 0.0), ('L2', -0.1), ('L3', float('nan')), ('l', float('inf')), ('alpha', 'x')])
def test_invalid_design_values_are_refused(field, value):
    with pytest.raises(ParameterError, match=field):
        Design(**{field: value})


def test_design_that_cannot_close_the_loop_is_refused():
    with pytest.raises(AssemblyError, match='L3 - l sin'):
        Design(L3=0.1, l=0.15, alpha=1.0)
    with pytest.raises(AssemblyError, match='alpha'):
        Design(alpha=2.0)


def test_invalid_mass_values_are_refused():
    with pytest.raises(ParameterError, match='rho'):
        MassModel(rho=0.0)
    with pytest.raises(ParameterError, match='inertia'):
        MassModel(inertia='wrong')


def test_wrong_vector_length_names_the_expected_shape():
    with pytest.raises(ParameterError, match=r'shape \(5,\)'):
        Design.from_xi([0.6, 0.5, 0.2])


def test_workspace_validation():
    with pytest.raises(ParameterError, match='step'):
        Workspace(step=(0.0, 0.1))
    with pytest.raises(ParameterError, match='below'):
        Workspace(lower_left=(0.0, 0.0), upper_right=(-1.0, 1.0))


def test_yaml_overrides_merge_with_defaults(tmp_path):
    path = tmp_path / 'design.yaml'
    path.write_text('design:\n  L1: 0.62\nmass:\n  inertia: physical\n')
    params = load_params(path)
    assert params.design.L1 == 0.62
    assert params.design.L2 == 0.5
    assert params.mass.inertia is InertiaReading.PHYSICAL


@pytest.mark.parametrize('text, match', [
    ('design: [1, 2]\n', 'mapping'),
    ('design:\n  L9: 1\n', 'L9'),
    ('extra: 1\n', 'extra'),
    ('design: {L1: 0.6\n', 'YAML'),
])
def test_bad_yaml_is_refused(tmp_path, text, match):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_params(path)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(ParameterError, match='cannot read'):
        load_params(tmp_path / 'missing.yaml')
