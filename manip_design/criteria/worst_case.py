"""The exact worst case of eq. (60): max over unit directions u of ||C u + s||, in 2-D.

With C = a_nom B J_man^-1 and s = G + J_man^T F, ||C u + s|| is the actuator torque norm
when the end effector, at rest, accelerates at a_nom along u (eq. 58-60). Eq. (65) bounds
its maximum by the triangle inequality; this module computes the maximum itself.

The method (a trust-region argument, on the sphere instead of the ball). Write
C = U diag(sigma_1, sigma_2) V^T (sigma_1 >= sigma_2 >= 0), s' = U^T s and w = V^T u, so
that ||C u + s||^2 = (sigma_1 w_1 + s'_1)^2 + (sigma_2 w_2 + s'_2)^2 over the unit circle
||w|| = 1. A unit w maximises it if and only if, for some lambda,

    sigma_i (sigma_i w_i + s'_i) = lambda w_i  (i = 1, 2)  and  lambda >= sigma_1^2

(the second-order condition of the global maximum of a quadratic on a sphere: the
multiplier dominates the Hessian). With mu = lambda - sigma_1^2 >= 0 and
delta = sigma_1^2 - sigma_2^2 >= 0 this reads w_1 = sigma_1 s'_1 / mu,
w_2 = sigma_2 s'_2 / (mu + delta), and ||w|| = 1 becomes the secular equation

    phi(mu) = a_1^2 / mu^2 + a_2^2 / (mu + delta)^2 = 1,   a_i = sigma_i |s'_i|,

whose left side falls strictly on mu > 0. Its root lies in [a_1, hypot(a_1, a_2)]: the
first term alone is 1 at mu = a_1, and at mu = hypot(a_1, a_2) both terms together are at
most 1. Bisection on that bracket finds it to the last bit whatever the data (no start
guess, no division by a vanishing derivative). Where a_1 = 0 and phi stays below 1 (the
"hard case": s has no component along the most amplified direction), mu = 0 and w_1 takes
up what w_2 leaves of the unit norm. In every case w_2 comes from the formula and w_1 from
the unit norm, w_1 = sign(s'_1) sqrt(1 - w_2^2): w lies exactly on the circle, and since the
value is stationary there, an error e in the root moves it by O(e^2) only.

Never above the bound, equal to it where s = 0: for every u, ||C u + s|| <= ||C u|| + ||s||
<= sigma_1 + ||s|| (the triangle inequality of eq. 61 and the induced norm of eq. 62), so
the maximum is at most sigma_max(C) + ||s||, eq. (65) with a_nom inside C. Where s = 0 the
maximum is max ||C u|| = sigma_1, attained at the first right singular vector: the bound.
Rounding could put the computed value a few ulp above the bound; `worst_case_norm` returns
the smaller of the two, which is what the maths guarantees.

Everything is elementwise over arrays of any shape (designs x points).
"""

from typing import Any

import numpy as np

# Bisection halvings of the bracket [a_1, hypot(a_1, a_2)], whose width is at most a_2:
# the root to 1e-12 of a_2. The value is stationary on the circle, so the error this
# leaves in it is of second order (about 1e-24 relative; near the hard case, where
# w_1 -> 0, at most of the order of the root's own error, 1e-12).
BISECTION_STEPS = 40


def worst_case_norm_sq(c11: Any, c12: Any, c21: Any, c22: Any, s1: Any, s2: Any) -> np.ndarray:
    """Return max over unit u of ||C u + s||^2, elementwise.

    Parameters
    ----------
    c11, c12, c21, c22 : ndarray
        The entries of C, shape (...).
    s1, s2 : ndarray
        The entries of s, broadcast against them.

    Returns
    -------
    ndarray, shape (...)
        The maximum (the square of the unit of C u + s); NaN where an input is NaN, inf
        where one is infinite.
    """
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        # The left singular vectors of C are the eigenvectors of K = C C^T.
        k11 = c11 * c11 + c12 * c12
        k12 = c11 * c21 + c12 * c22
        k22 = c21 * c21 + c22 * c22
        radius = np.hypot(0.5 * (k11 - k22), k12)
        sigma1_sq = 0.5 * (k11 + k22) + radius
        # det(C)^2 / sigma_1^2 keeps a small sigma_2 accurate (no cancellation).
        det = c11 * c22 - c12 * c21
        sigma2_sq = np.where(sigma1_sq > 0.0, det * det / sigma1_sq, 0.0)
        delta = 2.0 * radius
        angle = 0.5 * np.arctan2(2.0 * k12, k11 - k22)
        cos_a, sin_a = np.cos(angle), np.sin(angle)
        s1p = cos_a * s1 + sin_a * s2
        s2p = cos_a * s2 - sin_a * s1
        sigma1, sigma2 = np.sqrt(sigma1_sq), np.sqrt(sigma2_sq)
        a1, a2 = sigma1 * np.abs(s1p), sigma2 * np.abs(s2p)
        mu = _secular_root(a1, a2, delta)
        shifted = mu + delta
        w2 = np.where(shifted > 0.0, sigma2 * s2p / shifted, 0.0)
        w1 = np.copysign(np.sqrt(np.maximum(1.0 - w2 * w2, 0.0)), s1p)
        return (sigma1 * w1 + s1p) ** 2 + (sigma2 * w2 + s2p) ** 2


def _secular_root(a1: np.ndarray, a2: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Return the mu >= 0 of phi(mu) = 1 (0 in the hard case), by bisection."""
    lower = np.array(a1, dtype=float, copy=True)
    upper = np.hypot(a1, a2)
    a1_sq, a2_sq = a1 * a1, a2 * a2
    for _ in range(BISECTION_STEPS):
        middle = 0.5 * (lower + upper)
        shifted = middle + delta
        # a1^2 / mu^2 is 0 where a1 = 0 (the hard case) for every mu > 0; NaN (mu = 0,
        # only when the bracket is [0, 0], or a NaN input) compares False and shrinks the
        # bracket from above.
        above = a1_sq / (middle * middle) + a2_sq / (shifted * shifted) > 1.0
        lower = np.where(above, middle, lower)
        upper = np.where(above, upper, middle)
    return 0.5 * (lower + upper)


def worst_case_norm(c11: Any, c12: Any, c21: Any, c22: Any, s1: Any, s2: Any,
                    bound: Any) -> np.ndarray:
    """Return max over unit u of ||C u + s||, never above `bound` (see the module notes).

    Parameters
    ----------
    c11, c12, c21, c22, s1, s2 : ndarray
        As for `worst_case_norm_sq`.
    bound : ndarray
        sigma_max(C) + ||s||, computed by the caller (eq. 65).

    Returns
    -------
    ndarray, shape (...)
    """
    value = np.sqrt(worst_case_norm_sq(c11, c12, c21, c22, s1, s2))
    return np.where(value > bound, bound, value)
