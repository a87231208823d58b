"""The model node: the arm's kinematics, dynamics and design criterion as services.

Services (in the node's namespace, /manip_design in the launch file and the bring-up):
  solve_igm        manip_design/srv/SolveIGM         X -> active and passive joints
  solve_dgm        manip_design/srv/SolveDGM         q -> X, J_man, passive joints
  solve_idm        manip_design/srv/SolveIDM         q, qd, qdd, F -> tau, B, G, C qd, J^T F
  evaluate_design  manip_design/srv/EvaluateDesign   design -> the criterion over the workspace
"""

from rclpy.node import Node

from manip_design.srv import EvaluateDesign, SolveDGM, SolveIDM, SolveIGM
from . import conversions
from .conversions import RequestError, ResultCode
from .parameters import declare_model
from .runtime import run_nodes
from ..criteria.criterion import angle_margin_point, evaluate_design
from ..errors import ManipDesignError
from ..model import dynamics
from ..model.kinematics import dgm, igm_point, jacobian, passive_joints, passive_joints_point

NODE_NAME = 'model'


class ModelNode(Node):
    """Serves IGM, DGM, IDM and the design criterion from the core."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._params = declare_model(self, on_change=self._set_params)
        self.create_service(SolveIGM, 'solve_igm', self._solve_igm)
        self.create_service(SolveDGM, 'solve_dgm', self._solve_dgm)
        self.create_service(SolveIDM, 'solve_idm', self._solve_idm)
        self.create_service(EvaluateDesign, 'evaluate_design', self._evaluate_design)
        self.get_logger().info(
            f'serving the model of design {self._params.design.xi.tolist()} '
            f'({self._params.mass.inertia.value} inertias)')

    def _set_params(self, params):
        # One assignment: a callback running meanwhile sees the old or the new model whole.
        self._params = params
        self.get_logger().info(f'design now {params.design.xi.tolist()}, '
                               f'{params.mass.inertia.value} inertias')

    def _answer(self, service, handler, request, response):
        try:
            return handler(request, response, self._params)
        except RequestError as error:
            self.get_logger().warning(f'{service}: {error}')
            return conversions.fail(response, error)
        except ManipDesignError as error:
            self.get_logger().warning(f'{service}: {error}')
            return conversions.fail(response, RequestError(ResultCode.INVALID_INPUT, str(error)))
        except OverflowError:
            # Finite but absurd inputs (1e200 m): nothing a robot can be asked.
            error = RequestError(ResultCode.INVALID_INPUT, 'a value is too large to compute with')
            self.get_logger().warning(f'{service}: {error}')
            return conversions.fail(response, error)
        except Exception as error:  # noqa: B902 (a bug must not take the node down)
            self.get_logger().error(f'{service}: internal error: {error!r}')
            return conversions.fail(
                response, RequestError(ResultCode.INTERNAL_ERROR, f'internal error: {error!r}'))

    def _solve_igm(self, request, response):
        return self._answer('solve_igm', solve_igm, request, response)

    def _solve_dgm(self, request, response):
        return self._answer('solve_dgm', solve_dgm, request, response)

    def _solve_idm(self, request, response):
        return self._answer('solve_idm', solve_idm, request, response)

    def _evaluate_design(self, request, response):
        return self._answer('evaluate_design', evaluate, request, response)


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
    return conversions.fill_evaluate_response(
        response, evaluate_design(design, mass, params.criterion))


def main(args=None):
    """Run the model node."""
    return run_nodes([ModelNode], args, [NODE_NAME])
