"""The demo trajectory: its speed profile, the joint motion and torques along it, its errors."""

import csv
from dataclasses import replace
import json
import re

from conftest import arm, run_cli as run
import numpy as np
import pytest

from manip_design.errors import AngleLimitError, InputError, ParameterError, UnreachableError
from manip_design.model import dynamics
from manip_design.model.kinematics import dgm, passive_joints
from manip_design.model.params import Design, load_params
from manip_design.motion.planning import checked_trajectory, path_check_points
from manip_design.motion.trajectory import (
    load_trajectory_config, path_state, plan_trajectory, sample_times, sample_trajectory,
    segment_profile, trajectory_at, TrajectoryConfig)

GRID_OPTIMUM_XI = [0.62, 0.46, 0.28, 0.15, -0.1]
V_MAX = 0.25
A_MAX = 1.0
# Limits checked in double precision: a few ulps of the limit.
LIMIT_SLACK = 1e-12
# Positions at rest points and sums of durations: exact up to rounding.
TIGHT = 1e-12
# Central differences with step H_S: O(H_S^2) times the third derivative, which for the
# joints is at most a few hundred rad/s^3 here.
H_S = 1e-5
FD_ATOL = 1e-6


@pytest.fixture(scope='module')
def config():
    return load_trajectory_config()


@pytest.fixture(scope='module')
def plan(config):
    return config.plan()


def designs(report_params):
    """The nominal design and the grid optimum, as ModelParams."""
    return {'nominal': report_params,
            'grid optimum': report_params.with_design(Design.from_xi(GRID_OPTIMUM_XI))}


def smooth_times(plan, count, rng, clearance_s):
    """Return `count` random times at least `clearance_s` away from every phase switch."""
    switches = []
    for segment in plan.segments:
        switches += [segment.t_start_s, segment.t_start_s + segment.t_accel_s,
                     segment.t_end_s - segment.t_accel_s, segment.t_end_s]
    times = rng.uniform(clearance_s, plan.duration_s - clearance_s, 20 * count)
    far = np.min(np.abs(times[:, None] - np.array(switches)[None, :]), axis=1) > clearance_s
    return times[far][:count]


def test_segment_timing_is_the_analytic_one(plan):
    lengths = np.linalg.norm(np.diff(plan.points, axis=0), axis=1)
    full_speed = lengths >= V_MAX ** 2 / A_MAX
    # Trapezoid: L / v + v / a; triangle: 2 sqrt(L / a).
    expected = np.where(full_speed, lengths / V_MAX + V_MAX / A_MAX, 2 * np.sqrt(lengths / A_MAX))
    np.testing.assert_allclose(plan.segment_durations_s, expected, rtol=0, atol=TIGHT)
    np.testing.assert_allclose(plan.duration_s, expected.sum(), rtol=0, atol=TIGHT)
    np.testing.assert_allclose(plan.stop_times_s, np.concatenate([[0], np.cumsum(expected)]),
                               rtol=0, atol=TIGHT)
    # The defaults exercise both shapes of the profile.
    assert [segment.triangular for segment in plan.segments] == list(~full_speed)
    assert full_speed.any() and not full_speed.all()


def test_profile_stays_within_the_limits_and_reaches_them(plan):
    _, _, xd_ee, xdd_ee = path_state(plan, np.linspace(0.0, plan.duration_s, 20001))
    speed, accel = np.linalg.norm(xd_ee, axis=1), np.linalg.norm(xdd_ee, axis=1)
    assert speed.max() <= V_MAX * (1 + LIMIT_SLACK)
    assert accel.max() <= A_MAX * (1 + LIMIT_SLACK)
    assert speed.max() > V_MAX * (1 - 1e-6)
    short = next(segment for segment in plan.segments if segment.triangular)
    assert short.v_peak_mps == pytest.approx(np.sqrt(A_MAX * short.length_m), rel=1e-14)
    assert short.v_peak_mps < V_MAX


def test_path_is_continuous_and_stops_at_every_point(plan):
    index, x_ee, xd_ee, _ = path_state(plan, plan.stop_times_s)
    np.testing.assert_allclose(x_ee, plan.points, rtol=0, atol=TIGHT)
    np.testing.assert_allclose(xd_ee, 0.0, rtol=0, atol=TIGHT)
    # Just before and after each stop the end effector is within v dt of the point.
    inner = plan.stop_times_s[1:-1]
    for offset in (-1e-7, 1e-7):
        _, near, _, _ = path_state(plan, inner + offset)
        assert np.max(np.linalg.norm(near - plan.points[1:-1], axis=1)) < 1e-12
    times = np.linspace(0.0, plan.duration_s, 50001)
    _, x_ee, _, _ = path_state(plan, times)
    steps = np.linalg.norm(np.diff(x_ee, axis=0), axis=1)
    assert steps.max() <= V_MAX * (times[1] - times[0]) * (1 + 1e-9)


def test_velocity_and_acceleration_are_derivatives_of_the_position(plan, rng):
    times = smooth_times(plan, 200, rng, 2 * H_S)
    _, x_ee, xd_ee, xdd_ee = path_state(plan, times)
    _, after, xd_after, _ = path_state(plan, times + H_S)
    _, before, xd_before, _ = path_state(plan, times - H_S)
    np.testing.assert_allclose((after - before) / (2 * H_S), xd_ee, rtol=0, atol=1e-9)
    np.testing.assert_allclose((xd_after - xd_before) / (2 * H_S), xdd_ee, rtol=0, atol=1e-9)


def test_segments_are_straight(plan, rng):
    index, x_ee, xd_ee, _ = path_state(plan, rng.uniform(0, plan.duration_s, 300))
    starts, ends = plan.points[index], plan.points[index + 1]
    chord, offset = ends - starts, x_ee - starts
    cross = chord[:, 0] * offset[:, 1] - chord[:, 1] * offset[:, 0]
    np.testing.assert_allclose(cross, 0.0, rtol=0, atol=TIGHT)
    cross_v = chord[:, 0] * xd_ee[:, 1] - chord[:, 1] * xd_ee[:, 0]
    np.testing.assert_allclose(cross_v, 0.0, rtol=0, atol=TIGHT)


@pytest.mark.parametrize('name', ['nominal', 'grid optimum'])
def test_joint_motion_agrees_with_finite_differences(plan, report_params, rng, name):
    params = designs(report_params)[name]
    times = smooth_times(plan, 100, rng, 2 * H_S)
    now = trajectory_at(plan, times, params)
    after = trajectory_at(plan, times + H_S, params)
    before = trajectory_at(plan, times - H_S, params)
    np.testing.assert_allclose(dgm(now.q_active, params.design), now.x_ee, rtol=0, atol=TIGHT)
    np.testing.assert_allclose((after.q_active - before.q_active) / (2 * H_S), now.qd_active,
                               rtol=0, atol=FD_ATOL)
    np.testing.assert_allclose((after.qd_active - before.qd_active) / (2 * H_S),
                               now.qdd_active, rtol=0, atol=FD_ATOL)
    np.testing.assert_allclose(now.q_passive, passive_joints(now.q_active, params.design),
                               rtol=0, atol=TIGHT)


@pytest.mark.parametrize('name', ['nominal', 'grid optimum'])
def test_torques_are_the_inverse_dynamics_and_balance_the_power(plan, report_params, rng, name):
    params = designs(report_params)[name]
    samples = sample_trajectory(plan, params, 250.0)
    expected = dynamics.inverse_dynamics(*arm(params.design, params.mass), samples.q_active,
                                         samples.qd_active, samples.qdd_active)
    np.testing.assert_allclose(samples.tau_nm, expected, rtol=0, atol=1e-9)
    # Independently of the torque formula: the actuators' power is the rate of change of the
    # arm's energy, d/dt (T + V) = tau . qd.
    times = smooth_times(plan, 100, rng, 2 * H_S)
    now = trajectory_at(plan, times, params)

    def energy(run):
        closed_form = arm(params.design, params.mass)
        return (dynamics.kinetic_energy(*closed_form, run.q_active, run.qd_active)
                + dynamics.potential_energy(*closed_form, run.q_active))

    rate = (energy(trajectory_at(plan, times + H_S, params))
            - energy(trajectory_at(plan, times - H_S, params))) / (2 * H_S)
    power = np.sum(now.tau_nm * now.qd_active, axis=1)
    np.testing.assert_allclose(rate, power, rtol=0, atol=1e-4)
    assert np.max(np.abs(power)) > 10.0  # the check is not vacuous
    np.testing.assert_allclose(samples.peak_tau_nm, np.max(np.abs(expected), axis=0))
    assert samples.peak_tau_norm_nm == pytest.approx(np.max(np.linalg.norm(expected, axis=1)))


def test_default_path_suits_both_designs(config, plan, report_params):
    workspace = report_params.criterion.workspace
    assert len(plan.points) == 4
    assert np.all(plan.points >= workspace.lower_left)
    assert np.all(plan.points <= workspace.upper_right)
    for params in designs(report_params).values():
        samples = sample_trajectory(plan, params, config.rate_hz)
        assert np.min(samples.angle_margin) > 0.0
    # Horizontal and vertical moves, like a pallet loader.
    chords = np.diff(plan.points, axis=0)
    assert np.any(chords[:, 0] == 0.0) and np.any(chords[:, 1] == 0.0)


def test_samples_are_uniform_and_end_at_rest(plan, report_params):
    rate = 100.0
    samples = sample_trajectory(plan, report_params, rate)
    steps = np.diff(samples.t_s)
    assert samples.t_s[0] == 0.0 and samples.t_s[-1] == plan.duration_s
    np.testing.assert_allclose(steps[:-1], 1.0 / rate, rtol=1e-9)
    assert 0.0 < steps[-1] <= 1.0 / rate
    np.testing.assert_allclose(samples.x_ee[-1], plan.points[-1], rtol=0, atol=TIGHT)
    np.testing.assert_allclose(samples.qd_active[[0, -1]], 0.0, rtol=0, atol=1e-12)
    # A rate whose grid lands on the end does not repeat it.
    exact = plan_trajectory([[-0.5, 0.4], [-0.5, 0.65]], V_MAX, A_MAX)  # 1.25 s
    assert len(sample_times(exact, 4.0)) == 6


@pytest.mark.parametrize('points, message', [
    ([[-0.5, 0.4]], 'at least 2 points'),
    ([[-0.5, 0.4], [-0.5, 0.4], [-0.3, 0.4]], 'points 1 and 2 are the same'),
    ([[-0.5, 0.4], [-0.3, 0.4], [-0.3, 0.4]], 'points 2 and 3 are the same'),
    ([-0.5, 0.4, -0.3], r'shape \(\.\.\., 2\)'),
    ([[-0.5, np.nan], [-0.3, 0.4]], 'finite'),
])
def test_bad_points_raise_input_error(points, message):
    with pytest.raises(InputError, match=message):
        plan_trajectory(points, V_MAX, A_MAX)


@pytest.mark.parametrize('v_max, a_max, name', [
    (0.0, A_MAX, 'v_max'), (-0.1, A_MAX, 'v_max'), (np.inf, A_MAX, 'v_max'),
    (V_MAX, 0.0, 'a_max'), (V_MAX, np.nan, 'a_max'), (V_MAX, 'fast', 'a_max'),
])
def test_bad_limits_raise_parameter_error(v_max, a_max, name):
    with pytest.raises(ParameterError, match=name):
        plan_trajectory([[-0.5, 0.4], [-0.3, 0.4]], v_max, a_max)


@pytest.mark.parametrize('rate', [0.0, -100.0, np.nan])
def test_bad_rate_raises_parameter_error(plan, report_params, rate):
    with pytest.raises(ParameterError, match='rate'):
        sample_trajectory(plan, report_params, rate)
    with pytest.raises(ParameterError, match='rate'):
        TrajectoryConfig(points=plan.points, rate_hz=rate)


def test_unreachable_point_is_named(report_params):
    plan = plan_trajectory([[-0.5, 0.4], [-0.6, 0.5], [-1.5, 0.5]], V_MAX, A_MAX)
    with pytest.raises(UnreachableError, match=r'point 3 of the path, \[-1.5, 0.5\]'):
        sample_trajectory(plan, report_params, 50.0)


def test_segment_leaving_the_reach_is_named(report_params):
    # Both ends are reachable; the wrist passes within |L1 - L2| of the base on the way.
    plan = plan_trajectory([[-0.9, 0.05], [0.7, 0.05]], V_MAX, A_MAX)
    with pytest.raises(UnreachableError, match='segment 1 of the path leaves the reach'):
        sample_trajectory(plan, report_params, 50.0)


def test_times_outside_the_plan_are_refused(plan, report_params):
    with pytest.raises(InputError, match='outside the plan'):
        path_state(plan, [0.0, plan.duration_s + 1e-6])
    with pytest.raises(InputError, match='outside the plan'):
        trajectory_at(plan, [-1e-6], report_params)
    with pytest.raises(InputError, match='no length'):
        segment_profile([0.1, 0.2], [0.1, 0.2], V_MAX, A_MAX)


def test_config_overrides_and_errors(tmp_path, config):
    override = tmp_path / 'fast.yaml'
    override.write_text('v_max: 0.5\nrate: 20\n', encoding='utf-8')
    fast = load_trajectory_config(override)
    assert (fast.v_max_mps, fast.rate_hz, fast.a_max_mps2) == (0.5, 20.0, config.a_max_mps2)
    np.testing.assert_array_equal(fast.points, config.points)
    assert fast.plan().duration_s < config.plan().duration_s
    unknown = tmp_path / 'unknown.yaml'
    unknown.write_text('vmax: 0.5\n', encoding='utf-8')
    with pytest.raises(ParameterError, match='unknown key'):
        load_trajectory_config(unknown)
    with pytest.raises(ParameterError, match='cannot read'):
        load_trajectory_config(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a_max: -1\n', encoding='utf-8')
    with pytest.raises(ParameterError, match='a_max'):
        load_trajectory_config(bad)


def test_cli_json_matches_the_core(capsys, report_params, config, plan):
    code, out, err = run(capsys, 'trajectory', '--json', '--rate', 50, '--xi',
                         *GRID_OPTIMUM_XI)
    assert (code, err) == (0, '')
    answer = json.loads(out)
    samples = sample_trajectory(plan, designs(report_params)['grid optimum'], 50.0)
    assert answer['duration'] == pytest.approx(plan.duration_s, abs=TIGHT)
    np.testing.assert_allclose(answer['peak_tau'], samples.peak_tau_nm, rtol=1e-13)
    assert answer['peak_tau_norm'] == pytest.approx(samples.peak_tau_norm_nm, rel=1e-13)
    assert len(answer['samples']) == len(samples.t_s)
    for key, values in (('t', samples.t_s), ('x', samples.x_ee[:, 0]),
                        ('y', samples.x_ee[:, 1]), ('q', samples.q_active),
                        ('qd', samples.qd_active), ('qdd', samples.qdd_active),
                        ('tau', samples.tau_nm)):
        np.testing.assert_allclose([sample[key] for sample in answer['samples']], values,
                                   rtol=1e-13, atol=1e-13)


def test_cli_points_and_csv(capsys, tmp_path, report_params):
    target = tmp_path / 'samples.csv'
    code, out, err = run(capsys, 'trajectory', '--points', -0.8, 0.3, -0.4, 0.3, '--vmax', 0.2,
                         '--amax', 0.5, '--rate', 20, '--csv', target)
    assert (code, err) == (0, '')
    assert 'trapezoidal' in out and 'peak |tau1|' in out
    with open(target, encoding='utf-8', newline='') as stream:
        rows = list(csv.DictReader(stream))
    plan = plan_trajectory([[-0.8, 0.3], [-0.4, 0.3]], 0.2, 0.5)
    samples = sample_trajectory(plan, report_params, 20.0)
    assert len(rows) == len(samples.t_s)
    np.testing.assert_array_equal([float(row['tau2']) for row in rows], samples.tau_nm[:, 1])
    np.testing.assert_array_equal([float(row['qdd1']) for row in rows],
                                  samples.qdd_active[:, 0])


@pytest.mark.parametrize('argv, message', [
    (['--points', -0.5, 0.4, -0.3], 'pairs'),
    (['--points', -0.5, 0.4], 'at least 2 points'),
    (['--points', -0.5, 0.4, -0.5, 0.4], 'same point'),
    (['--points', -0.5, 0.4, -2.0, 0.0], 'point 2 of the path'),
    (['--vmax', 0], 'v_max'),
    (['--amax', -1], 'a_max'),
    (['--rate', 0], 'rate'),
    (['--rate', 'nan'], 'not a finite number'),
    (['--json', '--csv', 'x.csv'], 'not allowed with'),
])
def test_cli_errors_exit_2_with_one_line(capsys, argv, message):
    code, out, err = run(capsys, 'trajectory', *argv)
    assert code == 2 and out == ''
    assert message in err and err.count('\n') == 1


# --- the end-effector force along the path --------------------------------------------------

PER_SEGMENT_FORCES = [[0.0, -200.0], [50.0, 0.0], [-30.0, 120.0]]


def test_without_a_force_the_torques_are_exactly_the_unloaded_ones(plan, report_params):
    samples = sample_trajectory(plan, report_params, 50.0)
    np.testing.assert_array_equal(plan.forces_n, np.zeros((3, 2)))
    np.testing.assert_array_equal(samples.f_ee_n, np.zeros_like(samples.x_ee))
    np.testing.assert_array_equal(samples.tau_nm, dynamics.inverse_dynamics(
        *arm(report_params.design, report_params.mass), samples.q_active, samples.qd_active,
        samples.qdd_active))


@pytest.mark.parametrize('force', [[0.0, -200.0], PER_SEGMENT_FORCES])
def test_the_force_adds_its_torques_and_its_power(plan, report_params, rng, force):
    loaded = plan_trajectory(plan.points, plan.v_max_mps, plan.a_max_mps2, force)
    forces = np.broadcast_to(force, (3, 2))
    np.testing.assert_array_equal(loaded.forces_n, forces)
    samples = sample_trajectory(loaded, report_params, 50.0)
    # Each sample carries its segment's force; where two segments meet, the next one's.
    np.testing.assert_array_equal(samples.f_ee_n, forces[samples.segment_index])
    at_stops = trajectory_at(loaded, loaded.stop_times_s, report_params)
    np.testing.assert_array_equal(at_stops.f_ee_n, forces[[0, 1, 2, 2]])
    model, data = arm(report_params.design, report_params.mass)
    expected = dynamics.inverse_dynamics(model, data, samples.q_active, samples.qd_active,
                                         samples.qdd_active, samples.f_ee_n)
    np.testing.assert_array_equal(samples.tau_nm, expected)
    unloaded = sample_trajectory(plan, report_params, 50.0)
    assert np.max(np.abs(samples.tau_nm - unloaded.tau_nm)) > 10.0
    # Independently of J_man: the actuators' power goes into the arm's energy and into the
    # work the end effector does on its surroundings, tau . qd = d(T + V)/dt + F . xd.
    times = smooth_times(loaded, 100, rng, 2 * H_S)
    now = trajectory_at(loaded, times, report_params)

    def energy(run):
        return (dynamics.kinetic_energy(model, data, run.q_active, run.qd_active)
                + dynamics.potential_energy(model, data, run.q_active))

    rate = (energy(trajectory_at(loaded, times + H_S, report_params))
            - energy(trajectory_at(loaded, times - H_S, report_params))) / (2 * H_S)
    power = np.sum(now.tau_nm * now.qd_active, axis=1)
    np.testing.assert_allclose(power, rate + np.sum(now.f_ee_n * now.xd_ee, axis=1), rtol=0,
                               atol=1e-4)
    assert np.max(np.abs(np.sum(now.f_ee_n * now.xd_ee, axis=1))) > 5.0


@pytest.mark.parametrize('force, message', [
    ([[0.0, 1.0], [2.0, 3.0]], r'one per segment \(3\), got shape \(2, 2\)'),
    ([0.0, np.nan], 'force must be finite'),
    ([0.0, 1e13], r'force must lie in \[-1e\+12, 1e\+12\] N'),
    ([1.0, 2.0, 3.0], r'force must have shape \(\.\.\., 2\)'),
    ([[[1.0, 2.0]] * 3] * 2, 'force must be one'),
])
def test_bad_forces_are_refused(plan, force, message):
    with pytest.raises(InputError, match=message):
        plan_trajectory(plan.points, V_MAX, A_MAX, force)
    with pytest.raises(InputError, match=message):
        TrajectoryConfig(points=plan.points, force_n=force)


def test_the_force_from_the_config(tmp_path, config, report_params):
    assert config.force_n.tolist() == [0.0, 0.0]
    path = tmp_path / 'press.yaml'
    path.write_text('force: [[0, -200], [50, 0], [-30, 120]]\n', encoding='utf-8')
    loaded = load_trajectory_config(path)
    np.testing.assert_array_equal(loaded.plan().forces_n, PER_SEGMENT_FORCES)
    path.write_text('force: [0, -200, 5]\n', encoding='utf-8')
    with pytest.raises(InputError, match='force'):
        load_trajectory_config(path)
    # Two points and the packaged force: one segment, one constant force.
    constant = TrajectoryConfig(points=[[-0.5, 0.4], [-0.3, 0.4]])
    assert constant.plan().forces_n.tolist() == [[0.0, 0.0]]


def test_cli_force_reaches_the_samples(capsys, tmp_path, report_params, plan):
    target = tmp_path / 'samples.csv'
    code, out, err = run(capsys, 'trajectory', '--rate', 20, '--force',
                         *np.ravel(PER_SEGMENT_FORCES), '--csv', target)
    assert (code, err) == (0, '')
    assert '[-30.0 120.0]' in out
    loaded = plan_trajectory(plan.points, plan.v_max_mps, plan.a_max_mps2, PER_SEGMENT_FORCES)
    samples = sample_trajectory(loaded, report_params, 20.0)
    with open(target, encoding='utf-8', newline='') as stream:
        rows = list(csv.DictReader(stream))
    np.testing.assert_array_equal([[float(row['fx']), float(row['fy'])] for row in rows],
                                  samples.f_ee_n)
    np.testing.assert_array_equal([float(row['tau1']) for row in rows], samples.tau_nm[:, 0])
    code, out, err = run(capsys, 'trajectory', '--rate', 20, '--force', 0, -200, '--json')
    assert (code, err) == (0, '')
    answer = json.loads(out)
    assert answer['segment_forces'] == [[0.0, -200.0]] * 3
    constant = sample_trajectory(plan_trajectory(plan.points, plan.v_max_mps,
                                                 plan.a_max_mps2, [0.0, -200.0]),
                                 report_params, 20.0)
    np.testing.assert_allclose([sample['tau'] for sample in answer['samples']],
                               constant.tau_nm, rtol=1e-13)
    assert answer['peak_tau_norm'] == pytest.approx(constant.peak_tau_norm_nm, rel=1e-13)


@pytest.mark.parametrize('argv, message', [
    (['--force', 0, -200, 5], 'pairs FX FY'),
    (['--force', 0, -200, 5, 6], r'one per segment \(3\)'),
    (['--force', 'nan', 0], 'not a finite number'),
    (['--force', 1e13, 0], 'force must lie in'),
    (['--points', -0.5, 0.4, -0.3, 0.4, '--force', 0, 1, 2, 3], r'one per segment \(1\)'),
])
def test_cli_force_errors_exit_2_with_one_line(capsys, argv, message):
    code, out, err = run(capsys, 'trajectory', *argv)
    assert code == 2 and out == ''
    assert re.search(message, err) and err.count('\n') == 1


def test_a_path_is_checked_between_its_samples():
    # At 1 Hz the demo path of this design passed with margin 0.009 at the samples; between
    # them it leaves the angle limits by 0.26 (at 1000 Hz it was refused).
    params = load_params()
    design = Design(L1=0.6, L2=0.45, L3=0.42, l=0.15, alpha=-1.0)
    plan = load_trajectory_config(None).plan()
    for rate_hz in (1.0, 1000.0):
        with pytest.raises(AngleLimitError, match='segment 1') as error:
            checked_trajectory(plan, replace(params, design=design), rate_hz)
        assert error.value.segment == 1
    points, segments = path_check_points(plan)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)[np.diff(segments) == 0]
    assert steps.max() <= 1e-3 + 1e-12
    # The nominal design follows the demo path at any rate.
    checked_trajectory(plan, params, 1.0)
