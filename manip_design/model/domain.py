"""The physical domain of the model: which designs, mass models, motions and points exist.

Every rule is written once, as a function of numbers that works on floats and on numpy
arrays alike; the scalar checks at the edge of the core (a Design, a service's joint values)
and the vectorised tests of the hot paths (the criterion over thousands of designs) evaluate
the same rule. Lengths in m, angles in rad, masses in kg, times in s.

Why the bounds: every quantity has a lower and an upper bound far beyond any pallet loader,
so that nonsense gets a clear error naming its field, and every computation of the model
(IGM, IDM, the criterion, the trajectory) stays finite for every value inside the domain
(`test_domain` evaluates the domain's corners):

- lengths (L1 L2 L3 l and the rod radii r1 r2) in [1e-6, 1e3] m: the IGM divides by
  2 L1 L2 and the criterion by L1 L2 sin(q2), the inertias grow as L^3 r^2;
- density in [1e-3, 1e5] kg/m^3 (the densest element is 2.3e4), masses M and Mmot in
  [0, 1e9] kg, gravity in [0, 1e3] m/s^2;
- joint positions within 1e3 rad, rates within 1e4 rad/s, accelerations within
  1e6 rad/s^2, torques within 1e20 N m; end-effector positions within 1e6 m, velocities
  within 1e4 m/s and accelerations within 1e6 m/s^2;
- end-effector forces F (each component) within 1e12 N: the weight of the heaviest payload
  of the domain (1e9 kg) under its strongest gravity (1e3 m/s^2), so that no load the mass
  domain admits is refused, while J_man^T F (|J_man| <= L1 + L2 <= 2e3 m) stays below
  2e15 N m, far inside the torque domain.

Beside the bounds of each field, a design must close its loops: L3 - l sin(alpha) > 0 (the
cut link of Chain 2 points the way eq. (4) assumes), and |alpha| < pi/2.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import Any, Sequence

import numpy as np

from ..errors import AssemblyError, InputError, ManipDesignError, ParameterError, SingularityError
from ..validation import as_vectors, finite_number, numeric_vectors

# A configuration counts as singular when |det J_man| < this fraction of L1 L2, i.e. when
# |sin q2| is below it: J_man cannot be inverted there.
SINGULARITY_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Interval:
    """The values one quantity may take.

    Attributes
    ----------
    lower, upper : float
        The ends of the interval.
    unit : str
        The quantity's unit, for messages.
    open_ends : bool
        Whether both ends are excluded (alpha); otherwise both are included.
    error : type
        The ManipDesignError raised for a value outside.
    """

    lower: float
    upper: float
    unit: str
    open_ends: bool = False
    error: type[ManipDesignError] = ParameterError

    def contains(self, value: Any) -> Any:
        """Return where `value` (a float or an array) lies inside; NaN never does."""
        if self.open_ends:
            return (value > self.lower) & (value < self.upper)
        return (value >= self.lower) & (value <= self.upper)

    def __str__(self) -> str:
        left, right = '()' if self.open_ends else '[]'
        return f'{left}{self.lower:g}, {self.upper:g}{right} {self.unit}'.rstrip()

    def check(self, name: str, value: Any,
              error: type[ManipDesignError] | None = None) -> float:
        """Return `value` as a float; raise `error` (default: self.error) unless inside."""
        number = finite_number(name, value)
        if not self.contains(number):
            raise (error or self.error)(f'{name} must lie in {self}, got {number:g}')
        return number

    def holds_all(self, array: np.ndarray) -> bool:
        """Return whether every value of the float array `array` lies inside (fast)."""
        if array.size == 0:
            return True
        if not self.open_ends and self.lower == -self.upper:
            # One reduction; NaN fails the comparison.
            return bool(np.abs(array).max() <= self.upper)
        return bool(np.all(self.contains(array)))

    def check_array(self, name: str, array: np.ndarray) -> np.ndarray:
        """Return the finite array `array`; raise `error` naming the first value outside."""
        inside = self.contains(array)
        if not np.all(inside):
            first = np.asarray(array)[~np.asarray(inside)].flat[0]
            raise self.error(f'{name} must lie in {self}, got {first:g}')
        return array


# --- the design and the mass model ---------------------------------------------------------

LENGTH_M = Interval(1e-6, 1e3, 'm')
ALPHA_RAD = Interval(-math.pi / 2, math.pi / 2, 'rad', open_ends=True, error=AssemblyError)
DESIGN_INTERVALS = {'L1': LENGTH_M, 'L2': LENGTH_M, 'L3': LENGTH_M, 'l': LENGTH_M,
                    'alpha': ALPHA_RAD}
MASS_KG = Interval(0.0, 1e9, 'kg')
MASS_INTERVALS = {
    'r1': LENGTH_M,
    'r2': LENGTH_M,
    'rho': Interval(1e-3, 1e5, 'kg/m^3'),
    'M': MASS_KG,
    'Mmot': MASS_KG,
    'gravity': Interval(0.0, 1e3, 'm/s^2'),
}


def assembly_margin(xi: Any) -> Any:
    """Return L3 - l sin(alpha) for designs xi of shape (..., 5); it must be positive (m).

    Link 6 closes the loop of Chain 2 only if the cut link points the way eq. (4) assumes.
    """
    xi = np.asarray(xi, dtype=float)
    return xi[..., 2] - xi[..., 3] * np.sin(xi[..., 4])


def design_in_domain(xi: Any) -> np.ndarray:
    """Return where designs xi = [L1 L2 L3 l alpha], shape (..., 5), exist, shape (...).

    Every field within its interval of DESIGN_INTERVALS and the loop closed
    (assembly_margin > 0); NaN is outside.
    """
    xi = np.asarray(xi, dtype=float)
    inside = assembly_margin(xi) > 0.0
    for index, interval in enumerate(DESIGN_INTERVALS.values()):
        inside = inside & interval.contains(xi[..., index])
    return inside


def require_design(values: Sequence[Any]) -> tuple[float, ...]:
    """Return the design [L1 L2 L3 l alpha] as 5 floats, checked against the domain.

    Raises
    ------
    ParameterError
        Naming the first field that is not a number or lies outside its interval.
    AssemblyError
        If alpha is not in (-pi/2, pi/2) or the loop cannot close.
    """
    xi = tuple(interval.check(name, value)
               for (name, interval), value in zip(DESIGN_INTERVALS.items(), values))
    if not assembly_margin(np.array(xi)) > 0.0:
        L3, l, alpha = xi[2:]  # noqa: E741 (the report's names)
        raise AssemblyError(
            f'L3 - l sin(alpha) must be positive for link 6 to close the loop, '
            f'got L3={L3}, l={l}, alpha={alpha}')
    return xi


def require_mass_model(values: dict[str, Any]) -> dict[str, float]:
    """Return the mass model's numbers by name, each checked against MASS_INTERVALS.

    Raises
    ------
    ParameterError
        Naming the first field that is not a number or lies outside its interval.
    """
    return {name: MASS_INTERVALS[name].check(name, value) for name, value in values.items()}


# --- joint motion and end-effector motion --------------------------------------------------

JOINT_POSITION_RAD = Interval(-1e3, 1e3, 'rad', error=InputError)
JOINT_RATE_RAD_S = Interval(-1e4, 1e4, 'rad/s', error=InputError)
JOINT_ACCELERATION_RAD_S2 = Interval(-1e6, 1e6, 'rad/s^2', error=InputError)
JOINT_TORQUE_NM = Interval(-1e20, 1e20, 'N m', error=InputError)
POSITION_M = Interval(-1e6, 1e6, 'm', error=InputError)
VELOCITY_M_S = Interval(-1e4, 1e4, 'm/s', error=InputError)
ACCELERATION_M_S2 = Interval(-1e6, 1e6, 'm/s^2', error=InputError)
# The force F = [Fx Fy] the end effector exerts, in F0 (eq. 44); see the module docstring.
FORCE_N = Interval(-MASS_KG.upper * MASS_INTERVALS['gravity'].upper,
                   MASS_KG.upper * MASS_INTERVALS['gravity'].upper, 'N', error=InputError)


def bounded_vectors(name: str, value: Any, size: int, interval: Interval) -> np.ndarray:
    """Return `value` as a float array of shape (..., size) inside `interval`.

    Raises
    ------
    InputError
        If `value` is not numeric, has the wrong last axis, is not finite, or lies outside.
    """
    array = numeric_vectors(name, value, size)
    if not interval.holds_all(array):
        # The slow path names the offending value: first non-finite ones, then the bounds.
        interval.check_array(name, as_vectors(name, array, size))
    return array


def bounded_floats(name: str, values: Sequence[Any], size: int,
                   interval: Interval) -> tuple[float, ...]:
    """Return a sequence of `size` numbers as floats inside `interval` (the scalar path).

    The length is checked before any value is converted, so an oversized input costs
    nothing.

    Raises
    ------
    InputError
        If `values` does not hold `size` finite numbers inside `interval`.
    """
    if len(values) != size:
        raise InputError(f'{name} must hold {size} values, got {len(values)}')
    try:
        numbers = tuple(float(value) for value in values)
    except (TypeError, ValueError):
        raise InputError(f'{name} must hold numbers') from None
    for number in numbers:
        if not math.isfinite(number):
            raise InputError(f'{name} must be finite, got {number}')
        if not interval.contains(number):
            raise InputError(f'{name} must lie in {interval}, got {number:g}')
    return numbers


# --- reach, regularity, feasibility -------------------------------------------------------

def wrist_reach(x_ee: Any, y_ee: Any, L1: Any, L2: Any, L3: Any) -> tuple[Any, Any]:
    """Return (|O2|^2, cos q2) for end-effector points X = (x_ee, y_ee).

    Link 6 stays horizontal, so the wrist O2 sits L3 to the right of X; q2 is the elbow
    angle of the two-link arm of links 1 and 4 reaching it (eq. 22). Floats or arrays.
    """
    reach_sq = (x_ee + L3) ** 2 + y_ee ** 2
    return reach_sq, (reach_sq - L1 ** 2 - L2 ** 2) / (2.0 * L1 * L2)


def reachable(reach_sq: Any, c2: Any) -> Any:
    """Return where the wrist lies within the reach of links 1 and 4 (|cos q2| <= 1).

    A wrist exactly on the base axis (possible only for L1 = L2) leaves q1 undefined and
    counts as out of reach.
    """
    return (abs(c2) <= 1.0) & (reach_sq > 0.0)


def reach_margins(reach_sq: Any, L1: Any, L2: Any) -> tuple[Any, Any]:
    """Return the reach as two smooth margins, (L1 + L2)^2 - |O2|^2 and |O2|^2 - (L1 - L2)^2.

    Both are >= 0 exactly where |cos q2| <= 1: the form of `reachable` that a gradient-based
    optimiser can follow (m^2).
    """
    return (L1 + L2) ** 2 - reach_sq, reach_sq - (L1 - L2) ** 2


def singular(q2: Any) -> Any:
    """Return where J_man is singular: |sin q2| < SINGULARITY_TOLERANCE (floats or arrays)."""
    return np.abs(np.sin(q2)) < SINGULARITY_TOLERANCE


def solve_regular(matrix: np.ndarray, rhs: np.ndarray, name: str) -> np.ndarray:
    """Return matrix^-1 rhs for matrices of shape (..., n, n) and rhs of shape (..., n[, k]).

    Raises
    ------
    SingularityError
        If a matrix is singular in floating point (for a mass matrix B(q): masses in the
        domain that differ by more orders of magnitude than a double holds), so that no
        finite solution exists.
    """
    try:
        with np.errstate(all='ignore'):
            solution = np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        solution = None
    if solution is None or not np.all(np.isfinite(solution)):
        raise SingularityError(f'{name} is singular in floating point: its entries differ by '
                               'more orders of magnitude than a double holds')
    return solution


@functools.cache
def _dgesv() -> Any:
    # Imported on first use: scipy.linalg costs a process 0.2 s to import, and most
    # processes (the ROS nodes, the CLI) never integrate a motion.
    from scipy.linalg import lapack
    return lapack.dgesv


def solve_regular_one(matrix: np.ndarray, rhs: np.ndarray, name: str) -> np.ndarray:
    """Return matrix^-1 rhs for one matrix (n, n) and rhs (n,): `solve_regular`'s hot path.

    The same LAPACK routine (gesv, LU with partial pivoting) that numpy's solve runs, called
    directly: a few microseconds instead of tens for the integrator's 2 x 2 systems.

    Raises
    ------
    SingularityError
        As solve_regular.
    """
    _, _, solution, info = _dgesv()(matrix, rhs)
    if info != 0 or not np.isfinite(solution).all():
        raise SingularityError(f'{name} is singular in floating point: its entries differ by '
                               'more orders of magnitude than a double holds')
    return solution


def feasible(reachable_points: Any, penalty: Any, torque_bound: Any,
             axis: int | None = -1) -> Any:
    """Return whether designs are feasible over their workspace points.

    Feasible: every point reachable, within the angle limits (penalty J_pen = 0) and
    regular (a finite torque bound J_obj).

    Parameters
    ----------
    reachable_points, penalty, torque_bound : array-like, shape (..., M)
        Per point: reachable, J_pen and J_obj of the criterion.
    axis : int or None
        The axis of the points; None for all.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    with np.errstate(invalid='ignore'):
        good = (np.asarray(reachable_points, dtype=bool) & (np.asarray(penalty) == 0.0)
                & np.isfinite(torque_bound))
    return np.all(good, axis=axis)
