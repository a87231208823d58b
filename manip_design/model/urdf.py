"""A URDF of the arm generated from the design: links, inertias, the loops cut into a tree.

The closed mechanism becomes a tree of two branches from the report's base frame F0, the
D-H chains of Tables 1 and 2, with one revolute joint for each of the seven joints of the
JointState stream:

    base_link --(fixed)--> base (F0) +-q1--> link1 --q2--> link4 --q3--> link6 --> tool0
                                     +-q1b-> link2 --q2b-> link3 --q3b-> link5 --q4b-->
                                             cut_link --> tool0_loop     (link3 --> elbow_loop)

Each joint turns about its z axis (the z axis of F0) by the joint's D-H angle, so the
positions of the JointState (eq. 20) drive it directly. Two loops are cut: loop 1 at the
massless cut link of Chain 2, whose end frame `tool0_loop` is the end frame F3 reached
through Chain 2 and coincides with `tool0` (F3 through Chain 1); loop 2 at the elbow, where
the vertex `elbow_loop` of link 3 coincides with the origin of link 4 (the elbow O1 on
link 1). A tree driven by all seven positions of one configuration therefore draws the
closed mechanism, both loops closed.

Frames: `base_link` is z-up (REP-103); the fixed joint to `base` turns it by pi/2 about x,
so that F0's y axis points up and its z axis, the axis of every joint, along -y of
base_link. `tool0` is F3 at the end-effector point O3. Every link frame is the frame of
the joint that moves it; the report's D-H frame of link i sits a_i along its x axis.

Inertial data come from `mass_properties.link_inertias` (the design, the mass model and
its inertia reading), moved from each link's D-H frame to its joint frame. Visual and
collision shapes are cylinders: the rods with their radii (r1 for links 1 and 4, r2 for
links 2 and 5), the edges of the triangular plates 3 and 6 with their thicknesses (r2 and
r1). Joint limits are those of the parallelogram angle limits in the working mode of the
report's workspace (see `joint_limits`); efforts and rates of the two actuators come from
config/urdf.yaml. Lengths in m, angles in rad, masses in kg.

The generator writes plain XML with the standard library: every number follows from the
core's formulas, which a xacro file would have to repeat in its own expression language.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from typing import Any, Sequence
from xml.etree import ElementTree

import numpy as np
import numpy.typing as npt

from .chains import chain_1, chain_2
from .criterion_settings import CriterionSettings
from .kinematics import (
    ACTIVE_JOINT_NAMES, CHAIN1_JOINT_NAMES, CHAIN2_JOINT_NAMES, JOINT_NAMES, PASSIVE_JACOBIAN,
    PASSIVE_JOINT_NAMES)
from .mass_properties import link_inertias
from .params import Design, MassModel
from ..config_files import load_layered, packaged_defaults
from ..errors import InputError, ParameterError
from ..validation import as_vectors, non_negative_number

CONFIG_FILE_NAME = 'urdf.yaml'
ROBOT_NAME = 'manip_design'
ROOT_LINK = 'base_link'
BASE_FRAME = 'base'
TOOL_FRAME = 'tool0'
# The other ends of the two cut loops (see the module's docstring).
LOOP1_END_FRAME = 'tool0_loop'
LOOP2_END_FRAME = 'elbow_loop'
LOOP2_START_FRAME = 'link4'
CUT_LINK = 'cut_link'
CHAIN1 = tuple(zip(CHAIN1_JOINT_NAMES, ('link1', 'link4', 'link6')))
CHAIN2 = tuple(zip(CHAIN2_JOINT_NAMES, ('link2', 'link3', 'link5', CUT_LINK)))
# base_link from F0: Rot(x, pi/2) takes F0's y (up) to base_link's z (REP-103).
BASE_LINK_FROM_F0_RPY = (0.5 * math.pi, 0.0, 0.0)
BASE_LINK_FROM_F0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# Angle of the vertex of link 3 seen from its joint q2b (a right isosceles triangle).
VERTEX_ANGLE = 0.25 * math.pi
# A cylinder's axis is its z axis: Rot(y, pi/2) lays it along the link's x axis.
ALONG_X_PITCH = 0.5 * math.pi
_DEFAULTS = packaged_defaults(CONFIG_FILE_NAME)
MATERIALS = {
    'rod': (0.20, 0.35, 0.75, 1.0),       # links 1 and 4, actuated
    'parallel': (0.85, 0.55, 0.15, 1.0),  # links 2 and 5 of the parallelogram
    'plate': (0.55, 0.55, 0.60, 1.0),     # the triangular plates 3 and 6
    'ground': (0.25, 0.25, 0.25, 1.0),    # the base offset of the parallelogram
}


@dataclass(frozen=True)
class ActuatorLimits:
    """Ratings of the two actuators, written into the <limit> of q1 and q2.

    Attributes
    ----------
    effort_nm : tuple of float
        Largest torque of q1 and q2 (N m).
    velocity_radps : tuple of float
        Largest rate of q1 and q2 (rad/s). The passive joints' rate limits follow from the
        constant map qd_passive = J_PA qd_active of eq. (37); their effort limit is 0, as
        nothing drives them.
    """

    effort_nm: tuple[float, ...] = tuple(_DEFAULTS['effort'])
    velocity_radps: tuple[float, ...] = tuple(_DEFAULTS['velocity'])

    def __post_init__(self) -> None:
        for name in ('effort_nm', 'velocity_radps'):
            values = getattr(self, name)
            if not isinstance(values, (list, tuple)) or len(values) != len(ACTIVE_JOINT_NAMES):
                raise ParameterError(f'{name} must hold 2 numbers (q1, q2), got {values!r}')
            object.__setattr__(self, name, tuple(
                non_negative_number(f'{name}[{i}]', v) for i, v in enumerate(values)))

    def passive_velocity_radps(self) -> np.ndarray:
        """Return the rate limits of [q3 q1b q2b q3b q4b] implied by the actuators', (5,)."""
        return np.abs(PASSIVE_JACOBIAN) @ np.array(self.velocity_radps)


def load_actuator_limits(path: str | os.PathLike[str] | None = None) -> ActuatorLimits:
    """Load ActuatorLimits from config/urdf.yaml, keys `effort` and `velocity` overridable."""
    data = load_layered(CONFIG_FILE_NAME, path)
    unknown = set(data) - {'effort', 'velocity'}
    if unknown:
        raise ParameterError(f'unknown key(s) in the URDF settings: {", ".join(sorted(unknown))}')
    return ActuatorLimits(effort_nm=data['effort'], velocity_radps=data['velocity'])


def joint_limits(design: Design, gamma_min: float) -> dict[str, tuple[float, float]]:
    """Return the position limits of the seven joints in the workspace's working mode.

    The angle limits of the criterion read |sin(q1 - alpha)| >= sin(gamma_min) (P2) and
    |cos(q1 + q2 - alpha)| >= sin(gamma_min) (P3). Over the report's workspace the arm
    works with q1 - alpha in [gamma_min, pi - gamma_min] and q1 + q2 - alpha in
    [pi/2 + gamma_min, 3 pi/2 - gamma_min]; leaving either interval means passing through a
    flat parallelogram. Each passive joint of eq. (20) is a function of one of the two
    sums, so each gets an interval of its own; q2 keeps (0, pi), the report's branch.

    Parameters
    ----------
    design : Design
    gamma_min : float
        Smallest parallelogram angle (rad).

    Returns
    -------
    dict of str to (float, float)
        (lower, upper) per joint name (rad).
    """
    gamma, alpha, beta = gamma_min, design.alpha, design.beta
    q1 = (alpha + gamma, alpha + math.pi - gamma)
    # theta = q1 + q2 - alpha, the direction of link 4 from the offset's.
    theta = (0.5 * math.pi + gamma, 1.5 * math.pi - gamma)
    return {
        'q1': q1,
        'q2': (0.0, math.pi),
        'q3': (math.pi - alpha - theta[1], math.pi - alpha - theta[0]),
        'q1b': q1,
        'q2b': (0.75 * math.pi + alpha - q1[1], 0.75 * math.pi + alpha - q1[0]),
        'q3b': (theta[0] - 0.75 * math.pi, theta[1] - 0.75 * math.pi),
        'q4b': (math.pi + beta - alpha - theta[1], math.pi + beta - alpha - theta[0]),
    }


def base_link_points(points_f0: npt.ArrayLike) -> np.ndarray:
    """Return points of F0 (shape (..., 2) or (..., 3), m) in base_link, shape (..., 3)."""
    points = np.asarray(points_f0, dtype=float)
    if points.ndim == 0 or points.shape[-1] not in (2, 3):
        raise InputError(f'points must have shape (..., 2) or (..., 3), got {points.shape}')
    if points.shape[-1] == 2:
        points = np.concatenate([points, np.zeros(points.shape[:-1] + (1,))], axis=-1)
    return points @ BASE_LINK_FROM_F0.T


@dataclass(frozen=True)
class _Link:
    """One moving link: its joint, its D-H length and the shapes that draw it."""

    joint: str
    name: str
    parent: str
    origin: tuple[float, float]
    length_m: float
    edges: tuple[tuple[tuple[Any, Any], tuple[Any, Any]], ...]
    radius_m: float
    material: str | None


def _links(design, mass_model):
    """Return the moving links of both chains in tree order."""
    first, second = chain_1(design), chain_2(design)
    l, L3, alpha = design.l, design.L3, design.alpha  # noqa: E741
    vertex = (l * math.cos(VERTEX_ANGLE), l * math.sin(VERTEX_ANGLE))
    # Link 6: the wrist O2, the end point O3, and the pin R of link 5 (joint q4b).
    pin_r = (l * math.sin(alpha), -l * math.cos(alpha))
    plate_6 = (((0.0, 0.0), (L3, 0.0)), ((L3, 0.0), pin_r), (pin_r, (0.0, 0.0)))
    a3 = float(second.a[1])
    plate_3 = (((0.0, 0.0), (a3, 0.0)), ((a3, 0.0), vertex), (vertex, (0.0, 0.0)))
    r1, r2 = mass_model.r1, mass_model.r2
    chain1_shapes = ((None, r1, 'rod'), (None, r1, 'rod'), (plate_6, r1, 'plate'))
    chain2_shapes = ((None, r2, 'parallel'), (plate_3, r2, 'plate'),
                     (None, r2, 'parallel'), ((), 0.0, None))
    links = []
    for chain, joints, shapes in ((first, CHAIN1, chain1_shapes),
                                  (second, CHAIN2, chain2_shapes)):
        parent, origin = BASE_FRAME, (float(chain.base[0, 3]), float(chain.base[1, 3]))
        for (joint, name), a_m, (shape, radius, material) in zip(joints, chain.a, shapes):
            a_m = float(a_m)
            # A rod without a shape of its own is drawn along its D-H length.
            edges = (((0.0, 0.0), (a_m, 0.0)),) if shape is None else shape
            links.append(_Link(joint, name, parent, origin, a_m, edges, radius, material))
            parent, origin = name, (a_m, 0.0)
    return links, vertex


def robot_description(design: Design, mass_model: MassModel,
                      criterion: CriterionSettings | None = None,
                      actuators: ActuatorLimits | None = None, name: str = ROBOT_NAME) -> str:
    """Return the URDF of one design as text.

    Parameters
    ----------
    design : Design
    mass_model : MassModel
        Masses, centres of mass and inertias (`link_inertias`, its inertia reading).
    criterion : CriterionSettings, optional
        Its gamma_min sets the joint limits; default: the report's settings.
    actuators : ActuatorLimits, optional
        Default: config/urdf.yaml.
    name : str
        The robot's name.

    Returns
    -------
    str
        The URDF document (UTF-8 XML, with its declaration).

    Raises
    ------
    InputError
        If `design` or `mass_model` are not a Design and a MassModel.
    """
    if not isinstance(design, Design):
        raise InputError(f'design must be a Design, got {type(design).__name__}')
    if not isinstance(mass_model, MassModel):
        raise InputError(f'mass_model must be a MassModel, got {type(mass_model).__name__}')
    criterion = criterion or CriterionSettings()
    actuators = actuators or load_actuator_limits()
    inertias = link_inertias(design.xi, mass_model)
    links, vertex = _links(design, mass_model)
    limits = joint_limits(design, criterion.gamma_min)
    velocity = dict(zip(JOINT_NAMES, (*actuators.velocity_radps,
                                      *actuators.passive_velocity_radps())))
    effort = dict(zip(JOINT_NAMES, (*actuators.effort_nm, *([0.0] * len(PASSIVE_JOINT_NAMES)))))

    robot, base = robot_root(
        name, f' Generated by manip_design from the design [L1 L2 L3 l alpha] = '
              f'{[float(v) for v in design.xi]} and the mass model [r1 r2 rho M Mmot] = '
              f'{[float(v) for v in mass_model.mu]} ({mass_model.inertia.value} inertias). ')
    offset = links[len(CHAIN1)].origin
    add_rod(base, (0.0, 0.0), offset, mass_model.r2, 'ground')
    for link in links:
        element = add_link(robot, link.name)
        body = inertias.get(link.name)
        if body is not None:
            # The D-H frame of the link lies a_i along the x axis of its joint frame.
            com = np.asarray(body.com, dtype=float) + np.array([link.length_m, 0.0, 0.0])
            add_inertial(element, float(body.mass), com, np.asarray(body.inertia_diag))
        for start, end in link.edges:
            add_rod(element, start, end, link.radius_m, link.material)
        joint = ElementTree.SubElement(robot, 'joint', name=link.joint, type='revolute')
        ElementTree.SubElement(joint, 'parent', link=link.parent)
        ElementTree.SubElement(joint, 'child', link=link.name)
        add_origin(joint, link.origin)
        ElementTree.SubElement(joint, 'axis', xyz='0 0 1')
        lower, upper = limits[link.joint]
        ElementTree.SubElement(joint, 'limit', lower=urdf_number(lower), upper=urdf_number(upper),
                               effort=urdf_number(effort[link.joint]),
                               velocity=urdf_number(velocity[link.joint]))
    last1, last2 = links[len(CHAIN1) - 1], links[-1]
    for frame, parent, xy, yaw in ((TOOL_FRAME, last1.name, (last1.length_m, 0.0), 0.0),
                                   (LOOP1_END_FRAME, last2.name, (last2.length_m, 0.0),
                                    -design.beta),
                                   (LOOP2_END_FRAME, 'link3', vertex, 0.0)):
        add_link(robot, frame)
        add_fixed_joint(robot, f'{parent}_to_{frame}', parent, frame, xy, (0.0, 0.0, yaw))
    ElementTree.indent(robot)
    return ('<?xml version="1.0" encoding="utf-8"?>\n'
            + ElementTree.tostring(robot, encoding='unicode') + '\n')


def robot_root(name: str, comment: str) -> tuple[Any, Any]:
    """Return a <robot> with its comment, materials, base_link and base (F0), and base."""
    robot = ElementTree.Element('robot', name=name)
    robot.append(ElementTree.Comment(comment))
    for material, rgba in MATERIALS.items():
        ElementTree.SubElement(ElementTree.SubElement(robot, 'material', name=material),
                               'color', rgba=urdf_numbers(rgba))
    add_link(robot, ROOT_LINK)
    base = add_link(robot, BASE_FRAME)
    add_fixed_joint(robot, f'{ROOT_LINK}_to_{BASE_FRAME}', ROOT_LINK, BASE_FRAME, (0.0, 0.0),
                    BASE_LINK_FROM_F0_RPY)
    return robot, base


def urdf_number(value: float) -> str:
    """Return the shortest text that reads back as the same float64.

    A parser of the URDF rebuilds the design exactly.
    """
    return repr(float(value))


def urdf_numbers(values: Sequence[float]) -> str:
    """Return the values as URDF writes a vector: space-separated, each exact."""
    return ' '.join(urdf_number(value) for value in values)


def add_link(robot: ElementTree.Element, name: str) -> ElementTree.Element:
    """Add an empty <link> to the robot and return it."""
    return ElementTree.SubElement(robot, 'link', name=name)


def add_origin(parent: ElementTree.Element, xy: npt.ArrayLike,
               rpy: Sequence[float] = (0.0, 0.0, 0.0), z: float = 0.0) -> ElementTree.Element:
    """Add an <origin> at (x, y, z) m, turned by roll-pitch-yaw `rpy` rad, to `parent`."""
    return ElementTree.SubElement(parent, 'origin', xyz=urdf_numbers((*np.ravel(xy), z)),
                                  rpy=urdf_numbers(rpy))


def add_fixed_joint(robot: ElementTree.Element, name: str, parent: str, child: str,
                    xy: npt.ArrayLike, rpy: Sequence[float]) -> None:
    """Add a fixed joint from link `parent` to link `child`, at `xy` m turned by `rpy` rad."""
    joint = ElementTree.SubElement(robot, 'joint', name=name, type='fixed')
    ElementTree.SubElement(joint, 'parent', link=parent)
    ElementTree.SubElement(joint, 'child', link=child)
    add_origin(joint, xy, rpy)


def add_inertial(link: ElementTree.Element, mass: float, com: npt.ArrayLike,
                 inertia_diag: npt.ArrayLike) -> None:
    """Add the link's <inertial>: mass (kg), centre of mass (m), principal inertias (kg m^2)."""
    com, inertia_diag = as_vectors('com', com, 3), as_vectors('inertia_diag', inertia_diag, 3)
    inertial = ElementTree.SubElement(link, 'inertial')
    add_origin(inertial, com[:2], z=com[2])
    ElementTree.SubElement(inertial, 'mass', value=urdf_number(mass))
    ElementTree.SubElement(
        inertial, 'inertia', ixx=urdf_number(inertia_diag[0]), ixy='0', ixz='0',
        iyy=urdf_number(inertia_diag[1]), iyz='0', izz=urdf_number(inertia_diag[2]))


def add_rod(link: ElementTree.Element, start: npt.ArrayLike, end: npt.ArrayLike,
            radius_m: float, material: str) -> None:
    """Add a visual and a collision cylinder from `start` to `end` in the link's plane."""
    start, end = as_vectors('start', start, 2), as_vectors('end', end, 2)
    length = float(np.linalg.norm(end - start))
    middle = 0.5 * (start + end)
    yaw = math.atan2(end[1] - start[1], end[0] - start[0])
    for kind in ('visual', 'collision'):
        shape = ElementTree.SubElement(link, kind)
        add_origin(shape, middle, (0.0, ALONG_X_PITCH, yaw))
        ElementTree.SubElement(ElementTree.SubElement(shape, 'geometry'), 'cylinder',
                               radius=urdf_number(radius_m), length=urdf_number(length))
        if kind == 'visual':
            ElementTree.SubElement(shape, 'material', name=material)
