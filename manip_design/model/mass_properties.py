"""Masses, centres of mass and inertias of the six links (eqs. 10-12).

Each link's centre of mass and inertia are expressed in the link's own D-H frame:
link 1 in F1, link 2 in F1bar, link 3 in F2bar, link 4 in F2, link 5 in F3bar and
link 6 in F3. Every quantity broadcasts over designs xi of shape (..., 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .params import InertiaReading, MassModel

LINK_NAMES = ('link1', 'link2', 'link3', 'link4', 'link5', 'link6')


@dataclass(frozen=True)
class LinkInertia:
    """Inertial properties of one link.

    Attributes
    ----------
    mass : ndarray, shape (...)
        Mass (kg).
    com : ndarray, shape (..., 3)
        Centre of mass in the link's D-H frame (m).
    inertia_diag : ndarray, shape (..., 3)
        Principal moments of inertia about the centre of mass, axes of the link's D-H
        frame (kg m^2). Only the z component acts in the planar motion.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia_diag: np.ndarray


def link_inertias(xi: npt.ArrayLike, mass_model: MassModel) -> dict[str, LinkInertia]:
    """Return the inertial properties of the six links.

    Parameters
    ----------
    xi : array-like, shape (..., 5)
        Designs [L1 L2 L3 l alpha] (m, rad).
    mass_model : MassModel
        Radii, density, payload, motor mass and inertia reading.

    Returns
    -------
    links : dict of str to LinkInertia
        Keyed by LINK_NAMES. Links 3 and 6 only translate, so their rotational inertia is
        irrelevant and set to zero.
    """
    xi = np.asarray(xi, dtype=float)
    L1, L2, L3, l, alpha = np.moveaxis(xi, -1, 0)  # noqa: E741
    mu = mass_model
    zero = np.zeros_like(L1)

    m1_link = np.pi * mu.r1 ** 2 * L1 * mu.rho
    m1 = m1_link + mu.Mmot
    m2 = np.pi * mu.r2 ** 2 * L1 * mu.rho
    m3 = 0.5 * l ** 2 * mu.r2 * mu.rho
    m4 = np.pi * mu.r1 ** 2 * L2 * mu.rho
    m5 = np.pi * mu.r2 ** 2 * L2 * mu.rho
    m6 = 0.5 * L3 * l * np.cos(alpha) * mu.r1 * mu.rho + mu.M

    com1_link_x = -0.5 * L1
    com1_x = m1_link / m1 * com1_link_x
    rod = _report_rod if mass_model.inertia is InertiaReading.REPORT else _physical_rod
    # Eq. (12) as printed takes the motor-laden m1 for link 1's rod; the physical reading
    # gives the rod its own mass and treats the motor as a point at the joint.
    rod1_mass = m1 if mass_model.inertia is InertiaReading.REPORT else m1_link
    steiner1 = (com1_link_x - com1_x) ** 2 * m1_link + com1_x ** 2 * mu.Mmot
    inertia1 = rod(rod1_mass, mu.r1, L1) + np.stack([zero, steiner1, steiner1], axis=-1)

    def point(x, y=zero):
        return np.stack([x + zero, y + zero, zero], axis=-1)

    no_rotation = np.zeros(L1.shape + (3,))
    return {
        'link1': LinkInertia(m1, point(com1_x), inertia1),
        'link2': LinkInertia(m2, point(-0.5 * L1), rod(m2, mu.r2, L1)),
        'link3': LinkInertia(m3, point(-np.sqrt(2) / 2 * l, np.sqrt(2) / 6 * l), no_rotation),
        'link4': LinkInertia(m4, point(-0.5 * L2), rod(m4, mu.r1, L2)),
        'link5': LinkInertia(m5, point(-0.5 * L2), rod(m5, mu.r2, L2)),
        'link6': LinkInertia(
            m6, point((-2.0 * L3 + l * np.sin(alpha)) / 3.0, -l * np.cos(alpha) / 3.0),
            no_rotation),
    }


def _report_rod(mass, radius, length):
    # Eq. (12) exactly as printed: dimensionally wrong (L/3 instead of L^2/12), yet it is
    # what the report's published numbers were computed with.
    transverse = 0.5 * mass * (radius ** 2 + length / 3.0)
    return np.stack([0.5 * mass * radius ** 2, transverse, transverse], axis=-1)


def _physical_rod(mass, radius, length):
    # A solid cylinder about its centre of mass.
    transverse = mass * (radius ** 2 / 4.0 + length ** 2 / 12.0)
    return np.stack([0.5 * mass * radius ** 2 + 0.0 * length, transverse, transverse], axis=-1)
