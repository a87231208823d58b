"""The grid kernel equals the criterion of point_values to the bit, and the searches with it.

For the report's criterion and for every other member of the family: each criterion, an
end-effector force, a payload set, a joint range and the MEAN and RMS aggregates.
"""

from dataclasses import replace
from types import SimpleNamespace

from conftest import random_designs
import numpy as np
import pytest

from manip_design.criteria.costs import largest_singular_value
from manip_design.criteria.criterion import criterion_sites, min_criterion, point_values
from manip_design.criteria.grid_kernel import (_worst_case_bounds, design_terms,
                                               grid_design_values, grid_minima, grid_values)
from manip_design.criteria.sites import Sites
from manip_design.criteria.worst_case import worst_case_norm
from manip_design.errors import InputError, ParameterError
from manip_design.model.criterion_settings import CriterionName, JointRange
from manip_design.model.params import InertiaReading, MassModel
from manip_design.optimise import (brute_force, CriterionMatrix, cull, optimise_brute_force,
                                   optimise_culling)
from manip_design.optimise.grid_matrix import GridMatrix, GridTerms

# Table 3 and the culling count on the report's grid, as computed before the grid kernel.
REPORT_GRID_OPTIMUM = (0.62, 0.46, 0.28, -0.1)
REPORT_GRID_TAU_MAX = 676.73
REPORT_CULLING_EVALUATIONS = 27032
# Worst-case's grid optimum and value on the report's grid (the criteria table).
WORST_CASE_OPTIMUM = (0.60, 0.44, 0.28, -0.1)
WORST_CASE_TAU_MAX = 674.51
# The family beside the report's criterion: what changes, on top of the report's settings.
FAMILY = [
    {'name': 'worst-case'}, {'name': 'static'}, {'name': 'effort'},
    {'name': 'worst-case', 'force': (35.0, -200.0)}, {'force': (-60.0, 150.0)},
    {'name': 'effort', 'force': (0.0, -120.0), 'a_nom': 2.5},
    {'payloads': (0.0, 50.0, 80.0)}, {'name': 'worst-case', 'payloads': (10.0, 80.0)},
    {'aggregate': 'mean'}, {'name': 'static', 'aggregate': 'rms', 'force': (0.0, -80.0)},
    {'name': 'worst-case', 'aggregate': 'mean', 'payloads': (0.0, 80.0)},
    # A joint range that some configurations leave (the penalty is really added).
    {'joint_range': JointRange(center=(1.5, 1.5), range=(1.2, 1.0))},
    {'name': 'effort', 'joint_range': JointRange(center=(2.0, 1.0), range=(1.0, 1.0), K_q=7.0)},
]
PATH_FAMILY = [
    {'name': 'path-peak'}, {'name': 'path-rms'},
    {'name': 'path-peak', 'force': (0.0, -200.0), 'payloads': (0.0, 80.0)},
    {'name': 'path-peak', 'aggregate': 'mean'},
    {'name': 'path-rms', 'joint_range': JointRange(center=(1.5, 1.5), range=(1.2, 1.0))},
]


def _edge_designs(rng, count):
    """Designs of every kind the criterion distinguishes, in runs of shared lengths."""
    lengths = random_designs(rng, count)[:, :3]
    lengths[0] = [0.1, 0.1, 0.2]      # unreachable everywhere
    lengths[1] = [0.3, 0.3, 0.2]      # some points out of reach
    lengths[2] = [0.5, 0.5, 0.25]     # the wrist of point (0.75, 0) at full stretch: singular
    runs = []
    for length in lengths:
        n = int(rng.integers(1, 5))
        tail = np.column_stack([rng.uniform(0.05, 0.3, n), rng.uniform(-1.2, 1.2, n)])
        runs.append(np.column_stack([np.tile(length, (n, 1)), tail]))
    xi = np.concatenate(runs)
    xi[3] = [0.6, 0.5, 0.05, 0.15, 1.2]   # cannot be assembled: L3 < l sin(alpha)
    xi[4] = [0.6, 0.5, 0.2, 0.15, 1.6]    # cannot be assembled: alpha beyond pi/2
    return xi


def _points(params):
    # The report's workspace, a point where the singular design is stretched straight, and
    # points beyond every design's reach.
    return np.vstack([params.criterion.workspace.points(), [[0.75, 0.0], [3.0, 0.0]]])


def _settings_and_masses(params):
    settings = params.criterion
    return [
        (settings, params.mass),
        (settings, MassModel(inertia=InertiaReading.PHYSICAL)),
        (replace(settings, a_nom=2.5, K2=0.0, K3=3.0e5), params.mass),
        (replace(settings, gamma_min=np.radians(40.0)), MassModel(M=0.0, Mmot=5.0)),
    ]


def test_values_equal_point_values_bit_for_bit(rng, params):
    xi = _edge_designs(rng, 60)
    points = _points(params)
    for settings, mass_model in _settings_and_masses(params):
        expected = point_values(points, xi[:, None, :], mass_model, settings)
        # The edge cases are really there.
        assert np.any(~expected.reachable) and np.any(np.isinf(expected.J_obj))
        assert np.any(expected.J_pen[expected.reachable] > 0.0)
        assert np.all(expected.J[3:5] == 0.0)
        values = grid_values(xi, points, mass_model, settings)
        np.testing.assert_array_equal(values, expected.J)
        # Over the workspace alone, some designs have a positive minimum.
        for some in (points, points[:-2]):
            minima = grid_minima(xi, some, mass_model, settings)
            np.testing.assert_array_equal(minima, min_criterion(xi, mass_model, settings, some))
        assert np.any(minima > 0.0) and np.any(minima == 0.0)


def _family_settings(params, changes):
    return replace(params.criterion, **changes)


def _assert_kernel_equals_point_values(xi, sites, mass_model, settings):
    expected = point_values(sites, xi[:, None, :], mass_model, settings)
    np.testing.assert_array_equal(grid_values(xi, sites, mass_model, settings), expected.J)
    np.testing.assert_array_equal(grid_minima(xi, sites, mass_model, settings),
                                  expected.J.min(axis=1))
    np.testing.assert_array_equal(grid_design_values(xi, sites, mass_model, settings),
                                  expected.design_values())
    return expected


@pytest.mark.parametrize('changes', FAMILY)
def test_every_workspace_criterion_equals_point_values_bit_for_bit(rng, params, changes):
    settings = _family_settings(params, changes)
    xi = _edge_designs(rng, 40)
    for points in (_points(params), params.criterion.workspace.points()):
        expected = _assert_kernel_equals_point_values(xi, points, params.mass, settings)
    # Over the workspace alone, some designs have a positive criterion.
    assert np.any(expected.design_values() > 0.0) and np.any(expected.design_values() == 0.0)
    if settings.joint_range is not None:
        # The joint range's penalty is really there, beside the angle limits'.
        angle_only = point_values(points, xi[:, None, :], params.mass,
                                  replace(settings, joint_range=None))
        assert np.any(expected.J_pen > angle_only.J_pen)


def _path_sites(rng, params, settings):
    # The path's samples, and a few more states: out of reach, at a singular stretch, and
    # random points in motion.
    sites = criterion_sites(settings)
    extra = np.vstack([[[3.0, 0.0], [0.75, 0.0]], rng.uniform([-1.0, 0.1], [0.0, 0.8], (6, 2))])
    motion = rng.normal(0.0, 0.3, (2, len(extra), 2))
    return Sites(np.vstack([sites.positions[::7], extra]),
                 np.vstack([sites.velocities[::7], motion[0]]),
                 np.vstack([sites.accelerations[::7], motion[1]]))


@pytest.mark.parametrize('changes', PATH_FAMILY)
def test_every_path_criterion_equals_point_values_bit_for_bit(rng, params, changes):
    settings = _family_settings(params, changes)
    xi = _edge_designs(rng, 30)
    sites = _path_sites(rng, params, settings)
    for some in (sites, sites.take(np.arange(len(sites) - 8))):
        expected = _assert_kernel_equals_point_values(xi, some, params.mass, settings)
    assert np.any(expected.design_values() > 0.0) and np.any(expected.design_values() == 0.0)


def test_worst_case_near_its_hard_case_and_equal_singular_values(params):
    # Tiny forces against gravity put s nearly orthogonal to the most amplified direction
    # at some points, and alpha, L1 = L2 sweep A through nearly equal singular values: the
    # bounds that select where the secular equation is solved must hold there too.
    rng = np.random.default_rng(7)
    lengths = np.repeat(np.column_stack([np.linspace(0.35, 0.65, 9), np.linspace(0.35, 0.65, 9)
                                         [::-1], np.full(9, 0.25)]), 5, axis=0)
    tail = np.column_stack([np.full(45, 0.15), np.tile(np.linspace(-0.3, 0.3, 5), 9)])
    xi = np.column_stack([lengths, tail])
    points = rng.uniform([-0.95, 0.2], [-0.15, 0.7], (60, 2))
    for force in ((0.0, 0.0), (0.0, 1e-9), (300.0, 400.0)):
        for mass_model in (params.mass, MassModel(M=0.0, Mmot=0.0)):
            settings = replace(params.criterion, name=CriterionName.WORST_CASE, force=force)
            _assert_kernel_equals_point_values(xi, points, mass_model, settings)


def test_designs_in_any_order_and_grouping(rng, params):
    xi = _edge_designs(rng, 30)
    points = params.criterion.workspace.points()
    expected = point_values(points, xi[:, None, :], params.mass, params.criterion).J
    shuffled = rng.permutation(len(xi))
    labels = np.unique(xi[:, :3], axis=0, return_inverse=True)[1].reshape(-1)
    for order, group in ((shuffled, None), (shuffled, labels[shuffled] * 7 - 3),
                         (np.arange(len(xi)), np.arange(len(xi)))):
        np.testing.assert_array_equal(
            grid_values(xi[order], points, params.mass, params.criterion, group),
            expected[order])
        np.testing.assert_array_equal(
            grid_minima(xi[order], points, params.mass, params.criterion, group),
            expected[order].min(axis=1))


def test_ties_and_near_ties_of_the_worst_point(params):
    # Repeated points tie exactly: the minimum is the same whichever of them it is taken at.
    points = np.repeat(params.criterion.workspace.points()[:5], 3, axis=0)
    xi = np.array([[0.62, 0.46, 0.28, 0.15, -0.1], [0.6, 0.5, 0.2, 0.15, 0.0]])
    np.testing.assert_array_equal(grid_minima(xi, points, params.mass, params.criterion),
                                  min_criterion(xi, params.mass, params.criterion, points))


def test_bad_input(params):
    points = params.criterion.workspace.points()
    with pytest.raises(InputError, match='xi'):
        grid_values(np.ones((3, 4)), points, params.mass, params.criterion)
    with pytest.raises(InputError, match='finite'):
        grid_minima([[0.6, 0.5, 0.2, 0.15, np.nan]], points, params.mass, params.criterion)
    with pytest.raises(InputError, match='group'):
        grid_values(np.ones((3, 5)), points, params.mass, params.criterion, group=[1, 2])
    path_peak = replace(params.criterion, name=CriterionName.PATH_PEAK)
    with pytest.raises(ParameterError, match='samples of its path'):
        grid_minima(np.ones((3, 5)), points, params.mass, path_peak)


@pytest.mark.parametrize('names, step, count', [
    (('L1', 'L2', 'L3', 'alpha'), 0.05, 5),
    (('L1', 'L2', 'L3', 'l', 'alpha'), 0.03, 3),
    (('L3', 'alpha'), 0.09, 5),          # alpha up to 0.18 rad: angle limits violated
    (('L1', 'L2'), 0.1, 7),              # reach lost at the short end
    (('l', 'alpha'), 0.04, 5),           # one kinematic design
])
def test_grid_matrix_equals_the_criterion_matrix(params, config, names, step, count):
    grid = config.grid.grid(params.design.xi, optimise=names, step=step, count=count)
    old, new = CriterionMatrix(grid, params), GridMatrix(grid, params)
    designs, points = np.arange(grid.size), np.arange(old.shape[1])
    expected = old.values(designs, points)
    np.testing.assert_array_equal(new.values(designs, points), expected)
    np.testing.assert_array_equal(new.minima(designs), expected.min(axis=1))
    rng = np.random.default_rng(len(names))
    for _ in range(3):
        some = np.sort(rng.choice(grid.size, size=min(grid.size, 17), replace=False))
        rows = rng.choice(old.shape[1], size=4, replace=False)
        np.testing.assert_array_equal(new.values(some, rows), expected[np.ix_(some, rows)])
    assert new.design(3) == old.design(3)


@pytest.mark.parametrize('names', [('L1', 'L2', 'L3', 'l', 'alpha'), ('L3', 'alpha'), ('l',),
                                   ('L1', 'L2')])
def test_grid_terms_equal_the_coefficients_of_every_design(params, config, names):
    rng = np.random.default_rng(len(names))
    grid = config.grid.grid(params.design.xi, optimise=names, step=0.07, count=5)
    designs = rng.permutation(grid.size)
    for mass_model in (params.mass, MassModel(inertia=InertiaReading.PHYSICAL),
                       MassModel(r1=0.04, r2=0.02, rho=7800.0, M=12.5, Mmot=3.0,
                                 gravity=9.80665)):
        expected = design_terms(grid.designs(designs), mass_model)
        terms = GridTerms(grid, mass_model).terms(designs)
        for name in ('alpha', 'k0', 'k1', 'k2', 'g1', 'g2'):
            np.testing.assert_array_equal(getattr(terms, name), getattr(expected, name))


def test_searches_find_table_3_as_before(params, config):
    grid = config.grid.grid(params.design.xi)
    old, new = CriterionMatrix(grid, params), GridMatrix(grid, params)
    brute_old, brute_new = brute_force(old), brute_force(new)
    assert brute_new == brute_old
    np.testing.assert_allclose(grid.optimised_values(brute_new.index), REPORT_GRID_OPTIMUM,
                               atol=1e-12)
    assert 1.0 / brute_new.min_J == pytest.approx(REPORT_GRID_TAU_MAX, abs=0.005)
    culling_old = cull(old, grid.center_index)
    culling_new = cull(new, grid.center_index)
    assert culling_new == culling_old
    assert culling_new.evaluations == REPORT_CULLING_EVALUATIONS
    assert (culling_new.index, culling_new.min_J) == (brute_new.index, brute_new.min_J)


@pytest.mark.parametrize('changes', [FAMILY[0], FAMILY[4], FAMILY[6], FAMILY[9], FAMILY[11],
                                     PATH_FAMILY[2], PATH_FAMILY[1]])
def test_grid_matrix_equals_the_criterion_matrix_for_the_family(params, config, changes):
    run_params = replace(params, criterion=_family_settings(params, changes))
    grid = config.grid.grid(params.design.xi, optimise=('L1', 'L2', 'L3', 'alpha'), step=0.06,
                            count=3)
    old, new = CriterionMatrix(grid, run_params), GridMatrix(grid, run_params)
    designs, points = np.arange(grid.size), np.arange(old.shape[1])
    np.testing.assert_array_equal(new.values(designs, points), old.values(designs, points))
    np.testing.assert_array_equal(new.design_values(designs), old.design_values(designs))
    assert new.aggregate is old.aggregate and new.shape == old.shape
    some, rows = designs[::5], points[::9]
    np.testing.assert_array_equal(new.values(some, rows), old.values(some, rows))


def test_searches_find_worst_cases_optimum_as_the_general_path(params, config):
    run_params = replace(params, criterion=replace(params.criterion, name='worst-case'))
    grid = config.grid.grid(params.design.xi)
    new = GridMatrix(grid, run_params)
    brute, culling = brute_force(new), cull(new, grid.center_index)
    assert culling == cull(CriterionMatrix(grid, run_params), grid.center_index)
    assert (culling.index, culling.min_J) == (brute.index, brute.min_J)
    np.testing.assert_allclose(grid.optimised_values(brute.index), WORST_CASE_OPTIMUM,
                               atol=1e-12)
    assert 1.0 / brute.min_J == pytest.approx(WORST_CASE_TAU_MAX, abs=0.005)


def test_the_optimisers_use_the_grid_kernel(params, config):
    grid = config.grid.grid(params.design.xi, optimise=['L1', 'L2', 'L3', 'l', 'alpha'],
                            step=0.03, count=3)
    old = CriterionMatrix(grid, params)
    expected = brute_force(old)
    brute = optimise_brute_force(grid, params, chunk_evaluations=1000)
    culling = optimise_culling(grid, params, chunk_evaluations=50)
    assert brute.xi == culling.xi == tuple(grid.optimised_values(expected.index).tolist())
    assert brute.min_J == culling.min_J == expected.min_J
    assert culling.evaluations == cull(old, grid.center_index, 50).evaluations


def _bound_inputs(rng, count):
    """Random and adversarial inputs of the worst-case bounds: J, B's and G's terms."""
    j = rng.normal(0.0, 1.0, (4, count))
    k = np.abs(rng.normal(1.0, 0.5, (3, count)))
    c = rng.uniform(-1.0, 1.0, (3, count))
    g = rng.normal(0.0, 100.0, (2, count))
    # B = I and J a scaled rotation: equal singular values; J = diag(1, 2) and s = (0, 1):
    # s orthogonal to the most amplified direction (the hard case), and nearly so.
    angle = rng.uniform(-np.pi, np.pi, 8)
    j[:, :8] = [np.cos(angle), -np.sin(angle), np.sin(angle), np.cos(angle)]
    j[:, 8:16] = [[1.0] * 8, [0.0] * 8, [0.0] * 8, [2.0] * 8]
    k[:, :16] = [[1.0] * 16, [0.0] * 16, [1.0] * 16]
    c[:, 8:16] = [[0.0] * 8, [1.0] * 8, [1.0] * 8]
    g[:, 8:16] = [[-1.0] * 4 + [-1.0 + 1e-9] * 4, [1.0] * 8]
    shared = SimpleNamespace(
        j11=j[0], j12=j[1], j21=j[2], j22=j[3], det=j[0] * j[3] - j[1] * j[2],
        cos_q2=c[0], c1=c[1], c12=c[2], force_torques=None)
    terms = SimpleNamespace(k0=k[0] + 2.0 * k[1], k1=k[1], k2=k[2], g1=g[0], g2=g[1])
    return shared, terms


@pytest.mark.parametrize('a_nom', [1.0, 2.5])
def test_worst_case_bounds_bracket_the_exact_value(rng, params, a_nom):
    shared, terms = _bound_inputs(rng, 20000)
    settings = replace(params.criterion, name=CriterionName.WORST_CASE, a_nom=a_nom)
    upper, lower = _worst_case_bounds(shared, terms, settings)
    # The exact value, as costs computes it: C = a_nom B J_man^-1, s = G.
    b11 = terms.k0 + 2.0 * terms.k1 * shared.cos_q2
    b12 = terms.k2 + terms.k1 * shared.cos_q2
    inverse = np.array([[shared.j22, -shared.j12], [-shared.j21, shared.j11]]) / shared.det
    c11 = a_nom * (b11 * inverse[0, 0] + b12 * inverse[1, 0])
    c12 = a_nom * (b11 * inverse[0, 1] + b12 * inverse[1, 1])
    c21 = a_nom * (b12 * inverse[0, 0] + terms.k2 * inverse[1, 0])
    c22 = a_nom * (b12 * inverse[0, 1] + terms.k2 * inverse[1, 1])
    s1 = terms.g1 * shared.c1 + terms.g2 * shared.c12
    s2 = terms.g2 * shared.c12
    bound = largest_singular_value(c11, c12, c21, c22) + np.hypot(s1, s2)
    exact = worst_case_norm(c11, c12, c21, c22, s1, s2, bound)
    assert np.all(s1[8:12] == 0.0) and np.all(np.abs(s1[12:16]) < 1e-8)
    assert np.all(lower <= exact) and np.all(exact <= upper)
    # Tight enough to leave few pairs to the secular equation.
    assert np.median(upper / lower) < 1.01
