"""Local refinement of a design on the continuous max-min problem (section 5.2.2).

Two methods start from a design (usually the grid optimum) and vary the parameters the grid
optimises:

- Nelder-Mead (Algorithm 3, the report's choice): maximises J(xi) = min_j J(X_j, xi) of
  eq. (77) directly. The surface is a non-smooth ridge where angle limits are active, and
  the penalty (K = 1e8) makes violations of 1e-8 nearly free, so the simplex can end on a
  slightly infeasible design.
- The epigraph form, solved with SLSQP: minimise t subject to J_obj(X_j, xi) <= t at every
  workspace point, both angle margins >= 0 at every point, every point within reach and the
  mechanism assemblable. Smooth constraints replace the non-smooth minimum and the penalty.

Every criterion of the family works with both. Nelder-Mead maximises the design's J(xi)
whatever it is. The epigraph form stays exact for each: with the MIN aggregate every
(point, payload) pair's J_obj is a constraint of its own, so the maxima over the points
and over a payload set add no kink; with MEAN or RMS the constraint is t >= that
aggregate of J_obj, one per payload. A configured joint range adds range_i - |q_i - q_i0|
>= 0 at every point (the kink of |.| lies at q_i = q_i0, where this constraint is slack).
What is left non-smooth is inside J_obj itself: sigma_max of torque-bound where the two
singular values of B J_man^-1 meet, the norm ||G + J^T F|| (static, torque-bound) and
||tau|| (the path criteria) where it is zero, and worst-case and effort where the worst
direction jumps between two equal maxima. There a central difference averages the two
one-sided slopes and SLSQP may stop early; the run still returns its best iterate,
feasible designs first, and says so in its message.

Both keep the best of the designs they step to (the start included; not the perturbed
designs of a finite difference), feasible designs first (domain.feasible: every point
reachable, regular and within the angle limits), and return it: a run never ends worse
than its start, and ends feasible whenever the start is.
"""

from __future__ import annotations

import math
import time

import numpy as np
import numpy.typing as npt

from .grid import DesignGrid
from .results import (ignore_progress, make_result, Method, never_stop, OptimisationResult,
                      Phase, Progress, ProgressCallback, StopRequest, summary_of)
from .settings import Bounds, EpigraphSettings, NelderMeadSettings
from ..criteria.criterion import angle_margins, criterion_sites, point_values, range_margins
from ..errors import InputError
from ..model import domain
from ..model.criterion_settings import Aggregate
from ..model.params import DESIGN_NAMES, ModelParams
from ..validation import as_vectors

# Bounds when the box of the grid does not bound the search, inside the physical domain
# (domain.DESIGN_INTERVALS): links of at least a millimetre, and alpha kept this far from
# +-pi/2 where the parallelogram degenerates.
MIN_LENGTH_M = 1e-3
ALPHA_CLEARANCE_RAD = 1e-3
# The loop closes only while domain.assembly_margin > 0: the search keeps this clearance (m).
ASSEMBLY_CLEARANCE_M = 1e-4
# Stand-ins where a trial design misses a point, so that SLSQP sees finite, clearly
# violated constraints: a torque this many times the start's, a margin below any real one.
UNREACHABLE_TORQUE_SCALE = 10.0
UNREACHABLE_MARGIN = -1.0
LENGTH_NAMES = ('L1', 'L2', 'L3', 'l')
# SLSQP runs that end in failure (a line search that cannot progress) are restarted from
# the best feasible design at most this many times.
EPIGRAPH_RESTARTS = 10
# A solution this close to an edge of a restart's box (m, rad) lies on it.
TRUST_EDGE_TOLERANCE = 1e-9


class _Stopped(Exception):
    """Raised inside an objective when should_stop() asks the run to end."""


class _Tracker:
    """Evaluates designs for a local method: counts, keeps the best, reports, stops."""

    def __init__(self, grid, params, start_xi, phase, on_progress, should_stop):
        self.grid = grid
        self.params = params
        self.sites = criterion_sites(params.criterion)
        self.points = self.sites.positions
        self.base_xi = as_vectors('start_xi', start_xi, len(DESIGN_NAMES))
        if self.base_xi.ndim != 1:
            raise InputError(f'start_xi must have shape (5,), got shape {self.base_xi.shape}')
        self.phase = phase
        self.on_progress = on_progress or ignore_progress
        self.should_stop = should_stop or never_stop
        self.evaluations = 0
        self.best_xi, self.best_key = None, None
        self._memo = {}

    def full_xi(self, x_batch):
        """Return full designs, shape (K, 5), for optimised parameters of shape (K, m)."""
        xi = np.repeat(self.base_xi[None, :], len(x_batch), axis=0)
        xi[:, list(self.grid.indices)] = x_batch
        return xi

    def evaluate(self, x_batch, candidates=True):
        """Evaluate designs x_batch, shape (K, m); return (PointValues (K, M), xi (K, 5)).

        With `candidates` False (the perturbed designs of a finite difference) they are
        counted but not considered for the best design.
        """
        x_batch = np.atleast_2d(np.asarray(x_batch, dtype=float))
        key = x_batch.tobytes() if len(x_batch) == 1 else None
        if key in self._memo:
            return self._memo[key]
        if self.should_stop():
            raise _Stopped
        xi = self.full_xi(x_batch)
        with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
            values = point_values(self.sites, xi[:, None, :], self.params.mass,
                                  self.params.criterion)
        self.evaluations += values.J.size
        if candidates:
            self._update_best(values, xi)
        best_value = -math.inf if self.best_key is None else self.best_key[1]
        self.on_progress(Progress(self.phase, self.evaluations, self.best_optimised(),
                                  best_value))
        if key is not None:
            self._memo[key] = (values, xi)
        return values, xi

    def _update_best(self, values, xi):
        feasible = domain.feasible(values.reachable, values.J_pen, values.J_obj, axis=1)
        min_j = values.design_values()
        for k in range(len(xi)):
            # Feasible designs first, then the larger min_J; the earlier wins a tie.
            key = (bool(feasible[k]), float(min_j[k]))
            if self.best_key is None or key > self.best_key:
                self.best_key, self.best_xi = key, xi[k].copy()

    def best_is_feasible(self) -> bool:
        """Return whether the best design so far is feasible."""
        return self.best_key is not None and self.best_key[0]

    def best_full_xi(self) -> np.ndarray:
        """Return the best design so far (the start before any), shape (5,)."""
        return self.base_xi if self.best_xi is None else self.best_xi

    def best_optimised(self):
        """Return the optimised parameters of the best design so far, a tuple."""
        xi = self.base_xi if self.best_xi is None else self.best_xi
        return tuple(self.grid.optimised_part(xi).tolist())

    def result(self, method, started, cancelled, message):
        """Return the OptimisationResult for the best design evaluated (or the start)."""
        xi = self.base_xi if self.best_xi is None else self.best_xi
        return make_result(method, self.grid, xi, self.params, self.evaluations,
                           time.perf_counter() - started, cancelled, message)


def refine_nelder_mead(grid: DesignGrid, params: ModelParams, start_xi: npt.ArrayLike,
                       settings: NelderMeadSettings, on_progress: ProgressCallback | None = None,
                       should_stop: StopRequest | None = None) -> OptimisationResult:
    """Refine a design by Nelder-Mead on J(xi) = min over the workspace of J (eq. 77).

    Parameters
    ----------
    grid : DesignGrid
        Which parameters vary, and the box used when `settings.bounds` is GRID.
    params : ModelParams
    start_xi : array-like, shape (5,)
        The start design [L1 L2 L3 l alpha]; it also supplies the fixed parameters.
    settings : NelderMeadSettings
    on_progress : callable(Progress), optional
        Called after every design evaluated.
    should_stop : callable() -> bool, optional
        Asked before every design evaluation.

    Returns
    -------
    OptimisationResult
        The best design evaluated, feasible designs first.
    """
    started = time.perf_counter()
    tracker = _Tracker(grid, params, start_xi, Phase.NELDER_MEAD, on_progress, should_stop)
    x0 = grid.optimised_part(tracker.base_xi)

    def negative_min_j(x):
        values, _ = tracker.evaluate(x[None, :])
        return -float(values.design_values()[0])

    from scipy.optimize import minimize  # as in _slsqp
    bounds = list(zip(grid.lower, grid.upper)) if settings.bounds is Bounds.GRID else None
    options = {'xatol': settings.xatol, 'fatol': settings.fatol,
               'maxfev': settings.max_evaluations_per_parameter * len(x0)}
    try:
        tracker.evaluate(x0[None, :])
        if bounds is not None:
            # The simplex starts inside the box it must stay in.
            x0 = np.clip(x0, grid.lower, grid.upper)
        solution = minimize(negative_min_j, x0, method='Nelder-Mead', bounds=bounds,
                            options=options)
    except _Stopped:
        return tracker.result(Method.NELDER_MEAD, started, True, 'stopped: best design so far')
    return tracker.result(Method.NELDER_MEAD, started, False,
                          _ending(solution, tracker, solution.x))


def refine_epigraph(grid: DesignGrid, params: ModelParams, start_xi: npt.ArrayLike,
                    settings: EpigraphSettings, on_progress: ProgressCallback | None = None,
                    should_stop: StopRequest | None = None) -> OptimisationResult:
    """Refine a design by SLSQP on the epigraph form of the max-min problem.

    Minimise t over (x, t) subject to J_obj(X_j, x) <= t (for the MIN aggregate; for MEAN
    and RMS, that aggregate of J_obj <= t; with a payload set, for every payload), both
    angle margins >= `settings.margin_buffer`, the joint ranges if configured, the wrist of
    every X_j within reach of links 1 and 4, and L3 - l sin(alpha) > 0. The constraint
    Jacobian is a central difference whose 2 m perturbed designs are evaluated in one
    vectorised call.

    Parameters
    ----------
    grid : DesignGrid
        Which parameters vary, and the box used when `settings.bounds` is GRID.
    params : ModelParams
    start_xi : array-like, shape (5,)
        The start design [L1 L2 L3 l alpha]; it also supplies the fixed parameters.
    settings : EpigraphSettings
    on_progress, should_stop
        As for `refine_nelder_mead`.

    Returns
    -------
    OptimisationResult
        The best design evaluated, feasible designs first.
    """
    started = time.perf_counter()
    tracker = _Tracker(grid, params, start_xi, Phase.EPIGRAPH, on_progress, should_stop)
    x0 = grid.optimised_part(tracker.base_xi)
    try:
        values, _ = tracker.evaluate(x0[None, :])
        problem = _Epigraph(tracker, params, 1.0, settings)
        start_torques = problem.torques(values)
        finite = start_torques[np.isfinite(start_torques)]
        problem.tau_scale = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
        bounds = _epigraph_bounds(grid, settings.bounds)
        box, z0, restarts = bounds, np.append(x0, 1.0), 0
        while True:
            solution = _slsqp(problem, z0, box, settings)
            tracker.evaluate(solution.x[None, :-1])
            done = solution.success and not _on_narrowed_edge(solution.x, box, bounds)
            if done or restarts == EPIGRAPH_RESTARTS or not tracker.best_is_feasible():
                break
            # SLSQP has no trust region: a first step far beyond where its linearisation
            # holds can end the line search. Go on from the best feasible design, inside a
            # box of the grid's extent around it (moved on while the solution ends on it).
            restarts += 1
            x_best = grid.optimised_part(tracker.best_full_xi())
            box = _trust_box(bounds, x_best, grid)
            best_values, _ = tracker.evaluate(x_best[None, :])
            z0 = np.append(x_best, np.nanmax(problem.torques(best_values)) / problem.tau_scale)
    except _Stopped:
        return tracker.result(Method.EPIGRAPH, started, True, 'stopped: best design so far')
    note = '' if not restarts else (
        f' (after {restarts} restart{"s" if restarts > 1 else ""} from the best feasible '
        "design, inside the grid's extent around it)")
    return tracker.result(Method.EPIGRAPH, started, False,
                          _ending(solution, tracker, solution.x[:-1]) + note)


def _slsqp(problem, z0, box, settings):
    # scipy.optimize costs a process 0.2 s to import: only where a local method runs.
    from scipy.optimize import minimize
    return minimize(
        _last, z0, jac=_last_gradient, method='SLSQP', bounds=box,
        constraints=[{'type': 'ineq', 'fun': problem.constraints, 'jac': problem.jacobian}],
        options={'ftol': settings.ftol, 'maxiter': settings.max_iterations})


def _trust_box(box, x_best, grid):
    """Return `box` narrowed to the grid's extent (n_min, n_max steps) around x_best."""
    center = np.array(grid.center)
    lower, upper = x_best - (center - grid.lower), x_best + (grid.upper - center)
    narrowed = []
    for (low, high), near_low, near_high in zip(box[:-1], lower, upper):
        narrowed.append((near_low if low is None else max(low, near_low),
                         near_high if high is None else min(high, near_high)))
    return narrowed + [box[-1]]


def _on_narrowed_edge(z, box, bounds):
    """Return whether z lies on an edge of `box` that is not one of the `bounds`."""
    for value, (low, high), (bound_low, bound_high) in zip(z[:-1], box, bounds):
        if (low is not None and low != bound_low and value <= low + TRUST_EDGE_TOLERANCE) or (
                high is not None and high != bound_high and value >= high - TRUST_EDGE_TOLERANCE):
            return True
    return False


def _ending(solution, tracker, x_final):
    """Say how the solver ended and which design is returned."""
    x_best = tracker.grid.optimised_part(tracker.best_xi)
    if np.array_equal(x_best, x_final):
        return f'{solution.message}; result: its final design'
    if not tracker.best_key[0]:
        return f'{solution.message}; result: its best iterate (none is feasible)'
    # The final design was evaluated already: this reads the memo, it does not count.
    values, _ = tracker.evaluate(x_final[None, :])
    final = summary_of(values)  # one design: arrays of shape (1, M)
    if not final.feasible:
        return f'{solution.message}; result: its best feasible iterate (the final one is not)'
    worse = final.tau_max - 1.0 / tracker.best_key[1]
    return (f'{solution.message}; result: its best iterate (the final one has a torque '
            f'bound {worse:.1e} N m higher)')


def _last(z):
    return z[-1]


def _last_gradient(z):
    gradient = np.zeros_like(z)
    gradient[-1] = 1.0
    return gradient


def _epigraph_bounds(grid, bounds):
    if bounds is Bounds.GRID:
        box = list(zip(grid.lower.tolist(), grid.upper.tolist()))
    else:
        alpha_limit = math.pi / 2 - ALPHA_CLEARANCE_RAD
        box = [(MIN_LENGTH_M, None) if name in LENGTH_NAMES else (-alpha_limit, alpha_limit)
               for name in grid.names]
    return box + [(None, None)]


class _Epigraph:
    """Constraints g(x, t) >= 0 of the epigraph problem, with t scaled by tau_scale."""

    def __init__(self, tracker, params, tau_scale, settings):
        self.tracker = tracker
        self.points = tracker.points
        self.gamma_min = params.criterion.gamma_min
        self.aggregate = params.criterion.criterion_aggregate
        self.joint_range = params.criterion.joint_range
        self.tau_scale = tau_scale
        self.settings = settings

    def torques(self, values):
        """Return the torque measures t must bound, unscaled, shape (K, C).

        MIN: J_obj at every (payload, point) pair; MEAN, RMS: its aggregate over the points,
        one per payload. NaN or inf where a point fails.
        """
        costs = np.moveaxis(values.costs_by_payload(), 0, 1)  # (K, payloads, M)
        if self.aggregate is Aggregate.MIN:
            return costs.reshape(len(costs), -1)
        with np.errstate(invalid='ignore', over='ignore'):
            if self.aggregate is Aggregate.MEAN:
                return costs.mean(axis=-1)
            return np.sqrt((costs ** 2).mean(axis=-1))

    def parts(self, x_batch, candidates=True):
        """Return (scaled torques, shape (K, C); other constraints, shape (K, R))."""
        values, xi = self.tracker.evaluate(x_batch, candidates)
        torques = self.torques(values)
        torque = np.where(np.isfinite(torques), torques / self.tau_scale,
                          UNREACHABLE_TORQUE_SCALE)
        margins = np.concatenate(
            angle_margins(values.q_active, xi[:, None, :], self.gamma_min), axis=1)
        if self.joint_range is not None:
            margins = np.concatenate(
                [margins, *range_margins(values.q_active, self.joint_range)], axis=1)
        margins = np.where(np.isnan(margins), UNREACHABLE_MARGIN, margins)
        L1, L2, L3 = (xi[:, k, None] for k in range(3))
        reach_sq, _ = domain.wrist_reach(self.points[:, 0], self.points[:, 1], L1, L2, L3)
        others = np.concatenate([
            margins - self.settings.margin_buffer,
            *domain.reach_margins(reach_sq, L1, L2),
            domain.assembly_margin(xi)[:, None] - ASSEMBLY_CLEARANCE_M,
        ], axis=1)
        return torque, others

    def constraints(self, z):
        """Return g(z) for z = [x, t / tau_scale]: the torque rows, then the others."""
        torque, others = self.parts(z[None, :-1])
        return np.concatenate([z[-1] - torque[0], others[0]])

    def jacobian(self, z):
        """Return dg/dz, shape (rows of g, m + 1), by central differences in x."""
        x, step = z[:-1], self.settings.fd_step
        shifts = step * np.eye(len(x))
        torque, others = self.parts(np.vstack([x + shifts, x - shifts]), candidates=False)
        half = len(x)
        d_torque = (torque[:half] - torque[half:]).T / (2.0 * step)
        d_others = (others[:half] - others[half:]).T / (2.0 * step)
        return np.block([
            [-d_torque, np.ones((d_torque.shape[0], 1))],
            [d_others, np.zeros((d_others.shape[0], 1))],
        ])
