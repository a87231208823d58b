"""The design grid of eq. (69) and the optimisers' settings (config/optimise.yaml)."""

import itertools

import numpy as np
import pytest

from manip_design.errors import ParameterError
from manip_design.model.params import load_params
from manip_design.optimise import GridSpec, load_optimise_config, make_grid, Method
from manip_design.optimise.settings import Bounds, optimise_config_from_dict

NOMINAL_XI = (0.6, 0.5, 0.2, 0.15, 0.0)


def test_defaults_are_the_reports_problem(config):
    grid = config.grid.grid(load_params().design.xi)
    assert grid.names == ('L1', 'L2', 'L3', 'alpha')
    assert grid.shape == (11, 11, 11, 11)
    assert grid.size == 14641
    np.testing.assert_allclose(grid.designs(grid.center_index), NOMINAL_XI, atol=1e-15)
    np.testing.assert_allclose(grid.lower, [0.5, 0.4, 0.1, -0.1], atol=1e-15)
    np.testing.assert_allclose(grid.upper, [0.7, 0.6, 0.3, 0.1], atol=1e-15)
    assert config.pipeline_local is Method.EPIGRAPH
    assert config.nelder_mead.bounds is Bounds.NONE


def test_flat_index_is_c_order_over_the_parameters_in_xi_order():
    grid = make_grid(['alpha', 'L2'], NOMINAL_XI, center=[0.5, 0.0], step=[0.1, 0.01],
                     n_min=[1, 2], n_max=[2, 0])
    assert grid.names == ('L2', 'alpha')
    assert grid.shape == (4, 3)
    expected = [(0.5 + 0.1 * i, 0.01 * k) for i, k in itertools.product(
        range(-1, 3), range(-2, 1))]
    np.testing.assert_allclose(grid.optimised_values(np.arange(grid.size)), expected,
                               atol=1e-15)
    full = grid.designs(np.arange(grid.size))
    np.testing.assert_array_equal(full[:, [0, 2, 3]], np.tile([0.6, 0.2, 0.15], (12, 1)))
    np.testing.assert_allclose(grid.designs(grid.center_index), [0.6, 0.5, 0.2, 0.15, 0.0],
                               atol=1e-15)
    np.testing.assert_allclose(grid.axis_values(1), [-0.02, -0.01, 0.0], atol=1e-15)


def test_five_parameter_grid_centres_l_on_the_design(config):
    grid = config.grid.grid(NOMINAL_XI, optimise=['L1', 'L2', 'L3', 'l', 'alpha'])
    assert grid.size == 11 ** 5
    np.testing.assert_allclose(grid.designs(grid.center_index), NOMINAL_XI, atol=1e-15)


def test_overrides_on_the_spec():
    spec = GridSpec(center={'L1': 0.7})
    grid = spec.grid(NOMINAL_XI, optimise=['L1', 'l'], step=[0.01, 0.005], count=[3, 5])
    assert grid.center == (0.7, 0.15)
    assert (grid.n_min, grid.n_max) == ((1, 2), (1, 2))
    grid = spec.grid(NOMINAL_XI, optimise=['L3'], n_max=4)
    assert (grid.n_min, grid.n_max, grid.step) == ((5,), (4,), (0.02,))


@pytest.mark.parametrize('kwargs, message', [
    ({'step': 0.0}, 'step of L1 must be positive'),
    ({'step': -0.02}, 'step of L1 must be positive'),
    ({'step': float('nan')}, 'step of L1 must be finite'),
    ({'step': [0.02, float('inf')]}, 'step of L2 must be finite'),
    ({'center': [0.6, float('nan')]}, 'center of L2 must be finite'),
    ({'count': 0}, 'empty grid'),
    ({'count': 4}, 'odd count'),
    ({'n_min': -1}, 'n_min of L1 must be at least 0'),
    ({'n_max': 1.5}, 'n_max of L1 must be a whole number'),
    ({'step': [0.1, 0.1, 0.1]}, 'step needs one value per optimised parameter'),
    ({'count': 3, 'n_min': 1}, 'either count or n_min'),
])
def test_bad_grids_raise_parameter_error(kwargs, message):
    arguments = {'step': 0.02, 'n_min': 1, 'n_max': 1}
    if 'count' in kwargs:
        arguments.pop('n_min')
        arguments.pop('n_max')
    arguments.update(kwargs)
    with pytest.raises(ParameterError, match=message):
        make_grid(['L1', 'L2'], NOMINAL_XI, **arguments)


@pytest.mark.parametrize('names, message', [
    ([], 'empty grid'),
    (['L4'], 'unknown design parameter'),
    (['L1', 'L1'], 'repeated'),
])
def test_bad_parameter_names_raise(names, message):
    with pytest.raises(ParameterError, match=message):
        make_grid(names, NOMINAL_XI, step=0.02, count=3)


def test_index_out_of_range_raises():
    grid = make_grid(['L1'], NOMINAL_XI, step=0.02, count=3)
    with pytest.raises(ParameterError, match='out of range'):
        grid.designs(3)


def test_yaml_override_file(tmp_path):
    path = tmp_path / 'optimise.yaml'
    path.write_text('grid:\n  step: {L1: 0.01, L2: 0.01, L3: 0.01, alpha: 0.05}\n'
                    '  n_min: 2\nepigraph:\n  bounds: grid\npipeline:\n  local: nelder-mead\n')
    config = load_optimise_config(path)
    grid = config.grid.grid(NOMINAL_XI)
    assert grid.step == (0.01, 0.01, 0.01, 0.05)
    assert grid.shape == (8, 8, 8, 8)
    assert config.epigraph.bounds is Bounds.GRID
    assert config.pipeline_local is Method.NELDER_MEAD
    assert config.nelder_mead.xatol == 1e-4


@pytest.mark.parametrize('data, message', [
    ({'grids': {}}, 'unknown section'),
    ({'grid': {'steps': 0.1}}, 'unknown key'),
    ({'grid': {'center': {'L9': 1.0}}}, 'unknown parameter'),
    ({'grid': {'optimise': 'L1'}}, 'list of names'),
    ({'epigraph': {'bounds': 'box'}}, 'bounds must be one of'),
    ({'epigraph': {'fd_step': 0.0}}, 'fd_step must be positive'),
    ({'nelder_mead': {'max_evaluations_per_parameter': 0}}, 'must be at least 1'),
    ({'search': {'chunk_evaluations': 'many'}}, 'must be a whole number'),
    ({'pipeline': {'local': 'brute'}}, 'pipeline.local must be one of'),
])
def test_bad_settings_raise(data, message):
    with pytest.raises(ParameterError, match=message):
        optimise_config_from_dict(data)


def test_unreadable_file_raises(tmp_path):
    with pytest.raises(ParameterError, match='cannot read'):
        load_optimise_config(tmp_path / 'missing.yaml')
