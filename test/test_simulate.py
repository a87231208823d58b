"""Forward simulation: energy conservation; the DDM against Pinocchio's constrained dynamics."""

import csv
import json
import re

from conftest import arm, random_configurations, random_designs, run_cli as run
import numpy as np
import pinocchio as pin
import pytest

from manip_design.errors import ConvergenceError, InputError, ParameterError
from manip_design.model import chain_dynamics, dynamics
from manip_design.model.kinematics import CHAIN_JACOBIAN, dgm, jacobian, passive_joints
from manip_design.model.mass_properties import link_inertias
from manip_design.model.params import Design, InertiaReading, MassModel
from manip_design.model.simulate import (
    energy_balance, MAX_SAMPLES, MAX_STEP_S, MAX_STEPS, simulate, total_energy)

FALL_DURATION = 2.0  # s, about two swings of the unactuated arm
# With rtol = 1e-11 per step over a few hundred steps the integrator's energy error is
# ~4e-11 of the swing of potential energy (the README's claim: within 1e-10); any model
# error (a wrong Coriolis sign, a mass missing from B) breaks conservation at the 1e-3 level.
ENERGY_TOLERANCE = 1e-10
GAMMA_MIN = np.radians(15.0)
# The constrained solver and the closed form differ by rounding only (~3e-13 measured; the
# README's claim: within 1e-12).
ACCELERATION_TOLERANCE = 1e-12
PROXIMAL_ACCURACY = 1e-13
# Regularisation of the proximal solver; it makes the Delassus matrix invertible although
# the z rows of the planar point constraints are redundant.
PROXIMAL_MU = 1e-8
PROXIMAL_ITERATIONS = 50


def energy_swing(design, mass_model, trajectory):
    potential = dynamics.potential_energy(*arm(design, mass_model), trajectory.q_active)
    return potential.max() - potential.min()


@pytest.mark.parametrize('q0', [[0.3, 1.5], [2.0, 0.8], [-0.4, 2.4]])
@pytest.mark.parametrize('reading', list(InertiaReading))
def test_unactuated_fall_keeps_its_energy(q0, reading):
    design, mass_model = Design(), MassModel(inertia=reading)
    trajectory = simulate(design, mass_model, q0, [0.0, 0.0], FALL_DURATION)
    assert trajectory.t[0] == 0.0 and trajectory.t[-1] == FALL_DURATION
    assert not trajectory.cancelled
    energy = total_energy(design, mass_model, trajectory.q_active, trajectory.qd_active)
    swing = energy_swing(design, mass_model, trajectory)
    assert swing > 100.0  # J: the arm really falls and swings
    assert np.max(np.abs(energy - energy[0])) < ENERGY_TOLERANCE * swing


def test_constant_torque_does_work_tau_dot_dq(rng):
    design, mass_model = Design.from_xi(random_designs(rng, 1)[0]), MassModel()
    tau = np.array([150.0, -40.0])
    trajectory = simulate(design, mass_model, [1.0, 1.0], [0.5, -0.5], FALL_DURATION, tau)
    energy = total_energy(design, mass_model, trajectory.q_active, trajectory.qd_active)
    work = (trajectory.q_active - trajectory.q_active[0]) @ tau
    swing = energy_swing(design, mass_model, trajectory)
    assert np.max(np.abs(energy - energy[0] - work)) < ENERGY_TOLERANCE * swing


@pytest.mark.parametrize('tau', [None, [150.0, -40.0]])
@pytest.mark.parametrize('force', [[0.0, -200.0], [300.0, 150.0]])
def test_with_a_force_the_energy_balance_closes(rng, tau, force):
    # T + V changes by the work of the torques, tau . dq, and of the reaction -F, -F . dX.
    design, mass_model = Design.from_xi(random_designs(rng, 1)[0]), MassModel()
    trajectory = simulate(design, mass_model, [1.0, 1.0], [0.5, -0.5], FALL_DURATION, tau,
                          force)
    balance = energy_balance(design, mass_model, trajectory, tau, force)
    assert balance.relative_residual < ENERGY_TOLERANCE
    assert np.max(np.abs(balance.work_force_j)) > 50.0  # J: the force does real work
    energy = total_energy(design, mass_model, trajectory.q_active, trajectory.qd_active)
    x_ee = dgm(trajectory.q_active, design)
    work = (trajectory.q_active - trajectory.q_active[0]) @ (tau or np.zeros(2))
    np.testing.assert_allclose(balance.residual_j,
                               energy - energy[0] - work + (x_ee - x_ee[0]) @ force,
                               rtol=0, atol=1e-9)
    # Ignoring the force's work, the balance is far from closed: the check is not vacuous.
    unloaded = energy_balance(design, mass_model, trajectory, tau)
    assert unloaded.relative_residual > 1e-3


def test_the_torque_that_balances_gravity_and_the_force_holds_the_arm_still():
    design, mass_model = Design(), MassModel()
    q0, force = np.array([1.2, 1.4]), np.array([80.0, -250.0])

    def hold(t, q_active, qd_active):
        return (dynamics.gravity_torques(*arm(design, mass_model), q_active)
                + jacobian(q_active, design).T @ force)

    held = simulate(design, mass_model, q0, [0.0, 0.0], 1.0, hold, force)
    np.testing.assert_allclose(held.q_active, np.broadcast_to(q0, held.q_active.shape),
                               atol=1e-9)
    pushed = simulate(design, mass_model, q0, [0.0, 0.0], 1.0, hold)
    assert np.max(np.abs(pushed.q_active - q0)) > 0.1


def test_the_energy_balance_needs_constant_torques():
    trajectory = simulate(Design(), MassModel(), [0.3, 1.5], [0.0, 0.0], 0.1)
    with pytest.raises(InputError, match='constant torques'):
        energy_balance(Design(), MassModel(), trajectory, lambda t, q, qd: np.zeros(2))
    with pytest.raises(InputError, match='torque'):
        energy_balance(Design(), MassModel(), trajectory, [1.0])


def test_gravity_compensation_holds_the_arm_still():
    design, mass_model = Design(), MassModel()
    q0 = np.array([1.2, 1.4])

    def hold(t, q_active, qd_active):
        return dynamics.gravity_torques(*arm(design, mass_model), q_active)

    trajectory = simulate(design, mass_model, q0, [0.0, 0.0], 1.0, hold)
    np.testing.assert_allclose(trajectory.q_active, np.broadcast_to(q0, trajectory.q_active.shape),
                               atol=1e-9)


def test_samples_follow_the_dense_output():
    design, mass_model = Design(), MassModel()
    steps = simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0)
    samples = simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0,
                       t_eval=np.linspace(0.0, 1.0, 11))
    np.testing.assert_array_equal(samples.t, np.linspace(0.0, 1.0, 11))
    np.testing.assert_array_equal(samples.q_active[0], [0.3, 1.5])
    np.testing.assert_allclose(samples.q_active[-1], steps.q_active[-1], atol=1e-12)
    np.testing.assert_allclose(samples.qd_active[-1], steps.qd_active[-1], atol=1e-12)


def test_progress_is_reported_and_a_stop_honoured():
    reports = []

    def stop_after_five():
        return len(reports) >= 5

    trajectory = simulate(Design(), MassModel(), [0.3, 1.5], [0.0, 0.0], FALL_DURATION,
                          on_progress=lambda t, total: reports.append((t, total)),
                          should_stop=stop_after_five)
    assert trajectory.cancelled
    assert len(trajectory.t) == 6  # the start and five steps
    times = [t for t, _ in reports]
    assert times == sorted(times) and times[-1] < FALL_DURATION
    assert all(total == FALL_DURATION for _, total in reports)
    np.testing.assert_array_equal(trajectory.t[1:], times)


@pytest.mark.parametrize('duration', [0.0, -1.0, np.nan, np.inf, 'long'])
def test_simulate_refuses_a_bad_duration(duration):
    with pytest.raises(ParameterError, match='duration'):
        simulate(Design(), MassModel(), [0.3, 1.5], [0.0, 0.0], duration)


def test_simulate_refuses_bad_states_torques_and_samples():
    design, mass_model = Design(), MassModel()
    with pytest.raises(InputError, match='q0'):
        simulate(design, mass_model, [0.3, 1.5, 0.0], [0.0, 0.0], 1.0)
    with pytest.raises(InputError, match='torque'):
        simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0, torque=[1.0])
    with pytest.raises(InputError, match='torque must be finite'):
        simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0,
                 torque=lambda t, q, qd: np.array([np.nan, 0.0]))
    with pytest.raises(InputError, match='t_eval'):
        simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0, t_eval=[0.5, 0.2])
    with pytest.raises(InputError, match='t_eval'):
        simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0, t_eval=[0.5, 2.0])


def test_simulate_bounds_its_work_and_refuses_bad_forces():
    design, mass_model = Design(), MassModel()
    # 2 s fit in 20 steps of at most 0.1 s; the fall needs about 145.
    with pytest.raises(ConvergenceError, match='more than 20 steps'):
        simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], FALL_DURATION, max_steps=20)
    for steps in (0, MAX_STEPS + 1, 2.5, 'many'):
        with pytest.raises(ParameterError, match='max_steps'):
            simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0, max_steps=steps)
    with pytest.raises(InputError, match=f'more than {MAX_SAMPLES}'):
        simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0,
                 t_eval=np.linspace(0.0, 1.0, MAX_SAMPLES + 1))
    for force in ([np.nan, 0.0], [0.0, 1e13], [1.0], [[1.0, 2.0]] * 2):
        with pytest.raises(InputError, match='f_ee_n'):
            simulate(design, mass_model, [0.3, 1.5], [0.0, 0.0], 1.0, f_ee_n=force)


# The 2 s fall from [0.3 1.5] rad at rest, as the integrator ran it before its hot path
# skipped the per-evaluation checks and called LAPACK's gesv directly: the same arithmetic,
# so the same state to rounding.
FALL_END_STATE = [-1.398838109791141, -6.575600521725997, -2.1120921621584676,
                  17.710910254343027]


def test_the_fast_ddm_path_keeps_the_fall_where_it_was(report_params):
    fall = simulate(report_params.design, report_params.mass, [0.3, 1.5], [0.0, 0.0],
                    FALL_DURATION, t_eval=np.linspace(0.0, FALL_DURATION, 21))
    end = np.concatenate([fall.q_active[-1], fall.qd_active[-1]])
    np.testing.assert_allclose(end, FALL_END_STATE, rtol=1e-12, atol=1e-12)


def test_the_integrators_ddm_is_the_checked_ddm(rng, report_params):
    models = chain_dynamics.build_model(report_params.design, report_params.mass)
    data = chain_dynamics.create_data(models)
    for _ in range(20):
        q, qd, tau = rng.uniform(-3.0, 3.0, (3, 2)) * [[1.0], [1.0], [300.0]]
        force = rng.uniform(-500.0, 500.0, 2)
        reference = np.linalg.solve(
            chain_dynamics.mass_matrix(models, data, q),
            tau - chain_dynamics.inverse_dynamics(models, data, q, qd, np.zeros(2), force))
        fast = chain_dynamics.forward_dynamics_checked(models, data, q, qd, tau, force)
        np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-12)
        assert np.array_equal(fast, chain_dynamics.forward_dynamics(models, data, q, qd, tau,
                                                                    force))


def test_a_duration_beyond_the_step_bound_is_refused_before_any_evaluation():
    calls = []

    def torque(t, q_active, qd_active):
        calls.append(t)
        return np.zeros(2)

    longest = MAX_STEPS * MAX_STEP_S
    with pytest.raises(ParameterError, match=f'at most {longest:g} s'):
        simulate(Design(), MassModel(), [0.3, 1.5], [0.0, 0.0], 1e6, torque)
    with pytest.raises(ParameterError, match='more than max_steps = 100'):
        simulate(Design(), MassModel(), [0.3, 1.5], [0.0, 0.0], 10.5, torque, max_steps=100)
    assert calls == []


def test_no_step_is_longer_than_the_bound(report_params):
    # At rest under gravity compensation the integrator would cross 1 s in one step.
    design, mass_model = report_params.design, report_params.mass
    q0 = np.array([1.0, 1.2])
    hold = dynamics.gravity_torques(*arm(design, mass_model), q0)
    held = simulate(design, mass_model, q0, [0.0, 0.0], 1.0, hold)
    assert np.max(np.diff(held.t)) <= MAX_STEP_S * (1.0 + 1e-12) and len(held.t) >= 11


def test_a_motion_that_blows_up_raises():
    # qdd ~ qd^2 escapes to infinity in finite time: the step size collapses.
    def runaway(t, q_active, qd_active):
        return 1e4 * qd_active * np.abs(qd_active)

    with pytest.raises(ConvergenceError, match='integration failed'):
        simulate(Design(), MassModel(), [0.3, 1.5], [1.0, 1.0], 2.0, runaway)


def placement(x=0.0, y=0.0):
    return pin.SE3(np.eye(3), np.array([x, y, 0.0]))


def closed_loop_model(design, mass_model):
    """One Pinocchio model of the whole mechanism, closed by two revolute point constraints.

    Two branches from the ground: Chain 1 (q1, q2, q3: links 1, 4, 6) and Chain 2 without
    its cut link (q1b, q2b, q3b: links 2, 3, 5). The geometry is written out from the
    drawing, not taken from the D-H tables: the cut joint q4b puts the end of link 5 on
    link 6 at [l sin(alpha), -l cos(alpha)] from the wrist O2 in link 6's joint frame,
    and loop 2 puts the elbow O1 on the right-angle vertex of link 3, [l, l] / sqrt(2)
    in link 3's joint frame.
    """
    L1, L2, L3, l, alpha = design.xi  # noqa: E741
    links = link_inertias(design.xi, mass_model)
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -mass_model.gravity, 0.0]), np.zeros(3))

    def add(parent, joint_placement, name, length):
        joint = model.addJoint(parent, pin.JointModelRZ(), joint_placement, name)
        body = links[name]
        # A link's CoM and inertia are given in its D-H frame, at the far end of the link.
        model.appendBodyToJoint(
            joint, pin.Inertia(float(body.mass), body.com, np.diag(body.inertia_diag)),
            placement(length))
        return joint

    link1 = add(0, placement(), 'link1', L1)
    link4 = add(link1, placement(L1), 'link4', L2)
    link6 = add(link4, placement(L2), 'link6', L3)
    link2 = add(0, placement(l * np.cos(alpha), l * np.sin(alpha)), 'link2', L1)
    link3 = add(link2, placement(L1), 'link3', np.sqrt(2.0) * l)
    link5 = add(link3, placement(np.sqrt(2.0) * l), 'link5', L2)
    constraints = [
        pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D, model, link5, placement(L2),
            link6, placement(l * np.sin(alpha), -l * np.cos(alpha)), pin.ReferenceFrame.LOCAL),
        pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D, model, link1, placement(L1),
            link3, placement(l / np.sqrt(2.0), l / np.sqrt(2.0)), pin.ReferenceFrame.LOCAL),
    ]
    return model, constraints


def constraint_gap(model, data, constraints, q):
    pin.forwardKinematics(model, data, q)
    return max(np.linalg.norm(
        (data.oMi[c.joint1_id] * c.joint1_placement).translation
        - (data.oMi[c.joint2_id] * c.joint2_placement).translation) for c in constraints)


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_ddm_matches_pinocchio_constrained_dynamics(rng, reading):
    mass_model = MassModel(inertia=reading)
    settings = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_MU, PROXIMAL_ITERATIONS)
    checked = 0
    for xi, q_active in zip(random_designs(rng, 40), random_configurations(rng, 40)):
        margin = min(abs(np.sin(q_active[0] - xi[4])), abs(np.cos(q_active.sum() - xi[4])))
        if margin < np.sin(GAMMA_MIN):
            continue  # a flat parallelogram makes the constraints singular
        design = Design.from_xi(xi)
        model, constraints = closed_loop_model(design, mass_model)
        data = model.createData()
        constraint_data = [c.createData() for c in constraints]
        pin.initConstraintDynamics(model, data, constraints, constraint_data)
        # Chain coordinates without q4b: the closed form's passive joints close both loops.
        q = np.concatenate([q_active, passive_joints(q_active, design)[:4]])
        assert constraint_gap(model, data, constraints, q) < 1e-14
        qd_active = rng.normal(0.0, 2.0, 2)
        tau_active = rng.normal(0.0, 300.0, 2)
        qd = CHAIN_JACOBIAN[:6] @ qd_active
        tau = np.concatenate([tau_active, np.zeros(4)])
        accelerations = pin.constraintDynamics(
            model, data, q, qd, tau, constraints, constraint_data, settings)
        expected = dynamics.forward_dynamics(*arm(design, mass_model), q_active, qd_active,
                                             tau_active)
        error = np.linalg.norm(accelerations[:2] - expected)
        assert error < ACCELERATION_TOLERANCE * np.linalg.norm(expected)
        # The passive joints follow with the constant J_PA of eq. (38).
        np.testing.assert_allclose(accelerations[2:], CHAIN_JACOBIAN[2:6] @ expected,
                                   atol=ACCELERATION_TOLERANCE * np.linalg.norm(expected))
        checked += 1
    assert checked >= 15


# --- manip-design simulate ----------------------------------------------------------------


SIMULATE = ['simulate', '--q', 0.3, 1.5, '--qd', 0.2, -0.1, '--tau', 120.0, -30.0,
            '--force', 50.0, -200.0, '--duration', 1.5]


def test_simulate_command_matches_the_core_and_its_energy_balance_closes(capsys, report_params):
    code, out, err = run(capsys, *SIMULATE, '--samples', 31, '--json')
    assert (code, err) == (0, '')
    answer = json.loads(out)
    times = np.linspace(0.0, 1.5, 31)
    expected = simulate(report_params.design, report_params.mass, [0.3, 1.5], [0.2, -0.1], 1.5,
                        [120.0, -30.0], [50.0, -200.0], t_eval=times)
    samples = answer['samples']
    assert len(samples) == 31
    np.testing.assert_array_equal([sample['t'] for sample in samples], times)
    np.testing.assert_allclose([sample['q'] for sample in samples], expected.q_active,
                               rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose([sample['x'] for sample in samples],
                               dgm(expected.q_active, report_params.design), atol=1e-13)
    energy = answer['energy']
    assert energy['closes'] and energy['tolerance'] == 1e-8
    assert energy['relative_residual'] < 1e-8 and energy['scale'] > 100.0
    residual = [sample['residual'] for sample in samples]
    assert max(map(abs, residual)) == pytest.approx(energy['max_residual'])
    for sample in samples:
        assert sample['residual'] == pytest.approx(
            sample['kinetic'] + sample['potential'] - samples[0]['potential']
            - samples[0]['kinetic'] - sample['work_torque'] - sample['work_force'], abs=1e-9)
    assert answer['force'] == [50.0, -200.0] and answer['tau'] == [120.0, -30.0]


def test_simulate_command_writes_csv_and_json_and_prints_a_table(capsys, tmp_path):
    code, out, err = run(capsys, 'simulate', '--q', 0.3, 1.5, '--duration', 1.0)
    assert (code, err) == (0, '')
    lines = out.splitlines()
    assert lines[0].startswith('Forward dynamics') and 'closes to 1e-08' in lines[-1]
    assert len(lines) == 21 + 3  # title, header, 21 samples, balance
    target = tmp_path / 'fall.csv'
    code, out, err = run(capsys, *SIMULATE, '--samples', 11, '--out', target)
    assert (code, err) == (0, '') and f'11 samples written to {target}' in out
    with open(target, encoding='utf-8', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 11 and float(rows[-1]['t']) == 1.5
    as_json = tmp_path / 'fall.json'
    code, out, err = run(capsys, *SIMULATE, '--samples', 11, '--out', as_json)
    assert (code, err) == (0, '')
    samples = json.loads(as_json.read_text(encoding='utf-8'))['samples']
    np.testing.assert_array_equal([float(row['q1']) for row in rows],
                                  [sample['q'][0] for sample in samples])
    np.testing.assert_array_equal([float(row['residual']) for row in rows],
                                  [sample['residual'] for sample in samples])


def test_simulate_command_without_torques_or_force_is_the_fall(capsys, report_params):
    code, out, err = run(capsys, 'simulate', '--q', 0.3, 1.5, '--duration', 1.0, '--samples', 5,
                         '--json')
    assert (code, err) == (0, '')
    answer = json.loads(out)
    fall = simulate(report_params.design, report_params.mass, [0.3, 1.5], [0.0, 0.0], 1.0,
                    t_eval=np.linspace(0.0, 1.0, 5))
    np.testing.assert_array_equal([sample['q'] for sample in answer['samples']],
                                  fall.q_active)
    assert all(sample['work_torque'] == sample['work_force'] == 0.0
               for sample in answer['samples'])


@pytest.mark.parametrize('argv, message', [
    (['--duration', -1.0], 'duration must be positive'),
    (['--duration', 0.0], 'duration must be positive'),
    (['--duration', 'nan'], 'not a finite number'),
    (['--duration', 1.0, '--samples', 1], r'--samples must lie in \[2, 100000\]'),
    (['--duration', 1.0, '--samples', 10 ** 9], '--samples must lie in'),
    (['--duration', 1.0, '--samples', '1e9'], 'invalid int value'),
    (['--duration', 1.0, '--max-steps', 0], 'max_steps must be at least 1'),
    (['--duration', 1.0, '--max-steps', 10 ** 7], 'max_steps must be at most'),
    (['--duration', 1.0, '--max-steps', 10], 'more than 10 steps'),
    (['--duration', 1.0, '--max-steps', 3], r'more than max_steps = 3: at most 0\.3 s'),
    (['--duration', 1e6], r'needs at least 1e\+07 integrator steps .* at most 10000 s'),
    (['--duration', 1.0, '--force', 'nan', 0.0], 'not a finite number'),
    (['--duration', 1.0, '--force', 1e13, 0.0], 'f_ee_n must lie in'),
    (['--duration', 1.0, '--tau', 'inf', 0.0], 'not a finite number'),
    (['--duration', 1.0, '--tau', 1e21, 0.0], 'tau must lie in'),
    (['--duration', 1.0, '--qd', 1e5, 0.0], r'^manip-design: error: qd0 must lie in'),
    (['--duration', 1.0, '--q', 1e4, 0.0], r'^manip-design: error: q0 must lie in'),
    (['--duration', 1.0, '--out', 'missing/fall.csv'], 'cannot write'),
    ([], 'required: --duration'),
])
def test_simulate_command_bad_input_is_one_line_and_exit_code_2(capsys, tmp_path, argv, message):
    argv = [tmp_path / arg if str(arg).startswith('missing') else arg for arg in argv]
    code, out, err = run(capsys, 'simulate', '--q', 0.3, 1.5, *argv)
    assert code == 2 and out == ''
    assert len(err.splitlines()) == 1 and 'Traceback' not in err
    assert re.search(message, err), err
