# The design optimisation of the report (section 5.2 and 6): grid, grid searches and local
# refinement. Lengths in m, angles in rad.
grid:
  # The optimised parameters, any of L1 L2 L3 l alpha; the others keep the model's design
  # (config/model.yaml). The report optimises L1 L2 L3 alpha with l = 0.15 fixed.
  optimise: [L1, L2, L3, alpha]
  # Grid centre xi_C (eq. 75), by name, e.g. {L1: 0.6, alpha: 0.0}; a parameter left out
  # is centred on the model's design (the report's: xi_C = [0.6 0.5 0.2 0]), so --xi moves
  # the grid with the design.
  center: {}
  # Step and the values below (n_min) and above (n_max) the centre, eq. (69): one number
  # for every parameter, or a mapping by name. 0.02 and 5 + 5 + 1 = 11 values each give
  # the report's 11^4 = 14641 designs.
  step: 0.02
  n_min: 5
  n_max: 5
search:
  # Criterion evaluations per call of the grid kernel by brute force and by a culling row
  # sweep (the kernel works through them in cache-sized blocks, so this bounds the memory of
  # a search only loosely); between two calls a search reports progress and checks for a stop.
  chunk_evaluations: 262144
  # How many of the best designs brute force and culling return, ranked as brute force
  # ranks them (the largest J first, ties to the lowest grid index); culling stays exact.
  top: 1
nelder_mead:
  # Matlab fminsearch's defaults (TolX, TolFun, MaxFunEvals = 200 per parameter), the
  # report's Algorithm 3; scipy also starts from fminsearch's initial simplex.
  xatol: 1.0e-4
  fatol: 1.0e-4
  max_evaluations_per_parameter: 200
  bounds: none          # 'none': the simplex may leave the grid box, as the report's did
epigraph:
  # minimise t s.t. J_obj(X_j) <= t, angle margins >= margin_buffer, every X_j reachable.
  bounds: none          # 'grid': stay in the grid box; 'none': physical limits only
  ftol: 1.0e-12
  max_iterations: 300
  fd_step: 1.0e-6       # central differences of the constraints (m, rad)
  margin_buffer: 1.0e-8
pipeline:
  local: epigraph       # the local method after culling: epigraph or nelder-mead
