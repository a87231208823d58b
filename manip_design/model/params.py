"""Model parameters: the design xi, the mass model mu, and the whole set with the criterion's.

Every parameter set is a frozen dataclass validated on construction against the physical
domain (`domain`), so an object that exists is a mechanism that can be assembled and
computed with. Lengths in m, angles in rad, masses in kg. The defaults of every field are
those of the packaged config/model.yaml, read once.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import enum
import functools
import os
from typing import Any

import numpy as np

from .criterion_settings import CONFIG_FILE_NAME, CriterionSettings, payload_set, Workspace
from .domain import require_design, require_mass_model
from ..config_files import load_layered, packaged_defaults
from ..errors import ParameterError
from ..validation import only_fields, parse_choice

DESIGN_NAMES = ('L1', 'L2', 'L3', 'l', 'alpha')
MASS_NAMES = ('r1', 'r2', 'rho', 'M', 'Mmot')
_DEFAULTS = packaged_defaults(CONFIG_FILE_NAME)


class InertiaReading(str, enum.Enum):
    """How the link inertias of eq. (12) are read.

    REPORT is eq. (12) exactly as printed, which reproduces the report's Table 3;
    PHYSICAL uses solid cylinders about their centres of mass.
    """

    REPORT = 'report'
    PHYSICAL = 'physical'


@dataclass(frozen=True)
class Design:
    """Kinematic design parameters xi = [L1 L2 L3 l alpha] (eq. 8).

    Attributes
    ----------
    L1, L2, L3 : float
        Lengths of links 1, 4 and 6 (m).
    l : float
        Leg of the triangular link 3, the offset of the parallelogram (m).
    alpha : float
        Orientation of the parallelogram offset at the base (rad).
    """

    L1: float = _DEFAULTS['design']['L1']
    L2: float = _DEFAULTS['design']['L2']
    L3: float = _DEFAULTS['design']['L3']
    l: float = _DEFAULTS['design']['l']  # noqa: E741 (the report's name)
    alpha: float = _DEFAULTS['design']['alpha']

    def __post_init__(self) -> None:
        values = require_design([getattr(self, name) for name in DESIGN_NAMES])
        for name, value in zip(DESIGN_NAMES, values):
            object.__setattr__(self, name, value)

    @functools.cached_property
    def xi(self) -> np.ndarray:
        """Return xi = [L1 L2 L3 l alpha] as a read-only array of shape (5,)."""
        xi = np.array([self.L1, self.L2, self.L3, self.l, self.alpha])
        xi.setflags(write=False)
        return xi

    @classmethod
    def from_xi(cls, xi: Any) -> Design:
        """Build a design from xi = [L1 L2 L3 l alpha], shape (5,)."""
        values = _float_array('xi', xi)
        if values.shape != (5,):
            raise ParameterError(
                f'xi must have shape (5,) = [L1 L2 L3 l alpha], got shape {values.shape}')
        return cls(*values.tolist())

    @functools.cached_property
    def L_cut(self) -> float:
        """Length L of the massless cut link closing Chain 2 (m)."""
        return cut_link_length(self.xi)

    @functools.cached_property
    def beta(self) -> float:
        """End correction angle beta of Chain 2, eq. (4) (rad)."""
        return cut_link_angle(self.xi)


def cut_link_length(xi: Any) -> Any:
    """Length L of the cut link, L^2 = L3^2 + l^2 - 2 L3 l cos(pi/2 - alpha).

    Parameters
    ----------
    xi : array-like, shape (..., 5)
        Designs [L1 L2 L3 l alpha].

    Returns
    -------
    L : ndarray, shape (...)
        Cut link length (m).
    """
    xi = np.asarray(xi, dtype=float)
    L3, l, alpha = xi[..., 2], xi[..., 3], xi[..., 4]  # noqa: E741
    return np.sqrt(L3 ** 2 + l ** 2 - 2.0 * L3 * l * np.sin(alpha))


def cut_link_angle(xi: Any) -> Any:
    """End correction angle beta = asin(l sin(pi/2 - alpha) / L) of eq. (4), shape (...)."""
    xi = np.asarray(xi, dtype=float)
    return np.arcsin(xi[..., 3] * np.cos(xi[..., 4]) / cut_link_length(xi))


@dataclass(frozen=True)
class MassModel:
    """Dynamic parameters mu = [r1 r2 rho M Mmot] (eq. 9) and the inertia reading.

    Attributes
    ----------
    r1, r2 : float
        Radii of the rods of links 1, 4 and of links 2, 5 (m); the plate thicknesses of
        links 6 and 3.
    rho : float
        Density of all links (kg/m^3).
    M : float
        Payload, a point mass at the centre of mass of link 6 (kg).
    Mmot : float
        Mass of the actuator of q2, carried by link 1 at the elbow (kg).
    gravity : float
        Magnitude of gravity acting along -y0 (m/s^2).
    inertia : InertiaReading
        How eq. (12) is read.
    """

    r1: float = _DEFAULTS['mass']['r1']
    r2: float = _DEFAULTS['mass']['r2']
    rho: float = _DEFAULTS['mass']['rho']
    M: float = _DEFAULTS['mass']['M']
    Mmot: float = _DEFAULTS['mass']['Mmot']
    gravity: float = _DEFAULTS['mass']['gravity']
    inertia: InertiaReading = InertiaReading(_DEFAULTS['mass']['inertia'])

    def __post_init__(self) -> None:
        numbers = require_mass_model({name: getattr(self, name)
                                      for name in MASS_NAMES + ('gravity',)})
        for name, value in numbers.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, 'inertia', parse_inertia_reading(self.inertia))

    @property
    def mu(self) -> np.ndarray:
        """Return mu = [r1 r2 rho M Mmot] as an array of shape (5,)."""
        return np.array([self.r1, self.r2, self.rho, self.M, self.Mmot])

    @classmethod
    def from_mu(cls, mu: Any, **kwargs: Any) -> MassModel:
        """Build a mass model from mu = [r1 r2 rho M Mmot], shape (5,)."""
        values = _float_array('mu', mu)
        if values.shape != (5,):
            raise ParameterError(
                f'mu must have shape (5,) = [r1 r2 rho M Mmot], got shape {values.shape}')
        return cls(*values.tolist(), **kwargs)


def _float_array(name: str, value: Any) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f'{name} must hold numbers, got {value!r}') from None


def parse_inertia_reading(value: Any) -> InertiaReading:
    """Return the InertiaReading named by `value` ('report' or 'physical')."""
    return parse_choice('inertia', value, InertiaReading)


@dataclass(frozen=True)
class ModelParams:
    """Everything the model needs: design, mass model and criterion settings."""

    design: Design = field(default_factory=Design)
    mass: MassModel = field(default_factory=MassModel)
    criterion: CriterionSettings = field(default_factory=CriterionSettings)

    def with_design(self, design: Design) -> ModelParams:
        """Return a copy with another design."""
        return replace(self, design=design)


def load_params(path: str | os.PathLike[str] | None = None) -> ModelParams:
    """Load and validate model parameters from a YAML file.

    Parameters
    ----------
    path : str or Path, optional
        YAML file with the sections `design`, `mass` and `criterion`, each optional;
        anything it leaves out keeps the packaged default (config/model.yaml).

    Returns
    -------
    params : ModelParams

    Raises
    ------
    ParameterError
        If the file cannot be read or a value is invalid.
    """
    return params_from_dict(load_layered(CONFIG_FILE_NAME, path))


def params_from_dict(data: dict[str, Any]) -> ModelParams:
    """Build ModelParams from a nested mapping like config/model.yaml."""
    unknown = set(map(str, data)) - {'design', 'mass', 'criterion'}
    if unknown:
        raise ParameterError(f'unknown section(s): {", ".join(sorted(unknown))}')
    criterion = only_fields(CriterionSettings, data.get('criterion'), 'criterion')
    workspace = Workspace(**only_fields(Workspace, criterion.pop('workspace', None),
                                        'workspace'))
    mass = only_fields(MassModel, data.get('mass'), 'mass')
    if isinstance(mass.get('M'), (list, tuple)):
        # A payload set: the criterion takes the worst case over it; the computations of
        # one motion (IDM, trajectory) carry the heaviest.
        criterion['payloads'] = payload_set(mass['M'])
        mass['M'] = max(criterion['payloads'])
    elif 'payloads' in criterion:
        raise ParameterError('give a payload set as the list mass.M, not criterion.payloads')
    return ModelParams(
        design=Design(**only_fields(Design, data.get('design'), 'design')),
        mass=MassModel(**mass),
        criterion=CriterionSettings(workspace=workspace, **criterion),
    )
