"""Every conversion between ROS messages and the core's types.

Requests become core inputs (raising RequestError with the code to answer), core results
fill responses. Every array field's length and every string field's size is checked before
its values are converted, and every number against the physical domain
(parameters.DOMAIN), so that nothing a client sends can make the core overflow or the node
copy a huge input. Nothing here needs rclpy.init(): the functions only build and read
messages, so they are tested without a ROS context.

A package by message family: designs (the fields every request shares), services (the model
node's), optimisation (the action), stream (the joint states), visualisation (the robot
description, the joint trajectory, the markers and PlanTrajectory). Everything is importable
from here, as `manip_design.ros.conversions.NAME`.
"""

from .designs import (
    BASE_FRAME_ID, choice_text, DEFAULT_MAX_GOAL_DESIGNS, design_from_msg, design_to_msg,
    joint_vector, legacy_xi, MAX_CHOICE_CHARS, MAX_GOAL_DESIGNS_LIMIT, NANOSECONDS_PER_SECOND,
    Number, Pair, PALLET_LOADER_NAME, requested_design, requested_mass, require_finite_point)
from .mechanism_goals import (
    fill_mechanism_result, GENERIC_METHODS, mechanism_feedback, mechanism_front_msg,
    mechanism_goal, mechanism_outcome, MechanismGoal, require_box_in_intervals)
from .mechanisms import (
    BRANCH_DECLARED, fill_generic_dgm_response, fill_generic_evaluate_response,
    fill_generic_idm_response, fill_generic_igm_response, generic_dgm_request,
    generic_evaluate_request, generic_idm_request, generic_igm_request, generic_plan_request,
    generic_xi_from_msg, GenericIdmRequest, GenericPlanRequest, load_served, MAX_DESIGN_PARAMETERS,
    MAX_NAME_CHARS, mechanism_criterion, mechanism_design_msg, mechanism_of_msg, one_design,
    requested_xi, Served, served_xi, xi_of_msg)
from .optimisation import (
    busy, fill_optimise_result, goal_name, latch_rank, optimisation_outcome, optimise_feedback,
    optimise_request, OptimiserDefaults, OptimiseRequest, ranked_design_msg,
    require_grid_in_domain, require_grid_size)
from .services import (
    criterion_point, dgm_request, end_effector_force, evaluate_request, fill_dgm_response,
    fill_evaluate_response, fill_idm_response, fill_igm_response, idm_request, IdmRequest,
    igm_request, IgmRequest, requested_criterion, unreachable)
from .stream import (
    end_effector_point, joint_state, mechanism_stream_frames, RESPONSE_TYPES, stamp_of,
    stream_frames, StreamFrames)
from .tradeoffs import fill_pareto_result, pareto_feedback, pareto_front_msg
from .visualisation import (
    ARM_RGBA, duration_msg, fill_plan_response, GRID_POINT_FRACTION, joint_trajectory,
    joint_trajectory_arrays, JointTrajectoryArrays, LABEL_HEIGHT_M, LABEL_OFFSET_M, LABEL_RGBA,
    marker_array, MARKER_FRAME_ID, MAX_PLAN_POINTS, MAX_PLAN_SAMPLES, mechanism_marker_array,
    OUTLINE_RGBA, PARALLEL_RGBA, PATH_RGBA, PATH_WIDTH_FRACTION, plan_error, plan_of,
    plan_path_fields, plan_request, PlanRequest, PLATE_RGBA, robot_description_msg,
    STOP_SIZE_FRACTION)
from ..codes import fail, RequestError, ResultCode

__all__ = [
    'ARM_RGBA', 'BASE_FRAME_ID', 'BRANCH_DECLARED', 'busy', 'choice_text', 'criterion_point',
    'DEFAULT_MAX_GOAL_DESIGNS', 'design_from_msg', 'design_to_msg', 'dgm_request', 'duration_msg',
    'end_effector_force', 'end_effector_point', 'evaluate_request', 'fail', 'fill_dgm_response',
    'fill_evaluate_response', 'fill_generic_dgm_response', 'fill_generic_evaluate_response',
    'fill_generic_idm_response', 'fill_generic_igm_response', 'fill_idm_response',
    'fill_igm_response', 'fill_mechanism_result', 'fill_optimise_result', 'fill_pareto_result',
    'fill_plan_response', 'generic_dgm_request', 'generic_evaluate_request', 'generic_idm_request',
    'generic_igm_request', 'GENERIC_METHODS', 'generic_plan_request', 'generic_xi_from_msg',
    'GenericIdmRequest', 'GenericPlanRequest', 'goal_name', 'GRID_POINT_FRACTION', 'idm_request',
    'IdmRequest', 'igm_request', 'IgmRequest', 'joint_state', 'joint_trajectory',
    'joint_trajectory_arrays', 'joint_vector', 'JointTrajectoryArrays', 'LABEL_HEIGHT_M',
    'LABEL_OFFSET_M', 'LABEL_RGBA', 'latch_rank', 'legacy_xi', 'load_served', 'marker_array',
    'MARKER_FRAME_ID', 'MAX_CHOICE_CHARS', 'MAX_DESIGN_PARAMETERS', 'MAX_GOAL_DESIGNS_LIMIT',
    'MAX_NAME_CHARS', 'MAX_PLAN_POINTS', 'MAX_PLAN_SAMPLES', 'mechanism_criterion',
    'mechanism_design_msg', 'mechanism_feedback', 'mechanism_front_msg', 'mechanism_goal',
    'mechanism_marker_array', 'mechanism_of_msg', 'mechanism_outcome', 'mechanism_stream_frames',
    'MechanismGoal', 'NANOSECONDS_PER_SECOND', 'Number', 'one_design', 'optimisation_outcome',
    'optimise_feedback', 'optimise_request', 'OptimiserDefaults', 'OptimiseRequest',
    'OUTLINE_RGBA', 'Pair', 'PALLET_LOADER_NAME', 'PARALLEL_RGBA', 'pareto_feedback',
    'pareto_front_msg', 'PATH_RGBA', 'PATH_WIDTH_FRACTION', 'plan_error', 'plan_of',
    'plan_path_fields', 'plan_request', 'PlanRequest', 'PLATE_RGBA', 'ranked_design_msg',
    'requested_criterion', 'requested_design', 'requested_mass', 'requested_xi', 'RequestError',
    'require_box_in_intervals', 'require_finite_point', 'require_grid_in_domain',
    'require_grid_size', 'RESPONSE_TYPES', 'ResultCode', 'robot_description_msg', 'Served',
    'served_xi', 'stamp_of', 'STOP_SIZE_FRACTION', 'stream_frames', 'StreamFrames', 'unreachable',
    'xi_of_msg'
]
