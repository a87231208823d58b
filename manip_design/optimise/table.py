"""The report's Table 3 recomputed: nominal design, grid optimum and local optima.

Every number in a row is computed here. Beside it stands what the report printed (section 6),
labelled as the report's and kept only for comparison: nothing is computed from it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import time

from .brute import optimise_brute_force
from .culling import optimise_culling
from .grid import DesignGrid
from .local import refine_epigraph, refine_nelder_mead
from .results import OptimisationResult, ProgressCallback, StopRequest, summarise_design
from .settings import Bounds, OptimiseConfig
from ..criteria.criterion import criterion_sites, DesignSummary, Summarised
from ..model.params import InertiaReading, ModelParams


@dataclass(frozen=True)
class ReportedValues:
    """What the report printed for a row (for comparison only).

    Attributes
    ----------
    xi : tuple of float
        [L1 L2 L3 alpha] as printed (m, rad).
    min_J : float
        1/(N m).
    tau_max : float
        N m.
    evaluations : int or None
        Criterion evaluations, where the report gives them.
    seconds : float or None
        Time, where the report gives it (at 5 ms per evaluation in Matlab).
    note : str
    """

    xi: tuple[float, ...]
    min_J: float
    tau_max: float
    evaluations: int | None = None
    seconds: float | None = None
    note: str = ''


# Section 6 of the report, eqs. (82, 83) and the text around them.
REPORTED = {
    'nominal': ReportedValues((0.6, 0.5, 0.2, 0.0), 1.335e-3, 749.1),
    'brute force': ReportedValues((0.62, 0.46, 0.28, -0.1), 1.478e-3, 676.7, 658845,
                                  54.9 * 60.0, 'time estimated, not run'),
    'culling': ReportedValues((0.62, 0.46, 0.28, -0.1), 1.478e-3, 676.7, 27754, 138.0),
    'nelder-mead': ReportedValues((0.5852, 0.4246, 0.3084, -0.1857), 1.531e-3, 653.0, None,
                                  None, 'rounded as printed, it violates an angle limit'),
}


@dataclass(frozen=True)
class TableRow(Summarised):
    """One row of the recomputed Table 3.

    Attributes
    ----------
    label : str
    key : str
        Which printed row it compares with (a key of REPORTED), or '' for none.
    xi : tuple of float
        The optimised parameters (m, rad).
    xi_full : tuple of float
        [L1 L2 L3 l alpha].
    summary : DesignSummary
        min_J, tau_max, feasible, min_margin (also read as attributes).
    evaluations : int
    seconds : float
    cancelled : bool
        The optimiser was stopped by `should_stop`.
    """

    label: str
    key: str
    xi: tuple[float, ...]
    xi_full: tuple[float, ...]
    summary: DesignSummary
    evaluations: int
    seconds: float
    cancelled: bool = False

    @property
    def reported(self) -> ReportedValues | None:
        """Return the report's printed values for this row, or None."""
        return REPORTED.get(self.key)


def table3(grid: DesignGrid, params: ModelParams, config: OptimiseConfig,
           on_progress: ProgressCallback | None = None,
           should_stop: StopRequest | None = None) -> tuple[TableRow, ...]:
    """Recompute Table 3 on `grid`.

    Parameters
    ----------
    grid : DesignGrid
        The report's grid by default (config/optimise.yaml); its centre is the nominal row.
    params : ModelParams
    config : OptimiseConfig
    on_progress, should_stop
        Passed to every optimiser.

    Returns
    -------
    tuple of TableRow
        nominal; grid optimum by brute force and by culling; Nelder-Mead from the grid
        optimum; the epigraph method from the grid optimum within the grid box and without.
    """
    chunk, top = config.search.chunk_evaluations, config.search.top
    # The printed values were computed with the report's reading of the inertias and the
    # report's criterion only.
    compared = (params.mass.inertia is InertiaReading.REPORT
                and params.criterion.is_report_criterion)

    def key(name):
        return name if compared else ''

    rows = [_nominal_row(grid, params, key('nominal'))]
    brute = optimise_brute_force(grid, params, chunk, on_progress, should_stop, top=top)
    rows.append(_row('grid optimum (brute force)', key('brute force'), brute))
    culling = optimise_culling(grid, params, chunk, on_progress, should_stop, top=top)
    rows.append(_row('grid optimum (culling)', key('culling'), culling))
    start = culling.xi_full
    rows.append(_row('Nelder-Mead from the grid optimum', key('nelder-mead'), refine_nelder_mead(
        grid, params, start, config.nelder_mead, on_progress, should_stop)))
    for bounds, label in ((Bounds.GRID, 'within the grid box'), (Bounds.NONE, 'unbounded')):
        settings = replace(config.epigraph, bounds=bounds)
        result = refine_epigraph(grid, params, start, settings, on_progress, should_stop)
        rows.append(_row(f'epigraph SLSQP, {label}', '', result))
    return tuple(rows)


def _nominal_row(grid, params, key):
    started = time.perf_counter()
    xi_full = grid.designs(grid.center_index)
    summary = summarise_design(xi_full, params)
    return TableRow(
        label='nominal (grid centre)', key=key,
        xi=tuple(grid.optimised_part(xi_full).tolist()), xi_full=tuple(xi_full.tolist()),
        summary=summary, evaluations=len(criterion_sites(params.criterion)),
        seconds=time.perf_counter() - started)


def _row(label: str, key: str, result: OptimisationResult) -> TableRow:
    return TableRow(
        label=label, key=key, xi=result.xi, xi_full=result.xi_full, summary=result.summary,
        evaluations=result.evaluations, seconds=result.seconds, cancelled=result.cancelled)
