"""The pallet loader's parallelogram angle limits (eq. 55): margins of a configuration.

They belong to the mechanism, as a declared mechanism's margins belong to its file
(config/mechanisms/pallet-loader.yaml states the same two): the criterion penalises them
(criteria.criterion), the trajectory checks them (motion.trajectory).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .kinematics import ARRAY_MATH, SCALAR_MATH
from .params import Design


def angle_margins(q_active: np.ndarray, xi: np.ndarray,
                  gamma_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the margins of the two parallelogram angle limits (eq. 55), each shape (...).

    |sin(q1 - alpha)| - sin(gamma_min) for the base parallelogram and
    |cos(q1 + q2 - alpha)| - sin(gamma_min) for the elbow one: negative where the
    parallelogram is flatter than gamma_min allows.
    """
    return _margins(q_active[..., 0], q_active[..., 1], xi[..., 4], gamma_min, ARRAY_MATH)


def angle_margin_point(q1: float, q2: float, design: Design, gamma_min: float) -> float:
    """Return the smaller angle margin of one configuration, a float (see angle_margins)."""
    return min(_margins(q1, q2, design.alpha, gamma_min, SCALAR_MATH))


def _margins(q1: Any, q2: Any, alpha: Any, gamma_min: float, ops: Any) -> tuple[Any, Any]:
    limit = ops.sin(gamma_min)
    return ops.abs(ops.sin(q1 - alpha)) - limit, ops.abs(ops.cos(q1 + q2 - alpha)) - limit
