"""The generated ROS 2 interfaces: types, result codes, defaults and one service round trip."""

import math
import os
import time

from geometry_msgs.msg import Point
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message

from manip_design.action import OptimiseDesign
from manip_design.msg import CriterionPoint, Design, OptimisationResult
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM

# One value, one meaning, in every interface of the package.
CODES = {
    'SUCCESS': 0,
    'INVALID_INPUT': 1,
    'UNREACHABLE': 2,
    'INVALID_DESIGN': 3,
    'INVALID_GRID': 4,
    'CANCELED': 5,
    'BUSY': 6,
    'OUTSIDE_LIMITS': 7,
    'SINGULAR': 8,
    'CLUSTER_UNAVAILABLE': 9,
    'LIMIT_REACHED': 10,
    'NOT_ACTIVE': 11,
    'INTERNAL_ERROR': 255,
}
RESPONSES = {
    SolveIGM.Response: {'SUCCESS', 'INVALID_INPUT', 'UNREACHABLE', 'INVALID_DESIGN',
                        'NOT_ACTIVE', 'INTERNAL_ERROR'},
    SolveDGM.Response: {'SUCCESS', 'INVALID_INPUT', 'INVALID_DESIGN', 'NOT_ACTIVE',
                        'INTERNAL_ERROR'},
    SolveIDM.Response: {'SUCCESS', 'INVALID_INPUT', 'INVALID_DESIGN', 'NOT_ACTIVE',
                        'INTERNAL_ERROR'},
    EvaluateDesign.Response: {'SUCCESS', 'INVALID_INPUT', 'UNREACHABLE', 'INVALID_DESIGN',
                              'SINGULAR', 'NOT_ACTIVE', 'INTERNAL_ERROR'},
    OptimiseDesign.Result: {'SUCCESS', 'INVALID_INPUT', 'UNREACHABLE', 'INVALID_DESIGN',
                            'INVALID_GRID', 'CANCELED', 'BUSY', 'SINGULAR', 'CLUSTER_UNAVAILABLE',
                            'LIMIT_REACHED', 'INTERNAL_ERROR'},
    PlanTrajectory.Response: {'SUCCESS', 'INVALID_INPUT', 'UNREACHABLE', 'INVALID_DESIGN',
                              'OUTSIDE_LIMITS', 'NOT_ACTIVE', 'INTERNAL_ERROR'},
}
# Every array and string a client sends has an upper bound: no request can make a node copy
# a huge input (the middleware's buffers for one, kept for reuse, took a node from 117 MB to
# 206 MB per 10 million values, never given back). (type, field): bound.
REQUEST_BOUNDS = {
    (SolveDGM.Request, 'q'): 16,
    (SolveIDM.Request, 'q'): 16, (SolveIDM.Request, 'qd'): 16, (SolveIDM.Request, 'qdd'): 16,
    (SolveIDM.Request, 'force'): 16, (SolveIDM.Request, 'inertia'): 256,
    (SolveIGM.Request, 'branch'): 256,
    (EvaluateDesign.Request, 'force'): 16, (EvaluateDesign.Request, 'payloads'): 64,
    (EvaluateDesign.Request, 'path'): 2048, (EvaluateDesign.Request, 'criterion'): 256,
    (EvaluateDesign.Request, 'inertia'): 256, (EvaluateDesign.Request, 'aggregate'): 256,
    (PlanTrajectory.Request, 'points'): 1024, (PlanTrajectory.Request, 'inertia'): 256,
    (OptimiseDesign.Goal, 'method'): 256, (OptimiseDesign.Goal, 'optimise'): 16,
    (OptimiseDesign.Goal, 'step'): 16, (OptimiseDesign.Goal, 'n_min'): 16,
    (OptimiseDesign.Goal, 'n_max'): 16, (OptimiseDesign.Goal, 'bounds'): 256,
    (OptimiseDesign.Goal, 'inertia'): 256, (OptimiseDesign.Goal, 'criterion'): 256,
    (OptimiseDesign.Goal, 'aggregate'): 256, (OptimiseDesign.Goal, 'force'): 16,
    (OptimiseDesign.Goal, 'payloads'): 64, (OptimiseDesign.Goal, 'path'): 2048,
}
REQUEST_TYPES = (SolveDGM.Request, SolveIDM.Request, SolveIGM.Request, EvaluateDesign.Request,
                 PlanTrajectory.Request, OptimiseDesign.Goal)
NOMINAL = {'l1': 0.6, 'l2': 0.5, 'l3': 0.2, 'l': 0.15, 'alpha': 0.0}
DEADLINE_S = 10.0


def constants(message_type):
    """Map the constants of a generated message type to their values."""
    names = type(message_type).__prepare__(message_type.__name__, ())
    return {name: value for name, value in names.items() if not name.endswith('__DEFAULT')}


@pytest.mark.parametrize('response_type', list(RESPONSES), ids=lambda t: t.__name__)
def test_result_codes(response_type):
    codes = {name: value for name, value in constants(response_type).items()
             if isinstance(value, int)}
    assert set(codes) == RESPONSES[response_type]
    assert codes == {name: CODES[name] for name in codes}
    assert len(set(codes.values())) == len(codes)
    fields = response_type.get_fields_and_field_types()
    assert fields['code'] == 'uint8'
    assert fields['message'] == 'string'
    assert response_type().code == CODES['SUCCESS']


def test_every_array_and_string_of_a_request_is_bounded():
    for request_type in REQUEST_TYPES:
        for field, text in request_type.get_fields_and_field_types().items():
            if text in ('boolean', 'double', 'int32') or text.startswith('manip_design/'):
                continue
            # 'sequence<double, 16>', 'string<256>', 'sequence<string<256>, 16>'
            assert text.endswith(f'{REQUEST_BOUNDS[request_type, field]}>'), (request_type, field)


def too_long(request_type, field, length):
    text = request_type.get_fields_and_field_types()[field]
    item = {'sequence<geometry_msgs/Point, 1024>': Point(), 'sequence<uint32, 16>': 1,
            'sequence<string<256>, 16>': 'l1'}.get(text, 0.5)
    return [item] * length


SEQUENCES = [key for key in REQUEST_BOUNDS
             if key[0].get_fields_and_field_types()[key[1]].startswith('sequence')]


@pytest.mark.parametrize('key', SEQUENCES, ids=lambda key: f'{key[0].__name__}.{key[1]}')
def test_a_client_cannot_send_a_sequence_beyond_its_bound(key):
    request_type, field = key
    bound = REQUEST_BOUNDS[key]
    # At the bound it is a request; one more and the client's middleware refuses to send it.
    # (The bounds of strings are declared, but neither rclpy nor Fast DDS enforces them: the
    # nodes refuse a long choice by its length, before reading it.)
    serialize_message(request_type(**{field: too_long(request_type, field, bound)}))
    # rclpy's RMWError, a RuntimeError: 'array size exceeds upper bound'.
    with pytest.raises(RuntimeError, match='serialize'):
        serialize_message(request_type(**{field: too_long(request_type, field, bound + 1)}))


def test_design_defaults_are_the_nominal_design():
    design = Design()
    assert {name: getattr(design, name) for name in NOMINAL} == NOMINAL
    # Any mechanism's design vector first, then the pallet loader's named fields.
    assert list(Design.get_fields_and_field_types()) == ['mechanism', 'xi', 'names',
                                                         *NOMINAL]
    assert (design.mechanism, list(design.xi), list(design.names)) == ('', [], [])


def test_request_defaults():
    igm = SolveIGM.Request(x=-0.5, y=0.4)
    assert igm.use_design is False
    assert igm.branch == ''
    assert igm.design == Design()
    assert {SolveIGM.Request.BRANCH_REPORT, SolveIGM.Request.BRANCH_OTHER} == {'report', 'other'}
    for request_type in (SolveDGM.Request, SolveIDM.Request, EvaluateDesign.Request):
        assert request_type().use_design is False
    idm = SolveIDM.Request()
    assert (list(idm.q), list(idm.qd), list(idm.qdd), idm.inertia) == ([], [], [], '')
    for request_type in (SolveIDM.Request, EvaluateDesign.Request, OptimiseDesign.Goal):
        assert request_type.INERTIA_REPORT == 'report'
        assert request_type.INERTIA_PHYSICAL == 'physical'


def test_goal_defaults_ask_for_the_reports_problem():
    goal = OptimiseDesign.Goal()
    assert goal.method == ''
    assert {goal.METHOD_BRUTE, goal.METHOD_CULLING, goal.METHOD_NELDER_MEAD,
            goal.METHOD_EPIGRAPH, goal.METHOD_PIPELINE} == {
        'brute', 'culling', 'nelder-mead', 'epigraph', 'pipeline'}
    assert {goal.BOUNDS_GRID, goal.BOUNDS_NONE} == {'grid', 'none'}
    assert goal.use_centre is False
    assert goal.centre == Design()
    assert (list(goal.optimise), list(goal.step), list(goal.n_min), list(goal.n_max)) == (
        [], [], [], [])
    assert (goal.bounds, goal.inertia) == ('', '')


def test_the_optimisation_outcome_is_a_message_of_its_own():
    # A topic's type must be a msg/ type: ros2cli and rosbag2 cannot look up an action's
    # inner types.
    assert OptimisationResult.__module__.startswith('manip_design.msg')
    assert OptimiseDesign.Result.get_fields_and_field_types() == {
        'code': 'uint8', 'message': 'string', 'outcome': 'manip_design/OptimisationResult',
        'designs': 'sequence<manip_design/RankedDesign>', 'criterion': 'string'}
    fields = OptimisationResult.get_fields_and_field_types()
    assert list(fields) == ['complete', 'method', 'optimised', 'design', 'min_j', 'tau_max',
                            'feasible', 'min_margin', 'evaluations', 'seconds']
    # One naming convention: every field of every interface is lowercase snake_case.
    for message_type in (OptimisationResult, Design, CriterionPoint, OptimiseDesign.Goal,
                         EvaluateDesign.Request, SolveIDM.Request):
        assert all(name == name.lower() for name in message_type.get_fields_and_field_types())


def test_response_arrays():
    assert len(SolveIGM.Response().q) == 2
    # The passive joints are the mechanism's: the pallet loader's five, the five-bar's two.
    assert len(SolveIGM.Response().q_passive) == 0
    assert len(SolveDGM.Response().jacobian) == 4
    idm = SolveIDM.Response()
    assert (len(idm.tau), len(idm.mass_matrix), len(idm.gravity),
            len(idm.velocity_torques)) == (2, 4, 2, 2)
    assert len(SolveDGM.Response().q_passive) == 0
    evaluation = EvaluateDesign.Response(points=[CriterionPoint(x=-0.97, y=0.2)] * 45)
    assert len(evaluation.points) == 45


@pytest.fixture
def ros_context(monkeypatch):
    """Yield an rclpy context of its own that sends nothing beyond this process."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'OFF'
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def spin_until(executor, done):
    """Spin the executor until done() holds, for at most DEADLINE_S."""
    deadline = time.monotonic() + DEADLINE_S
    while not done():
        assert time.monotonic() < deadline, 'timed out'
        executor.spin_once(timeout_sec=0.05)


def test_solve_igm_round_trip(ros_context):
    node = rclpy.create_node('test_interfaces', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    requests = []

    def solve(request, response):
        requests.append(request)
        response.code = response.SUCCESS
        response.message = 'dummy IGM'
        response.reachable = True
        response.within_limits = True
        response.q = [math.atan2(request.y, request.x), request.design.l1]
        response.q_passive = [0.1, 0.2, 0.3, 0.4, 0.5]
        return response

    try:
        node.create_service(SolveIGM, 'manip_design/solve_igm', solve)
        client = node.create_client(SolveIGM, 'manip_design/solve_igm')
        spin_until(executor, client.service_is_ready)
        future = client.call_async(SolveIGM.Request(x=-0.5, y=0.4))
        spin_until(executor, future.done)
        response = future.result()
    finally:
        executor.shutdown()
        node.destroy_node()

    assert len(requests) == 1
    assert (requests[0].x, requests[0].y, requests[0].branch) == (-0.5, 0.4, '')
    assert requests[0].use_design is False
    assert response.code == SolveIGM.Response.SUCCESS
    assert response.message == 'dummy IGM'
    assert response.reachable and response.within_limits
    assert list(response.q) == pytest.approx([math.atan2(0.4, -0.5), 0.6])
    assert list(response.q_passive) == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])
