"""The model node: the arm's kinematics, dynamics and design criterion as services.

Services (in the node's namespace, /manip_design in the launch file and the bring-up):
  solve_igm        manip_design/srv/SolveIGM         X -> active and passive joints
  solve_dgm        manip_design/srv/SolveDGM         q -> X, J_man, passive joints
  solve_idm        manip_design/srv/SolveIDM         q, qd, qdd, F -> tau, B, G, C qd, J^T F
  evaluate_design  manip_design/srv/EvaluateDesign   design -> the criterion over the workspace
Topic /diagnostics (diagnostic_msgs/DiagnosticArray, 1 Hz): the lifecycle state, requests
served and refused, the model served, the last error.

A managed node (lifecycle.ManagedNode): until it is active every service answers NOT_ACTIVE.
Its parameter `mechanism` (a shipped name or a mechanism file, loaded at configure) chooses
what it serves: the pallet loader by its closed forms (the default), or any declared
mechanism by the generic solver (mechanism_model), `solver` and `design.xi` with it.

Every answer goes through codes.answer: a typed code for whatever the core refuses, and
SUCCESS only with finite numbers.
"""

from dataclasses import replace
import threading
from typing import Optional

from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM
from . import conversions, mechanism_model
from .codes import answer, ResultCode
from .health import Health, OK, Report
from .lifecycle import ManagedNode
from .names import EVALUATE_DESIGN, SERVICE_QOS, SOLVE_DGM, SOLVE_IDM, SOLVE_IGM
from .parameters import declare_mechanism, declare_model
from .runtime import run_nodes
from ..criteria.criterion import angle_margin_point, evaluate_design
from ..model import dynamics
from ..model.kinematics import dgm, igm_point, jacobian, passive_joints, passive_joints_point
from ..model.params import Design

NODE_NAME = 'model'


class ModelNode(ManagedNode):
    """Serves IGM, DGM, IDM and the design criterion from the core."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._params = declare_model(self, on_change=self._set_params)
        self._choice = declare_mechanism(self)
        self._mechanism: Optional[conversions.Served] = None
        self._counts_lock = threading.Lock()
        self._served = 0
        self._refused = 0
        self._health = Health(self, 'services', self._report)
        for service_type, name, handler, generic in (
                (SolveIGM, SOLVE_IGM, solve_igm, mechanism_model.solve_igm),
                (SolveDGM, SOLVE_DGM, solve_dgm, mechanism_model.solve_dgm),
                (SolveIDM, SOLVE_IDM, solve_idm, mechanism_model.solve_idm),
                (EvaluateDesign, EVALUATE_DESIGN, evaluate, mechanism_model.evaluate)):
            self.create_service(service_type, name, self._server(name, handler, generic),
                                qos_profile=SERVICE_QOS)
        if self._choice.is_default:
            self.get_logger().info(
                f'serving the model of design {self._params.design.xi.tolist()} '
                f'({self._params.mass.inertia.value} inertias)')
        self.start()

    def configure_work(self) -> None:
        """Load the mechanism served (raises MechanismFileError naming a bad file's field)."""
        served = conversions.load_served(self._choice.name, self._choice.solver,
                                         self._choice.xi)
        if not self._choice.is_default:
            self.get_logger().info(
                f'serving {served.name} by the {"generic" if served.generic else "closed-form"}'
                f' solver, design {served.xi.tolist()} '
                f'[{" ".join(served.parameter_names)}]')
        if not served.generic and self._choice.xi:
            # The closed forms' design: design.xi in place of design.l1 .. design.alpha.
            self._params = replace(self._params, design=Design.from_xi(served.xi))
        self._mechanism = served

    def _set_params(self, params):
        # One assignment: a callback running meanwhile sees the old or the new model whole.
        self._params = params
        self.get_logger().info(f'model now: design {params.design.xi.tolist()}, mass model '
                               f'{params.mass.mu.tolist()}, {params.mass.inertia.value} '
                               'inertias')

    def _server(self, name, handler, generic):
        """Return the service callback answering with handler(request, response, params).

        On the generic path generic(request, response, params, served) answers instead.
        """
        def serve(request, response):
            if not self.is_active:
                return self.not_active(response)
            params, served = self._params, self._mechanism
            if served is not None and served.generic:
                def compute():
                    return generic(request, response, params, served)
            else:
                def compute():
                    return handler(request, response, params)
            answered = answer(response, compute, self.get_logger(), name,
                              self._health.record_error)
            with self._counts_lock:
                if answered.code == ResultCode.SUCCESS:
                    self._served += 1
                else:
                    self._refused += 1
            return answered
        return serve

    def _report(self) -> Report:
        with self._counts_lock:
            served, refused = self._served, self._refused
        params, model = self._params, self._mechanism
        if model is not None and model.generic:
            return Report(OK, f'serving {model.name}, design {model.xi.tolist()}', [
                ('mechanism', model.name), ('solver', 'generic'),
                ('design', str(model.xi.tolist())),
                ('requests answered with SUCCESS', str(served)),
                ('requests answered with an error code', str(refused)),
            ])
        return Report(OK, f'serving design {params.design.xi.tolist()}', [
            ('design', str(params.design.xi.tolist())),
            ('inertia', params.mass.inertia.value),
            ('requests answered with SUCCESS', str(served)),
            ('requests answered with an error code', str(refused)),
        ])


def solve_igm(request, response, params):
    """Answer a SolveIGM request with the model `params` (one point, in plain floats)."""
    query = conversions.igm_request(request, params.design)
    q_active = igm_point(query.x, query.y, query.design, query.branch)
    if q_active is None:
        raise conversions.unreachable(query.x, query.y)
    margin = angle_margin_point(*q_active, query.design, params.criterion.gamma_min)
    return conversions.fill_igm_response(
        response, q_active, passive_joints_point(*q_active, query.design), margin)


def solve_dgm(request, response, params):
    """Answer a SolveDGM request with the model `params`."""
    q_active, design = conversions.dgm_request(request, params.design)
    return conversions.fill_dgm_response(
        response, dgm(q_active, design), jacobian(q_active, design),
        passive_joints(q_active, design))


def solve_idm(request, response, params):
    """Answer a SolveIDM request with the model `params` (closed form, in plain floats)."""
    query = conversions.idm_request(request, params.design, params.mass)
    model = dynamics.build_model(query.design, query.mass)
    terms = dynamics.create_data(model)
    tau_nm = dynamics.inverse_dynamics_point(model, terms, query.q_active, query.qd_active,
                                             query.qdd_active, query.f_ee_n)
    return conversions.fill_idm_response(response, tau_nm, terms)


def evaluate(request, response, params):
    """Answer an EvaluateDesign request with the model `params`."""
    design, mass = conversions.evaluate_request(request, params.design, params.mass)
    settings = conversions.requested_criterion(request, params.criterion)
    return conversions.fill_evaluate_response(
        response, evaluate_design(design, mass, settings), settings)


def main(args=None):
    """Run the model node."""
    return run_nodes([ModelNode], args, [NODE_NAME])
