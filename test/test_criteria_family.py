"""The criterion family: each measure against an independent computation, and its bounds."""

from dataclasses import replace

from conftest import arm, random_designs
import numpy as np
import pytest

from manip_design.criteria.criterion import (
    criterion_sites, evaluate_design, min_criterion, point_values, torque_bound)
from manip_design.criteria.worst_case import worst_case_norm, worst_case_norm_sq
from manip_design.errors import ParameterError
from manip_design.model.criterion_settings import (
    Aggregate, CriterionName, CriterionSettings, JointRange, PathSpec)
from manip_design.model.dynamics import gravity_torques, inverse_dynamics, mass_matrix
from manip_design.model.kinematics import igm, jacobian
from manip_design.model.params import Design, InertiaReading, MassModel, params_from_dict
from manip_design.motion.trajectory import plan_trajectory, sample_trajectory
from manip_design.report.document import map_settings

# 2^19 directions: the dense sampling misses the maximum by at most (pi / 2^19)^2 / 2 of the
# curvature, a few 1e-11 relative.
DENSE_DIRECTIONS = 2 ** 19
FORCE = (0.0, -200.0)
GRID_OPTIMUM = Design(0.62, 0.46, 0.28, 0.15, -0.1)
PAYLOADS = (0.0, 50.0, 80.0)


def settings_of(params, **changes):
    return replace(params.criterion, **changes)


def random_pairs(rng, params, count):
    """Return designs (count, 5), points (count, 2) and q (count, 2), all reachable."""
    xi = random_designs(rng, 2 * count)
    points = params.criterion.workspace.points()[rng.integers(0, 45, 2 * count)]
    reachable = np.flatnonzero(igm(points, xi).reachable)[:count]
    assert reachable.size == count
    xi, points = xi[reachable], points[reachable]
    return xi, points, igm(points, xi).q_active


def feasible_designs(rng, params, count):
    """Return `count` designs near the nominal one feasible over the workspace, (count, 5)."""
    xi = params.design.xi + rng.uniform(-1.0, 1.0, size=(4 * count, 5)) * np.array(
        [0.06, 0.06, 0.08, 0.0, 0.1])
    values = point_values(params.criterion.workspace.points(), xi[:, None, :], params.mass,
                          params.criterion)
    feasible = np.flatnonzero(np.all(values.J_pen == 0.0, axis=1))[:count]
    assert feasible.size == count
    return xi[feasible]


def dynamics_at(xi, q_active, mass_model, force, a_nom):
    """Return C = a_nom B J^-1 and s = G + J^T F from the dynamics module, (K, 2, 2), (K, 2)."""
    model = arm(xi, mass_model)
    jac = jacobian(q_active, xi)
    inertia = a_nom * mass_matrix(*model, q_active) @ np.linalg.inv(jac)
    static = gravity_torques(*model, q_active) + np.einsum('kji,j->ki', jac, np.array(force))
    return inertia, static


def dense_maximum(inertia, static):
    """Return max over DENSE_DIRECTIONS unit directions u of ||C u + s||, shape (K,)."""
    angles = np.linspace(0.0, 2.0 * np.pi, DENSE_DIRECTIONS, endpoint=False)
    directions = np.stack([np.cos(angles), np.sin(angles)])
    return np.array([np.linalg.norm(c @ directions + s[:, None], axis=0).max()
                     for c, s in zip(inertia, static)])


def test_static_is_the_norm_of_gravity_plus_the_force_torques(rng, params):
    xi, points, q_active = random_pairs(rng, params, 40)
    for force in ((0.0, 0.0), FORCE, (350.0, 120.0)):
        settings = settings_of(params, name=CriterionName.STATIC, force=force)
        values = point_values(points, xi, params.mass, settings)
        _, static = dynamics_at(xi, q_active, params.mass, force, 1.0)
        np.testing.assert_allclose(values.J_obj, np.linalg.norm(static, axis=1), rtol=1e-12)
        # At rest the IDM with F is the static part (eq. 57).
        model = arm(xi, params.mass)
        tau = inverse_dynamics(*model, q_active, np.zeros(2), np.zeros(2), np.array(force))
        np.testing.assert_allclose(values.J_obj, np.linalg.norm(tau, axis=1), rtol=1e-12)


def test_torque_bound_takes_the_force_into_its_static_part(rng, params):
    xi, points, q_active = random_pairs(rng, params, 40)
    for mass_model in (params.mass, MassModel(inertia=InertiaReading.PHYSICAL)):
        inertia, static = dynamics_at(xi, q_active, mass_model, FORCE, 2.0)
        expected = (np.linalg.svd(inertia, compute_uv=False)[:, 0]
                    + np.linalg.norm(static, axis=1))
        np.testing.assert_allclose(torque_bound(q_active, xi, mass_model, 2.0, FORCE),
                                   expected, rtol=1e-12)


def test_zero_force_leaves_the_reports_criterion_bit_for_bit(rng, params):
    xi = random_designs(rng, 30)[:, None, :]
    points = params.criterion.workspace.points()
    default = point_values(points, xi, params.mass, params.criterion)
    explicit = point_values(points, xi, params.mass, settings_of(
        params, name='torque-bound', aggregate='min', force=(0.0, -0.0), payloads=(50.0,)))
    for name in ('J', 'J_obj', 'J_pen', 'margin'):
        assert np.array_equal(getattr(default, name), getattr(explicit, name), equal_nan=True)


def test_worst_case_equals_a_dense_sampling_of_directions(rng, params):
    xi, points, q_active = random_pairs(rng, params, 8)
    for force, a_nom in (((0.0, 0.0), 1.0), (FORCE, 1.0), ((500.0, 300.0), 5.0)):
        settings = settings_of(params, name=CriterionName.WORST_CASE, force=force, a_nom=a_nom)
        values = point_values(points, xi, params.mass, settings)
        dense = dense_maximum(*dynamics_at(xi, q_active, params.mass, force, a_nom))
        np.testing.assert_allclose(values.J_obj, dense, rtol=1e-9)
        assert np.all(values.J_obj >= dense)


@pytest.mark.parametrize('case', ['hard case', 'isotropic', 'rank one', 'zero matrix',
                                  'zero offset', 'tiny offset'])
def test_worst_direction_in_the_degenerate_cases(rng, case):
    rotation = np.array([[0.6, -0.8], [0.8, 0.6]])
    singular = {'isotropic': (3.0, 3.0), 'rank one': (3.0, 0.0), 'zero matrix': (0.0, 0.0)}
    sigma = singular.get(case, (3.0, 1.0))
    inertia = rotation @ np.diag(sigma) @ rotation.T
    offsets = {
        # s orthogonal to the most amplified direction, too short to pull w away from it.
        'hard case': 0.5 * rotation[:, 1], 'zero offset': np.zeros(2),
        'tiny offset': 1e-12 * rotation[:, 0] + 0.3 * rotation[:, 1]}
    static = offsets.get(case, rng.normal(size=2))
    entries = (*inertia.ravel(), *static)
    expected = dense_maximum(inertia[None], static[None])[0]
    assert np.sqrt(worst_case_norm_sq(*entries)) == pytest.approx(expected, rel=1e-9, abs=1e-15)


def test_worst_case_never_exceeds_the_bound(rng, params):
    xi, points, _ = random_pairs(rng, params, 400)
    for force in ((0.0, 0.0), FORCE, (-800.0, 800.0)):
        bound = point_values(points, xi, params.mass, settings_of(params, force=force))
        worst = point_values(points, xi, params.mass, settings_of(
            params, name=CriterionName.WORST_CASE, force=force))
        assert np.all(worst.J_obj <= bound.J_obj)
        # The triangle inequality is strict wherever the static part is not aligned.
        assert np.mean(worst.J_obj < bound.J_obj) > 0.9


def test_worst_case_equals_the_bound_without_static_torques(rng, params):
    xi, points, q_active = random_pairs(rng, params, 40)
    weightless = replace(params.mass, gravity=0.0)
    bound = point_values(points, xi, weightless, params.criterion)
    worst = point_values(points, xi, weightless, settings_of(
        params, name=CriterionName.WORST_CASE))
    np.testing.assert_allclose(worst.J_obj, bound.J_obj, rtol=1e-12)
    # With gravity, the force F = -J^-T G cancels the static part at one point.
    for k in range(5):
        model = arm(xi[k], params.mass)
        gravity = gravity_torques(*model, q_active[k])
        force = -np.linalg.solve(jacobian(q_active[k], xi[k]).T, gravity)
        values = [point_values(points[k], xi[k], params.mass, settings_of(
            params, name=name, force=tuple(force))).J_obj
            for name in (CriterionName.TORQUE_BOUND, CriterionName.WORST_CASE)]
        assert values[1] == pytest.approx(values[0], rel=1e-9)


def test_worst_case_is_clamped_to_the_bound_it_never_exceeds():
    # Where rounding puts the computed maximum a few ulp above the bound, the bound is returned.
    entries = (np.array([2.0]), np.array([0.0]), np.array([0.0]), np.array([1.0]),
               np.array([0.0]), np.array([0.0]))
    assert worst_case_norm(*entries, np.array([2.0 - 1e-15]))[0] == 2.0 - 1e-15


def test_effort_is_the_worst_squared_torque_norm(rng, params):
    xi, points, q_active = random_pairs(rng, params, 8)
    effort = point_values(points, xi, params.mass, settings_of(
        params, name=CriterionName.EFFORT, force=FORCE))
    worst = point_values(points, xi, params.mass, settings_of(
        params, name=CriterionName.WORST_CASE, force=FORCE))
    np.testing.assert_allclose(effort.J_obj, worst.J_obj ** 2, rtol=1e-12)
    dense = dense_maximum(*dynamics_at(xi, q_active, params.mass, FORCE, 1.0))
    np.testing.assert_allclose(effort.J_obj, dense ** 2, rtol=1e-9)
    assert CriterionName.EFFORT.unit == 'N^2 m^2'


def test_singular_configurations_fail_every_criterion(params):
    # L1 = L2 and a point on the base axis: the wrist at the base, singular there.
    stretched = Design(0.5, 0.5, 0.2, 0.15, 0.0)
    point = np.array([[0.8, 0.0]])
    for name in (CriterionName.TORQUE_BOUND, CriterionName.WORST_CASE, CriterionName.STATIC,
                 CriterionName.EFFORT):
        values = point_values(point, stretched.xi, params.mass, settings_of(params, name=name))
        assert values.reachable[0] and np.isinf(values.J_obj[0]) and values.J[0] == 0.0


# --- the path criteria --------------------------------------------------------------------


@pytest.mark.parametrize('force', [(0.0, 0.0), FORCE])
def test_path_peak_and_rms_are_those_of_the_sampled_trajectory(params, force):
    settings = settings_of(params, name=CriterionName.PATH_PEAK, force=force)
    path = settings.path
    # The trajectory carries the force itself (eq. 44), computed by the dynamics module.
    plan = plan_trajectory(np.array(path.points), path.v_max, path.a_max, force)
    for design in (params.design, GRID_OPTIMUM):
        samples = sample_trajectory(plan, params.with_design(design), path.rate)
        norms = np.linalg.norm(samples.tau_nm, axis=1)
        peak = evaluate_design(design, params.mass, settings)
        assert peak.feasible
        np.testing.assert_allclose(peak.values.J_obj, norms, rtol=1e-12)
        assert peak.tau_max == pytest.approx(samples.peak_tau_norm_nm, rel=1e-12)
        rms = evaluate_design(design, params.mass, replace(settings,
                                                           name=CriterionName.PATH_RMS))
        assert rms.tau_max == pytest.approx(np.sqrt(np.mean(norms ** 2)), rel=1e-12)


def test_path_sites_are_the_trajectory_samples(params):
    settings = settings_of(params, name=CriterionName.PATH_RMS)
    sites = criterion_sites(settings)
    assert sites.on_path and len(sites) == len(sites.times_s) == 476
    assert settings.criterion_aggregate is Aggregate.RMS
    np.testing.assert_allclose(sites.positions[0], settings.path.points[0])
    np.testing.assert_allclose(sites.positions[-1], settings.path.points[-1], atol=1e-12)
    assert not sites.positions.flags.writeable


def test_a_path_criterion_needs_its_samples(params):
    with pytest.raises(ParameterError, match='samples of its path'):
        point_values(params.criterion.workspace.points(), params.design.xi, params.mass,
                     settings_of(params, name=CriterionName.PATH_PEAK))


# --- aggregates, payload sets, joint ranges ---------------------------------------------


def test_mean_and_rms_aggregate_the_cost(rng, params):
    xi = feasible_designs(rng, params, 20)
    costs = point_values(criterion_sites(params.criterion), xi[:, None, :], params.mass,
                         params.criterion)
    total = costs.J_pen + costs.J_obj
    for aggregate, expected in ((Aggregate.MEAN, total.mean(axis=1)),
                                (Aggregate.RMS, np.sqrt((total ** 2).mean(axis=1)))):
        values = min_criterion(xi, params.mass, settings_of(params, aggregate=aggregate))
        np.testing.assert_allclose(values, 1.0 / expected, rtol=1e-14)
    assert np.all(1.0 / total.max(axis=1) <= min_criterion(
        xi, params.mass, settings_of(params, aggregate=Aggregate.MEAN)))


def test_an_unreachable_point_fails_every_aggregate(params):
    short = Design(0.3, 0.3, 0.2, 0.15, 0.0)
    for aggregate in Aggregate:
        assert min_criterion(short.xi[None], params.mass,
                             settings_of(params, aggregate=aggregate))[0] == 0.0


@pytest.mark.parametrize('name', [CriterionName.TORQUE_BOUND, CriterionName.WORST_CASE,
                                  CriterionName.PATH_PEAK])
@pytest.mark.parametrize('aggregate', [Aggregate.MIN, Aggregate.MEAN])
def test_payload_set_is_the_minimum_over_separate_runs(rng, params, name, aggregate):
    xi = feasible_designs(rng, params, 12)
    settings = settings_of(params, name=name, aggregate=aggregate, force=FORCE)
    together = min_criterion(xi, params.mass, replace(settings, payloads=PAYLOADS))
    separate = [min_criterion(xi, replace(params.mass, M=payload), settings)
                for payload in PAYLOADS]
    assert np.array_equal(together, np.minimum.reduce(separate))
    assert np.all(together > 0.0) and np.all(together < separate[0])


def test_a_list_payload_in_the_model_file_is_a_payload_set():
    params = params_from_dict({'mass': {'M': [0, 50, 80]}})
    assert params.criterion.payloads == PAYLOADS
    assert params.mass.M == 80.0
    for bad, match in (([], 'empty'), ([10, -1], 'M\\[1\\]'), ([float('nan')], 'finite')):
        with pytest.raises(ParameterError, match=match):
            params_from_dict({'mass': {'M': bad}})
    with pytest.raises(ParameterError, match='mass.M'):
        params_from_dict({'criterion': {'payloads': [1, 2]}})


def test_joint_range_penalty_of_example_1(params):
    design = params.design
    points = params.criterion.workspace.points()
    q_active = igm(points, design).q_active
    center, half = (1.5, 1.5), (0.6, 0.9)
    ranged = settings_of(params, joint_range=JointRange(center=center, range=half, K_q=1e3))
    plain = point_values(points, design.xi, params.mass, params.criterion)
    values = point_values(points, design.xi, params.mass, ranged)
    excess = np.maximum(0.0, np.abs(q_active - center) - half).sum(axis=1)
    assert np.any(excess > 0.0) and np.any(excess == 0.0)
    np.testing.assert_allclose(values.J_pen, plain.J_pen + 1e3 * excess, rtol=1e-14)
    assert not evaluate_design(design, params.mass, ranged).feasible
    wide = settings_of(params, joint_range={'center': [0, 1.5], 'range': [3.2, 1.6]})
    assert evaluate_design(design, params.mass, wide).summary == evaluate_design(
        design, params.mass, params.criterion).summary


# --- bad settings -------------------------------------------------------------------------


@pytest.mark.parametrize('changes, match', [
    ({'name': 'bogus'}, 'criterion must be one of'),
    ({'aggregate': 'median'}, 'aggregate must be one of'),
    ({'name': 'path-rms', 'aggregate': 'mean'}, 'takes no aggregate'),
    ({'force': (float('nan'), 0.0)}, 'finite'),
    ({'force': (float('inf'), 0.0)}, 'finite'),
    ({'force': (0.0, 1e13)}, r'force\[1\] must lie in'),
    ({'force': (1.0,)}, '2 numbers'),
    ({'payloads': (50.0, -1.0)}, r'M\[1\] must lie in'),
    ({'payloads': tuple(range(17))}, 'more than 16'),
    ({'joint_range': {'center': [0, 0], 'range': [0, 1]}}, 'must be positive'),
    ({'joint_range': {'centre': [0, 0]}}, 'unknown key'),
    ({'name': 'path-peak', 'path': PathSpec(points=((-0.85, 0.25), (-1.2, 0.25)))},
     'leaves the workspace: point 2'),
])
def test_bad_criterion_settings_are_refused(params, changes, match):
    with pytest.raises(ParameterError, match=match):
        settings_of(params, **changes)


def test_bad_paths_are_refused():
    with pytest.raises(ParameterError, match='v_max'):
        PathSpec(v_max=0.0)
    with pytest.raises(ValueError, match='same point'):
        PathSpec(points=((-0.5, 0.3), (-0.5, 0.3), (-0.4, 0.3)))
    with pytest.raises(ValueError, match='at least 2'):
        PathSpec(points=((-0.5, 0.3),))
    # A path outside the workspace is only refused where a path criterion uses it.
    outside = PathSpec(points=((-0.5, 0.3), (-1.5, 0.3)))
    assert CriterionSettings(path=outside).name is CriterionName.TORQUE_BOUND


def test_the_reports_figures_show_the_reports_criterion_by_default(params):
    settings, measure = map_settings(params.criterion)
    assert settings is params.criterion and measure == 'torque bound J_obj'
    # A path criterion has no workspace grid: its maps show the torque bound, with its force.
    path = settings_of(params, name=CriterionName.PATH_PEAK, force=FORCE)
    shown, measure = map_settings(path)
    assert shown.name is CriterionName.TORQUE_BOUND and shown.force == FORCE
    assert measure == 'torque bound J_obj'
    assert map_settings(settings_of(params, name=CriterionName.STATIC))[1] == 'static J_obj'
