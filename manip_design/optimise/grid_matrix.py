"""The J matrix of a design grid computed by the grid kernel: what the grid searches use.

`GridMatrix` has the interface of `CriterionMatrix` (values, design_values, design, shape,
aggregate, sites) and the same values to the bit, for every criterion of the family. It
tells the kernel which designs share their kinematics: l and alpha vary fastest in a grid's
flat index, so designs flat // designs_per_kinematics share L1, L2 and L3. It gives brute
force each design's criterion directly (`design_values`; `minima`, the smallest J), and it
assembles each design's masses and coefficients from per-parameter tables (`GridTerms`,
one per payload of a set).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any

import numpy as np

from .grid import DesignGrid
from ..criteria.grid_kernel import (DesignTerms, kinematic_table, KinematicTable,
                                    payload_models, table_design_values, table_minima,
                                    table_values)
from ..criteria.sites import criterion_sites, Sites
from ..model import domain
from ..model.criterion_settings import Aggregate
from ..model.dynamics import build_model
from ..model.mass_properties import link_inertias
from ..model.params import DESIGN_NAMES, MassModel, ModelParams

# The parameters that the IGM, the Jacobian and their trigonometry do not depend on. They
# come last in the order [L1 L2 L3 l alpha], so they vary fastest in a grid's flat index.
NON_KINEMATIC_NAMES = ('l', 'alpha')
# Designs whose terms are computed together (arrays below 128 KiB, as the kernel's blocks).
TERMS_BLOCK = 8192


class GridTerms:
    """The DesignTerms of a grid's designs, assembled from tables over its parameters.

    dynamics.build_model sums the links' terms in a fixed order; those of links 1-5
    depend on L1, L2 and l only, and link 6, the last, brings in L3 and alpha through its
    mass m6(L3, l, alpha) = 0.5 L3 l cos(alpha) r1 rho + M. So the sums over links 1-5 come
    from build_model itself, once per (L1, L2, l) of the grid, on designs whose link 6
    is massless (L3 = 0, no payload) with gravity 1 (g1, g2 the plain sums); m6 comes from
    link_inertias once per (L3, l, alpha). Per design there remain link 6's terms and the
    gravity factor, added as build_model adds them: the terms equal those of
    criteria.grid_kernel.design_terms to the bit (the tests check it), at a few
    operations per design instead of some hundred.

    Parameters
    ----------
    grid : DesignGrid
    mass_model : MassModel
    """

    def __init__(self, grid: DesignGrid, mass_model: MassModel) -> None:
        self.grid = grid
        self.gravity = mass_model.gravity
        values = [self._values(name) for name in DESIGN_NAMES]
        L1, L2, L3, l, alpha = np.meshgrid(*values, indexing='ij', sparse=True)  # noqa: E741
        self.values = values
        # Links 1-5: every (L1, L2, l), link 6 massless, gravity 1.
        shape = (len(values[0]), len(values[1]), len(values[3]))
        prefix = np.zeros(shape + (5,))
        prefix[..., 0] = L1[:, :, 0, :, 0]
        prefix[..., 1] = L2[:, :, 0, :, 0]
        prefix[..., 3] = l[:, :, 0, :, 0]
        before = build_model(prefix, replace(mass_model, M=0.0, gravity=1.0))
        self.links_1_to_5 = {name: np.ravel(getattr(before, name))
                             for name in ('k0', 'k1', 'k2', 'g1', 'g2')}
        # Link 6's mass and the assembly of every (L3, l, alpha).
        shape = (len(values[2]), len(values[3]), len(values[4]))
        xi = np.zeros(shape + (5,))
        xi[..., 0], xi[..., 1] = values[0][0], values[1][0]
        xi[..., 2], xi[..., 3], xi[..., 4] = L3[0, 0], l[0, 0], alpha[0, 0]
        self.link6_mass = np.ravel(link_inertias(xi, mass_model)['link6'].mass)
        # domain.design_in_domain is every field in its interval and the loop closed, which
        # depends on L3, l and alpha; L1 and L2 are checked on their own.
        self.in_domain = np.ravel(domain.design_in_domain(xi))
        self.lengths_in_domain = [domain.DESIGN_INTERVALS[name].contains(values[index])
                                  for index, name in ((0, 'L1'), (1, 'L2'))]

    def _values(self, name: str) -> np.ndarray:
        if name in self.grid.names:
            return self.grid.axis_values(self.grid.names.index(name))
        return np.array([self.grid.base_xi[DESIGN_NAMES.index(name)]])

    def terms(self, design_index: Any) -> DesignTerms:
        """Return the DesignTerms of designs `design_index`, shape (K,)."""
        design_index = np.asarray(design_index).reshape(-1)
        if len(design_index) <= TERMS_BLOCK:
            return self._block_terms(design_index)
        # In blocks whose arrays stay in a core's cache.
        names = DesignTerms.__dataclass_fields__
        terms = {name: np.empty(len(design_index)) for name in names}
        for start in range(0, len(design_index), TERMS_BLOCK):
            block = self._block_terms(design_index[start:start + TERMS_BLOCK])
            for name in names:
                terms[name][start:start + TERMS_BLOCK] = getattr(block, name)
        return DesignTerms(**terms)

    def _block_terms(self, design_index: np.ndarray) -> DesignTerms:
        index = [np.zeros(len(design_index), dtype=np.int64) for _ in DESIGN_NAMES]
        for axis, offsets in enumerate(np.unravel_index(design_index, self.grid.shape)):
            index[DESIGN_NAMES.index(self.grid.names[axis])] = offsets
        i1, i2, i3, il, ia = index
        n1, n2, n3, nl, na = (len(values) for values in self.values)
        L1, L2, alpha = self.values[0][i1], self.values[1][i2], self.values[4][ia]
        first = (i1 * n2 + i2) * nl + il
        last = (i3 * nl + il) * na + ia
        before = {name: table[first] for name, table in self.links_1_to_5.items()}
        mass = self.link6_mass[last]
        # The last step of dynamics' sum over the links: link 6, a = L1, b = L2.
        k0 = before['k0'] + mass * (L1 ** 2 + L2 ** 2)
        k1 = before['k1'] + mass * L1 * L2
        k2 = before['k2'] + mass * L2 ** 2
        g1 = self.gravity * (before['g1'] + mass * L1)
        g2 = self.gravity * (before['g2'] + mass * L2)
        apart = ~(self.in_domain[last] & self.lengths_in_domain[0][i1]
                  & self.lengths_in_domain[1][i2])
        for value in (k0, k1, k2, g1, g2):
            value[apart] = np.nan
        return DesignTerms(alpha=alpha, k0=k0, k1=k1, k2=k2, g1=g1, g2=g2)


@dataclass(frozen=True)
class GridMatrix:
    """J(X_j, xi_i) for the designs of a grid and the criterion's sites.

    Attributes
    ----------
    grid : DesignGrid
    params : ModelParams
        Mass model and criterion settings; its design is not used (the grid supplies it).
    sites : Sites
        The criterion's sites, M of them: the workspace grid, or a task path's samples.
    points : ndarray, shape (M, 2)
        Their positions (m, F0).
    designs_per_kinematics : int
        Consecutive designs of the grid that share L1, L2 and L3.
    """

    grid: DesignGrid
    params: ModelParams
    sites: Sites = field(init=False, repr=False)
    points: np.ndarray = field(init=False, repr=False)
    designs_per_kinematics: int = field(init=False)
    _terms: tuple[GridTerms, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        sites = criterion_sites(self.params.criterion)
        object.__setattr__(self, 'sites', sites)
        object.__setattr__(self, 'points', sites.positions)
        object.__setattr__(self, 'designs_per_kinematics', math.prod(
            size for name, size in zip(self.grid.names, self.grid.shape)
            if name in NON_KINEMATIC_NAMES))
        object.__setattr__(self, '_terms', tuple(
            GridTerms(self.grid, model)
            for model in payload_models(self.params.mass, self.params.criterion)))

    @property
    def shape(self) -> tuple[int, int]:
        """(number of designs N, number of points M)."""
        return (self.grid.size, len(self.points))

    @property
    def aggregate(self) -> Aggregate:
        """How a design's points make its criterion."""
        return self.params.criterion.criterion_aggregate

    def values(self, design_index: np.ndarray, point_index: np.ndarray) -> np.ndarray:
        """Return J at every pair of the given designs and points.

        Parameters
        ----------
        design_index : ndarray of int, shape (K,)
        point_index : ndarray of int, shape (P,)

        Returns
        -------
        ndarray, shape (K, P)
            J (1/(N m)).
        """
        kin, inverse, terms = self._parts(design_index, self.sites.take(point_index))
        return table_values(kin, inverse, terms, self.params.criterion)

    def design_values(self, design_index: np.ndarray) -> np.ndarray:
        """Return the criterion J(xi) of the given designs over all the points, shape (K,)."""
        kin, inverse, terms = self._parts(design_index, self.sites)
        return table_design_values(kin, inverse, terms, self.params.criterion)

    def minima(self, design_index: np.ndarray) -> np.ndarray:
        """Return min over all the points of J for each design, shape (K,) (1/(N m))."""
        kin, inverse, terms = self._parts(design_index, self.sites)
        return table_minima(kin, inverse, terms, self.params.criterion)

    def design(self, design_index: int) -> tuple[float, ...]:
        """Return the optimised parameters of design `design_index` as a tuple."""
        return tuple(self.grid.optimised_values(design_index).tolist())

    def parts(self, design_index: Any) -> tuple[KinematicTable, np.ndarray, list[DesignTerms]]:
        """Return what `minima` computes from, at all the points (table_minima's arguments).

        The KinematicTable of the designs' distinct kinematics, shape (M, U), each design's
        column in it, shape (K,), and the designs' DesignTerms, one per payload: for callers
        that need the joint angles beside the criterion (the design trade-offs' margins).
        """
        return self._parts(design_index, self.sites)

    def _parts(self, design_index: Any,
               sites: Sites) -> tuple[KinematicTable, np.ndarray, list[DesignTerms]]:
        design_index = np.asarray(design_index).reshape(-1)
        per_kinematics = self.designs_per_kinematics
        kinematics, inverse = np.unique(design_index // per_kinematics, return_inverse=True)
        lengths = self.grid.designs(kinematics * per_kinematics)[:, :3]
        return (kinematic_table(lengths, sites), inverse.reshape(-1),
                [terms.terms(design_index) for terms in self._terms])
