"""Message <-> core conversions, without rclpy.init(): codes, designs, requests, responses."""

import math

from geometry_msgs.msg import Point
import numpy as np
import pytest

from manip_design.action import OptimiseDesign
from manip_design.criteria.criterion import evaluate_design
from manip_design.errors import ParameterError
from manip_design.model.kinematics import Branch
from manip_design.model.params import Design, InertiaReading, MassModel
from manip_design.motion.trajectory import load_trajectory_config
from manip_design.msg import Design as DesignMsg
from manip_design.optimise import Bounds, load_optimise_config, Method
from manip_design.optimise import DesignSummary, OptimisationResult as CoreResult
from manip_design.ros import conversions
from manip_design.ros.conversions import RequestError, ResultCode
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM


def code_constants(message_type):
    names = type(message_type).__prepare__(message_type.__name__, ())
    return {name: value for name, value in names.items()
            if isinstance(value, int) and not name.endswith('__DEFAULT') and name.isupper()}


@pytest.mark.parametrize('message_type', conversions.RESPONSE_TYPES, ids=lambda t: t.__name__)
def test_result_codes_mirror_the_interface_constants(message_type):
    for name, value in code_constants(message_type).items():
        assert ResultCode[name] == value


def test_design_round_trip():
    design = Design(0.62, 0.46, 0.28, 0.15, -0.1)
    assert conversions.design_from_msg(conversions.design_to_msg(design)) == design
    np.testing.assert_array_equal(
        conversions.design_from_msg(conversions.design_to_msg(design.xi)).xi, design.xi)


def test_design_override_only_when_asked():
    default = Design()
    request = SolveIGM.Request(x=-0.5, y=0.4)
    request.design.l1 = 0.7
    assert conversions.requested_design(request, default) is default
    request.use_design = True
    assert conversions.requested_design(request, default).L1 == 0.7


@pytest.mark.parametrize('field, value', [('l3', -0.2), ('l1', math.nan), ('alpha', 2.0)])
def test_invalid_design_override_is_invalid_design(field, value):
    request = SolveIGM.Request(x=-0.5, y=0.4, use_design=True)
    setattr(request.design, field, value)
    with pytest.raises(RequestError) as caught:
        conversions.requested_design(request, Design())
    assert caught.value.code is ResultCode.INVALID_DESIGN


def test_inertia_reading_selection():
    default = MassModel()
    assert conversions.requested_mass('', default) is default
    assert conversions.requested_mass('physical', default).inertia is InertiaReading.PHYSICAL
    with pytest.raises(RequestError) as caught:
        conversions.requested_mass('exact', default)
    assert caught.value.code is ResultCode.INVALID_INPUT


@pytest.mark.parametrize('values, match', [
    ([1.0], '2 values'), ([1.0, 2.0, 3.0], '2 values'), ([1.0, math.inf], 'finite'),
    ([1.0, 1e308], r'q\[1\] must lie in \[-1000, 1000\] rad, got 1e\+308')])
def test_joint_vectors_are_checked(values, match):
    with pytest.raises(RequestError, match=match) as caught:
        conversions.joint_vector('q', values)
    assert caught.value.code is ResultCode.INVALID_INPUT


def test_empty_rates_mean_rest():
    request = SolveIDM.Request(q=[1.0, 1.2])
    query = conversions.idm_request(request, Design(), MassModel())
    np.testing.assert_array_equal(query.qd_active, [0.0, 0.0])
    np.testing.assert_array_equal(query.qdd_active, [0.0, 0.0])


def test_the_force_field_is_optional_and_checked():
    query = conversions.idm_request(SolveIDM.Request(q=[1.0, 1.2]), Design(), MassModel())
    assert query.f_ee_n is None
    query = conversions.idm_request(SolveIDM.Request(q=[1.0, 1.2], force=[10.0, -200.0]),
                                    Design(), MassModel())
    assert query.f_ee_n == (10.0, -200.0)
    for force, match in (([1.0], '2 values'), ([1.0, 2.0, 3.0], '2 values'),
                         ([math.nan, 0.0], 'finite'), ([0.0, -2e12], 'lie in')):
        with pytest.raises(RequestError, match=f'^force must .*{match}') as caught:
            conversions.idm_request(SolveIDM.Request(q=[1.0, 1.2], force=force), Design(),
                                    MassModel())
        assert caught.value.code is ResultCode.INVALID_INPUT


def test_igm_request_defaults_to_the_report_branch():
    query = conversions.igm_request(SolveIGM.Request(x=-0.5, y=0.4), Design())
    assert query.branch is Branch.REPORT
    assert (query.x, query.y) == (-0.5, 0.4)
    with pytest.raises(RequestError) as caught:
        conversions.igm_request(SolveIGM.Request(x=-0.5, y=0.4, branch='left'), Design())
    assert caught.value.code is ResultCode.INVALID_INPUT


def test_failure_fills_code_and_message():
    response = conversions.fail(SolveDGM.Response(), conversions.unreachable(5.0, 0.0))
    assert response.code == SolveIGM.Response.UNREACHABLE
    assert 'out of reach' in response.message


def test_evaluate_response_carries_every_point(report_params):
    evaluation = evaluate_design(report_params.design, report_params.mass,
                                 report_params.criterion)
    response = conversions.fill_evaluate_response(EvaluateDesign.Response(), evaluation)
    assert response.code == ResultCode.SUCCESS
    assert response.tau_max == evaluation.tau_max
    assert len(response.points) == len(evaluation.points)
    worst = response.points[evaluation.worst_index]
    assert (worst.x, worst.y, worst.torque) == (response.worst.x, response.worst.y,
                                                response.worst.torque)
    assert [p.criterion for p in response.points] == evaluation.values.J.tolist()


def defaults_of(params):
    """The optimiser node's defaults for the packaged configuration."""
    return conversions.OptimiserDefaults(design=params.design, mass=params.mass,
                                         grid=load_optimise_config().grid, bounds=Bounds.NONE)


def test_empty_goal_is_the_reports_problem(report_params):
    query = conversions.optimise_request(OptimiseDesign.Goal(), defaults_of(report_params))
    assert query.method is Method.PIPELINE
    assert query.grid.names == ('L1', 'L2', 'L3', 'alpha')
    assert query.grid.shape == (11, 11, 11, 11)
    np.testing.assert_allclose(query.grid.center, [0.6, 0.5, 0.2, 0.0])


def test_goal_grid_options(report_params):
    goal = OptimiseDesign.Goal(method='brute', optimise=['l1', 'alpha'], step=[0.01, 0.05],
                               n_min=[2], n_max=[3], bounds='grid')
    query = conversions.optimise_request(goal, defaults_of(report_params))
    assert query.method is Method.BRUTE and query.bounds is Bounds.GRID
    assert query.grid.names == ('L1', 'alpha')
    assert query.grid.shape == (6, 6)
    np.testing.assert_allclose(query.grid.step, [0.01, 0.05])


@pytest.mark.parametrize('fields, code', [
    ({'method': 'bogus'}, ResultCode.INVALID_INPUT),
    ({'optimise': ['L9']}, ResultCode.INVALID_INPUT),
    ({'bounds': 'box'}, ResultCode.INVALID_INPUT),
    ({'step': [-0.02]}, ResultCode.INVALID_GRID),
    ({'step': [0.02, 0.02]}, ResultCode.INVALID_GRID),
    ({'use_centre': True, 'centre': DesignMsg(l3=-1.0)}, ResultCode.INVALID_DESIGN),
    ({'n_min': [30], 'n_max': [30]}, ResultCode.INVALID_GRID),
    # 2001^4 = 1.6e13 designs: refused by the size, never built.
    ({'n_min': [1000], 'n_max': [1000]}, ResultCode.INVALID_GRID),
    # Inside the core's limits but beyond the physical domain: links up to 1500 m long.
    ({'optimise': ['l1'], 'step': [300.0], 'n_min': [0]}, ResultCode.INVALID_GRID),
    ({'optimise': ['l1'] * 6}, ResultCode.INVALID_INPUT),
    ({'step': [0.02] * 10_000}, ResultCode.INVALID_GRID),
    ({'method': 'x' * 10_000}, ResultCode.INVALID_INPUT),
])
def test_bad_goals_get_their_codes(report_params, fields, code):
    with pytest.raises(RequestError) as caught:
        conversions.optimise_request(OptimiseDesign.Goal(**fields), defaults_of(report_params))
    assert caught.value.code is code


class CountingSequence:
    """A float64[] field of `size` values that counts how many are read."""

    def __init__(self, size):
        self.size, self.read = size, 0

    def __len__(self):
        return self.size

    def __getitem__(self, index):
        self.read += 1
        return 0.5

    def __iter__(self):
        for index in range(self.size):
            yield self[index]


def test_a_long_array_is_refused_before_it_is_read():
    values = CountingSequence(10_000_000)
    with pytest.raises(RequestError, match='q must hold 2 values, got 10000000'):
        conversions.joint_vector('q', values)
    assert values.read == 0


def test_designs_outside_the_physical_domain_name_the_field():
    for field, value in (('l1', 1e155), ('l2', 1e-200), ('alpha', 1.6), ('l', math.inf)):
        msg = conversions.design_to_msg(Design())
        setattr(msg, field, value)
        with pytest.raises(ParameterError, match=rf'centre\.{field} must '):
            conversions.design_from_msg(msg, 'centre')


def test_evaluation_of_a_design_short_of_the_workspace_is_unreachable(report_params):
    evaluation = evaluate_design(Design(L1=0.2), report_params.mass, report_params.criterion)
    response = conversions.fill_evaluate_response(EvaluateDesign.Response(), evaluation)
    assert response.code == ResultCode.UNREACHABLE
    assert response.tau_max == math.inf
    assert [p.reachable for p in response.points] == evaluation.values.reachable.tolist()


def core_result(**changes):
    """A core OptimisationResult of the grid optimum, with `changes`."""
    summary = dict(min_J=1 / 676.73, tau_max=676.73, feasible=True, min_margin=0.01)
    fields = dict(method=Method.CULLING, names=('L1', 'L2', 'L3', 'alpha'),
                  xi=(0.62, 0.46, 0.28, -0.1), xi_full=(0.62, 0.46, 0.28, 0.15, -0.1),
                  evaluations=27032, seconds=0.03, cancelled=False, message='done')
    for name, value in changes.items():
        (summary if name in summary else fields)[name] = value
    return CoreResult(summary=DesignSummary(**summary), **fields)


def test_the_outcome_message_names_parameters_as_the_interfaces_do():
    result = conversions.fill_optimise_result(OptimiseDesign.Result(), core_result())
    assert result.code == ResultCode.SUCCESS
    outcome = result.outcome
    assert outcome.complete and outcome.method == 'culling'
    assert list(outcome.optimised) == ['l1', 'l2', 'l3', 'alpha']
    assert (outcome.design.l1, outcome.design.alpha) == (0.62, -0.1)
    assert (outcome.tau_max, outcome.evaluations) == (676.73, 27032)


@pytest.mark.parametrize('changes, code', [
    ({}, ResultCode.SUCCESS),
    ({'cancelled': True}, ResultCode.CANCELED),
    # Every design of the search misses a point: no finite torque bound, no success.
    ({'min_J': 0.0, 'tau_max': math.inf, 'feasible': False, 'min_margin': math.nan},
     ResultCode.UNREACHABLE),
    ({'min_J': 0.0, 'tau_max': math.inf, 'feasible': False}, ResultCode.SINGULAR),
])
def test_optimise_result_codes(changes, code):
    result = conversions.fill_optimise_result(OptimiseDesign.Result(), core_result(**changes))
    assert result.code == code
    assert result.outcome.complete is not changes.get('cancelled', False)


def test_only_a_result_at_least_as_meaningful_is_latched():
    def rank(**changes):
        return conversions.latch_rank(
            conversions.fill_optimise_result(OptimiseDesign.Result(), core_result(**changes)))

    assert rank() == 2
    assert rank(cancelled=True) == 1
    # Cancelled before a design was fully evaluated: nothing to keep.
    assert rank(cancelled=True, min_J=0.0, tau_max=math.inf) == 0
    assert rank(min_J=0.0, tau_max=math.inf, min_margin=math.nan) == 0
    # A brute force cancelled before its first chunk reports its grid's centre, summarised
    # (min_J > 0) but never evaluated by the run: it latched that, though nothing ran.
    assert rank(cancelled=True, evaluations=0) == 0
    # Cut short by the node's deadline or evaluation budget: like a cancelled run.
    limited = conversions.fill_optimise_result(OptimiseDesign.Result(),
                                               core_result(cancelled=True))
    limited.code = int(ResultCode.LIMIT_REACHED)
    assert conversions.latch_rank(limited) == 1
    assert conversions.latch_rank(conversions.fail(
        OptimiseDesign.Result(), RequestError(ResultCode.BUSY, 'busy'))) == 0


@pytest.mark.parametrize('fields, match', [
    ({'points': [Point(x=-0.5, y=0.4)] * 1001}, 'more than the 1000'),
    ({'points': [Point(x=1e308, y=0.4), Point(x=-0.5, y=0.4)]},
     r'points\[0\]\.x must lie in .* got 1e\+308'),
    ({'points': [Point(x=-0.5, y=0.4), Point(x=-0.5, y=math.nan)]},
     r'points\[1\]\.y must be finite'),
    # 0.001 m/s over the demo path: 2000 s, 2 million points at 1 kHz.
    ({'v_max': 0.001, 'rate_hz': 1000.0}, 'more than 100000'),
])
def test_plan_requests_are_bounded(report_params, fields, match):
    config = load_trajectory_config()
    with pytest.raises(RequestError, match=match) as caught:
        conversions.plan_request(PlanTrajectory.Request(**fields), report_params, config)
    assert caught.value.code is ResultCode.INVALID_INPUT
