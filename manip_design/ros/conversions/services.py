"""The model node's services: SolveIGM, SolveDGM, SolveIDM and EvaluateDesign."""

from dataclasses import dataclass, replace
from typing import Any, Optional, Sequence, Tuple

import numpy as np

from manip_design.msg import CriterionPoint
from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM
from .designs import (
    choice_text, joint_vector, Pair, requested_design, requested_mass, require_finite_point)
from .visualisation import MAX_PLAN_POINTS, MAX_PLAN_SAMPLES
from ..codes import fail, guard, RequestError, ResultCode
from ...criteria.criterion import DesignEvaluation
from ...model.criterion_settings import CriterionSettings, MAX_PAYLOADS, payload_set
from ...model.domain import bounded_floats, FORCE_N
from ...model.kinematics import Branch, PASSIVE_JOINT_NAMES
from ...model.params import Design, MassModel
from ...motion.trajectory import plan_trajectory

# --- services ------------------------------------------------------------------------------


@dataclass(frozen=True)
class IgmRequest:
    """A SolveIGM request in core terms: the point X = (x, y) (m, F0), finite."""

    x: float
    y: float
    design: Design
    branch: Branch


def igm_request(request: SolveIGM.Request, default_design: Design) -> IgmRequest:
    """Convert a SolveIGM request (raises RequestError)."""
    require_finite_point(request.x, request.y)
    branch = choice_text('branch', request.branch) or Branch.REPORT.value
    if branch not in {b.value for b in Branch}:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f"branch must be 'report' or 'other', got {request.branch!r}")
    return IgmRequest(request.x, request.y, requested_design(request, default_design),
                      Branch(branch))


def fill_igm_response(response: SolveIGM.Response, q_active: Pair, q_passive: Sequence[float],
                      margin: float) -> SolveIGM.Response:
    """Fill a SolveIGM response with a solution and its angle margin."""
    response.code = int(ResultCode.SUCCESS)
    response.reachable = True
    response.within_limits = bool(margin >= 0.0)
    response.q = [float(v) for v in q_active]
    response.q_passive = [float(v) for v in q_passive]
    response.passive_names = list(PASSIVE_JOINT_NAMES)
    response.message = ('within the angle limits' if response.within_limits
                        else f'outside the angle limits by {-margin:.3g}')
    return response


def unreachable(x: float, y: float) -> RequestError:
    """Return the RequestError answering a point X = (x, y) out of reach."""
    return RequestError(ResultCode.UNREACHABLE,
                        f'X = [{x:g}, {y:g}] m is out of reach: no IGM solution')


def dgm_request(request: SolveDGM.Request, default_design: Design) -> Tuple[Pair, Design]:
    """Convert a SolveDGM request to (q_active (2,), design)."""
    return joint_vector('q', request.q), requested_design(request, default_design)


def fill_dgm_response(response: SolveDGM.Response, x_ee: Sequence[float], jacobian: Any,
                      q_passive: Sequence[float]) -> SolveDGM.Response:
    """Fill a SolveDGM response."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.x, response.y = float(x_ee[0]), float(x_ee[1])
    response.jacobian = [float(v) for v in np.ravel(jacobian)]
    response.q_passive = [float(v) for v in q_passive]
    response.passive_names = list(PASSIVE_JOINT_NAMES)
    return response


@dataclass(frozen=True)
class IdmRequest:
    """A SolveIDM request in core terms."""

    q_active: Pair
    qd_active: Pair
    qdd_active: Pair
    design: Design
    mass: MassModel
    f_ee_n: Optional[Tuple[float, ...]] = None


def idm_request(request: SolveIDM.Request, default_design: Design,
                default_mass: MassModel) -> IdmRequest:
    """Convert a SolveIDM request (raises RequestError)."""
    return IdmRequest(
        q_active=joint_vector('q', request.q),
        qd_active=joint_vector('qd', request.qd, empty_means_zero=True),
        qdd_active=joint_vector('qdd', request.qdd, empty_means_zero=True),
        design=requested_design(request, default_design),
        mass=requested_mass(request.inertia, default_mass),
        f_ee_n=end_effector_force(request.force),
    )


def end_effector_force(values: Sequence[float]) -> Optional[Tuple[float, ...]]:
    """Return a force field [Fx, Fy] (N) as 2 floats in the domain, None if empty."""
    if len(values) == 0:
        return None
    return guard(ResultCode.INVALID_INPUT, bounded_floats, 'force', values, 2, FORCE_N)


def fill_idm_response(response: SolveIDM.Response, tau_nm: Sequence[float],
                      terms: Any) -> SolveIDM.Response:
    """Fill a SolveIDM response with the torques and the dynamics.ArmData they came from."""
    response.code = int(ResultCode.SUCCESS)
    response.message = 'ok'
    response.tau = [float(v) for v in tau_nm]
    response.mass_matrix = [float(v) for row in terms.mass_matrix for v in row]
    response.gravity = [float(v) for v in terms.gravity_torques]
    response.velocity_torques = [float(v) for v in terms.velocity_torques]
    response.force_torques = [float(v) for v in terms.force_torques]
    return response


def evaluate_request(request: EvaluateDesign.Request, default_design: Design,
                     default_mass: MassModel) -> Tuple[Design, MassModel]:
    """Convert an EvaluateDesign request to (design, mass model)."""
    return (requested_design(request, default_design),
            requested_mass(request.inertia, default_mass))


def requested_criterion(request: Any, default: CriterionSettings) -> CriterionSettings:
    """Return the criterion settings a request or goal asks for (raises RequestError).

    Its fields criterion, aggregate, force, payloads and path override those of `default`
    (the node's CriterionSettings) where they are not empty; anything invalid is
    INVALID_INPUT. Array lengths are checked before their values are converted.
    """
    changes: dict = {}
    if choice_text('criterion', request.criterion):
        changes['name'] = request.criterion
    if choice_text('aggregate', request.aggregate):
        changes['aggregate'] = request.aggregate
    force = end_effector_force(request.force)
    if force is not None:
        changes['force'] = force
    if len(request.payloads) > MAX_PAYLOADS:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'payloads holds {len(request.payloads)} masses, more than '
                           f'{MAX_PAYLOADS}')
    if len(request.payloads):
        changes['payloads'] = guard(ResultCode.INVALID_INPUT, payload_set,
                                    [float(v) for v in request.payloads])
    if len(request.path):
        changes['path'] = _criterion_path(request.path, default)
    if not changes:
        return default
    return guard(ResultCode.INVALID_INPUT, lambda: replace(default, **changes))


def _criterion_path(values: Sequence[float], default: CriterionSettings) -> Any:
    if len(values) > 2 * MAX_PLAN_POINTS or len(values) % 2:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'path must hold pairs x y, at most {MAX_PLAN_POINTS}, got '
                           f'{len(values)} values')
    numbers = [float(v) for v in values]
    path = guard(ResultCode.INVALID_INPUT, lambda: replace(
        default.path, points=tuple(zip(numbers[::2], numbers[1::2]))))
    plan = plan_trajectory(np.array(path.points), path.v_max, path.a_max)
    if plan.duration_s * path.rate > MAX_PLAN_SAMPLES:
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'the path would make {plan.duration_s * path.rate:.0f} samples at '
                           f'{path.rate:g} Hz, more than {MAX_PLAN_SAMPLES}')
    return path


def criterion_point(evaluation: DesignEvaluation, index: int) -> CriterionPoint:
    """Return the CriterionPoint message of point `index` of a DesignEvaluation."""
    values = evaluation.values
    reachable = bool(values.reachable[index])
    q_active = values.q_active[index] if reachable else (0.0, 0.0)
    return CriterionPoint(
        x=float(evaluation.points[index, 0]), y=float(evaluation.points[index, 1]),
        reachable=reachable, q1=float(q_active[0]), q2=float(q_active[1]),
        penalty=float(values.J_pen[index]), torque=float(values.J_obj[index]),
        criterion=float(values.J[index]))


def fill_evaluate_response(response: EvaluateDesign.Response, evaluation: DesignEvaluation,
                           settings: Optional[CriterionSettings] = None
                           ) -> EvaluateDesign.Response:
    """Fill an EvaluateDesign response with a DesignEvaluation (of the criterion `settings`).

    A design that fails a workspace point (out of reach, or singular there) has no finite
    torque bound: its answer is UNREACHABLE or SINGULAR, naming the first such point, with
    every point's values as computed.
    """
    settings = settings or CriterionSettings()
    response.criterion = settings.name.value
    response.unit = settings.name.unit
    values = evaluation.values
    response.min_j = evaluation.min_J
    response.tau_max = evaluation.tau_max
    response.feasible = evaluation.feasible
    response.min_margin = evaluation.min_margin
    response.worst = criterion_point(evaluation, evaluation.worst_index)
    response.points = [criterion_point(evaluation, k) for k in range(len(evaluation.points))]
    unreachable_points = np.flatnonzero(~values.reachable)
    singular_points = np.flatnonzero(values.reachable & ~np.isfinite(values.J_obj))
    if unreachable_points.size:
        code, index, what = ResultCode.UNREACHABLE, unreachable_points[0], 'is out of reach'
    elif singular_points.size:
        code, index, what = ResultCode.SINGULAR, singular_points[0], 'is a singular configuration'
    else:
        response.code = int(ResultCode.SUCCESS)
        response.message = ('feasible' if evaluation.feasible
                            else 'infeasible: a point is outside the angle limits')
        return response
    x, y = evaluation.points[index]
    count = max(unreachable_points.size, singular_points.size)
    return fail(response, RequestError(
        code, f'workspace point {index} X = [{x:g}, {y:g}] m {what} of the design '
              f'({count} of {len(evaluation.points)} points fail): min_j 0, tau_max inf'))
