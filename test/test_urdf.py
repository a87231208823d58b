"""The generated URDF read by Pinocchio's parser: kinematics, closed loops, masses, dynamics."""

import math
from xml.etree import ElementTree

from conftest import arm, random_configurations, random_designs, run_cli as run
import numpy as np
import pinocchio as pin
import pytest

from manip_design.cli import main
from manip_design.criteria.criterion import angle_margins
from manip_design.errors import InputError, ParameterError
from manip_design.mechanisms.registry import load_mechanism
from manip_design.model.chains import chain_coordinates, loop_geometry
from manip_design.model.dynamics import inverse_dynamics
from manip_design.model.kinematics import (
    ACTIVE_JOINT_NAMES, CHAIN_JACOBIAN, dgm, igm, JOINT_NAMES, passive_joints)
from manip_design.model.mass_properties import link_inertias
from manip_design.model.params import Design, InertiaReading, MassModel
from manip_design.model.urdf import (
    ActuatorLimits, base_link_points, joint_limits, load_actuator_limits,
    LOOP1_END_FRAME, LOOP2_END_FRAME, LOOP2_START_FRAME, robot_description, TOOL_FRAME)
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory

# Forward kinematics through the parsed tree and the closed form differ by rounding only.
POSITION_TOLERANCE_M = 1e-9
ROTATION_TOLERANCE = 1e-9
# Pinocchio's RNEA on the tree against the closed-form IDM: rounding of two derivations.
TORQUE_RELATIVE_TOLERANCE = 1e-9
CASES = 25


def tree_model(design, mass_model=None):
    text = robot_description(design, mass_model or MassModel())
    return pin.buildModelFromXML(text), text


def tree_configuration(model, q_chains):
    """Return Pinocchio's q for chain coordinates [q1 q2 q3 q1b q2b q3b q4b], by joint name."""
    q = np.zeros(model.nq)
    for name, value in zip(JOINT_NAMES, q_chains):
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def frame(model, data, name):
    return data.oMf[model.getFrameId(name)]


def test_the_movable_joints_are_the_joint_states():
    model, _ = tree_model(Design())
    assert set(model.names[1:]) == set(JOINT_NAMES)
    assert model.nq == model.nv == len(JOINT_NAMES)  # one angle each, no cos/sin pair


def test_the_declared_pallet_loader_names_the_same_joints():
    spec = load_mechanism('pallet-loader').spec
    assert set(spec.joint_names) == set(JOINT_NAMES)
    assert tuple(spec.joint_names[i] for i in spec.active) == ACTIVE_JOINT_NAMES


def test_tool0_is_the_dgm_and_both_loops_close(rng):
    for xi, q_active in zip(random_designs(rng, CASES), random_configurations(rng, CASES)):
        design = Design.from_xi(xi)
        model, _ = tree_model(design)
        data = model.createData()
        q_chains = np.concatenate([q_active, passive_joints(q_active, design)])
        pin.framesForwardKinematics(model, data, tree_configuration(model, q_chains))
        tool = frame(model, data, TOOL_FRAME)
        np.testing.assert_allclose(tool.translation, base_link_points(dgm(q_active, design)),
                                   rtol=0, atol=POSITION_TOLERANCE_M)
        # Loop 1: F3 through Chain 2 is F3 through Chain 1, position and orientation.
        loop_end = frame(model, data, LOOP1_END_FRAME)
        np.testing.assert_allclose(loop_end.translation, tool.translation, rtol=0,
                                   atol=POSITION_TOLERANCE_M)
        np.testing.assert_allclose(loop_end.rotation, tool.rotation, rtol=0,
                                   atol=ROTATION_TOLERANCE)
        # Loop 2: the vertex of link 3 is the elbow O1.
        np.testing.assert_allclose(frame(model, data, LOOP2_END_FRAME).translation,
                                   frame(model, data, LOOP2_START_FRAME).translation,
                                   rtol=0, atol=POSITION_TOLERANCE_M)
        # Link 6 stays horizontal: tool0's x axis is -x0, its z axis F0's z.
        np.testing.assert_allclose(tool.rotation[:, 0], base_link_points([-1.0, 0.0]),
                                   atol=ROTATION_TOLERANCE)


def test_base_link_is_z_up_and_base_is_the_reports_frame():
    model, _ = tree_model(Design())
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    base = frame(model, data, 'base')
    np.testing.assert_allclose(base.translation, 0.0, atol=1e-15)
    # F0's y axis (up, against gravity) is base_link's z axis.
    np.testing.assert_allclose(base.rotation @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(base.rotation, pin.rpy.rpyToMatrix(math.pi / 2, 0.0, 0.0))


@pytest.mark.parametrize('reading', list(InertiaReading))
def test_total_mass_and_inverse_dynamics_are_the_models(rng, reading):
    mass_model = MassModel(inertia=reading)
    for xi, q_active in zip(random_designs(rng, CASES), random_configurations(rng, CASES)):
        design = Design.from_xi(xi)
        model, _ = tree_model(design, mass_model)
        links = link_inertias(design.xi, mass_model)
        expected_mass = sum(float(body.mass) for body in links.values())
        assert pin.computeTotalMass(model) == pytest.approx(expected_mass, rel=1e-12)
        # Gravity along -y0 is along -z of the tree's root base_link. RNEA over the cut
        # chains, mapped back to the actuators by tau = H^T tau_chains (eq. 47), is the
        # closed form's IDM.
        model.gravity = pin.Motion(base_link_points([0.0, -mass_model.gravity]), np.zeros(3))
        data = model.createData()
        qd_active, qdd_active = rng.normal(0.0, 1.0, 2), rng.normal(0.0, 3.0, 2)
        q_chains = np.concatenate([q_active, passive_joints(q_active, design)])
        order = [model.joints[model.getJointId(name)].idx_v for name in JOINT_NAMES]
        h_tree = np.zeros((model.nv, 2))
        h_tree[order] = CHAIN_JACOBIAN
        tau_tree = pin.rnea(model, data, tree_configuration(model, q_chains),
                            h_tree @ qd_active, h_tree @ qdd_active)
        expected = inverse_dynamics(*arm(design, mass_model), q_active, qd_active, qdd_active)
        np.testing.assert_allclose(h_tree.T @ tau_tree, expected,
                                   rtol=TORQUE_RELATIVE_TOLERANCE,
                                   atol=TORQUE_RELATIVE_TOLERANCE * np.abs(expected).max())


def test_cylinders_are_the_links_with_their_radii(rng):
    mass_model = MassModel()
    radius = {'base': mass_model.r2, 'link1': mass_model.r1, 'link4': mass_model.r1,
              'link6': mass_model.r1, 'link2': mass_model.r2, 'link3': mass_model.r2,
              'link5': mass_model.r2}
    design = Design.from_xi(random_designs(rng, 1)[0])
    q_active = igm([-0.5, 0.45], design).q_active
    model, text = tree_model(design, mass_model)
    q_chains = chain_coordinates(q_active, passive_joints(q_active, design))
    geometry = loop_geometry(q_chains, design)
    joints = np.vstack([geometry.frames_1[:, :3, 3], geometry.frames_2[:, :3, 3]])
    joints = base_link_points(joints)
    data = model.createData()
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        geometries = pin.buildGeomFromUrdfString(model, text, kind)
        geometry_data = pin.GeometryData(geometries)
        pin.updateGeometryPlacements(model, data, geometries, geometry_data,
                                     tree_configuration(model, q_chains))
        assert geometries.ngeoms == 11  # base, 5 rods, 2 triangles of 3 edges
        for shape, placement in zip(geometries.geometryObjects, geometry_data.oMg):
            link = model.frames[shape.parentFrame].name
            assert isinstance(shape.geometry, pin.hppfcl.Cylinder)
            assert shape.geometry.radius == radius[link]
            axis = placement.rotation[:, 2] * shape.geometry.halfLength
            # Both ends of every cylinder are joints of the closed mechanism.
            for end in (placement.translation - axis, placement.translation + axis):
                assert np.min(np.linalg.norm(joints - end, axis=1)) < POSITION_TOLERANCE_M


def test_joint_limits_are_the_angle_limits(rng, report_params):
    gamma_min = report_params.criterion.gamma_min
    for xi in random_designs(rng, 5):
        design = Design.from_xi(xi)
        limits = np.array([joint_limits(design, gamma_min)[name] for name in JOINT_NAMES])
        q_active = np.column_stack([rng.uniform(-np.pi, np.pi, 4000),
                                    rng.uniform(0.0, np.pi, 4000)])
        q_chains = np.column_stack([q_active, passive_joints(q_active, design)])
        inside = np.all((q_chains >= limits[:, 0]) & (q_chains <= limits[:, 1]), axis=1)
        assert 100 < inside.sum() < 4000
        margins = np.minimum(*angle_margins(q_active, design.xi, gamma_min))
        assert np.all(margins[inside] >= -1e-12)
    # The demo path of the nominal design and of the grid optimum stays inside.
    config = load_trajectory_config()
    for xi in ([0.6, 0.5, 0.2, 0.15, 0.0], [0.62, 0.46, 0.28, 0.15, -0.1]):
        params = report_params.with_design(Design.from_xi(xi))
        samples = sample_trajectory(config.plan(), params, config.rate_hz)
        limits = joint_limits(params.design, gamma_min)
        q_chains = np.column_stack([samples.q_active, samples.q_passive])
        for column, name in enumerate(JOINT_NAMES):
            assert np.all(q_chains[:, column] >= limits[name][0]), name
            assert np.all(q_chains[:, column] <= limits[name][1]), name


def test_limits_of_the_actuators_and_the_passive_joints():
    limits = ActuatorLimits(effort_nm=(800.0, 400.0), velocity_radps=(1.5, 0.5))
    root = ElementTree.fromstring(robot_description(Design(), MassModel(), actuators=limits))
    values = {joint.get('name'): joint.find('limit').attrib
              for joint in root.iter('joint') if joint.get('type') == 'revolute'}
    assert [float(values[name]['effort']) for name in JOINT_NAMES] == [800, 400, 0, 0, 0, 0, 0]
    # q3 = pi - q1 - q2, q1b = q1, q2b = ... - q1, q3b = q1 + q2 - ..., q4b = ... - q1 - q2.
    assert [float(values[name]['velocity']) for name in JOINT_NAMES] == [
        1.5, 0.5, 2.0, 1.5, 1.5, 2.0, 2.0]
    assert load_actuator_limits() == ActuatorLimits()
    with pytest.raises(ParameterError, match='effort_nm'):
        ActuatorLimits(effort_nm=(1.0,))
    with pytest.raises(ParameterError, match='velocity_radps'):
        ActuatorLimits(velocity_radps=(1.0, -1.0))


def test_urdf_command_prints_or_writes_the_description(capsys, tmp_path):
    xi = ['0.62', '0.46', '0.28', '0.15', '-0.1']
    assert main(['urdf', '--xi', *xi, '--inertia', 'physical']) == 0
    printed = capsys.readouterr().out
    expected = robot_description(Design.from_xi([float(v) for v in xi]),
                                 MassModel(inertia='physical'))
    assert printed == expected
    out = tmp_path / 'arm.urdf'
    assert main(['urdf', '--xi', *xi, '--inertia', 'physical', '--out', str(out)]) == 0
    assert capsys.readouterr().out == ''
    assert out.read_text(encoding='utf-8') == expected


@pytest.mark.parametrize('argv', [
    ['--xi', '0.6', '0.5', '0.1', '0.15', '1.4'],   # L3 - l sin(alpha) < 0: no loop 1
    ['--xi', '0.6', '0.5', '0.2', '0.15', '1.6'],   # |alpha| >= pi/2
    ['--xi', '0.6', '-0.5', '0.2', '0.15', '0.0'],
    ['--xi', '0.6', 'nan', '0.2', '0.15', '0.0'],
])
def test_a_design_that_cannot_be_assembled_gets_no_urdf(capsys, tmp_path, argv):
    out = tmp_path / 'arm.urdf'
    code, printed, error = run(capsys, 'urdf', *argv, '--out', str(out))
    assert code == 2 and printed == '' and len(error.splitlines()) == 1
    assert not out.exists()


def test_robot_description_refuses_what_is_not_a_design():
    with pytest.raises(InputError, match='Design'):
        robot_description(Design().xi, MassModel())
    with pytest.raises(InputError, match='MassModel'):
        robot_description(Design(), MassModel().mu)
