"""Settings of the optimisers, loaded and validated from config/optimise.yaml.

The defaults of every field are those of the packaged config/optimise.yaml, read once.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import enum
import os
from types import MappingProxyType
from typing import Any, Callable, Mapping

from .grid import DesignGrid, make_grid, require_grid_size
from .results import LOCAL_METHODS, Method, shortlist_size
from ..config_files import load_layered, packaged_defaults
from ..errors import ParameterError
from ..model.params import DESIGN_NAMES
from ..validation import finite_number, parse_choice, positive_number, whole_number

CONFIG_FILE_NAME = 'optimise.yaml'
SECTIONS = ('grid', 'search', 'nelder_mead', 'epigraph', 'pipeline')
_DEFAULTS = packaged_defaults(CONFIG_FILE_NAME)


class Bounds(str, enum.Enum):
    """What bounds a local method: the box of the design grid, or only physical limits."""

    GRID = 'grid'
    NONE = 'none'


def parse_bounds(value: Any) -> Bounds:
    """Return the Bounds named by `value` ('grid' or 'none')."""
    return parse_choice('bounds', value, Bounds)


@dataclass(frozen=True)
class GridSpec:
    """The design grid as configured, before a base design fills the fixed parameters.

    Attributes
    ----------
    optimise : tuple of str
        The optimised parameters.
    center : dict of str to float
        Grid centre xi_C by parameter name; a parameter without an entry is centred on the
        base design.
    step : dict of str to float
        Step by parameter name.
    n_min, n_max : dict of str to int
        Values below and above the centre, by parameter name.
    """

    optimise: tuple[str, ...] = tuple(_DEFAULTS['grid']['optimise'])
    center: Mapping[str, float] = field(default_factory=lambda: _DEFAULTS['grid']['center'])
    step: Mapping[str, float] = field(default_factory=lambda: _DEFAULTS['grid']['step'])
    n_min: Mapping[str, int] = field(default_factory=lambda: _DEFAULTS['grid']['n_min'])
    n_max: Mapping[str, int] = field(default_factory=lambda: _DEFAULTS['grid']['n_max'])

    def __post_init__(self) -> None:
        if isinstance(self.optimise, str) or not hasattr(self.optimise, '__iter__'):
            raise ParameterError(
                f'grid.optimise must be a list of names, got {str(self.optimise):.60}')
        names = tuple(self.optimise)
        unknown = [str(name) for name in names if name not in DESIGN_NAMES]
        if unknown:
            raise ParameterError(f'grid.optimise names unknown parameter(s) '
                                 f'{", ".join(unknown)}; choose from {" ".join(DESIGN_NAMES)}')
        object.__setattr__(self, 'optimise', names)
        checks = {'center': finite_number, 'step': positive_number, 'n_min': whole_number,
                  'n_max': whole_number}
        for name, check in checks.items():
            object.__setattr__(self, name, _by_name(f'grid.{name}', getattr(self, name), check))
        # The configured grid must be one a search can hold, whatever the base design.
        counts = [self.n_min[name] + self.n_max[name] + 1 for name in names
                  if name in self.n_min and name in self.n_max]
        if len(counts) == len(names):
            require_grid_size(counts)

    def grid(self, base_xi: Any, optimise: Any = None, center: Any = None, step: Any = None,
             n_min: Any = None, n_max: Any = None, count: Any = None) -> DesignGrid:
        """Return the DesignGrid, with optional overrides.

        Parameters
        ----------
        base_xi : array-like, shape (5,)
            The design that supplies the fixed parameters.
        optimise : sequence of str, optional
            Replaces the optimised parameters.
        center, step, n_min, n_max, count : optional
            Override the configured values: one value for every optimised parameter, or one
            per optimised parameter in the order [L1 L2 L3 l alpha] (see `make_grid`).
        """
        names = tuple(self.optimise if optimise is None else optimise)
        known = [name for name in DESIGN_NAMES if name in names]
        base = list(map(float, base_xi))

        def configured(mapping):
            return [mapping.get(name) for name in known]

        if center is None:
            center = [self.center.get(name, base[DESIGN_NAMES.index(name)]) for name in known]
        if step is None:
            step = configured(self.step)
            _require_configured(known, step, 'step')
        if count is None:
            n_min = configured(self.n_min) if n_min is None else n_min
            n_max = configured(self.n_max) if n_max is None else n_max
        return make_grid(names, base, center=center, step=step, n_min=n_min, n_max=n_max,
                         count=count)


def _require_configured(names: Any, values: Any, label: str) -> None:
    missing = [name for name, value in zip(names, values) if value is None]
    if missing:
        raise ParameterError(f'no {label} configured for {", ".join(missing)}')


def _by_name(label: str, value: Any,
             check: Callable[[str, Any], Any]) -> MappingProxyType[str, Any]:
    if isinstance(value, (dict, MappingProxyType)):
        unknown = sorted(str(name) for name in set(value) - set(DESIGN_NAMES))
        if unknown:
            raise ParameterError(
                f'{label} has unknown parameter(s) {", ".join(unknown)}; '
                f'choose from {" ".join(DESIGN_NAMES)}')
        return MappingProxyType({name: check(f'{label}.{name}', item)
                                 for name, item in value.items()})
    # One value for every parameter.
    number = check(label, value)
    return MappingProxyType(dict.fromkeys(DESIGN_NAMES, number))


@dataclass(frozen=True)
class SearchSettings:
    """Settings of the grid searches.

    Attributes
    ----------
    chunk_evaluations : int
        Criterion evaluations per vectorised call; bounds the memory of a search.
    top : int
        How many of the best designs brute force and culling return (a shortlist),
        1 to MAX_TOP.
    """

    chunk_evaluations: int = _DEFAULTS['search']['chunk_evaluations']
    top: int = _DEFAULTS['search']['top']

    def __post_init__(self) -> None:
        object.__setattr__(self, 'chunk_evaluations',
                           positive_integer('search.chunk_evaluations', self.chunk_evaluations))
        object.__setattr__(self, 'top', shortlist_size(self.top))


@dataclass(frozen=True)
class NelderMeadSettings:
    """Settings of Nelder-Mead (scipy), by default those of Matlab's fminsearch.

    Attributes
    ----------
    xatol : float
        Simplex size at which to stop (m, rad).
    fatol : float
        Spread of J(xi) over the simplex at which to stop (1/(N m)).
    max_evaluations_per_parameter : int
        The run stops after this many designs per optimised parameter.
    bounds : Bounds
        NONE lets the simplex leave the grid box, as the report's did.
    """

    xatol: float = _DEFAULTS['nelder_mead']['xatol']
    fatol: float = _DEFAULTS['nelder_mead']['fatol']
    max_evaluations_per_parameter: int = _DEFAULTS['nelder_mead'][
        'max_evaluations_per_parameter']
    bounds: Bounds = Bounds(_DEFAULTS['nelder_mead']['bounds'])

    def __post_init__(self) -> None:
        for name in ('xatol', 'fatol'):
            value = positive_number(f'nelder_mead.{name}', getattr(self, name))
            object.__setattr__(self, name, value)
        object.__setattr__(self, 'max_evaluations_per_parameter', positive_integer(
            'nelder_mead.max_evaluations_per_parameter', self.max_evaluations_per_parameter))
        object.__setattr__(self, 'bounds', parse_bounds(self.bounds))


@dataclass(frozen=True)
class EpigraphSettings:
    """Settings of the epigraph method (SLSQP).

    Attributes
    ----------
    bounds : Bounds
        GRID keeps the design inside the grid box; NONE only within physical limits.
    ftol : float
        SLSQP's tolerance on the objective t / tau_start.
    max_iterations : int
        SLSQP iterations at most.
    fd_step : float
        Step of the central differences of the constraints (m, rad).
    margin_buffer : float
        The angle margins (differences of sines) are held above this, so that a solution
        within SLSQP's constraint tolerance still has J_pen = 0.
    """

    bounds: Bounds = Bounds(_DEFAULTS['epigraph']['bounds'])
    ftol: float = _DEFAULTS['epigraph']['ftol']
    max_iterations: int = _DEFAULTS['epigraph']['max_iterations']
    fd_step: float = _DEFAULTS['epigraph']['fd_step']
    margin_buffer: float = _DEFAULTS['epigraph']['margin_buffer']

    def __post_init__(self) -> None:
        object.__setattr__(self, 'bounds', parse_bounds(self.bounds))
        for name in ('ftol', 'fd_step', 'margin_buffer'):
            value = positive_number(f'epigraph.{name}', getattr(self, name))
            object.__setattr__(self, name, value)
        object.__setattr__(self, 'max_iterations',
                           positive_integer('epigraph.max_iterations', self.max_iterations))


@dataclass(frozen=True)
class OptimiseConfig:
    """Everything the optimisers are configured with.

    Attributes
    ----------
    grid : GridSpec
    search : SearchSettings
    nelder_mead : NelderMeadSettings
    epigraph : EpigraphSettings
    pipeline_local : Method
        The local method the pipeline runs after culling (NELDER_MEAD or EPIGRAPH).
    """

    grid: GridSpec = field(default_factory=GridSpec)
    search: SearchSettings = field(default_factory=SearchSettings)
    nelder_mead: NelderMeadSettings = field(default_factory=NelderMeadSettings)
    epigraph: EpigraphSettings = field(default_factory=EpigraphSettings)
    pipeline_local: Method = Method(_DEFAULTS['pipeline']['local'])

    def __post_init__(self) -> None:
        try:
            method: Method | None = Method(self.pipeline_local)
        except (ValueError, TypeError):
            method = None
        if method not in LOCAL_METHODS:
            names = ', '.join(m.value for m in LOCAL_METHODS)
            raise ParameterError(
                f'pipeline.local must be one of {names}, got {str(self.pipeline_local):.60}')
        object.__setattr__(self, 'pipeline_local', method)


def load_optimise_config(path: str | os.PathLike[str] | None = None) -> OptimiseConfig:
    """Load and validate the optimisers' settings.

    Parameters
    ----------
    path : str or Path, optional
        YAML file with any of the sections grid, search, nelder_mead, epigraph, pipeline;
        its mappings override the packaged config/optimise.yaml key by key.

    Returns
    -------
    OptimiseConfig

    Raises
    ------
    ParameterError
        If a file cannot be read or a value is invalid.
    """
    return optimise_config_from_dict(load_layered(CONFIG_FILE_NAME, path))


def optimise_config_from_dict(data: dict[str, Any]) -> OptimiseConfig:
    """Build an OptimiseConfig from a mapping like config/optimise.yaml."""
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ParameterError(f'unknown section(s): {", ".join(unknown)}')
    pipeline = _section(data, 'pipeline', ('local',))
    return OptimiseConfig(
        grid=GridSpec(**_section(data, 'grid', _names(GridSpec))),
        search=SearchSettings(**_section(data, 'search', _names(SearchSettings))),
        nelder_mead=NelderMeadSettings(**_section(data, 'nelder_mead',
                                                  _names(NelderMeadSettings))),
        epigraph=EpigraphSettings(**_section(data, 'epigraph', _names(EpigraphSettings))),
        **({'pipeline_local': pipeline['local']} if 'local' in pipeline else {}),
    )


def _names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def _section(data: dict[str, Any], name: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    section = data.get(name) or {}
    if not isinstance(section, dict):
        raise ParameterError(f'section {name} must be a mapping')
    unknown = sorted(set(section) - set(allowed))
    if unknown:
        raise ParameterError(f'unknown key(s) in {name}: {", ".join(unknown)}')
    return section


def positive_integer(label: str, value: Any) -> int:
    """Return `value` as an int; raise ParameterError unless a whole number >= 1."""
    return whole_number(label, value, minimum=1)
