"""One source of defaults: the packaged config/*.yaml; the code and the messages follow it."""

from dataclasses import fields
from pathlib import Path
import re

import pytest
import yaml

from manip_design.errors import ParameterError
from manip_design.model.criterion_settings import CriterionSettings, PathSpec, Workspace
from manip_design.model.params import Design, DESIGN_NAMES, MassModel
from manip_design.model.urdf import ActuatorLimits, load_actuator_limits
from manip_design.motion.trajectory import load_trajectory_config, TrajectoryConfig
from manip_design.optimise import brute
from manip_design.optimise.settings import (
    EpigraphSettings, GridSpec, load_optimise_config, NelderMeadSettings, OptimiseConfig,
    SearchSettings)

ROOT = Path(__file__).resolve().parents[1]
# The field names of the Design message, in the order of DESIGN_NAMES.
DESIGN_MSG_FIELDS = ('l1', 'l2', 'l3', 'l', 'alpha')


def config(name):
    return yaml.safe_load((ROOT / 'config' / name).read_text(encoding='utf-8'))


def test_model_defaults_are_those_of_model_yaml():
    model = config('model.yaml')
    assert {name: getattr(Design(), name) for name in DESIGN_NAMES} == model['design']
    mass = MassModel()
    assert {f.name: getattr(mass, f.name) for f in fields(mass)} == {
        **model['mass'], 'inertia': mass.inertia}
    assert mass.inertia.value == model['mass']['inertia']
    workspace = Workspace()
    assert {name: list(getattr(workspace, name)) for name in ('lower_left', 'upper_right', 'step')
            } == model['criterion']['workspace']
    criterion = CriterionSettings()
    numbers = ('gamma_min', 'K2', 'K3', 'a_nom')
    assert {name: getattr(criterion, name) for name in numbers} == {
        name: model['criterion'][name] for name in numbers}
    assert criterion.name.value == model['criterion']['name']
    assert criterion.aggregate is model['criterion']['aggregate'] is None
    assert list(criterion.force) == model['criterion']['force']
    assert criterion.joint_range is model['criterion']['joint_range'] is None
    assert model['criterion']['path'] is None
    assert criterion.path == PathSpec()
    trajectory = config('trajectory.yaml')
    assert [list(point) for point in criterion.path.points] == trajectory['points']
    assert (criterion.path.v_max, criterion.path.a_max, criterion.path.rate) == (
        trajectory['v_max'], trajectory['a_max'], trajectory['rate'])
    assert set(model['criterion']) == {field.name for field in fields(criterion)} - {
        'payloads'}


def test_optimiser_defaults_are_those_of_optimise_yaml():
    optimise = config('optimise.yaml')
    defaults = OptimiseConfig()
    assert defaults == load_optimise_config()
    assert defaults.grid == GridSpec()
    assert list(defaults.grid.optimise) == optimise['grid']['optimise']
    assert set(defaults.grid.step.values()) == {optimise['grid']['step']}
    assert SearchSettings().chunk_evaluations == optimise['search']['chunk_evaluations']
    assert SearchSettings().top == optimise['search']['top'] == 1
    # The grid searches' default chunk is the configured one, not a number of their own.
    assert brute.DEFAULT_CHUNK_EVALUATIONS == optimise['search']['chunk_evaluations']
    nelder_mead, epigraph = NelderMeadSettings(), EpigraphSettings()
    for settings, section in ((nelder_mead, 'nelder_mead'), (epigraph, 'epigraph')):
        assert {f.name: getattr(settings, f.name) for f in fields(settings)} == {
            name: (getattr(settings, name) if name == 'bounds' else value)
            for name, value in optimise[section].items()}
        assert settings.bounds.value == optimise[section]['bounds']
    assert defaults.pipeline_local.value == optimise['pipeline']['local']


def test_trajectory_defaults_are_those_of_trajectory_yaml():
    trajectory = config('trajectory.yaml')
    loaded = load_trajectory_config()
    assert (loaded.v_max_mps, loaded.a_max_mps2, loaded.rate_hz) == (
        trajectory['v_max'], trajectory['a_max'], trajectory['rate'])
    default = TrajectoryConfig(points=trajectory['points'])
    assert (default.v_max_mps, default.a_max_mps2, default.rate_hz) == (
        trajectory['v_max'], trajectory['a_max'], trajectory['rate'])


def test_the_design_message_documents_the_configured_design():
    text = (ROOT / 'msg' / 'Design.msg').read_text(encoding='utf-8')
    model = config('model.yaml')['design']
    for field_name, name in zip(DESIGN_MSG_FIELDS, DESIGN_NAMES):
        match = re.search(rf'^float64 {field_name}\s+([-+0-9.eE]+)', text, re.MULTILINE)
        assert match, f'{field_name} missing from Design.msg'
        assert float(match.group(1)) == model[name], field_name


def test_a_grid_too_large_to_search_is_refused_when_the_config_is_loaded(tmp_path):
    path = tmp_path / 'huge.yaml'
    # 2001^4 = 1.6e13 designs.
    path.write_text('grid:\n  n_min: 1000\n  n_max: 1000\n', encoding='utf-8')
    with pytest.raises(ParameterError, match=r'1\.603e\+13 designs'):
        load_optimise_config(path)


@pytest.mark.parametrize('text, named', [
    ('grid:\n  step: 0\n', 'grid.step'),
    ('grid:\n  n_min: {L1: -1}\n', 'grid.n_min.L1'),
    ('grid:\n  optimise: [L9]\n', 'L9'),
    ('grid:\n  center: {L1: .nan}\n', 'grid.center.L1'),
])
def test_configured_grid_values_are_checked_when_loaded(tmp_path, text, named):
    path = tmp_path / 'grid.yaml'
    path.write_text(text, encoding='utf-8')
    with pytest.raises(ParameterError, match=re.escape(named)):
        load_optimise_config(path)


def test_actuator_defaults_are_those_of_urdf_yaml():
    urdf = config('urdf.yaml')
    limits = ActuatorLimits()
    assert (list(limits.effort_nm), list(limits.velocity_radps)) == (
        urdf['effort'], urdf['velocity'])
    assert limits == load_actuator_limits()
