"""The names and QoS profiles of every topic, service and action of the nodes.

One place, so that a publisher and its subscribers (in other nodes, the client, the tests
and the benchmarks) cannot disagree. Names are relative: they resolve in the node's
namespace (given by the launch file or the bring-up, never by node code), except the
diagnostics topic, which is absolute as in every ROS 2 package.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Every service and every service of the action, on the server's side. The default services
# QoS keeps the last 10 requests: the requests of a burst that arrive while the executor is
# busy push the oldest out of that queue, and those vanish with no answer, no code and no log
# line on either side (of 50 concurrent requests from one client, 10-13 were answered). A
# queue of SERVICE_QUEUE_DEPTH requests holds any burst a cell sends; the requests are small
# and bounded (every array and string of a request has a bound in its interface file), so the
# queue's memory is bounded too.
SERVICE_QUEUE_DEPTH = 1000
SERVICE_QOS = QoSProfile(depth=SERVICE_QUEUE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

# The model node.
SOLVE_IGM = 'solve_igm'
SOLVE_DGM = 'solve_dgm'
SOLVE_IDM = 'solve_idm'
EVALUATE_DESIGN = 'evaluate_design'

# The optimiser node.
OPTIMISE_ACTION = 'optimise_design'
RESULT_TOPIC = 'optimised_design'
# The design trade-offs: their action and the latched topic of their fronts.
PARETO_ACTION = 'optimise_pareto'
PARETO_TOPIC = 'pareto_front'
# Latched: a subscriber that comes later (the trajectory node) still gets the latest result.
RESULT_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)

# The trajectory node.
JOINT_STATES_TOPIC = 'joint_states'
# Its visualisation (visualisation.ArmVisualisation).
DESCRIPTION_TOPIC = 'robot_description'
MARKER_TOPIC = 'markers'
TRAJECTORY_TOPIC = 'joint_trajectory'
PLAN_SERVICE = 'plan_trajectory'
# The latest message stays with the topic for subscribers that come later (RViz, a bag).
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
END_EFFECTOR_TOPIC = 'end_effector'
RESTART_SERVICE = 'restart_trajectory'
# Reliable, keep last 10: the default of ROS 2 publishers, which every subscriber matches.
STREAM_QUEUE_DEPTH = 10

# Every node: diagnostic_msgs/DiagnosticArray, as diagnostic_updater publishes it
# (reliable, volatile, the aggregator's and rqt's default).
DIAGNOSTICS_TOPIC = '/diagnostics'
DIAGNOSTICS_QUEUE_DEPTH = 10
