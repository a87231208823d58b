# The outcome of one design optimisation (eq. 67): the best design found and how it was found.
# The result of the action optimise_design carries it, and the optimiser node latches the
# latest one worth keeping on the topic optimised_design (transient local, depth 1):
#   ros2 topic echo /manip_design/optimised_design manip_design/msg/OptimisationResult

bool complete            # true: the method ran to its end; false: it was cancelled, and this
                         # is the best design found before
string method             # the method that ran (METHOD_* of OptimiseDesign)
string[] optimised       # the optimised parameters, in the order of [l1 l2 l3 l alpha] (a
                         # declared mechanism's: its file's names, in its order)
Design design            # the best design found (all its parameters: xi)
float64 min_j            # 1/(N m), its criterion: min over the workspace of J
float64 tau_max          # N m, 1 / min_j: its worst-case torque norm
bool feasible            # every point reachable, regular and within the angle limits (J_pen = 0)
float64 min_margin       # smallest parallelogram angle margin; < 0: a limit is violated
uint64 evaluations       # criterion evaluations J(X, xi), one design at one workspace point
float64 seconds          # s, wall-clock time of the optimisation
