"""Any declared mechanism's designs and service answers (the nodes' `mechanism` parameter).

A node serves one mechanism (`Served`): the pallet loader by its closed forms (the other
modules of this package), or any mechanism file by the generic solver. Its Design messages
carry the design vector xi in the file's declared order (`xi`, `names`, `mechanism`); the
pallet loader's also its named fields. Each function raises RequestError with the code to
answer, or the core's ParameterError where the caller guards it.
"""

from dataclasses import dataclass, replace
import math
from typing import Any, Optional, Sequence, Tuple

import numpy as np

from manip_design.msg import Design as DesignMsg
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM
from .designs import choice_text, joint_vector, Pair, require_finite_point
from .services import end_effector_force, fill_evaluate_response
from .visualisation import plan_of, plan_path_fields
from ..codes import guard, RequestError, ResultCode
from ...criteria.criterion import DesignEvaluation, PointValues, summary_of
from ...errors import MechanismFileError, ParameterError
from ...mechanisms.criterion import GENERIC_CRITERIA, MechanismCriterion
from ...mechanisms.registry import load_mechanism, PALLET_LOADER, resolve_solver, Solver
from ...mechanisms.solver import Mechanism
from ...model.criterion_settings import CriterionSettings
from ...model.params import DESIGN_NAMES
from ...motion.trajectory import TrajectoryConfig, TrajectoryPlan

# The bounds of the Design message's arrays and strings (msg/Design.msg).
MAX_DESIGN_PARAMETERS = 32
MAX_NAME_CHARS = 64
# The branch of a declared mechanism's IGM (SolveIGM.BRANCH_DECLARED).
BRANCH_DECLARED = 'declared'


@dataclass(frozen=True)
class Served:
    """The mechanism a node serves.

    Attributes
    ----------
    mechanism : Mechanism
        Its generic solver (and file).
    xi : ndarray, shape (p,)
        The node's design, in the file's parameter order.
    generic : bool
        True: the generic path answers; False: the pallet loader's closed forms.
    """

    mechanism: Mechanism
    xi: np.ndarray
    generic: bool

    @property
    def name(self) -> str:
        """Return the name the mechanism's file gives it."""
        return self.mechanism.spec.name

    @property
    def parameter_names(self) -> Tuple[str, ...]:
        """The names of xi, in order."""
        return tuple(self.mechanism.spec.parameter_names)

    @property
    def active_names(self) -> Tuple[str, ...]:
        """The two actuated joints, in the file's order."""
        return tuple(self.mechanism.spec.joint_names[i] for i in self.mechanism.active)

    @property
    def passive_names(self) -> Tuple[str, ...]:
        """The passive joints, in the file's order."""
        return tuple(self.mechanism.spec.joint_names[i] for i in self.mechanism.passive)

    @property
    def joint_names(self) -> Tuple[str, ...]:
        """Every joint, the active ones first (the stream's order)."""
        return self.active_names + self.passive_names

    @property
    def is_pallet_loader(self) -> bool:
        """Whether its design vector is the pallet loader's [L1 L2 L3 l alpha]."""
        return self.parameter_names == DESIGN_NAMES and self.name == PALLET_LOADER


def served_xi(mechanism: Mechanism, values: Sequence[float], field: str = 'design.xi'
              ) -> np.ndarray:
    """Return a node's design vector: `values`, or the file's nominal one if empty.

    Raises
    ------
    ParameterError
        Naming `field`, if it holds the wrong number of values or leaves the intervals.
    """
    spec = mechanism.spec
    if len(values) == 0:
        return np.array(spec.nominal, dtype=float)
    return _checked_xi(mechanism, [float(v) for v in values], field)


def _checked_xi(mechanism: Mechanism, values: Sequence[float], field: str) -> np.ndarray:
    spec = mechanism.spec
    names = spec.parameter_names
    if len(values) != len(names):
        raise ParameterError(f'{field} takes {len(names)} values for {spec.name} '
                             f'[{" ".join(names)}], got {len(values)}')
    for name, value, parameter in zip(names, values, spec.parameters):
        low, high = parameter.interval
        if not (math.isfinite(value) and low <= value <= high):
            raise ParameterError(f'{field} {name} must lie in [{low:g}, {high:g}] '
                                 f'{parameter.unit}, got {value:.6g}')
    return np.array(values, dtype=float)


def mechanism_of_msg(msg: DesignMsg, served_name: str, field: str = 'design') -> None:
    """Raise ParameterError unless the design is for `served_name` ('' means it)."""
    name = msg.mechanism
    if len(name) > MAX_NAME_CHARS:
        raise ParameterError(f'{field}.mechanism holds {len(name)} characters, more than '
                             f'{MAX_NAME_CHARS}')
    if name and name != served_name:
        raise ParameterError(f'{field} is a design of {name!r:.64}; this node serves '
                             f'{served_name}: give its design, or mechanism empty')


def xi_of_msg(msg: DesignMsg, mechanism: Mechanism, field: str = 'design'
              ) -> Optional[np.ndarray]:
    """Return the xi of a Design message for `mechanism`, None if it gives no xi.

    Checks the mechanism's name, the names (empty or the declared order; the pallet
    loader's lowercase ones too) and each value against its interval.

    Raises
    ------
    ParameterError
        Naming the field.
    """
    spec = mechanism.spec
    mechanism_of_msg(msg, spec.name, field)
    if len(msg.xi) > MAX_DESIGN_PARAMETERS or len(msg.names) > MAX_DESIGN_PARAMETERS:
        raise ParameterError(f'{field}.xi and {field}.names hold at most '
                             f'{MAX_DESIGN_PARAMETERS} entries')
    declared = tuple(spec.parameter_names)
    if len(msg.names):
        names = tuple(str(name)[:MAX_NAME_CHARS + 1] for name in msg.names)
        lowered = tuple(name.lower() for name in declared)
        if names != declared and not (len(set(lowered)) == len(lowered)
                                      and tuple(n.lower() for n in names) == lowered):
            raise ParameterError(f'{field}.names must be empty or the parameters of '
                                 f'{spec.name} in their order, [{" ".join(declared)}]')
        if not len(msg.xi):
            raise ParameterError(f'{field}.names is given without {field}.xi')
    if not len(msg.xi):
        return None
    return _checked_xi(mechanism, [float(v) for v in msg.xi], f'{field}.xi')


def generic_xi_from_msg(msg: DesignMsg, mechanism: Mechanism, field: str = 'design'
                        ) -> np.ndarray:
    """Return the xi of a Design message on the generic path (raises ParameterError).

    An empty xi takes the named fields, which only the pallet loader has.
    """
    xi = xi_of_msg(msg, mechanism, field)
    if xi is not None:
        return xi
    if tuple(mechanism.spec.parameter_names) != DESIGN_NAMES:
        raise ParameterError(
            f'{field}.xi is empty: {mechanism.spec.name} takes its design as xi '
            f'[{" ".join(mechanism.spec.parameter_names)}] (the named fields l1 .. alpha are '
            "the pallet loader's)")
    from .designs import legacy_xi
    return _checked_xi(mechanism, legacy_xi(msg, field).tolist(), f'{field}')


def mechanism_design_msg(mechanism: Mechanism, xi: Any) -> DesignMsg:
    """Return the Design message of a design of `mechanism` (the pallet loader's fields too)."""
    spec = mechanism.spec
    values = [float(v) for v in np.ravel(np.asarray(xi, dtype=float))]
    msg = DesignMsg(mechanism=spec.name, xi=values, names=list(spec.parameter_names))
    if tuple(spec.parameter_names) == DESIGN_NAMES:
        for name, value in zip(('l1', 'l2', 'l3', 'l', 'alpha'), values):
            setattr(msg, name, value)
    return msg


def requested_xi(request: Any, served: Served) -> np.ndarray:
    """Return a request's design override on the generic path, else the node's design."""
    if not request.use_design:
        return served.xi
    return guard(ResultCode.INVALID_DESIGN, generic_xi_from_msg, request.design,
                 served.mechanism)


def _no_inertia(request: Any, served: Served) -> None:
    if choice_text('inertia', request.inertia):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f"inertia is the pallet loader's closed-form reading; {served.name} "
                           'declares its masses in its file: leave it empty')


# --- the model node's services on the generic path -------------------------------------------


def generic_igm_request(request: SolveIGM.Request, served: Served
                        ) -> Tuple[float, float, np.ndarray]:
    """Convert a SolveIGM request to (x, y, xi): the branch '' or 'declared' only."""
    require_finite_point(request.x, request.y)
    branch = choice_text('branch', request.branch)
    if branch not in ('', BRANCH_DECLARED):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'{served.name} has the working and assembly modes its file '
                           f"declares: branch must be '' or {BRANCH_DECLARED!r}, got "
                           f'{request.branch!r:.40}')
    return request.x, request.y, requested_xi(request, served)


def fill_generic_igm_response(response: SolveIGM.Response, served: Served, q: np.ndarray,
                              margins: np.ndarray) -> SolveIGM.Response:
    """Fill a SolveIGM response with a configuration q (n,) and its declared margins (m,)."""
    mechanism = served.mechanism
    response.code = int(ResultCode.SUCCESS)
    response.reachable = True
    smallest = float(np.min(margins, initial=np.inf))
    response.within_limits = bool(smallest >= 0.0)
    response.q = [float(v) for v in q[mechanism.active]]
    response.q_passive = [float(v) for v in q[mechanism.passive]]
    response.passive_names = list(served.passive_names)
    response.message = ('within the angle limits' if response.within_limits
                        else f'outside the angle limits by {-smallest:.3g}')
    return response


def generic_dgm_request(request: SolveDGM.Request, served: Served) -> Tuple[Pair, np.ndarray]:
    """Convert a SolveDGM request to (q_active, xi)."""
    return joint_vector('q', request.q), requested_xi(request, served)


def fill_generic_dgm_response(response: SolveDGM.Response, served: Served, x: float,
                              y: float, jacobian: np.ndarray, q: np.ndarray
                              ) -> SolveDGM.Response:
    """Fill a SolveDGM response: X, J_man (2, 2) and the passive joints of q (n,)."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.x, response.y = float(x), float(y)
    response.jacobian = [float(v) for v in np.ravel(jacobian)]
    response.q_passive = [float(v) for v in q[served.mechanism.passive]]
    response.passive_names = list(served.passive_names)
    return response


@dataclass(frozen=True)
class GenericIdmRequest:
    """A SolveIDM request on the generic path."""

    q_active: Pair
    qd_active: Pair
    qdd_active: Pair
    xi: np.ndarray
    f_ee_n: Optional[Tuple[float, ...]]


def generic_idm_request(request: SolveIDM.Request, served: Served) -> GenericIdmRequest:
    """Convert a SolveIDM request (the inertia reading must be empty)."""
    q_active = joint_vector('q', request.q)
    qd_active = joint_vector('qd', request.qd, empty_means_zero=True)
    qdd_active = joint_vector('qdd', request.qdd, empty_means_zero=True)
    force = end_effector_force(request.force)
    _no_inertia(request, served)
    return GenericIdmRequest(q_active, qd_active, qdd_active, requested_xi(request, served),
                             force)


def fill_generic_idm_response(response: SolveIDM.Response, tau: np.ndarray, terms: Any,
                              force_torques: np.ndarray) -> SolveIDM.Response:
    """Fill a SolveIDM response from the generic IDM's tau (2,) and DynamicsTerms (batch 1)."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.tau = [float(v) for v in np.ravel(tau)]
    response.mass_matrix = [float(v) for v in np.ravel(terms.B[..., 0])]
    response.gravity = [float(v) for v in np.ravel(terms.G[:, 0])]
    response.velocity_torques = [float(v) for v in np.ravel(terms.C_qd[:, 0])]
    response.force_torques = [float(v) for v in np.ravel(force_torques)]
    return response


def mechanism_criterion(request: Any, default: CriterionSettings,
                        served: Served) -> MechanismCriterion:
    """Return the generic criterion a request or goal asks for (raises RequestError).

    The criteria of mechanisms.criterion (torque-bound, worst-case, static, effort) with an
    aggregate and a force; payload sets and task paths are the pallet loader's.
    """
    for name in ('payloads', 'path'):
        if len(getattr(request, name)):
            raise RequestError(ResultCode.INVALID_INPUT,
                               f"{name} belongs to the pallet loader's closed forms; "
                               f'{served.name} takes criterion, aggregate and force')
    name = choice_text('criterion', request.criterion) or default.name.value
    if name not in {c.value for c in GENERIC_CRITERIA}:
        choices = ', '.join(c.value for c in GENERIC_CRITERIA)
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'criterion {name!r:.40} is not computed for {served.name}: the '
                           f'generic path takes {choices}')
    aggregate = choice_text('aggregate', request.aggregate) or (
        default.aggregate.value if default.aggregate is not None and not request.criterion
        else None)
    force = end_effector_force(request.force)
    return guard(ResultCode.INVALID_INPUT, MechanismCriterion, name, aggregate,
                 tuple(force) if force is not None else tuple(default.force))


def generic_evaluate_request(request: EvaluateDesign.Request, default: CriterionSettings,
                             served: Served) -> Tuple[np.ndarray, MechanismCriterion]:
    """Convert an EvaluateDesign request to (xi, criterion)."""
    _no_inertia(request, served)
    criterion = mechanism_criterion(request, default, served)
    return requested_xi(request, served), criterion


def one_design(values: PointValues) -> PointValues:
    """Return the PointValues of a batch of one design as arrays of shape (M,)."""
    return replace(values, J=values.J[0], J_obj=values.J_obj[0], J_pen=values.J_pen[0],
                   reachable=values.reachable[0], margin=values.margin[0],
                   q_active=values.q_active[0],
                   payload_costs=None if values.payload_costs is None
                   else values.payload_costs[:, 0])


def fill_generic_evaluate_response(response: EvaluateDesign.Response, values: PointValues,
                                   points: np.ndarray, criterion: MechanismCriterion
                                   ) -> EvaluateDesign.Response:
    """Fill an EvaluateDesign response with the generic criterion of one design (1, M)."""
    single = one_design(values)
    # No Design: the pallet loader's type; the response reads the points and values only.
    evaluation = DesignEvaluation(design=None,  # type: ignore[arg-type]
                                  points=np.asarray(points), values=single,
                                  summary=summary_of(single),
                                  worst_index=int(np.argmin(single.J)))
    settings = CriterionSettings(name=criterion.name)
    return fill_evaluate_response(response, evaluation, settings)


def load_served(name: str, solver: str = '', xi: Sequence[float] = ()) -> Served:
    """Return the Served mechanism of a node's parameters mechanism, solver and design.xi.

    Raises
    ------
    MechanismFileError
        One line: an unknown name, or the field of a bad file, prefixed `mechanism NAME:`.
    ParameterError
        A solver the mechanism has not, or a design.xi that does not fit it.
    """
    try:
        mechanism = load_mechanism(name)
    except MechanismFileError as error:
        raise MechanismFileError(f'mechanism {name!r:.200}: {error}') from None
    except OSError as error:
        raise MechanismFileError(f'mechanism {name!r:.200}: cannot read it: '
                                 f'{error.strerror or error}') from None
    chosen = resolve_solver(mechanism, solver or None)
    return Served(mechanism, served_xi(mechanism, xi), generic=chosen is Solver.GENERIC)


@dataclass(frozen=True)
class GenericPlanRequest:
    """A PlanTrajectory request on the generic path."""

    plan: TrajectoryPlan
    rate_hz: float
    xi: np.ndarray


def generic_plan_request(request: PlanTrajectory.Request, served: Served,
                         config: TrajectoryConfig) -> GenericPlanRequest:
    """Convert a PlanTrajectory request for a declared mechanism (inertia empty)."""
    path = plan_path_fields(request, config)
    xi = requested_xi(request, served)
    _no_inertia(request, served)
    plan, rate_hz = plan_of(*path)
    return GenericPlanRequest(plan, rate_hz, xi)


__all__ = [
    'BRANCH_DECLARED', 'fill_generic_dgm_response', 'fill_generic_evaluate_response',
    'fill_generic_idm_response', 'fill_generic_igm_response', 'generic_dgm_request',
    'generic_evaluate_request', 'generic_idm_request', 'generic_igm_request',
    'generic_plan_request', 'generic_xi_from_msg', 'GenericIdmRequest', 'GenericPlanRequest',
    'load_served', 'MAX_DESIGN_PARAMETERS', 'MAX_NAME_CHARS', 'mechanism_criterion',
    'mechanism_design_msg', 'mechanism_of_msg', 'one_design', 'requested_xi', 'Served',
    'served_xi', 'xi_of_msg']
