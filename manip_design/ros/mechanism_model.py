"""The model node's services on the generic path: any declared mechanism (conversions.Served).

Each handler converts its request (conversions.mechanisms), asks the core (the generic
solver, dynamics and criterion of manip_design.mechanisms) and fills its response; the
core's refusals (out of reach in the declared modes, singular) are raised as its precise
exceptions, which codes.answer maps to the typed codes.
"""

import numpy as np

from . import conversions
from .conversions import Served
from ..errors import UnreachableError
from ..mechanisms import criterion as generic
from ..mechanisms.dynamics import force_torques, idm
from ..mechanisms.solver import Configuration
from ..model.params import ModelParams
from ..motion.mechanism_trajectory import declared_margins


def _passive(served: Served, q_active, xi) -> Configuration:
    """Return the configuration at the active joints q_active (2,), in the declared modes."""
    mechanism = served.mechanism
    configuration = mechanism.solve_passive(np.asarray(xi)[None],
                                            np.asarray(q_active, dtype=float)[:, None])
    if not configuration.ok[0]:
        raise UnreachableError(
            f'{served.name}: the loops do not close at {" ".join(served.active_names)} = '
            f'{list(q_active)} rad in the declared modes')
    return configuration


def solve_igm(request, response, params: ModelParams, served: Served):
    """Answer a SolveIGM request: the declared working and assembly modes."""
    x, y, xi = conversions.generic_igm_request(request, served)
    mechanism = served.mechanism
    configuration = mechanism.solve_inverse(xi[None], np.array([[x], [y]]))
    if not configuration.ok[0]:
        raise conversions.unreachable(x, y)
    margins = declared_margins(mechanism, mechanism.values(xi[None]), configuration)
    return conversions.fill_generic_igm_response(response, served, configuration.q[:, 0],
                                                 margins[0])


def solve_dgm(request, response, params: ModelParams, served: Served):
    """Answer a SolveDGM request: X, J_man and the passive joints."""
    q_active, xi = conversions.generic_dgm_request(request, served)
    mechanism = served.mechanism
    configuration = _passive(served, q_active, xi)
    _, x, y = mechanism.end_effector(mechanism.values(xi[None]), configuration.frames, 1)
    return conversions.fill_generic_dgm_response(
        response, served, x[0], y[0], configuration.jacobian[..., 0], configuration.q[:, 0])


def solve_idm(request, response, params: ModelParams, served: Served):
    """Answer a SolveIDM request: tau = B qdd + C qd + G + J_man^T F (eq. 44)."""
    query = conversions.generic_idm_request(request, served)
    mechanism = served.mechanism
    configuration = _passive(served, query.q_active, query.xi)
    force = None if query.f_ee_n is None else np.array(query.f_ee_n)[:, None]
    tau, terms = idm(mechanism, mechanism.values(query.xi[None]), configuration.q,
                     configuration.H, configuration.jacobian,
                     np.array(query.qd_active)[:, None], np.array(query.qdd_active)[:, None],
                     force)
    f_ee = np.zeros((2, 1)) if force is None else force
    return conversions.fill_generic_idm_response(
        response, tau[:, 0], terms, force_torques(configuration.jacobian, f_ee)[:, 0])


def evaluate(request, response, params: ModelParams, served: Served):
    """Answer an EvaluateDesign request: the generic criterion over the file's workspace."""
    xi, criterion = conversions.generic_evaluate_request(request, params.criterion, served)
    mechanism = served.mechanism
    values = generic.evaluate(mechanism, xi, criterion)
    return conversions.fill_generic_evaluate_response(
        response, values, mechanism.spec.workspace.points(), criterion)
