# One design of a Pareto front of the design trade-offs (OptimisePareto, ParetoFront).

int64 grid_index         # its flat index in the design grid; -1 for a design off the grid
                         # (NSGA-II's, anywhere in the grid's box)
Design design            # all its parameters (xi; the pallet loader's named fields too)
float64 tau_max          # N m (N^2 m^2 for effort): the criterion's 1 / J(xi)
float64 moving_mass      # kg: links 1-6 and the motor Mmot, without the payload M
float64 min_margin       # smallest parallelogram angle margin over the workspace (>= 0 here)
bool feasible            # every point reachable, regular and within the angle limits
