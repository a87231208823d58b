# One entry of a grid search's shortlist (brute force, culling): the k best designs of the grid,
# ranked as brute force ranks them (the largest min_j first, ties to the lowest grid index).

uint32 rank              # 1 for the best design
uint64 grid_index        # its flat index in the design grid (C order over the optimised names)
Design design            # all its parameters (xi; the pallet loader's named fields too)
float64 min_j            # its criterion J(xi): 1/(N m), 1/(N^2 m^2) for effort
float64 tau_max          # 1 / min_j
bool feasible            # every point reachable, regular and within the angle limits
float64 min_margin       # smallest parallelogram angle margin; < 0: a limit is violated
