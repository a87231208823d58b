"""Node parameters as an integrator meets them: descriptors, ranges, choices, refusals."""

import math

import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.parameter import Parameter
from ros_processes import DUPLICATE_WAIT_VARIABLE, QUICK_DUPLICATE_WAIT_S
import yaml

from manip_design.errors import ManipDesignError, ParameterError
from manip_design.model.params import load_params
from manip_design.ros import optimiser_node, trajectory_node
from manip_design.ros.model_node import ModelNode
from manip_design.ros.optimiser_node import OptimiserNode
from manip_design.ros.parameters import DOMAIN, model_params_from_values, model_specs
from manip_design.ros.trajectory_node import TrajectoryNode

NODES = (ModelNode, OptimiserNode, TrajectoryNode)
# ROS's own parameter of every node.
ROS_PARAMETERS = {'use_sim_time'}
CHOICES = {'inertia': 'one of: report, physical',
           'local_method': 'one of: nelder-mead, epigraph',
           'solver': "one of: '', closed-form, generic"}
# The design vector of a declared mechanism: unset (its file's nominal design) or numbers.
ARRAYS = {'design.xi': (ParameterType.PARAMETER_NOT_SET,
                        ParameterType.PARAMETER_DOUBLE_ARRAY)}


@pytest.fixture
def context(monkeypatch):
    """An rclpy context of the test's own, nothing beyond the process."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def make(node_type, context, **parameters):
    return node_type(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in parameters.items()])


@pytest.mark.parametrize('node_type', NODES, ids=lambda t: t.__name__)
def test_every_parameter_describes_its_range_or_choices(node_type, context):
    node = make(node_type, context)
    try:
        names = sorted(set(node._parameters) - ROS_PARAMETERS)
        for name, descriptor in zip(names, node.describe_parameters(names)):
            assert descriptor.description, name
            if descriptor.type == ParameterType.PARAMETER_DOUBLE:
                [interval] = descriptor.floating_point_range
                assert interval.from_value < node.get_parameter(name).value <= interval.to_value
                assert descriptor.additional_constraints.startswith(('in [', 'in (')), name
            elif descriptor.type == ParameterType.PARAMETER_INTEGER:
                [interval] = descriptor.integer_range
                assert interval.from_value <= node.get_parameter(name).value <= interval.to_value
            elif name in CHOICES:
                assert descriptor.additional_constraints == CHOICES[name]
            elif name in ARRAYS:
                assert descriptor.type in ARRAYS[name] and descriptor.read_only, name
            else:
                # Files are strings, options booleans: neither has a range.
                assert descriptor.type in (ParameterType.PARAMETER_STRING,
                                           ParameterType.PARAMETER_BOOL), name
        # The model every node shares: design, payload, motor, rods, density, workspace.
        for name in ('design.l1', 'design.alpha', 'mass.m', 'mass.mmot', 'mass.r1', 'mass.r2',
                     'mass.rho', 'workspace.x_min', 'workspace.y_max', 'workspace.dx'):
            assert name in names
    finally:
        node.destroy_node()


def test_the_trajectory_limits_are_parameters(context):
    node = make(TrajectoryNode, context, v_max=0.5, a_max=2.0, autostart=False)
    try:
        assert node._plan.v_max_mps == 0.5 and node._plan.a_max_mps2 == 2.0
        [v_max] = node.describe_parameters(['v_max'])
        assert v_max.read_only
        assert v_max.floating_point_range[0].to_value == DOMAIN['v_max'].upper
    finally:
        node.destroy_node()


def test_out_of_range_sets_are_refused_by_rcl(context):
    node = make(OptimiserNode, context)
    try:
        for name, value in (('design.l1', 1e308), ('design.alpha', 1.6), ('mass.m', -1.0),
                            ('max_grid_designs', 0)):
            [result] = node.set_parameters([Parameter(name, value=value)])
            assert not result.successful
            # rcl's own wording: the descriptor refused it, before any callback ran.
            assert result.reason.startswith(f'Parameter {name} out of range'), result.reason
        [result] = node.set_parameters([Parameter('local_method', value='simplex')])
        assert not result.successful and 'nelder-mead' in result.reason
    finally:
        node.destroy_node()


@pytest.mark.parametrize('node_type, name, value, named', [
    (OptimiserNode, 'feedback_rate_hz', 1e-300, 'feedback_rate_hz must lie in [0.1, 100] Hz'),
    (OptimiserNode, 'feedback_rate_hz', 1e9, 'feedback_rate_hz must lie in [0.1, 100] Hz'),
    (OptimiserNode, 'feedback_rate_hz', 0.0, 'feedback_rate_hz'),
    (OptimiserNode, 'local_method', 'simplex', 'local_method'),
    (TrajectoryNode, 'rate_hz', 100000.0, 'rate_hz must lie in [1, 1000] Hz'),
    (TrajectoryNode, 'rate_hz', 'fast', 'rate_hz'),
    (ModelNode, 'design.l1', 1e308, 'design.l1 must lie in [1e-06, 1000] m'),
    (ModelNode, 'mass.rho', math.nan, 'mass.rho'),
])
def test_invalid_start_values_are_one_clear_error(context, node_type, name, value, named):
    with pytest.raises(ParameterError) as caught:
        make(node_type, context, **{name: value})
    assert named in str(caught.value)
    assert '\n' not in str(caught.value) and len(str(caught.value)) < 300


def write_yaml(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    return str(path)


def test_a_grid_no_goal_can_search_refuses_the_start(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    # With discovery off no other node can be found: the test processes' short look for one.
    monkeypatch.setenv(DUPLICATE_WAIT_VARIABLE, str(QUICK_DUPLICATE_WAIT_S))
    # 2001^4 = 1.6e13 designs: every default goal would abort.
    huge = write_yaml(tmp_path, 'huge.yaml', {'grid': {'n_min': 1000, 'n_max': 1000}})
    code = optimiser_node.main(['optimiser', '--ros-args', '-p', f'optimise_file:={huge}'])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(lines) == 1 and 'the grid holds 1.603e+13 designs' in lines[0]


def test_a_live_change_that_breaks_the_default_goal_is_refused(context):
    node = make(OptimiserNode, context)
    try:
        # 11^4 designs: within 10000, no longer.
        [result] = node.set_parameters([Parameter('max_grid_designs', value=10_000)])
        assert not result.successful and '14641' in result.reason
        # The default grid follows the design: l3 = 0.05 puts its centre 0.05 - 5 x 0.02 < 0.
        [result] = node.set_parameters([Parameter('design.l3', value=0.05)])
        assert not result.successful and 'l3' in result.reason.lower()
        assert node.get_parameter('design.l3').value == 0.2
    finally:
        node.destroy_node()


def test_an_infeasible_start_design_refuses_the_trajectory_node(context):
    # The report's other assemblable designs may still break the angle limits on the path.
    with pytest.raises(ManipDesignError, match='angle limits'):
        make(TrajectoryNode, context, **{'design.alpha': 1.2, 'design.l3': 0.14})


def test_model_specs_round_trip(report_params):
    values = {spec.name: spec.default for spec in model_specs(report_params)}
    assert model_params_from_values(report_params, values) == report_params
    assert load_params() == report_params
    assert trajectory_node.RATE_INTERVAL.upper == 1000.0


def test_a_whole_number_for_a_float_parameter_is_that_float(context):
    # -p rate_hz:=1000 (an integer to rclpy) was refused for the float parameter rate_hz.
    node = make(TrajectoryNode, context, rate_hz=1000, v_max=1, autostart=False)
    try:
        assert node.get_parameter('rate_hz').value == 1000.0
        assert node.get_parameter('rate_hz').type_ == Parameter.Type.DOUBLE
        assert node.get_parameter('v_max').value == 1.0
    finally:
        node.destroy_node()


def test_an_undeclared_parameter_is_refused_by_its_name(context):
    node = make(ModelNode, context)
    try:
        with pytest.raises(rclpy.exceptions.ParameterNotDeclaredException,
                           match=r"\['no_such'\]"):
            node.set_parameters_atomically([Parameter('no_such', value=1.0)])
    finally:
        node.destroy_node()
