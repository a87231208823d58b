"""The generic solver of declared mechanisms: against the pallet loader's closed forms, and
the five-bar against finite differences, energy and Pinocchio's constraint dynamics."""

import numpy as np
import pinocchio as pin
import pytest

from manip_design.criteria.criterion import point_values as closed_form_values
from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.dynamics import ddm, dynamics_terms, idm, pinocchio_idm
from manip_design.mechanisms.registry import load_mechanism
from manip_design.mechanisms.solver import dik, end_effector_bias, iik, wrap
from manip_design.model import dynamics as closed_dynamics
from manip_design.model import kinematics
from manip_design.model.criterion_settings import CriterionSettings, Workspace
from manip_design.model.params import Design, MassModel

RELATIVE = 1e-10
# Designs of the report's grid and beyond it, and random configurations of the workspace.
PALLET_DESIGNS = np.array([[0.6, 0.5, 0.2, 0.15, 0.0], [0.62, 0.46, 0.28, 0.15, -0.1],
                           [0.55, 0.54, 0.24, 0.13, 0.08]])


def close(actual, expected, relative=RELATIVE, scale=None):
    """Assert agreement to `relative` of the largest magnitude involved (or of `scale`)."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(np.max(np.abs(expected)), 1e-12) if scale is None else scale
    assert np.max(np.abs(actual - expected)) <= relative * scale, (actual, expected)


@pytest.fixture(scope='module')
def pallet():
    return load_mechanism('pallet-loader')


@pytest.fixture(scope='module')
def five_bar():
    return load_mechanism('five-bar')


def _pallet_pairs(rng, count=40):
    points = rng.uniform((-0.97, 0.2), (-0.12, 0.7), size=(count, 2))
    designs = PALLET_DESIGNS[rng.integers(0, len(PALLET_DESIGNS), count)]
    return designs, points


def test_pallet_loader_igm_and_jacobians_equal_the_closed_forms(pallet, rng):
    designs, points = _pallet_pairs(rng)
    configuration = pallet.solve_inverse(designs, points.T)
    solution = kinematics.igm(points, designs)
    assert np.array_equal(configuration.ok, solution.reachable)
    ok = solution.reachable
    assert ok.sum() > 30
    q = configuration.q[:, ok]
    close(q[:2].T, solution.q_active[ok])
    close(wrap(q[2:].T - kinematics.passive_joints(solution.q_active[ok], designs[ok])), 0.0,
          scale=np.pi)
    close(np.moveaxis(configuration.jacobian[..., ok], -1, 0),
          kinematics.jacobian(solution.q_active[ok], designs[ok]))
    close(np.moveaxis(configuration.H[..., ok], -1, 0),
          np.broadcast_to(kinematics.CHAIN_JACOBIAN, (ok.sum(), 7, 2)))


def test_pallet_loader_dgm_dik_iik_and_jacobian_dot(pallet, rng):
    designs, points = _pallet_pairs(rng)
    q_active = kinematics.igm(points, designs).q_active
    ok = ~np.isnan(q_active[:, 0])
    designs, q_active = designs[ok], q_active[ok]
    configuration = pallet.solve_passive(designs, q_active.T)
    assert np.all(configuration.ok)
    close(wrap(configuration.q[2:].T - kinematics.passive_joints(q_active, designs)), 0.0,
          scale=np.pi)
    values = pallet.values(designs)
    _, x, y = pallet.end_effector(values, configuration.frames, len(designs))
    close(np.stack([x, y], axis=1), kinematics.dgm(q_active, designs))
    qd, qdd = rng.normal(size=(2, len(designs))), rng.normal(size=(2, len(designs)))
    jdot_qd = np.einsum('nij,nj->ni', kinematics.jacobian_dot(q_active, qd.T, designs), qd.T)
    close(end_effector_bias(pallet, values, configuration, qd).T, jdot_qd)
    xd, xdd = dik(pallet, values, configuration, qd, qdd)
    expected = kinematics.dik(q_active, qd.T, qdd.T, designs)
    close(xd.T, expected[0])
    close(xdd.T, expected[1])
    back = iik(pallet, values, configuration, xd, xdd)
    close(back[0], qd)
    close(back[1], qdd)


def test_pallet_loader_idm_ddm_equal_the_closed_forms_and_pinocchio(pallet, rng):
    mass = MassModel()
    for xi in PALLET_DESIGNS:
        q_active = np.array([[1.0 + rng.uniform(0, 0.5)], [1.2 + rng.uniform(0, 0.8)]])
        configuration = pallet.solve_passive(xi[None], q_active)
        values = pallet.values(xi[None])
        qd, qdd = rng.normal(size=(2, 1)), rng.normal(size=(2, 1))
        force = rng.normal(scale=30.0, size=(2, 1))
        tau, terms = idm(pallet, values, configuration.q, configuration.H,
                         configuration.jacobian, qd, qdd, force)
        model = closed_dynamics.build_model(Design.from_xi(xi), mass)
        data = closed_dynamics.create_data(model)
        expected = closed_dynamics.inverse_dynamics(model, data, q_active[:, 0], qd[:, 0],
                                                    qdd[:, 0], force[:, 0])
        close(tau[:, 0], expected)
        close(terms.B[..., 0], data.mass_matrix)
        close(terms.G[:, 0], data.gravity_torques)
        close(terms.C_qd[:, 0], data.velocity_torques)
        close(pinocchio_idm(pallet, values, configuration.q, configuration.H, qd[:, 0],
                            qdd[:, 0], force[:, 0]), expected)
        close(ddm(pallet, values, configuration.q, configuration.H, configuration.jacobian,
                  qd, tau, force), qdd)


def test_pallet_loader_criterion_equals_the_closed_form(pallet, rng):
    settings = CriterionSettings()
    points = Workspace().points()
    designs = np.concatenate([PALLET_DESIGNS, rng.uniform(
        (0.5, 0.4, 0.15, 0.15, -0.2), (0.7, 0.6, 0.3, 0.15, 0.2), size=(6, 5))])
    mine = generic.point_values(pallet, designs, points, generic.MechanismCriterion())
    theirs = closed_form_values(points[None], designs[:, None, :], MassModel(), settings)
    assert np.array_equal(mine.reachable, theirs.reachable)
    close(mine.J, theirs.J)
    close(mine.design_values(), theirs.design_values())
    close(1.0 / mine.design_values()[:2], [749.0512, 676.7283], relative=1e-7)
    assert np.isclose(np.nanmin(mine.margin), np.nanmin(theirs.margin), rtol=1e-10)


# The five-bar.

def _five_bar_state(five_bar, xi, point):
    configuration = five_bar.solve_inverse(np.array([xi]), np.array(point)[:, None])
    assert configuration.ok[0]
    return configuration, five_bar.values(np.array([xi]))


def test_five_bar_modes_and_geometry(five_bar):
    xi = five_bar.spec.nominal
    configuration, values = _five_bar_state(five_bar, xi, (-0.4, 0.5))
    q1, t1, q2, t2 = configuration.q[:, 0]
    a1, b1, a2, b2, d = xi
    a_1 = np.array([-0.545 - d / 2, -0.2])
    a_2 = np.array([-0.545 + d / 2, -0.2])
    b_1 = a_1 + a1 * np.array([np.cos(q1), np.sin(q1)])
    b_2 = a_2 + a2 * np.array([np.cos(q2), np.sin(q2)])
    p = np.array([-0.4, 0.5])
    assert np.isclose(np.linalg.norm(p - b_1), b1) and np.isclose(np.linalg.norm(p - b_2), b2)

    def left(origin, towards, point):
        u, v = towards - origin, point - origin
        return u[0] * v[1] - u[1] * v[0] > 0

    assert left(a_1, p, b_1) and not left(a_2, p, b_2)   # elbows out
    assert left(b_1, b_2, p)                              # assembly mode


def test_five_bar_jacobians_against_finite_differences(five_bar):
    xi = np.array(five_bar.spec.nominal)
    configuration, values = _five_bar_state(five_bar, xi, (-0.6, 0.45))
    q_active = configuration.q[five_bar.active, 0]
    step = 1e-6

    def position(q):
        solved = five_bar.solve_passive(xi[None], q[:, None])
        _, x, y = five_bar.end_effector(values, solved.frames, 1)
        return np.array([x[0], y[0]]), solved

    columns = []
    for k in range(2):
        delta = np.zeros(2)
        delta[k] = step
        columns.append((position(q_active + delta)[0]
                        - position(q_active - delta)[0]) / (2 * step))
    close(configuration.jacobian[..., 0], np.stack(columns, axis=1), relative=1e-7)
    # Jdot qd against the second difference of X along q(t) = q + qd t.
    qd = np.array([0.8, -0.5])
    h = 1e-4
    second = (position(q_active + qd * h)[0] - 2 * position(q_active)[0]
              + position(q_active - qd * h)[0]) / h ** 2
    close(end_effector_bias(five_bar, values, configuration, qd[:, None])[:, 0], second,
          relative=1e-5)


def test_five_bar_mass_matrix_is_symmetric_positive_definite(five_bar, rng):
    points = rng.uniform((-0.97, 0.2), (-0.12, 0.7), size=(30, 2))
    xi = np.repeat(np.array(five_bar.spec.nominal)[None], 30, axis=0)
    configuration = five_bar.solve_inverse(xi, points.T)
    ok = configuration.ok
    assert ok.all()
    terms = dynamics_terms(five_bar, five_bar.values(xi), configuration.q, configuration.H)
    inertia = np.moveaxis(terms.B, -1, 0)
    close(inertia, np.swapaxes(inertia, 1, 2))
    assert np.all(np.linalg.eigvalsh(inertia) > 0.0)


def test_five_bar_ddm_conserves_energy(five_bar):
    """With tau = 0 the DDM's motion keeps T + V (RK4, small steps)."""
    xi = np.array(five_bar.spec.nominal)
    configuration, values = _five_bar_state(five_bar, xi, (-0.5, 0.45))
    state = np.concatenate([configuration.q[five_bar.active, 0], [0.3, -0.2]])

    def solved(q):
        return five_bar.solve_passive(xi[None], q[:, None])

    def derivative(state):
        c = solved(state[:2])
        qdd = ddm(five_bar, values, c.q, c.H, c.jacobian, state[2:, None], np.zeros((2, 1)))
        return np.concatenate([state[2:], qdd[:, 0]])

    def energy(state):
        c = solved(state[:2])
        terms = dynamics_terms(five_bar, values, c.q, c.H)
        kinetic = 0.5 * state[2:] @ terms.B[..., 0] @ state[2:]
        # V = sum m g y of every mass element.
        from manip_design.mechanisms.dynamics import bodies
        elements = bodies(five_bar, values, 1)
        potential = sum(m[0] * five_bar.spec.gravity * five_bar.point(c.frames, j, u, v)[1][0]
                        for j, m, u, v in zip(elements.joint, elements.mass, elements.u,
                                              elements.v))
        return kinetic + potential

    start = energy(state)
    dt = 2e-3
    for _ in range(100):
        k1 = derivative(state)
        k2 = derivative(state + 0.5 * dt * k1)
        k3 = derivative(state + 0.5 * dt * k2)
        k4 = derivative(state + dt * k3)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    moved = np.abs(state[:2] - configuration.q[five_bar.active, 0]).max()
    assert moved > 1e-3
    assert abs(energy(state) - start) < 1e-7 * max(abs(start), 1.0)


def _independent_five_bar(xi):
    """The five-bar in Pinocchio, built here from the issue's words, closed by a constraint."""
    a1, b1, a2, b2, d = xi
    rho, r1, r2, payload = 2800.0, 0.05, 0.03, 50.0
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3))

    def rod(length, radius, extra=0.0):
        mass = rho * np.pi * radius ** 2 * length
        izz = mass * (radius ** 2 / 4 + length ** 2 / 12)
        inertia = pin.Inertia(mass, np.array([length / 2, 0.0, 0.0]), np.diag([izz] * 3))
        if extra:
            inertia += pin.Inertia(extra, np.array([length, 0.0, 0.0]), np.zeros((3, 3)))
        return inertia

    ids = []
    for base_x, a, b, load in ((-0.545 - d / 2, a1, b1, payload), (-0.545 + d / 2, a2, b2, 0.0)):
        first = model.addJoint(0, pin.JointModelRZ(),
                               pin.SE3(np.eye(3), np.array([base_x, -0.2, 0.0])), 'proximal')
        model.appendBodyToJoint(first, rod(a, r1), pin.SE3.Identity())
        second = model.addJoint(first, pin.JointModelRZ(),
                                pin.SE3(np.eye(3), np.array([a, 0.0, 0.0])), 'distal')
        model.appendBodyToJoint(second, rod(b, r2, load), pin.SE3.Identity())
        ids.append((second, b))
    (j1, l1), (j2, l2) = ids
    constraint = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D, model, j1, pin.SE3(np.eye(3), np.array([l1, 0.0, 0.0])),
        j2, pin.SE3(np.eye(3), np.array([l2, 0.0, 0.0])), pin.ReferenceFrame.LOCAL)
    return model, constraint


def test_five_bar_idm_against_pinocchio_constraint_dynamics(five_bar, rng):
    xi = np.array([0.48, 0.72, 0.52, 0.69, 0.22])
    model, constraint = _independent_five_bar(xi)
    data = model.createData()
    models = pin.StdVec_RigidConstraintModel()
    models.append(constraint)
    datas = pin.StdVec_RigidConstraintData()
    datas.append(constraint.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    settings = pin.ProximalSettings(1e-14, 1e-10, 200)
    for point in ((-0.45, 0.5), (-0.8, 0.3), (-0.2, 0.65)):
        configuration, values = _five_bar_state(five_bar, xi, point)
        qd, qdd = rng.normal(size=(2, 1)), rng.normal(size=(2, 1))
        tau, _ = idm(five_bar, values, configuration.q, configuration.H,
                     configuration.jacobian, qd, qdd)
        close(pinocchio_idm(five_bar, values, configuration.q, configuration.H, qd[:, 0],
                            qdd[:, 0]), tau[:, 0])
        # Pinocchio's joints: [q1, t1, q2, t2], the file's order; passive joints unactuated.
        q = configuration.q[:, 0]
        v = configuration.H[..., 0] @ qd[:, 0]
        torques = np.zeros(4)
        torques[five_bar.active] = tau[:, 0]
        acceleration = pin.constraintDynamics(model, data, q, v, torques, models, datas,
                                              settings)
        close(acceleration[five_bar.active], qdd[:, 0], relative=1e-7)


def test_five_bar_brute_force_and_culling_agree(five_bar):
    grid = generic.default_grid(five_bar)
    grid = generic.MechanismGrid(names=grid.names, center=grid.center, step=grid.step,
                                 count=(5, 5, 5, 5), base_xi=grid.base_xi,
                                 parameter_names=grid.parameter_names)
    criterion = generic.MechanismCriterion()
    brute = generic.grid_search(five_bar, grid, criterion, 'brute')
    culling = generic.grid_search(five_bar, grid, criterion, 'culling')
    assert brute.xi == culling.xi
    assert culling.evaluations < brute.evaluations == grid.size * 45
    values = generic.min_criterion(five_bar, grid.designs(np.arange(grid.size)), criterion)
    assert np.isclose(brute.summary.min_J, values.max(), rtol=1e-12)
    refined = generic.nelder_mead(five_bar, grid, criterion, brute.xi_full, max_evaluations=60)
    assert refined.summary.min_J >= brute.summary.min_J


def test_base_drive_geometry_dynamics_and_published_figures():
    """The third structure: link 4 follows the crank (q4 - pi), no motor rides on link 1."""
    mechanism = load_mechanism('pallet-loader-base-drive')
    xi = np.array(mechanism.spec.nominal)
    configuration = mechanism.solve_inverse(xi[None], np.array([[-0.5], [0.45]]))
    assert configuration.ok[0]
    names = mechanism.spec.joint_names
    q = dict(zip(names, configuration.q[:, 0]))
    assert np.isclose(np.cos(q['q1'] + q['q2'] - (q['q4'] - np.pi)), 1.0, atol=1e-12)
    assert np.isclose(np.cos(q['q4'] + q['q5'] - q['q1']), 1.0, atol=1e-12)   # coupler || link 1
    values = mechanism.values(xi[None])
    qd, qdd = np.array([[0.4], [-0.3]]), np.array([[1.0], [0.5]])
    tau, terms = idm(mechanism, values, configuration.q, configuration.H,
                     configuration.jacobian, qd, qdd)
    close(pinocchio_idm(mechanism, values, configuration.q, configuration.H, qd[:, 0],
                        qdd[:, 0]), tau[:, 0])
    assert np.all(np.linalg.eigvalsh(terms.B[..., 0]) > 0.0)
    # The README's structures table: its nominal bound and culling's optimum.
    from manip_design.cli.mechanism_commands import structure_row
    row = structure_row('pallet-loader-base-drive', generic.MechanismCriterion(), 'culling')
    assert round(row['tau_nominal'], 2) == 599.07
    assert np.round(row['xi'], 2).tolist() == [0.62, 0.48, 0.14, 0.1]
    assert round(row['tau_max'], 2) == 527.70 and row['evaluations'] == 32174


def test_grid_search_kept_blocks_equal_a_fresh_solve(five_bar):
    """A grid search's kept IGM blocks (its legs solved once for the grid) change no bit."""
    grid = generic.default_grid(five_bar)
    criterion = generic.MechanismCriterion(force=(10.0, -200.0))
    matrix = generic.MechanismMatrix(five_bar, grid, criterion)
    index = np.arange(0, grid.size, 97)
    kept = matrix.design_values(index)
    assert matrix.store.shared and matrix.store.get(
        (0, np.array(grid.designs(0))[[0, 1, 4]].tobytes(), matrix.points.tobytes())) is not None
    fresh = generic.point_values(five_bar, grid.designs(index), matrix.points, criterion)
    assert np.array_equal(kept, fresh.design_values())
    points = np.array([3, 17, 44])
    assert np.array_equal(matrix.values(index[:20], points), fresh.J[:20][:, points])
    # Not a comparison of zeros: most pairs reachable, tens of designs reach every point.
    assert fresh.reachable.mean() > 0.5 and np.count_nonzero(kept) > 30


def test_wrap_is_the_remainder_bit_for_bit():
    """The wrap's shortcut inside [-pi, pi) gives the remainder's bits, NaN and scalars too."""
    angles = np.concatenate([np.random.default_rng(4).uniform(-20.0, 20.0, 2000),
                             [np.pi, -np.pi, 0.0, -0.0, np.nan, 1e300, np.nextafter(np.pi, 0)]])
    expected = (angles + np.pi) % (2.0 * np.pi) - np.pi
    assert np.array_equal(wrap(angles), expected, equal_nan=True)
    assert np.array_equal(wrap(angles.reshape(-1, 3)[:4]), expected.reshape(-1, 3)[:4])
    assert wrap(3.5) == (3.5 + np.pi) % (2.0 * np.pi) - np.pi
