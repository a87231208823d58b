"""The design criterion of section 5.1 for any declared mechanism, through the generic path.

Per (design, point) pair, as for the pallet loader (criteria.criterion): J = 1 / (J_pen +
J_obj), with J_pen = sum_k K_k max(0, -margin_k) over the file's margins, and J = 0 where
the point is out of reach, the solver left the declared modes, or the design lies outside
its parameters' intervals. J_obj is the criterion named (criteria.costs' formulas on the
mechanism's B, G and J_man at rest, F the force the end effector exerts):

- torque-bound (eq. 65): a_nom sigma_max(B J_man^-1) + ||G + J_man^T F||;
- worst-case: max over ||Xdd|| = a_nom of ||B J_man^-1 Xdd + G + J_man^T F||;
- static (eq. 57): ||G + J_man^T F||; effort (eq. 53): worst-case squared.

A design's J(xi) aggregates its points as criterion_settings.Aggregate says (min: the
max-min of eq. 67). Everything is vectorised over designs and points; the search classes
below give the grid searches (optimise.brute, optimise.culling) and Nelder-Mead any
mechanism.

The IGM's blocks are solved once per distinct value of their parameters (solver.BlockTable;
a grid search keeps them, BlockStore). A pair whose block solution certainly fails the
checks (BlockSolution.fails) is out of reach without further work; `design_values` also
leaves out the other points of a design failing at one (its J(xi) is 0 whatever the
aggregate), and where every chain's frames depend on one block (the five-bar's legs) they
are computed on the tables and taken at the pairs (solver.SharedFrames). Each of these
gives every value to the bit (test_mechanisms_fast_path).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import functools
import math
import time
from typing import Any, Callable

import numpy as np

from .dynamics import bodies, dynamics_terms, take_bodies
from .solver import BlockStore, Mechanism, SharedFrames, singular, take_values
from ..criteria.costs import largest_singular_value
from ..criteria.criterion import DesignSummary, PointValues, summary_of
from ..criteria.worst_case import worst_case_norm, worst_case_norm_sq
from ..errors import ParameterError
from ..model.criterion_settings import (
    Aggregate, CriterionName, force_vector, parse_aggregate, parse_criterion_name)
from ..optimise.grid import require_grid_size
from ..optimise.results import RankedDesign
from ..validation import finite_number, positive_number

# The criteria the generic path computes (the path criteria need the task path's IIK).
GENERIC_CRITERIA = (CriterionName.TORQUE_BOUND, CriterionName.WORST_CASE,
                    CriterionName.STATIC, CriterionName.EFFORT)
# (design, point) pairs a grid search asks for at a time (its progress reports).
CHUNK_EVALUATIONS = 65536
# (design, point) pairs solved together. The solver makes a few hundred temporary arrays
# per pass; at 65536 pairs each is a fresh block of MBs from the system, whose first
# touch (page faults) cost more than the arithmetic on it; at 16384 they are reused from
# the heap: the five-bar's brute force in 0.6 of the time.
PAIRS_PER_PASS = 16384
# glibc's malloc gives every block of at least its mmap threshold (128 KiB at first) pages
# of its own, and gives the free top of its heap back to the system beyond twice that; the
# threshold rises to the size of each such block freed, up to 32 MiB. A pass's few hundred
# arrays of 128 KiB to 1 MiB were then fresh pages, over and over: their faults took 40 % of
# the five-bar's brute force. One block of this size freed once (never touched, so never
# faulted in) lets the passes reuse their memory from the heap, which keeps at most twice
# that free. A threshold set explicitly (mallopt, as the ROS nodes' runtime does) stays.
HEAP_BLOCK_BYTES = 24 * 2 ** 20
# A grid search solves, once for its whole grid, the IGM blocks that have at most its size
# over this many distinct values (the five-bar's legs: 121 of 14641 designs).
SHARED_BLOCK_FRACTION = 8


@dataclass(frozen=True)
class MechanismCriterion:
    """The criterion's choice for a declared mechanism (the file gives margins and gamma_min).

    Attributes
    ----------
    name : CriterionName
        One of GENERIC_CRITERIA.
    aggregate : Aggregate or None
        None: MIN, the report's max-min.
    force : tuple of 2 floats
        F = [Fx, Fy] (N, F0) the end effector exerts at every point.
    a_nom : float or None
        End-effector acceleration of eq. (65) (m/s^2); None: the file's.
    """

    name: CriterionName = CriterionName.TORQUE_BOUND
    aggregate: Aggregate | None = None
    force: tuple[float, float] = (0.0, 0.0)
    a_nom: float | None = None

    def __post_init__(self) -> None:
        name = parse_criterion_name(self.name)
        if name not in GENERIC_CRITERIA:
            raise ParameterError(
                f'the generic path computes {", ".join(c.value for c in GENERIC_CRITERIA)}; '
                f'{name.value} needs the task path of the pallet loader')
        object.__setattr__(self, 'name', name)
        if self.aggregate is not None:
            object.__setattr__(self, 'aggregate', parse_aggregate(self.aggregate))
        object.__setattr__(self, 'force', force_vector(self.force))
        if self.a_nom is not None:
            object.__setattr__(self, 'a_nom', positive_number('a_nom', self.a_nom))

    @property
    def criterion_aggregate(self) -> Aggregate:
        """The aggregate in force."""
        return self.aggregate or Aggregate.MIN

    def describe(self) -> dict[str, Any]:
        """Return the choice as plain values (the JSON outputs' `criterion`)."""
        return {'name': self.name.value, 'aggregate': self.criterion_aggregate.value,
                'unit': self.name.unit, 'force': list(self.force), 'payloads': None,
                'joint_range': None}


def point_values(mechanism: Mechanism, xi: Any, points: Any, criterion: MechanismCriterion,
                 store: BlockStore | None = None) -> PointValues:
    """Evaluate the criterion at every (design, point) pair.

    Parameters
    ----------
    mechanism : Mechanism
    xi : array-like, shape (K, p)
        Designs in the file's parameter order.
    points : array-like, shape (P, 2)
        End-effector points X (m, F0).
    criterion : MechanismCriterion
    store : BlockStore, optional
        IGM blocks' solutions kept between the calls of a grid search.

    Returns
    -------
    PointValues
        Arrays of shape (K, P); q_active of shape (K, P, 2).
    """
    return _point_values(mechanism, xi, points, criterion, store, whole_designs=False)


def design_values(mechanism: Mechanism, xi: Any, points: Any, criterion: MechanismCriterion,
                  store: BlockStore | None = None) -> np.ndarray:
    """Return each design's criterion J(xi) over the points, shape (K,).

    point_values(...).design_values() to the bit, without the work on designs that fail at
    a point for sure: a failed point makes J(xi) = 0 whatever the aggregate.
    """
    return _point_values(mechanism, xi, points, criterion, store,
                         whole_designs=True).design_values()


def _point_values(mechanism: Mechanism, xi: Any, points: Any, criterion: MechanismCriterion,
                  store: BlockStore | None, whole_designs: bool) -> PointValues:
    """Return point_values; with `whole_designs`, right in its design_values() only.

    Only the pairs that can pass the IGM's checks are computed, PAIRS_PER_PASS at a time;
    the others hold what an unreachable pair holds (J = 0). With `whole_designs`, so does
    every pair of a design that fails at some point for sure, which makes its J(xi) = 0
    whatever the aggregate.
    """
    xi = mechanism.design_batch(xi)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    designs, count = len(xi), len(points)
    store = BlockStore() if store is None else store
    _reuse_heap()
    batch = designs * count
    out = {'J': np.zeros(batch), 'J_obj': np.full(batch, np.nan),
           'J_pen': np.full(batch, np.inf), 'reachable': np.zeros(batch, dtype=bool),
           'margin': np.full(batch, np.nan), 'q_active': np.full((batch, 2), np.nan)}
    # What depends on the design only is computed once per design.
    per_design = _PerDesign(mechanism, xi)
    tables = mechanism.block_tables(xi, points, store)
    fails = mechanism.pairs_fail(tables, designs) | ~per_design.in_domain[:, None]
    if whole_designs:
        fails = np.repeat(fails.any(axis=1), count)
    pairs = np.flatnonzero(~fails.reshape(-1))
    shared = mechanism.shared_frames(tables, xi, points, per_design.values,
                                     per_design.geometry, len(pairs))
    for first in range(0, len(pairs), PAIRS_PER_PASS):
        part = pairs[first:first + PAIRS_PER_PASS]
        _pairs(mechanism, per_design, points, criterion, mechanism.pairs_q(tables, part), part,
               shared, out)
    merged = {key: value.reshape((designs, count) + value.shape[1:])
              for key, value in out.items()}
    return PointValues(aggregate=criterion.criterion_aggregate, **merged)


@functools.cache
def _reuse_heap() -> None:
    """Raise glibc's dynamic mmap threshold to HEAP_BLOCK_BYTES, once (see there)."""
    block = np.empty(HEAP_BLOCK_BYTES // 8)
    del block  # freed untouched; with another allocator, nothing more


class _PerDesign:
    """What the criterion needs of the designs alone (K designs), computed once per call."""

    def __init__(self, mechanism: Mechanism, xi: np.ndarray) -> None:
        self.xi = xi
        self.in_domain = mechanism.in_domain(xi)
        self.values = mechanism.values(xi)
        self.geometry = mechanism.geometry(self.values, len(xi))
        self.elements = bodies(mechanism, self.values, len(xi))


def _pairs(mechanism: Mechanism, per_design: _PerDesign, points: np.ndarray,
           criterion: MechanismCriterion, q: np.ndarray, pairs: np.ndarray,
           shared: SharedFrames | None, out: dict[str, np.ndarray]) -> None:
    """Put the criterion's parts at the given pairs (design-major indices) into `out`.

    q (n, M): the blocks' solutions at the pairs; `shared`: the frames on the blocks'
    tables, if any.
    """
    count = len(points)
    xi = per_design.xi
    configuration = mechanism.checked_pairs(xi, points, q, pairs, per_design.values,
                                            per_design.geometry, shared)
    live = len(pairs)
    design_of = pairs // count
    reachable = configuration.ok & per_design.in_domain[design_of]
    values = take_values(per_design.values, len(xi), design_of)
    elements = take_bodies(per_design.elements, design_of)
    q = configuration.q
    frames = configuration.frames
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        terms = dynamics_terms(mechanism, values, q, configuration.H, frames=frames,
                               elements=elements)
        j_obj = point_cost(configuration.jacobian, terms.B, terms.G, criterion,
                           mechanism.spec.a_nom)
        names = configuration.names or mechanism.motion_names(values, None, q, live, frames)
        penalty = np.zeros(live)
        margin = np.full(live, np.inf)
        for item in mechanism.spec.margins:
            value = np.broadcast_to(np.asarray(item.expr(names), dtype=float), (live,))
            penalty = penalty + item.weight * np.maximum(0.0, -value)
            margin = np.minimum(margin, value)
        total = penalty + j_obj
        value = np.where(reachable & np.isfinite(total), 1.0 / total, 0.0)
    out['J'][pairs] = value
    out['J_obj'][pairs] = np.where(reachable, j_obj, np.nan)
    out['J_pen'][pairs] = np.where(reachable, penalty, np.inf)
    out['reachable'][pairs] = reachable
    out['margin'][pairs] = np.where(reachable, margin, np.nan)
    out['q_active'][pairs] = np.where(reachable, configuration.q[mechanism.active], np.nan).T


def point_cost(jacobian: np.ndarray, inertia: np.ndarray, gravity: np.ndarray,
               criterion: MechanismCriterion, a_nom: float) -> np.ndarray:
    """Return J_obj (N,) from J_man (2, 2, N), B (2, 2, N) and G (2, N); inf where singular."""
    a_nom = criterion.a_nom if criterion.a_nom is not None else a_nom
    j11, j12, j21, j22 = jacobian[0, 0], jacobian[0, 1], jacobian[1, 0], jacobian[1, 1]
    det = j11 * j22 - j12 * j21
    b11, b12, b21, b22 = inertia[0, 0], inertia[0, 1], inertia[1, 0], inertia[1, 1]
    # A = B J_man^-1 = B adj(J_man) / det, scaled by a_nom.
    a11, a12 = a_nom * (b11 * j22 - b12 * j21) / det, a_nom * (-b11 * j12 + b12 * j11) / det
    a21, a22 = a_nom * (b21 * j22 - b22 * j21) / det, a_nom * (-b21 * j12 + b22 * j11) / det
    fx, fy = criterion.force
    s1 = gravity[0] + j11 * fx + j21 * fy
    s2 = gravity[1] + j12 * fx + j22 * fy
    static = np.hypot(s1, s2)
    bound = largest_singular_value(a11, a12, a21, a22) + static
    name = criterion.name
    if name is CriterionName.TORQUE_BOUND:
        cost = bound
    elif name is CriterionName.STATIC:
        cost = static
    elif name is CriterionName.WORST_CASE:
        cost = worst_case_norm(a11, a12, a21, a22, s1, s2, bound)
    else:
        cost = np.minimum(worst_case_norm_sq(a11, a12, a21, a22, s1, s2), bound * bound)
    return np.where(singular(jacobian), np.inf, cost)


def min_criterion(mechanism: Mechanism, xi: Any, criterion: MechanismCriterion) -> np.ndarray:
    """Return each design's criterion J(xi) over the file's workspace, shape (K,)."""
    return design_values(mechanism, xi, mechanism.spec.workspace.points(), criterion)


@dataclass(frozen=True)
class MechanismGrid:
    """A grid of designs over some of a mechanism's parameters (eq. 69), the rest fixed.

    Attributes
    ----------
    names : tuple of str
        The optimised parameters, in the file's order; the last varies fastest.
    center, step : tuple of float
    count : tuple of int
        Odd numbers of values, centred.
    base_xi : tuple of float
        The full design supplying the fixed parameters.
    parameter_names : tuple of str
        Every parameter of the mechanism, in order.
    """

    names: tuple[str, ...]
    center: tuple[float, ...]
    step: tuple[float, ...]
    count: tuple[int, ...]
    base_xi: tuple[float, ...]
    parameter_names: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.names:
            raise ParameterError('empty grid: no parameter to optimise')
        for label in ('center', 'step', 'count'):
            if len(getattr(self, label)) != len(self.names):
                raise ParameterError(f'grid {label} needs one value per optimised parameter '
                                     f'({" ".join(self.names)})')
        for name, step, count in zip(self.names, self.step, self.count):
            positive_number(f'step of {name}', step)
            if count < 1 or count % 2 == 0:
                raise ParameterError(f'count of {name} must be a positive odd number')
        require_grid_size(self.count)

    @property
    def indices(self) -> tuple[int, ...]:
        """Positions of the optimised parameters in xi."""
        return tuple(self.parameter_names.index(name) for name in self.names)

    @property
    def shape(self) -> tuple[int, ...]:
        """Values per optimised parameter."""
        return tuple(self.count)

    @property
    def size(self) -> int:
        """Number of designs."""
        return math.prod(self.count)

    @property
    def center_index(self) -> int:
        """Flat index of the centre design."""
        return int(np.ravel_multi_index([c // 2 for c in self.count], self.shape))

    @property
    def lower(self) -> np.ndarray:
        """Smallest value of each optimised parameter."""
        return np.array(self.center) - np.array(self.step) * (np.array(self.count) // 2)

    @property
    def upper(self) -> np.ndarray:
        """Largest value of each optimised parameter."""
        return np.array(self.center) + np.array(self.step) * (np.array(self.count) // 2)

    def optimised_values(self, flat_index: Any) -> np.ndarray:
        """Return the optimised parameters of designs, shape (..., m)."""
        offsets = np.stack(np.unravel_index(np.asarray(flat_index), self.shape), axis=-1)
        return self.lower + np.array(self.step) * offsets

    def full_xi(self, optimised: Any) -> np.ndarray:
        """Return full designs (..., p) from their optimised parameters (..., m)."""
        optimised = np.asarray(optimised, dtype=float)
        xi = np.broadcast_to(np.array(self.base_xi),
                             optimised.shape[:-1] + (len(self.base_xi),)).copy()
        xi[..., list(self.indices)] = optimised
        return xi

    def designs(self, flat_index: Any) -> np.ndarray:
        """Return the full designs of grid indices, shape (..., p)."""
        return self.full_xi(self.optimised_values(flat_index))


def default_grid(mechanism: Mechanism, base_xi: Any = None, names: Any = None,
                 step: Any = None) -> MechanismGrid:
    """Return the file's default grid: the parameters with a grid step, centred on base_xi.

    `names` chooses other parameters; `step` (one value, or one per chosen parameter) gives
    the steps of those the file gives none.
    """
    spec = mechanism.spec
    base = np.array(spec.nominal if base_xi is None else base_xi, dtype=float)
    if names is None:
        chosen = [p for p in spec.parameters if p.step is not None and p.count > 1]
    else:
        missing = sorted(set(names) - set(spec.parameter_names))
        if missing:
            raise ParameterError(f'unknown parameter {missing[0]} of {spec.name}; the '
                                 f'parameters are {" ".join(spec.parameter_names)}')
        chosen = [p for p in spec.parameters if p.name in names]
    steps = [p.step for p in chosen]
    if step is not None:
        given = list(step) if isinstance(step, (list, tuple)) else [step]
        steps = given * len(chosen) if len(given) == 1 else given
    for parameter, value in zip(chosen, steps):
        if value is None:
            raise ParameterError(f'{parameter.name} has no grid step in {spec.name}: give '
                                 '--step')
    return MechanismGrid(
        names=tuple(p.name for p in chosen),
        center=tuple(float(base[spec.parameter_names.index(p.name)]) for p in chosen),
        step=tuple(float(value) for value in steps),  # type: ignore[arg-type]
        count=tuple(p.count if p.count > 1 else 11 for p in chosen),
        base_xi=tuple(base.tolist()), parameter_names=spec.parameter_names)


@dataclass(frozen=True)
class MechanismMatrix:
    """J(X_j, xi_i) of a mechanism's grid and workspace: the matrix the grid searches read.

    Has the interface of optimise.matrix.JMatrix (values, design_values, design, shape).
    Its calls share the IGM blocks they have solved (`store`).
    """

    mechanism: Mechanism
    grid: MechanismGrid
    criterion: MechanismCriterion = field(default_factory=MechanismCriterion)
    points: np.ndarray = field(init=False, repr=False)
    store: BlockStore = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'points', self.mechanism.spec.workspace.points())
        object.__setattr__(self, 'store', BlockStore())

    @property
    def shape(self) -> tuple[int, int]:
        """(number of designs N, number of points M)."""
        return (self.grid.size, len(self.points))

    @property
    def aggregate(self) -> Aggregate:
        """How a design's points make its criterion."""
        return self.criterion.criterion_aggregate

    def values(self, design_index: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        """Return J at every pair of the given designs and points, shape (K, P)."""
        return point_values(self.mechanism, self.grid.designs(design_index),
                            self.points[point_index], self.criterion, self.store).J

    def design_values(self, design_index: np.ndarray) -> np.ndarray:
        """Return the criterion J(xi) of the given designs, shape (K,)."""
        return design_values(self.mechanism, self.grid.designs(design_index), self.points,
                             self.criterion, self._shared())

    def _shared(self) -> BlockStore:
        """Return the store, with the grid's shared blocks solved at the first call.

        For whole designs only (brute force): culling asks for a few points at a time, and
        the store keeps solutions per point set.
        """
        if not self.store.shared:
            self.mechanism.share_blocks(self.grid.designs(np.arange(self.grid.size)),
                                        self.points, self.store,
                                        self.grid.size // SHARED_BLOCK_FRACTION)
            self.store.shared = True
        return self.store

    def design(self, design_index: int) -> tuple[float, ...]:
        """Return the optimised parameters of a design."""
        return tuple(self.grid.optimised_values(design_index).tolist())


@dataclass(frozen=True)
class MechanismResult:
    """The outcome of optimising a mechanism's design.

    Attributes
    ----------
    mechanism : str
    method : str
    names : tuple of str
        The optimised parameters.
    xi : tuple of float
        Their optimum.
    xi_full : tuple of float
        The full design, in the file's order.
    summary : DesignSummary
    evaluations : int
    seconds : float
    cancelled : bool
    message : str
    stages : tuple of MechanismResult
    designs : tuple of optimise.results.RankedDesign
        The shortlist of a grid search asked for more than one design (`top`), best first,
        its xi the optimised parameters and xi_full in the file's order; empty otherwise.
    """

    mechanism: str
    method: str
    names: tuple[str, ...]
    xi: tuple[float, ...]
    xi_full: tuple[float, ...]
    summary: DesignSummary
    evaluations: int
    seconds: float
    cancelled: bool
    message: str
    stages: tuple[MechanismResult, ...] = ()
    designs: tuple[RankedDesign, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """Return the result as plain values, with the keys of `optimise --json`."""
        return {'mechanism': self.mechanism, 'method': self.method, 'names': self.names,
                'xi': self.xi, 'xi_full': self.xi_full, **self.summary.as_dict(),
                'evaluations': self.evaluations, 'seconds': self.seconds,
                'cancelled': self.cancelled, 'message': self.message,
                'stages': [stage.as_dict() for stage in self.stages],
                'designs': [design.as_dict() for design in self.designs]}


def evaluate(mechanism: Mechanism, xi: Any, criterion: MechanismCriterion) -> PointValues:
    """Return one design's PointValues over the file's workspace, arrays of shape (1, M)."""
    return point_values(mechanism, np.atleast_2d(np.asarray(xi, dtype=float)),
                        mechanism.spec.workspace.points(), criterion)


def _result(mechanism, grid, method, xi_full, evaluations, started, cancelled, message,
            criterion, stages=()):
    xi_full = np.asarray(xi_full, dtype=float)
    return MechanismResult(
        mechanism=mechanism.spec.name, method=method, names=grid.names,
        xi=tuple(xi_full[list(grid.indices)].tolist()), xi_full=tuple(xi_full.tolist()),
        summary=summary_of(evaluate(mechanism, xi_full, criterion)), evaluations=evaluations,
        seconds=time.perf_counter() - started, cancelled=cancelled, message=message,
        stages=tuple(stages))


def grid_search(mechanism: Mechanism, grid: MechanismGrid, criterion: MechanismCriterion,
                method: str = 'brute', on_progress: Callable[..., None] | None = None,
                should_stop: Callable[[], bool] | None = None,
                top: int = 1) -> MechanismResult:
    """Run brute force (Algorithm 1) or culling (Algorithm 2) over a mechanism's grid.

    With `top` above 1 the result's `designs` holds the `top` best designs, ranked as brute
    force ranks them (optimise.brute, optimise.culling).
    """
    from ..optimise.brute import brute_force
    from ..optimise.culling import cull

    started = time.perf_counter()
    matrix = MechanismMatrix(mechanism, grid, criterion)
    if method == 'brute':
        search = brute_force(matrix, CHUNK_EVALUATIONS, on_progress, should_stop,
                             first_guess=grid.center_index, top=top)
    elif method == 'culling':
        search = cull(matrix, grid.center_index, CHUNK_EVALUATIONS, on_progress, should_stop,
                      top=top)
    else:
        raise ParameterError(f'unknown grid search {method!r}; use brute or culling')
    result = _result(mechanism, grid, method, grid.designs(search.index), search.evaluations,
                     started, search.cancelled, f'grid optimum over {grid.size} designs',
                     criterion)
    if top == 1:
        return result
    return replace(result, designs=tuple(
        _ranked(mechanism, grid, criterion, rank, index)
        for rank, (index, _) in enumerate(search.shortlist, start=1)))


def _ranked(mechanism: Mechanism, grid: MechanismGrid, criterion: MechanismCriterion,
            rank: int, index: int) -> RankedDesign:
    xi_full = grid.designs(index)
    return RankedDesign(
        rank=rank, index=int(index), xi=tuple(xi_full[list(grid.indices)].tolist()),
        xi_full=tuple(xi_full.tolist()),
        summary=summary_of(evaluate(mechanism, xi_full, criterion)))


def nelder_mead(mechanism: Mechanism, grid: MechanismGrid, criterion: MechanismCriterion,
                start_xi: Any, max_evaluations: int = 400,
                should_stop: Callable[[], bool] | None = None) -> MechanismResult:
    """Algorithm 3: Nelder-Mead on the continuous max-min J(xi) over the grid's parameters.

    Keeps the best design it steps to (the start included), so it never ends worse.
    """
    started = time.perf_counter()
    start = np.asarray(start_xi, dtype=float)
    indices = list(grid.indices)
    best: dict[str, Any] = {
        'value': float(min_criterion(mechanism, start[None], criterion)[0]), 'xi': start}
    evaluations = [0]

    def objective(z):
        if should_stop is not None and should_stop():
            raise StopIteration
        xi = start.copy()
        xi[indices] = z
        value = float(min_criterion(mechanism, xi[None], criterion)[0])
        evaluations[0] += len(mechanism.spec.workspace.points())
        if value > best['value']:
            best.update(value=value, xi=xi)
        return -value

    # scipy.optimize costs a process 0.2 s to import: only where Nelder-Mead runs.
    from scipy.optimize import minimize
    cancelled = False
    try:
        minimize(objective, start[indices], method='Nelder-Mead',
                 options={'maxfev': int(finite_number('max_evaluations', max_evaluations)),
                          'xatol': 1e-4, 'fatol': 1e-9})
    except StopIteration:
        cancelled = True
    return _result(mechanism, grid, 'nelder-mead', best['xi'], evaluations[0], started,
                   cancelled, 'best design of the simplex (the start included)', criterion)


def optimise_mechanism(mechanism: Mechanism, grid: MechanismGrid,
                       criterion: MechanismCriterion, method: str = 'pipeline',
                       on_progress: Callable[..., None] | None = None,
                       should_stop: Callable[[], bool] | None = None,
                       top: int = 1) -> MechanismResult:
    """Optimise a mechanism: brute, culling, nelder-mead (from the grid's base) or pipeline.

    The pipeline is culling, then Nelder-Mead from the grid optimum. `top`: the grid
    searches' shortlist (the pipeline's, its culling's).
    """
    if method in ('brute', 'culling'):
        return grid_search(mechanism, grid, criterion, method, on_progress, should_stop, top)
    if method == 'nelder-mead':
        return nelder_mead(mechanism, grid, criterion, grid.base_xi, should_stop=should_stop)
    if method != 'pipeline':
        raise ParameterError(f'unknown method {method!r} for a declared mechanism; use '
                             'brute, culling, nelder-mead or pipeline')
    started = time.perf_counter()
    first = grid_search(mechanism, grid, criterion, 'culling', on_progress, should_stop, top)
    second = nelder_mead(mechanism, grid, criterion, first.xi_full, should_stop=should_stop)
    return replace(_result(mechanism, grid, 'pipeline', second.xi_full,
                           first.evaluations + second.evaluations, started,
                           first.cancelled or second.cancelled, 'culling, then Nelder-Mead',
                           criterion, (first, second)), designs=first.designs)


__all__ = ['default_grid', 'design_values', 'evaluate', 'GENERIC_CRITERIA',
           'grid_search', 'MechanismCriterion', 'MechanismGrid', 'MechanismMatrix',
           'MechanismResult', 'min_criterion', 'nelder_mead', 'optimise_mechanism',
           'point_cost', 'point_values']
