"""Where a criterion is evaluated: the workspace grid at rest, or the samples of a task path.

The workspace criteria (torque-bound, worst-case, static, effort) look at the end effector
at rest at every point of the workspace grid (eq. 54). The path criteria (path-peak,
path-rms) look at the samples of a planned task path instead: position, velocity and
acceleration of the end effector at t = k / rate (motion.trajectory plans and samples it).
The path does not depend on the design, so it is planned once per criterion settings.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from typing import Any

import numpy as np

from ..model.criterion_settings import CriterionSettings
from ..validation import as_vectors


@dataclass(frozen=True)
class Sites:
    """The end-effector states a criterion is evaluated at, P of them.

    Attributes
    ----------
    positions : ndarray, shape (P, 2)
        End-effector points X (m, F0).
    velocities, accelerations : ndarray, shape (P, 2), or None
        Xdot (m/s) and Xddot (m/s^2) along a path; None at rest (the workspace criteria).
    times_s : ndarray, shape (P,), or None
        Sample times along a path (s).
    """

    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    times_s: np.ndarray | None = None

    @property
    def on_path(self) -> bool:
        """Whether these are the samples of a path (with velocities and accelerations)."""
        return self.velocities is not None

    def __len__(self) -> int:
        """Return P."""
        return len(self.positions)

    def take(self, index: Any) -> Sites:
        """Return the sites `index` (an index array), in that order."""
        def pick(array: np.ndarray | None) -> np.ndarray | None:
            return None if array is None else array[index]
        return Sites(self.positions[index], pick(self.velocities), pick(self.accelerations),
                     pick(self.times_s))


def rest_sites(points: Any) -> Sites:
    """Return points X of shape (..., 2) (m, F0) as sites at rest."""
    return Sites(as_vectors('points', points, 2))


def criterion_sites(settings: CriterionSettings) -> Sites:
    """Return the sites of the criterion `settings`: its workspace grid, or its path's samples.

    Computed once per settings (the arrays are read-only).
    """
    return _sites(settings.name.on_path, settings.workspace if not settings.name.on_path
                  else settings.path)


@functools.lru_cache(maxsize=32)
def _sites(on_path: bool, source: Any) -> Sites:
    if on_path:
        sites = path_sites(source)
    else:
        sites = Sites(source.points())
    for array in (sites.positions, sites.velocities, sites.accelerations, sites.times_s):
        if array is not None:
            array.setflags(write=False)
    return sites


def path_sites(path: Any) -> Sites:
    """Return the samples of a PathSpec: states at t = k / rate from start to end."""
    # The trajectory module imports the criteria (its angle margins): import it here.
    from ..motion.trajectory import path_state, plan_trajectory, sample_times
    plan = plan_trajectory(np.array(path.points), path.v_max, path.a_max)
    times = sample_times(plan, path.rate)
    _, x_ee, xd_ee, xdd_ee = path_state(plan, times)
    return Sites(x_ee, xd_ee, xdd_ee, times)
