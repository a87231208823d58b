"""The physical domain: one rule for floats and arrays, and finite numbers everywhere inside it."""

import itertools
import math

from conftest import arm, random_designs
import numpy as np
import pytest

from manip_design.criteria.criterion import point_values, summary_of, torque_bound
from manip_design.errors import AssemblyError, InputError, ParameterError, SingularityError
from manip_design.model import chain_dynamics, domain, dynamics
from manip_design.model.criterion_settings import CriterionSettings, Workspace
from manip_design.model.kinematics import dgm, igm, igm_point, iik, jacobian
from manip_design.model.params import Design, MassModel
from manip_design.optimise import local, make_grid
from manip_design.optimise.results import summarise_design

LENGTHS = (domain.LENGTH_M.lower, domain.LENGTH_M.upper)
MASSES = (domain.MASS_KG.lower, domain.MASS_KG.upper)
DENSITIES = (domain.MASS_INTERVALS['rho'].lower, domain.MASS_INTERVALS['rho'].upper)
GRAVITIES = (domain.MASS_INTERVALS['gravity'].lower, domain.MASS_INTERVALS['gravity'].upper)
# Just inside the open interval of alpha.
ALPHAS = (-math.pi / 2 + 1e-9, 0.0, math.pi / 2 - 1e-9)
Q_LIMIT = domain.JOINT_POSITION_RAD.upper
QD_LIMIT = domain.JOINT_RATE_RAD_S.upper
QDD_LIMIT = domain.JOINT_ACCELERATION_RAD_S2.upper


def corner_designs():
    """Every corner of the design domain whose loop closes, shape (N, 5)."""
    corners = [xi for xi in itertools.product(LENGTHS, LENGTHS, LENGTHS, LENGTHS, ALPHAS)
               if domain.assembly_margin(np.array(xi)) > 0.0]
    return np.array(corners)


def corner_mass_models():
    return [MassModel(r1=r1, r2=r2, rho=rho, M=mass, Mmot=motor, gravity=gravity)
            for r1, r2, rho, mass, motor, gravity in itertools.product(
                LENGTHS, LENGTHS[::-1], DENSITIES, MASSES, MASSES[::-1], GRAVITIES[1:])]


def test_the_vectorised_rule_is_the_scalar_rule(rng):
    # Designs around every edge of the domain: the array test and Design agree on each.
    scale = rng.choice([1e-7, 1e-6, 1e-3, 1.0, 1e3, 1e3 + 1e-9, 2e3], size=(400, 4))
    alpha = rng.choice([-math.pi / 2, -1.5, 0.0, 1.5, math.pi / 2, 2.0], size=(400, 1))
    xi = np.hstack([scale, alpha])
    inside = domain.design_in_domain(xi)
    for design, expected in zip(xi, inside):
        try:
            Design.from_xi(design)
            built = True
        except ParameterError:
            built = False
        assert built == expected, design
    assert inside.any() and not inside.all()


def test_design_errors_name_the_field():
    with pytest.raises(ParameterError, match=r'L1 must lie in \[1e-06, 1000\] m, got 1e\+308'):
        Design(L1=1e308)
    with pytest.raises(ParameterError, match='L2 must lie in'):
        Design(L2=1e-200)
    with pytest.raises(AssemblyError, match='alpha'):
        Design(alpha=math.pi / 2)
    with pytest.raises(AssemblyError, match='L3 - l sin'):
        Design(L3=0.1, l=0.2, alpha=1.0)
    with pytest.raises(ParameterError, match='rho must lie in'):
        MassModel(rho=1e308)
    with pytest.raises(ParameterError, match='M must lie in'):
        MassModel(M=2e9)
    with pytest.raises(ParameterError, match=r'lower_left\[0\] must lie in'):
        Workspace(lower_left=(-1e200, 0.2))
    with pytest.raises(ParameterError, match='a_nom must lie in'):
        CriterionSettings(a_nom=1e300)


def test_the_grid_box_must_lie_in_the_domain():
    with pytest.raises(ParameterError, match='the grid of L1 spans'):
        make_grid(['L1'], Design().xi, step=400.0, count=11)
    make_grid(['L1'], Design().xi, step=0.05, count=11)


@pytest.mark.parametrize('name, value', [('q', [1e308, 1e308]), ('qd', [1e308, 0.0]),
                                         ('qdd', [1e308, -1e308]), ('qdd', [1e308, 1e308]),
                                         ('qdd', [math.nan, 0.0]), ('q', [0.5, 1.2, 3.0])])
def test_joint_motion_outside_the_domain_is_refused(name, value):
    motion = {'q': [0.5, 1.2], 'qd': [0.0, 0.0], 'qdd': [0.0, 0.0], name: value}
    model, data = arm(Design(), MassModel())
    with pytest.raises(InputError, match=f'^{name} '):
        dynamics.inverse_dynamics_point(model, data, motion['q'], motion['qd'], motion['qdd'])
    with pytest.raises(InputError, match=f'^{name}_active '):
        dynamics.inverse_dynamics(model, data, motion['q'], motion['qd'], motion['qdd'])
    chains = chain_dynamics.build_model(Design(), MassModel())
    with pytest.raises(InputError, match=f'^{name}_active '):
        chain_dynamics.inverse_dynamics(chains, chain_dynamics.create_data(chains),
                                        motion['q'], motion['qd'], motion['qdd'])


def test_kinematics_refuse_what_lies_outside_the_domain():
    with pytest.raises(InputError, match='q_active must lie in'):
        dgm([1e308, 1e308], Design())
    with pytest.raises(InputError, match='x must lie in'):
        igm_point(1e200, 0.0, Design())
    with pytest.raises(InputError, match='x_ee must lie in'):
        igm([1e200, 0.0], Design())
    with pytest.raises(InputError, match='xd_ee must lie in'):
        iik([0.5, 1.2], [1e308, 0.0], [0.0, 0.0], Design())


def test_every_computation_is_finite_at_the_corners_of_the_domain(rng):
    designs = corner_designs()
    q_active = np.array([[Q_LIMIT, -Q_LIMIT], [0.3, 1e-8], [-Q_LIMIT, 3.0], [1.0, math.pi / 2]])
    qd_active = np.array([[QD_LIMIT, -QD_LIMIT], [-QD_LIMIT, QD_LIMIT]])
    qdd_active = np.array([[QDD_LIMIT, QDD_LIMIT], [-QDD_LIMIT, QDD_LIMIT]])
    states = list(itertools.product(q_active, qd_active, qdd_active))
    q, qd, qdd = (np.array(column) for column in zip(*states))
    for mass_model in corner_mass_models():
        model, data = arm(designs[:, None, :], mass_model)
        assert np.all(np.isfinite(dynamics.inverse_dynamics(model, data, q, qd, qdd)))
        regular = q[~domain.singular(q[:, 1])]
        bound = torque_bound(regular, designs[:, None, :], mass_model, 1e6)
        assert np.all(np.isfinite(bound))
        assert np.all(np.isfinite(dgm(q, designs[:, None, :])))
    for xi in designs[rng.choice(len(designs), 8, replace=False)]:
        design = Design.from_xi(xi)
        reach = 0.5 * (design.L1 + design.L2 + abs(design.L1 - design.L2))
        point = [reach - design.L3, 0.0]
        solution = igm(point, design)
        assert solution.reachable and np.all(np.isfinite(solution.q_active))
        assert np.all(np.isfinite(jacobian(solution.q_active, design)))


def test_forward_dynamics_is_finite_or_refused():
    refused = 0
    for mass_model in corner_mass_models():
        model, data = arm(corner_designs(), mass_model)
        try:
            qdd = dynamics.forward_dynamics(model, data, [0.3, 1.0], [QD_LIMIT, 0.0],
                                            [1e20, -1e20])
        except SingularityError as error:
            assert 'singular in floating point' in str(error)
            refused += 1
            continue
        assert np.all(np.isfinite(qdd))
    # Some corners put masses 30 orders of magnitude apart: B(q) is singular in doubles.
    assert 0 < refused < len(corner_mass_models())


def singular_point_design():
    """A design and workspace with one point where J_man is singular but J_pen = 0.

    The wrist of X = [0.5, 0] lies at full stretch of L1 = 0.5, L2 = 0.25 (cos q2 = 1 exactly,
    all numbers dyadic); gamma_min = 0 leaves every angle within its limit.
    """
    xi = np.array([0.5, 0.25, 0.25, 0.15, 0.0])
    settings = CriterionSettings(
        workspace=Workspace(lower_left=(0.5, 0.0), upper_right=(0.5, 0.0), step=(0.1, 0.1)),
        gamma_min=0.0)
    return xi, settings


def test_a_singular_point_makes_a_design_infeasible_for_every_caller(report_params):
    xi, settings = singular_point_design()
    params = type(report_params)(design=Design.from_xi(xi), mass=report_params.mass,
                                 criterion=settings)
    values = point_values(settings.workspace.points(), xi[None, :], params.mass, settings)
    assert values.reachable.all() and np.all(values.J_pen == 0.0)
    assert np.all(np.isinf(values.J_obj))
    assert not summary_of(values).feasible
    assert not summarise_design(xi, params).feasible
    # The local methods' choice of their best design agrees with the summary (they once
    # counted this design feasible).
    grid = make_grid(['L1'], xi, step=0.01, count=3)
    tracker = local._Tracker(grid, params, xi, local.Phase.EPIGRAPH, None, None)
    tracker.evaluate(grid.optimised_part(xi)[None, :])
    assert tracker.best_key[0] is False


def test_feasibility_and_reach_margins_agree_with_the_point_values(rng, report_params):
    xi = random_designs(rng, 50)
    points = report_params.criterion.workspace.points()
    values = point_values(points, xi[:, None, :], report_params.mass, report_params.criterion)
    expected = [summary_of(type(values)(*(getattr(values, name)[k] for name in (
        'J', 'J_obj', 'J_pen', 'reachable', 'margin', 'q_active')))).feasible
        for k in range(len(xi))]
    np.testing.assert_array_equal(
        domain.feasible(values.reachable, values.J_pen, values.J_obj, axis=1), expected)
    reach_sq, c2 = domain.wrist_reach(points[:, 0], points[:, 1], xi[:, 0, None],
                                      xi[:, 1, None], xi[:, 2, None])
    outer, inner = domain.reach_margins(reach_sq, xi[:, 0, None], xi[:, 1, None])
    np.testing.assert_array_equal((outer >= 0) & (inner >= 0), domain.reachable(reach_sq, c2))


def test_bounded_floats_checks_the_length_before_converting():
    class Huge:
        def __len__(self):
            return 10_000_000

        def __iter__(self):
            raise AssertionError('converted before its length was checked')

    with pytest.raises(InputError, match='q must hold 2 values, got 10000000'):
        domain.bounded_floats('q', Huge(), 2, domain.JOINT_POSITION_RAD)
    assert domain.bounded_floats('q', [1, 2.5], 2, domain.JOINT_POSITION_RAD) == (1.0, 2.5)
