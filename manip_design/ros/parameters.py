"""Node parameters, declared once: type, default, description, read-only flag, validation.

Each node lists its parameters as ParameterSpec rows. `declare` declares them on the node
with descriptors (so `ros2 param describe` shows the description and constraints),
validates the start-up values, and refuses invalid live changes with a reason; the node then
builds a plain settings object from the values and hands that to the core, never itself.
"""

from dataclasses import dataclass, replace
import math

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult

from ..errors import ManipDesignError, ParameterError
from ..model.params import Design, load_params, parse_inertia_reading


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter.

    Attributes
    ----------
    name : str
        Parameter name ('design.L1').
    default : bool, int, float or str
        Default value; its type is the parameter's type.
    description : str
        What it means, with its unit.
    read_only : bool
        True where a live change makes no sense (files, rates, topics).
    validate : callable(value), optional
        Raises ManipDesignError (or ValueError) for an invalid value.
    float_range : tuple of float, optional
        Inclusive (lower, upper) bounds of a floating-point parameter, shown by the
        descriptor and enforced by rclpy.
    """

    name: str
    default: object
    description: str
    read_only: bool = False
    validate: object = None
    float_range: tuple = None

    def descriptor(self):
        """Return the ParameterDescriptor of this parameter."""
        descriptor = ParameterDescriptor(description=self.description,
                                         read_only=self.read_only)
        if self.float_range is not None:
            lower, upper = self.float_range
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(lower), to_value=float(upper), step=0.0)]
        return descriptor

    def check(self, value):
        """Raise ParameterError unless `value` is valid for this parameter."""
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(f'{self.name} must be finite, got {value}')
        if self.validate is not None:
            try:
                self.validate(value)
            except (ManipDesignError, ValueError) as error:
                raise ParameterError(f'{self.name}: {error}') from None


def positive(value):
    """Validate a positive number."""
    if not value > 0:
        raise ParameterError(f'must be positive, got {value}')


def one_of(*choices):
    """Return a validator accepting only `choices`."""
    def validate(value):
        if value not in choices:
            raise ParameterError(f'must be one of {", ".join(choices)}, got {value!r}')
    return validate


def declare(node, specs, check_values=None, on_change=None):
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
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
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


# --- the model parameters every node shares -----------------------------------------------

PARAMS_FILE = ParameterSpec(
    'params_file', '', 'YAML file overriding the packaged config/model.yaml (design, mass '
    'model, criterion); empty: the packaged defaults', read_only=True)
DESIGN_PARAMETERS = (
    ('L1', 'length of link 1, base joint q1 to elbow joint q2 (m)'),
    ('L2', 'length of link 4, elbow to wrist O2 (m)'),
    ('L3', 'length of link 6, wrist O2 to the end-effector point X (m)'),
    ('l', 'parallelogram offset, the legs of the triangular link 3 (m)'),
    ('alpha', 'direction of the parallelogram offset in the base frame (rad)'),
)


def model_specs(params):
    """Return the specs of the design and inertia parameters, defaults from `params`.

    Parameters
    ----------
    params : ModelParams
        The model loaded from `params_file`: its design and inertia reading are the
        defaults.
    """
    specs = [ParameterSpec(f'design.{name}', float(getattr(params.design, name)), text)
             for name, text in DESIGN_PARAMETERS]
    specs.append(ParameterSpec(
        'inertia', params.mass.inertia.value,
        "reading of the link inertias: 'report' (eq. 12 as printed, reproduces the report) "
        "or 'physical' (solid cylinders)", validate=one_of('report', 'physical')))
    return specs


def model_params_from_values(params, values):
    """Return `params` with the design and inertia reading of the parameter `values`.

    Raises
    ------
    ParameterError
        If the design cannot be assembled or the reading is unknown.
    """
    design = Design(**{name: values[f'design.{name}'] for name, _ in DESIGN_PARAMETERS})
    mass = replace(params.mass, inertia=parse_inertia_reading(values['inertia']))
    return replace(params, design=design, mass=mass)


def declare_model(node, on_change=None):
    """Declare params_file, the design and the inertia reading; return the ModelParams.

    `on_change(ModelParams)` is called after each accepted live change.
    """
    params_file = declare(node, [PARAMS_FILE])[PARAMS_FILE.name]
    base = load_params(params_file or None)

    def changed(values):
        if on_change is not None:
            on_change(model_params_from_values(base, values))

    values = declare(node, model_specs(base),
                     check_values=lambda v: model_params_from_values(base, v),
                     on_change=changed)
    return model_params_from_values(base, values)
