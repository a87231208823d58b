"""Node parameters, declared once: type, default, description, range or choices, validation.

Each node lists its parameters as ParameterSpec rows. `declare` declares them on the node
with descriptors, so that `ros2 param describe` shows the description, the range
(FloatingPointRange, IntegerRange) or the choices, and rcl itself refuses a value out of
range; it validates the start-up values and refuses invalid live changes with a reason. The
node then builds a plain settings object from the values and hands that to the core.

Names follow one convention with the message fields: lowercase snake_case (ROS requires it
of message fields), the report's symbols where it has them, grouped like config/model.yaml:
the parameter `design.l1` is the field `design.l1` of a request.
"""

from dataclasses import dataclass, replace
import math
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..errors import ManipDesignError, ParameterError
from ..model import domain
from ..model.criterion_settings import Workspace
from ..model.domain import Interval
from ..model.params import Design, DESIGN_NAMES, load_params, ModelParams, parse_inertia_reading
from ..motion.trajectory import MAX_ACCELERATION_MPS2, MAX_SPEED_MPS

Value = Any


# The physical domain of every model input, from the core (model.domain), by the names of the
# parameters and request fields that carry it: parameter ranges, request checks and the fuzz
# tests all read it from here.
DOMAIN: Dict[str, Interval] = {
    **domain.DESIGN_INTERVALS,
    **domain.MASS_INTERVALS,
    'workspace': domain.POSITION_M,
    'workspace_step': domain.LENGTH_M,
    'q': domain.JOINT_POSITION_RAD,
    'qd': domain.JOINT_RATE_RAD_S,
    'qdd': domain.JOINT_ACCELERATION_RAD_S2,
    # The core's limits of a trajectory (motion.trajectory.motion_limits): positive, at most.
    'v_max': Interval(1e-6, MAX_SPEED_MPS, 'm/s'),
    'a_max': Interval(1e-6, MAX_ACCELERATION_MPS2, 'm/s^2'),
}


def require_in_domain(field: str, value: float, interval: Interval) -> float:
    """Return `value`; raise ParameterError naming `field` unless finite and in `interval`."""
    return interval.check(field, value, ParameterError)


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter.

    Attributes
    ----------
    name : str
        Parameter name ('design.l1').
    default : bool, int, float or str
        Default value; its type is the parameter's type.
    description : str
        What it means, with its unit.
    read_only : bool
        True where a live change makes no sense (files, rates, topics).
    interval : Interval, optional
        Inclusive range of a numeric parameter: a FloatingPointRange or IntegerRange in the
        descriptor, enforced by rcl.
    choices : tuple of str, optional
        The values a string parameter takes, listed in the descriptor's constraints.
    """

    name: str
    default: Value
    description: str
    read_only: bool = False
    interval: Optional[Interval] = None
    choices: Optional[Tuple[str, ...]] = None

    def descriptor(self) -> ParameterDescriptor:
        """Return the ParameterDescriptor of this parameter."""
        descriptor = ParameterDescriptor(description=self.description,
                                         read_only=self.read_only)
        if self.interval is not None:
            if isinstance(self.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.interval.lower), to_value=int(self.interval.upper),
                    step=1)]
            else:
                # An open end (alpha's) is refused by check(), the closed one by rcl.
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.interval.lower), to_value=float(self.interval.upper),
                    step=0.0)]
            descriptor.additional_constraints = f'in {self.interval}'
        if self.choices is not None:
            descriptor.additional_constraints = 'one of: ' + ', '.join(
                choice or "''" for choice in self.choices)
        return descriptor

    def check(self, value: Value) -> None:
        """Raise ParameterError unless `value` is valid for this parameter."""
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(f'{self.name} must be finite, got {value}')
        if self.interval is not None:
            self.interval.check(self.name, value, ParameterError)
        if self.choices is not None and value not in self.choices:
            raise ParameterError(f'{self.name} must be one of {", ".join(self.choices)}, '
                                 f'got {value!r:.80}')


def declare(node: Node, specs: Sequence[ParameterSpec],
            check_values: Optional[Callable[[Dict[str, Value]], None]] = None,
            on_change: Optional[Callable[[Dict[str, Value]], None]] = None
            ) -> Dict[str, Value]:
    """Declare `specs` on `node`, validate them, and return their values by name.

    Parameters
    ----------
    node : rclpy.node.Node
    specs : sequence of ParameterSpec
    check_values : callable(dict), optional
        Validates the values together (e.g. that the design parameters make a mechanism
        that can be assembled); raises ManipDesignError.
    on_change : callable(dict), optional
        Called with all values after an accepted live change.

    Returns
    -------
    values : dict of str to value

    Raises
    ------
    ParameterError
        If a start-up value (from a parameter file or the command line) is invalid.
    """
    by_name = {spec.name: spec for spec in specs}
    for spec in specs:
        _float_override(node, spec)
        try:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except ParameterException as error:
            # rcl's refusal of a start-up value out of range, or of the wrong type.
            raise ParameterError(_refusal(spec, error)) from None
    values = {spec.name: node.get_parameter(spec.name).value for spec in specs}
    for spec in specs:
        spec.check(values[spec.name])
    if check_values is not None:
        check_values(values)

    def accept(parameters):
        # Validation only: rclpy may still refuse the set in another callback.
        ours = [parameter for parameter in parameters if parameter.name in by_name]
        if not ours:
            return SetParametersResult(successful=True)
        changed = dict(values)
        try:
            for parameter in ours:
                by_name[parameter.name].check(parameter.value)
                changed[parameter.name] = parameter.value
            if check_values is not None:
                check_values(changed)
        except ManipDesignError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def applied(parameters):
        # Called once every callback has accepted and the values are set.
        ours = {parameter.name: parameter.value for parameter in parameters
                if parameter.name in by_name}
        if not ours:
            return
        values.update(ours)
        if on_change is not None:
            on_change(dict(values))

    node.add_on_set_parameters_callback(accept)
    node.add_post_set_parameters_callback(applied)
    return dict(values)


def _float_override(node: Node, spec: ParameterSpec) -> None:
    """Read a whole number given for a float parameter as that float (-p rate_hz:=1000).

    A command line's or file's 1000 is an integer to rclpy, which then refuses it for a float
    parameter; it means 1000.0. rclpy keeps the start-up values in `_parameter_overrides`.
    """
    overrides = getattr(node, '_parameter_overrides', {})
    given = overrides.get(spec.name)
    if (isinstance(spec.default, float) and given is not None
            and given.type_ == Parameter.Type.INTEGER):
        overrides[spec.name] = Parameter(spec.name, Parameter.Type.DOUBLE, float(given.value))


def _refusal(spec: ParameterSpec, error: ParameterException) -> str:
    if spec.interval is not None and 'out of range' in str(error):
        return f'{spec.name} must lie in {spec.interval}'
    # The type, or another refusal: rclpy's text says what it got and expected.
    return f'{spec.name}: {" ".join(str(error).split())[:200]}'


# --- the model parameters every node shares -----------------------------------------------

PARAMS_FILE = ParameterSpec(
    'params_file', '', 'YAML file overriding the packaged config/model.yaml (design, mass '
    'model, criterion); empty: the packaged defaults', read_only=True)
INERTIA_CHOICES = ('report', 'physical')
# (parameter, the core's name, description)
DESIGN_PARAMETERS = (
    ('design.l1', 'L1', 'L1: length of link 1, base joint q1 to elbow joint q2 (m)'),
    ('design.l2', 'L2', 'L2: length of link 4, elbow to wrist O2 (m)'),
    ('design.l3', 'L3', 'L3: length of link 6, wrist O2 to the end-effector point X (m)'),
    ('design.l', 'l', 'l: parallelogram offset, the legs of the triangular link 3 (m)'),
    ('design.alpha', 'alpha', 'alpha: direction of the parallelogram offset in the base '
                              'frame (rad)'),
)
MASS_PARAMETERS = (
    ('mass.r1', 'r1', 'r1: radius of the rods of links 1 and 4, thickness of plate 6 (m)'),
    ('mass.r2', 'r2', 'r2: radius of the rods of links 2 and 5, thickness of plate 3 (m)'),
    ('mass.rho', 'rho', 'rho: density of every link (kg/m^3)'),
    ('mass.m', 'M', 'M: payload, a point mass on link 6 (kg)'),
    ('mass.mmot', 'Mmot', 'Mmot: the actuator of q2, carried at the elbow of link 1 (kg)'),
)
# (parameter, corner or step, axis, description)
WORKSPACE_PARAMETERS = (
    ('workspace.x_min', 'lower_left', 0, 'left edge of the workspace rectangle, LB x (m, F0)'),
    ('workspace.y_min', 'lower_left', 1, 'bottom edge of the workspace rectangle, LB y (m)'),
    ('workspace.x_max', 'upper_right', 0, 'right edge of the workspace rectangle, RU x (m)'),
    ('workspace.y_max', 'upper_right', 1, 'top edge of the workspace rectangle, RU y (m)'),
    ('workspace.dx', 'step', 0, 'grid step of the workspace points along x (m)'),
    ('workspace.dy', 'step', 1, 'grid step of the workspace points along y (m)'),
)


def model_specs(params: ModelParams) -> List[ParameterSpec]:
    """Return the specs of the design, mass and workspace parameters, defaults from `params`.

    Parameters
    ----------
    params : ModelParams
        The model loaded from `params_file`: its values are the defaults.
    """
    specs = [ParameterSpec(name, float(getattr(params.design, core)), text, interval=DOMAIN[core])
             for name, core, text in DESIGN_PARAMETERS]
    specs.append(ParameterSpec(
        'inertia', params.mass.inertia.value,
        "reading of the link inertias: 'report' (eq. 12 as printed, reproduces the report) "
        "or 'physical' (solid cylinders)", choices=INERTIA_CHOICES))
    specs += [ParameterSpec(name, float(getattr(params.mass, core)), text, interval=DOMAIN[core])
              for name, core, text in MASS_PARAMETERS]
    workspace = params.criterion.workspace
    specs += [ParameterSpec(name, float(getattr(workspace, field)[axis]), text,
                            interval=DOMAIN['workspace_step' if field == 'step' else 'workspace'])
              for name, field, axis, text in WORKSPACE_PARAMETERS]
    return specs


def model_params_from_values(params: ModelParams, values: Mapping[str, Value]) -> ModelParams:
    """Return `params` with the design, mass model and workspace of the parameter `values`.

    Raises
    ------
    ParameterError
        If the design cannot be assembled, the reading is unknown or the workspace is
        malformed (e.g. more points than a criterion evaluation takes).
    """
    design = Design(**{core: values[name] for name, core, _ in DESIGN_PARAMETERS})
    mass = replace(params.mass, inertia=parse_inertia_reading(values['inertia']),
                   **{core: values[name] for name, core, _ in MASS_PARAMETERS})
    corners: Dict[str, List[float]] = {'lower_left': [0.0, 0.0], 'upper_right': [0.0, 0.0],
                                       'step': [0.0, 0.0]}
    for name, field, axis, _ in WORKSPACE_PARAMETERS:
        corners[field][axis] = values[name]
    workspace = Workspace(lower_left=_pair(corners['lower_left']),
                          upper_right=_pair(corners['upper_right']), step=_pair(corners['step']))
    criterion = replace(params.criterion, workspace=workspace)
    return replace(params, design=design, mass=mass, criterion=criterion)


def _pair(values: List[float]) -> Tuple[float, float]:
    return values[0], values[1]


def design_parameter_values(design: Design) -> Dict[str, float]:
    """Return the design.* parameter values of a Design."""
    return {name: float(getattr(design, core)) for name, core, _ in DESIGN_PARAMETERS}


def ros_design_name(core_name: str) -> str:
    """Return the ROS name of a design parameter ('L1' -> 'l1'): message field and suffix."""
    return core_name.lower()


def core_design_names(names: Iterable[str]) -> Tuple[str, ...]:
    """Return the core's names of design parameters given in any case ('l1' -> 'L1').

    Raises
    ------
    ParameterError
        Naming the first unknown name (a short prefix of it).
    """
    by_lower = {name.lower(): name for name in DESIGN_NAMES}
    result = []
    for name in names:
        if name.lower() not in by_lower:
            raise ParameterError(f'unknown design parameter {name!r:.40}: use '
                                 f'{" ".join(map(ros_design_name, DESIGN_NAMES))}')
        result.append(by_lower[name.lower()])
    return tuple(result)


def declare_model(node: Node, on_change: Optional[Callable[[ModelParams], None]] = None,
                  check_params: Optional[Callable[[ModelParams], None]] = None
                  ) -> ModelParams:
    """Declare params_file, the design, mass model and workspace; return the ModelParams.

    Parameters
    ----------
    node : rclpy.node.Node
    on_change : callable(ModelParams), optional
        Called after each accepted live change.
    check_params : callable(ModelParams), optional
        More validation of a model (at start-up and before a live change is accepted);
        raises ManipDesignError.
    """
    params_file = declare(node, [PARAMS_FILE])[PARAMS_FILE.name]
    base = load_params(params_file or None)

    def check(values):
        params = model_params_from_values(base, values)
        if check_params is not None:
            check_params(params)

    def changed(values):
        if on_change is not None:
            on_change(model_params_from_values(base, values))

    values = declare(node, model_specs(base), check_values=check, on_change=changed)
    return model_params_from_values(base, values)


# --- the mechanism a node serves ------------------------------------------------------------

SOLVER_CHOICES = ('', 'closed-form', 'generic')
MECHANISM = ParameterSpec(
    'mechanism', 'pallet-loader', 'the mechanism served: a shipped one (pallet-loader, '
    'pallet-loader-base-drive, five-bar) or the path of a mechanism file; loaded at '
    'configure, which fails naming the bad field of a bad file', read_only=True)
SOLVER = ParameterSpec(
    'solver', '', "'': the mechanism's fast path (the pallet loader's closed forms), else "
    "the generic solver; 'closed-form' or 'generic'", read_only=True, choices=SOLVER_CHOICES)
DESIGN_XI = 'design.xi'
DESIGN_XI_DESCRIPTION = (
    "the design vector xi of the mechanism served, in its file's parameter order (read at "
    "configure); unset (the default): the file's nominal design, or for the pallet loader "
    'design.l1 .. design.alpha')
# The longest mechanism name or file path a node takes.
MAX_MECHANISM_CHARS = 4096


@dataclass(frozen=True)
class MechanismChoice:
    """What a node's mechanism parameters ask for (loaded at configure).

    Attributes
    ----------
    name : str
        A shipped mechanism's name or a mechanism file's path.
    solver : str
        '' (the fast path where there is one), 'closed-form' or 'generic'.
    xi : tuple of float
        design.xi: the declared mechanism's design; () for its nominal one.
    """

    name: str
    solver: str
    xi: Tuple[float, ...]

    @property
    def is_default(self) -> bool:
        """Whether the pallet loader is served by its closed forms and design.* parameters."""
        return self.name == MECHANISM.default and self.solver in ('', 'closed-form') \
            and not self.xi


def declare_mechanism(node: Node) -> MechanismChoice:
    """Declare mechanism, solver and design.xi (read-only); return their values.

    Raises
    ------
    ParameterError
        If a start-up value is of the wrong type, an unknown solver, or a name too long.
    """
    values = declare(node, [MECHANISM, SOLVER])
    name = values[MECHANISM.name]
    if not name or len(name) > MAX_MECHANISM_CHARS:
        raise ParameterError(f'mechanism must name a shipped mechanism or a file, got '
                             f'{len(name)} characters')
    # rclpy cannot declare an empty double array (it takes [] for a byte array) nor read a
    # parameter declared by its type alone: unset is the default, a list of numbers the value.
    descriptor = ParameterDescriptor(description=DESIGN_XI_DESCRIPTION, read_only=True,
                                     dynamic_typing=True)
    try:
        given = node.declare_parameter(DESIGN_XI, None, descriptor).value
    except ParameterException as error:
        raise ParameterError(f'{DESIGN_XI}: {" ".join(str(error).split())[:200]}') from None
    if given is None:
        given = ()
    if isinstance(given, (str, bytes)) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in given):
        raise ParameterError(f'{DESIGN_XI} must be a list of numbers (the design vector), '
                             f'got {given!r:.80}')
    xi = tuple(float(v) for v in given)
    for index, value in enumerate(xi):
        if not math.isfinite(value):
            raise ParameterError(f'{DESIGN_XI}[{index}] must be finite, got {value}')
    return MechanismChoice(name=name, solver=values[SOLVER.name], xi=xi)
