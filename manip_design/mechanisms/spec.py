"""The mechanism file: a planar parallel mechanism declared as data, and its loader.

A mechanism is a set of open chains of revolute joints in planar D-H form that the cuts
close into loops (the report's chain cutting, sections 2-3). Every joint i of a chain turns
its link about the end of the previous link: frame F_i = F_{i-1} Rot(z, q_i + offset_i)
Trans(x, length_i), the chain's frame F_0 being its base Trans(x, y) Rot(z, angle) in the
base frame F0. Points, cuts, the end effector and the masses are attached to a joint's
frame F_i by local coordinates (the joint's pivot is at [-length_i, 0] there). Geometry
and masses are expressions (`expressions`) of the design parameters, the constants and
the derived quantities; modes and margins may also read the joint angles and the named
points' coordinates, as `<point>_x` and `<point>_y`. README, "Mechanisms as data", gives the
format field by field with the five-bar as its example.

Loading checks everything that can be checked without solving (fields, names, counts,
finite numbers); `solver.Mechanism` then checks that the loops close at the nominal design.
Every error is a MechanismFileError naming the file and the field, in one line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
from typing import Any, Mapping

from .expressions import Expression, parse_expression
from ..config_files import read_yaml_mapping
from ..errors import MechanismFileError, ParameterError
from ..model.criterion_settings import Workspace

TOP_LEVEL_FIELDS = ('name', 'description', 'parameters', 'constants', 'derived', 'gravity',
                    'chains', 'cuts', 'end_effector', 'points', 'masses', 'modes',
                    'criterion', 'workspace', 'reference', 'fast_path', 'solver',
                    'joint_colours')
REQUIRED_FIELDS = ('name', 'parameters', 'chains', 'cuts', 'end_effector', 'masses',
                   'criterion', 'workspace', 'reference')
MASS_KINDS = ('cylinder', 'point', 'rigid')
# The criterion's end effector is a point of the plane: two actuators move it.
ACTIVE_JOINTS = 2


@dataclass(frozen=True)
class Parameter:
    """One design parameter: an entry of xi, in the file's order.

    Attributes
    ----------
    name, unit, meaning : str
    nominal : float
        Its value in the nominal design.
    interval : tuple of 2 floats
        The physical interval; a design outside it has J = 0.
    step : float or None
        Default grid step; None: not optimised by default.
    count : int
        Default number of grid values (odd, centred on the nominal value).
    """

    name: str
    unit: str
    meaning: str
    nominal: float
    interval: tuple[float, float]
    step: float | None
    count: int


@dataclass(frozen=True)
class Attachment:
    """A point (and angle) fixed to the frame F_i of a joint.

    Attributes
    ----------
    joint : int
        Index of the joint in the mechanism's joint order (chains one after the other).
    x, y, angle : Expression
        Local coordinates in F_i (m) and a local angle (rad).
    """

    joint: int
    x: Expression
    y: Expression
    angle: Expression


@dataclass(frozen=True)
class Joint:
    """A revolute joint of a chain."""

    name: str
    chain: int
    active: bool
    length: Expression
    offset: Expression


@dataclass(frozen=True)
class Chain:
    """An open chain: its base in F0 and its joints (indices into Mechanism joints)."""

    name: str
    x: Expression
    y: Expression
    angle: Expression
    joints: tuple[int, ...]


@dataclass(frozen=True)
class Cut:
    """A loop closure: two attachments that coincide (and turn together if `angle`)."""

    name: str
    first: Attachment
    second: Attachment
    angle: bool

    @property
    def rows(self) -> int:
        """Number of scalar closure equations (2, or 3 with the angle)."""
        return 3 if self.angle else 2


@dataclass(frozen=True)
class Mass:
    """A mass element on a joint's frame: a solid cylinder, a point mass or a rigid lump.

    Attributes
    ----------
    kind : str
        'cylinder' (m = rho pi r^2 L, CoM mid-length, Izz = m (r^2/4 + L^2/12)), 'point'
        or 'rigid' (mass, CoM and Izz about the CoM given).
    joint : int
    values : dict of str to Expression
        cylinder: x0, y0, x1, y1, radius, density; point: x, y, mass; rigid: x, y, mass,
        izz.
    name : str
    """

    kind: str
    joint: int
    values: Mapping[str, Expression]
    name: str


@dataclass(frozen=True)
class Condition:
    """A declared mode: `expr` must have the sign `sign` (+1 or -1)."""

    name: str
    expr: Expression
    sign: int


@dataclass(frozen=True)
class Margin:
    """A constraint margin with its penalty weight: J_pen += weight max(0, -margin)."""

    name: str
    expr: Expression
    weight: float


@dataclass(frozen=True)
class SolverSettings:
    """Newton and continuation settings of the generic solver."""

    steps: int = 6
    iterations_per_step: int = 2
    polish_iterations: int = 8
    tolerance: float = 1e-10


@dataclass(frozen=True, eq=False)
class MechanismSpec:
    """Everything a mechanism file declares, checked.

    Attributes
    ----------
    name, description : str
    source : str
        The file it was read from.
    parameters : tuple of Parameter
        The design vector xi, in order.
    constants : dict of str to float
    derived : tuple of (str, Expression)
        Evaluated in order, each may read the parameters, constants and earlier ones.
    gravity : float
        Along -y0 (m/s^2).
    chains : tuple of Chain
    joints : tuple of Joint
        Every joint, chain after chain: the order of q_tree.
    cuts : tuple of Cut
    end_effector : Attachment
    points : dict of str to Attachment
    masses : tuple of Mass
    modes : tuple of Condition
        Working and assembly modes.
    margins : tuple of Margin
    a_nom, gamma_min : float
        Criterion settings (m/s^2, rad).
    workspace : Workspace
    reference : dict of str to float
        A configuration of every joint at the nominal design in the declared modes (rad);
        the solver's continuation starts from it.
    fast_path : str or None
        The name of registered closed forms.
    solver : SolverSettings
    joint_colours : dict of str to str
    """

    name: str
    description: str
    source: str
    parameters: tuple[Parameter, ...]
    constants: Mapping[str, float]
    derived: tuple[tuple[str, Expression], ...]
    gravity: float
    chains: tuple[Chain, ...]
    joints: tuple[Joint, ...]
    cuts: tuple[Cut, ...]
    end_effector: Attachment
    points: Mapping[str, Attachment]
    masses: tuple[Mass, ...]
    modes: tuple[Condition, ...]
    margins: tuple[Margin, ...]
    a_nom: float
    gamma_min: float
    workspace: Workspace
    reference: Mapping[str, float]
    fast_path: str | None = None
    solver: SolverSettings = field(default_factory=SolverSettings)
    joint_colours: Mapping[str, str] = field(default_factory=dict)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The names of xi, in order."""
        return tuple(parameter.name for parameter in self.parameters)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every joint's name, in the order of q_tree (the stream's joint names)."""
        return tuple(joint.name for joint in self.joints)

    @property
    def active(self) -> tuple[int, ...]:
        """Indices of the active joints in q_tree."""
        return tuple(i for i, joint in enumerate(self.joints) if joint.active)

    @property
    def passive(self) -> tuple[int, ...]:
        """Indices of the passive joints in q_tree."""
        return tuple(i for i, joint in enumerate(self.joints) if not joint.active)

    @property
    def nominal(self) -> tuple[float, ...]:
        """The nominal design xi."""
        return tuple(parameter.nominal for parameter in self.parameters)


def load_spec(path: str | os.PathLike[str]) -> MechanismSpec:
    """Read and check a mechanism file.

    Raises
    ------
    MechanismFileError
        One line naming the file and the field that is wrong.
    """
    try:
        data = read_yaml_mapping(path)
    except ParameterError as error:
        raise MechanismFileError(str(error)) from None
    try:
        return _Reader(data, str(path)).spec()
    except MechanismFileError:
        raise
    except ParameterError as error:
        raise MechanismFileError(f'{Path(path).name}: {error}') from None


class _Reader:
    """Reads one file's mapping into a MechanismSpec, naming fields in its errors."""

    def __init__(self, data: dict[str, Any], source: str) -> None:
        self.data = data
        self.source = source
        self.file = Path(source).name

    def fail(self, where: str, message: str) -> MechanismFileError:
        return MechanismFileError(f'{self.file}: {where}: {message}')

    def spec(self) -> MechanismSpec:
        data = self.data
        unknown = sorted(set(data) - set(TOP_LEVEL_FIELDS))
        if unknown:
            raise self.fail(unknown[0], f'unknown field; the fields are '
                                        f'{", ".join(TOP_LEVEL_FIELDS)}')
        for name in REQUIRED_FIELDS:
            if name not in data:
                raise self.fail(name, 'missing field')
        parameters = self.parameters()
        self.geometry_names = set(p.name for p in parameters)
        constants = self.constants()
        self.geometry_names |= set(constants)
        derived = self.derived()
        joints, chains = self.chains()
        self.joint_index = {joint.name: i for i, joint in enumerate(joints)}
        if len([joint for joint in joints if joint.active]) != ACTIVE_JOINTS:
            raise self.fail('chains', f'exactly {ACTIVE_JOINTS} joints must be active (the '
                                      'end effector is a point of the plane)')
        cuts = tuple(self.cut(f'cuts[{i}]', item)
                     for i, item in enumerate(self.sequence('cuts', data['cuts'])))
        rows = sum(cut.rows for cut in cuts)
        passive = len(joints) - ACTIVE_JOINTS
        if rows != passive:
            raise self.fail('cuts', f'the cuts give {rows} closure equations for {passive} '
                                    'passive joints: a loop cannot close')
        points = {str(name): self.attachment(f'points.{name}', item)
                  for name, item in self.mapping('points', data.get('points') or {}).items()}
        motion_names = (self.geometry_names | set(self.joint_index) | {'gamma_min'}
                        | {f'{name}_{axis}' for name in points for axis in 'xy'})
        criterion = self.mapping('criterion', data['criterion'])
        return MechanismSpec(
            name=self.text('name', data['name']),
            description=str(data.get('description', '')),
            source=self.source, parameters=parameters, constants=constants, derived=derived,
            gravity=self.number('gravity', data.get('gravity', 9.81)),
            chains=chains, joints=joints, cuts=cuts,
            end_effector=self.attachment('end_effector', data['end_effector']),
            points=points,
            masses=tuple(self.mass(f'masses[{i}]', item)
                         for i, item in enumerate(self.sequence('masses', data['masses']))),
            modes=tuple(self.condition(f'modes[{i}]', item, motion_names)
                        for i, item in enumerate(self.sequence('modes',
                                                               data.get('modes') or []))),
            margins=tuple(self.margin(f'criterion.margins[{i}]', item, motion_names)
                          for i, item in enumerate(self.sequence(
                              'criterion.margins', criterion.get('margins') or []))),
            a_nom=self.number('criterion.a_nom', criterion.get('a_nom', 1.0)),
            gamma_min=self.number('criterion.gamma_min', criterion.get('gamma_min', 0.0)),
            workspace=self.workspace(), reference=self.reference(joints),
            fast_path=data.get('fast_path'), solver=self.solver(),
            joint_colours={str(k): str(v) for k, v in self.mapping(
                'joint_colours', data.get('joint_colours') or {}).items()})

    # Plain values.

    def mapping(self, where: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, 'must be a mapping')
        return value

    def sequence(self, where: str, value: Any) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, 'must be a list')
        return value

    def text(self, where: str, value: Any) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(where, 'must be a non-empty text')
        return value.strip()

    def number(self, where: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f'must be a number, got {value!r:.40}')
        if not math.isfinite(value):
            raise self.fail(where, f'{value} is not a finite number')
        return float(value)

    def required(self, where: str, mapping: dict[str, Any], key: str) -> Any:
        if key not in mapping:
            raise self.fail(f'{where}.{key}', 'missing field')
        return mapping[key]

    def expression(self, where: str, value: Any, names: set[str] | None = None) -> Expression:
        return parse_expression(where, value,
                                self.geometry_names if names is None else names)

    # Sections.

    def parameters(self) -> tuple[Parameter, ...]:
        items = self.sequence('parameters', self.data['parameters'])
        if not items:
            raise self.fail('parameters', 'at least one design parameter is needed')
        parameters = []
        for i, item in enumerate(items):
            where = f'parameters[{i}]'
            item = self.mapping(where, item)
            name = self.text(f'{where}.name', self.required(where, item, 'name'))
            interval = self.sequence(f'{where}.interval', self.required(where, item, 'interval'))
            if len(interval) != 2:
                raise self.fail(f'{where}.interval', 'must hold 2 numbers [low, high]')
            low, high = (self.number(f'{where}.interval', v) for v in interval)
            nominal = self.number(f'{where}.nominal', self.required(where, item, 'nominal'))
            if not low <= nominal <= high:
                raise self.fail(f'{where}.nominal', f'{nominal} lies outside its interval '
                                                    f'[{low}, {high}]')
            grid = self.mapping(f'{where}.grid', item.get('grid') or {'count': 1})
            step = grid.get('step')
            count = grid.get('count', 11)
            if (isinstance(count, bool) or not isinstance(count, int) or count < 1
                    or not count % 2):
                raise self.fail(f'{where}.grid.count', 'must be a positive odd whole number')
            parameters.append(Parameter(
                name=name, unit=str(item.get('unit', '')), meaning=str(item.get('meaning', '')),
                nominal=nominal, interval=(low, high),
                step=None if step is None else self.number(f'{where}.grid.step', step),
                count=count))
        names = [p.name for p in parameters]
        if len(set(names)) != len(names):
            raise self.fail('parameters', 'a parameter name is repeated')
        return tuple(parameters)

    def constants(self) -> dict[str, float]:
        return {str(name): self.number(f'constants.{name}', value) for name, value in
                self.mapping('constants', self.data.get('constants') or {}).items()}

    def derived(self) -> tuple[tuple[str, Expression], ...]:
        derived = []
        for name, value in self.mapping('derived', self.data.get('derived') or {}).items():
            derived.append((str(name), self.expression(f'derived.{name}', value)))
            self.geometry_names.add(str(name))
        return tuple(derived)

    def chains(self) -> tuple[tuple[Joint, ...], tuple[Chain, ...]]:
        joints: list[Joint] = []
        chains = []
        items = self.sequence('chains', self.data['chains'])
        for c, item in enumerate(items):
            where = f'chains[{c}]'
            item = self.mapping(where, item)
            base = self.mapping(f'{where}.base', item.get('base') or {})
            members = self.sequence(f'{where}.joints', self.required(where, item, 'joints'))
            if not members:
                raise self.fail(f'{where}.joints', 'a chain needs at least one joint')
            first = len(joints)
            for j, member in enumerate(members):
                at = f'{where}.joints[{j}]'
                member = self.mapping(at, member)
                joints.append(Joint(
                    name=self.text(f'{at}.name', self.required(at, member, 'name')), chain=c,
                    active=bool(member.get('active', False)),
                    length=self.expression(f'{at}.length', self.required(at, member, 'length')),
                    offset=self.expression(f'{at}.offset', member.get('offset', 0))))
            chains.append(Chain(
                name=str(item.get('name', f'chain{c + 1}')),
                x=self.expression(f'{where}.base.x', base.get('x', 0)),
                y=self.expression(f'{where}.base.y', base.get('y', 0)),
                angle=self.expression(f'{where}.base.angle', base.get('angle', 0)),
                joints=tuple(range(first, len(joints)))))
        names = [joint.name for joint in joints]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise self.fail('chains', f'joint name {repeated[0]} is repeated')
        return tuple(joints), tuple(chains)

    def joint(self, where: str, value: Any) -> int:
        if value not in self.joint_index:
            raise self.fail(where, f'unknown joint {value!r}; the joints are '
                                   f'{", ".join(self.joint_index)}')
        return self.joint_index[value]

    def attachment(self, where: str, value: Any) -> Attachment:
        item = self.mapping(where, value)
        joint = self.joint(f'{where}.joint', self.required(where, item, 'joint'))
        point = item.get('point', [0, 0])
        if not isinstance(point, list) or len(point) != 2:
            raise self.fail(f'{where}.point', 'must hold 2 coordinates [x, y]')
        return Attachment(joint=joint, x=self.expression(f'{where}.point[0]', point[0]),
                          y=self.expression(f'{where}.point[1]', point[1]),
                          angle=self.expression(f'{where}.angle', item.get('angle', 0)))

    def cut(self, where: str, value: Any) -> Cut:
        item = self.mapping(where, value)
        between = self.sequence(f'{where}.between', self.required(where, item, 'between'))
        if len(between) != 2:
            raise self.fail(f'{where}.between', 'must hold 2 attachments')
        return Cut(name=str(item.get('name', where)),
                   first=self.attachment(f'{where}.between[0]', between[0]),
                   second=self.attachment(f'{where}.between[1]', between[1]),
                   angle=bool(item.get('angle', False)))

    def mass(self, where: str, value: Any) -> Mass:
        item = self.mapping(where, value)
        kind = item.get('type')
        if kind not in MASS_KINDS:
            raise self.fail(f'{where}.type', f'must be one of {", ".join(MASS_KINDS)}')
        joint = self.joint(f'{where}.joint', self.required(where, item, 'joint'))
        values: dict[str, Expression] = {}
        if kind == 'cylinder':
            for key in ('from', 'to'):
                pair = self.required(where, item, key)
                if not isinstance(pair, list) or len(pair) != 2:
                    raise self.fail(f'{where}.{key}', 'must hold 2 coordinates [x, y]')
                suffix = '0' if key == 'from' else '1'
                values['x' + suffix] = self.expression(f'{where}.{key}[0]', pair[0])
                values['y' + suffix] = self.expression(f'{where}.{key}[1]', pair[1])
            keys: tuple[str, ...] = ('radius', 'density')
        else:
            pair = item.get('at', [0, 0])
            if not isinstance(pair, list) or len(pair) != 2:
                raise self.fail(f'{where}.at', 'must hold 2 coordinates [x, y]')
            values['x'] = self.expression(f'{where}.at[0]', pair[0])
            values['y'] = self.expression(f'{where}.at[1]', pair[1])
            keys = ('mass', 'izz') if kind == 'rigid' else ('mass',)
        for key in keys:
            values[key] = self.expression(f'{where}.{key}', self.required(where, item, key))
        return Mass(kind=kind, joint=joint, values=values, name=str(item.get('name', where)))

    def condition(self, where: str, value: Any, names: set[str]) -> Condition:
        item = self.mapping(where, value)
        sign = item.get('sign')
        if sign not in ('positive', 'negative'):
            raise self.fail(f'{where}.sign', "must be 'positive' or 'negative'")
        return Condition(name=str(item.get('name', where)),
                         expr=self.expression(f'{where}.expr',
                                              self.required(where, item, 'expr'), names),
                         sign=1 if sign == 'positive' else -1)

    def margin(self, where: str, value: Any, names: set[str]) -> Margin:
        item = self.mapping(where, value)
        weight = self.number(f'{where}.weight', self.required(where, item, 'weight'))
        if weight < 0.0:
            raise self.fail(f'{where}.weight', 'must not be negative')
        return Margin(name=str(item.get('name', where)),
                      expr=self.expression(f'{where}.expr', self.required(where, item, 'expr'),
                                           names),
                      weight=weight)

    def workspace(self) -> Workspace:
        item = self.mapping('workspace', self.data['workspace'])
        for key in ('lower_left', 'upper_right', 'step'):
            self.required('workspace', item, key)
        unknown = sorted(set(item) - {'lower_left', 'upper_right', 'step'})
        if unknown:
            raise self.fail(f'workspace.{unknown[0]}', 'unknown field')
        try:
            return Workspace(**{key: tuple(value) if isinstance(value, list) else value
                                for key, value in item.items()})
        except ParameterError as error:
            raise self.fail('workspace', str(error)) from None

    def reference(self, joints: tuple[Joint, ...]) -> dict[str, float]:
        item = self.mapping('reference', self.data['reference'])
        for name in item:
            if name not in self.joint_index:
                raise self.fail(f'reference.{name}', 'unknown joint')
        for joint in joints:
            if joint.name not in item:
                raise self.fail(f'reference.{joint.name}',
                                'missing field (every joint needs a reference angle)')
        return {name: self.number(f'reference.{name}', value) for name, value in item.items()}

    def solver(self) -> SolverSettings:
        item = self.mapping('solver', self.data.get('solver') or {})
        defaults = SolverSettings()
        values: dict[str, Any] = {}
        for key in ('steps', 'iterations_per_step', 'polish_iterations'):
            value = item.get(key, getattr(defaults, key))
            if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= 100:
                raise self.fail(f'solver.{key}', 'must be a whole number in 1 .. 100')
            values[key] = value
        tolerance = self.number('solver.tolerance', item.get('tolerance', defaults.tolerance))
        if not 0.0 < tolerance < 1e-3:
            raise self.fail('solver.tolerance', 'must lie in (0, 1e-3)')
        return SolverSettings(tolerance=tolerance, **values)
