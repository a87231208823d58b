# A Pareto front of the design trade-offs and how it was found. The result of the action
# optimise_pareto carries it, and the optimiser node latches the latest non-empty one on the
# topic pareto_front (transient local, depth 1):
#   ros2 topic echo /manip_design/pareto_front manip_design/msg/ParetoFront

bool complete            # true: the search ran to its end; false: cancelled, the front so far
string method            # 'grid' (the exact front of the grid) or 'nsga2' (over its box)
string[] objectives      # the objectives, in the order of reference_point
string[] optimised       # the optimised parameters, in the order of [l1 l2 l3 l alpha] (a
                         # declared mechanism's: its file's names)
ParetoMember[] members   # in front order: the costs lexicographically (objectives[0] first,
                         # min_margin taken negated), ties by grid index
int32 knee               # index in members of the knee (nearest the ideal point with each
                         # objective scaled to [0, 1] over the front); -1 for an empty front
float64[] reference_point  # per objective in its own sense and unit; [] for an empty front
float64 hypervolume      # of the members from reference_point (product of the units); 0 if empty
float64 grid_hypervolume   # nsga2: the exact grid front's from the same point; 0: not computed
uint64 evaluations       # criterion evaluations, one design at one workspace point
uint64 designs           # designs evaluated
float64 seconds          # s, wall-clock time
string criterion         # the criterion's name: tau_max is its value
