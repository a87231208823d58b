"""The report's procedure, a global grid search then local refinement, and one entry point."""

from __future__ import annotations

from dataclasses import replace
import time

import numpy as np
import numpy.typing as npt

from .brute import optimise_brute_force
from .culling import optimise_culling
from .distributed import SweepCluster
from .grid import DesignGrid
from .local import refine_epigraph, refine_nelder_mead
from .results import Method, OptimisationResult, ProgressCallback, StopRequest
from .settings import OptimiseConfig
from ..criteria.criterion import criterion_sites, point_values
from ..model.criterion_settings import CriterionName
from ..model.params import ModelParams

# The report's penalty weights K2 = K3 = 1e8 are sized for torques of the report's scale,
# about 1e3 N m (1e6 N^2 m^2 for effort): a violation of the angle limits by 0.04 costs 4e6,
# far above any torque of the workspace. See feasibility_first.
PENALTY_SCALE_N_M = 1e3


def run_pipeline(grid: DesignGrid, params: ModelParams, config: OptimiseConfig,
                 on_progress: ProgressCallback | None = None,
                 should_stop: StopRequest | None = None) -> OptimisationResult:
    """Run culling on the grid, then the configured local method from the grid optimum.

    Parameters
    ----------
    grid : DesignGrid
    params : ModelParams
    config : OptimiseConfig
        Its `pipeline_local` names the local method.
    on_progress, should_stop
        Passed to every stage; a stop during culling skips the local stage.

    Returns
    -------
    OptimisationResult
        The local stage's design, with the evaluations and time of both stages, the stages
        themselves in `stages`, and the culling's shortlist in `designs`.
    """
    started = time.perf_counter()
    stages = [optimise_culling(grid, params, config.search.chunk_evaluations, on_progress,
                               should_stop, top=config.search.top)]
    if not stages[0].cancelled:
        stages.append(refine(config.pipeline_local, grid, params, stages[0].xi_full, config,
                             _offset(on_progress, stages[0].evaluations), should_stop))
    final = stages[-1]
    return replace(
        final, method=Method.PIPELINE, stages=tuple(stages), designs=stages[0].designs,
        evaluations=sum(stage.evaluations for stage in stages),
        seconds=time.perf_counter() - started,
        message=' -> '.join(f'{stage.method.value}: {stage.message}' for stage in stages))


def _offset(on_progress, evaluations):
    """Return on_progress for a later stage: evaluations counted from the pipeline's start."""
    if on_progress is None:
        return None
    return lambda progress: on_progress(
        replace(progress, evaluations=progress.evaluations + evaluations))


def refine(method: Method | str, grid: DesignGrid, params: ModelParams, start_xi: npt.ArrayLike,
           config: OptimiseConfig, on_progress: ProgressCallback | None = None,
           should_stop: StopRequest | None = None) -> OptimisationResult:
    """Run the local method `method` (NELDER_MEAD or EPIGRAPH) from design `start_xi`."""
    if Method(method) is Method.NELDER_MEAD:
        return refine_nelder_mead(grid, params, start_xi, config.nelder_mead, on_progress,
                                  should_stop)
    return refine_epigraph(grid, params, start_xi, config.epigraph, on_progress, should_stop)


def feasibility_first(params: ModelParams, grid: DesignGrid) -> ModelParams:
    """Return `params` with K2 and K3 scaled with the torques of the problem, if larger.

    With a payload of 1e9 kg (or a force of 1e12 N) J_obj reaches 9e9 N m and the report's
    penalties drowned in it: culling returned a design outside the angle limits (margin
    -0.042) though feasible designs were in the grid. The weights are multiplied by
    max(1, J_obj / PENALTY_SCALE_N_M) (squared for effort), J_obj the largest finite torque
    measure of the grid's centre over the criterion's points, so that a violation costs as
    much against the torques as it does at the report's scale, whatever the scale. At the
    report's scale (its model, and every criterion of the family at it) the factor is 1: no
    result changes there.
    """
    settings = params.criterion
    centre = grid.designs(grid.center_index)
    with np.errstate(invalid='ignore'):
        j_obj = point_values(criterion_sites(settings), centre, params.mass, settings).J_obj
        finite = j_obj[np.isfinite(j_obj)]
    reference = PENALTY_SCALE_N_M ** (2 if settings.name is CriterionName.EFFORT else 1)
    factor = max(1.0, float(finite.max()) / reference) if finite.size else 1.0
    if factor == 1.0:
        return params
    return replace(params, criterion=replace(settings, K2=settings.K2 * factor,
                                             K3=settings.K3 * factor))


def optimise(method: Method | str, grid: DesignGrid, params: ModelParams, config: OptimiseConfig,
             on_progress: ProgressCallback | None = None,
             should_stop: StopRequest | None = None,
             cluster: SweepCluster | None = None) -> OptimisationResult:
    """Run one optimisation method.

    Parameters
    ----------
    method : Method or str
        'brute', 'culling', 'nelder-mead', 'epigraph' or 'pipeline'.
    grid : DesignGrid
        The grid of the searches; for the local methods, which parameters vary (and the box
        when their bounds are GRID).
    params : ModelParams
        Mass model and criterion settings; its design is where the local methods start.
    config : OptimiseConfig
    on_progress : callable(Progress), optional
    should_stop : callable() -> bool, optional
    cluster : SweepCluster, optional
        Brute force runs its tasks there (optimise.distributed); the other methods are
        serial and run here.

    Returns
    -------
    OptimisationResult
    """
    method = Method(method)
    params = feasibility_first(params, grid)
    chunk, top = config.search.chunk_evaluations, config.search.top
    if method is Method.BRUTE:
        if cluster is not None:
            return cluster.brute_force(grid, params, chunk, on_progress, should_stop, top=top)
        return optimise_brute_force(grid, params, chunk, on_progress, should_stop, top=top)
    if method is Method.CULLING:
        return optimise_culling(grid, params, chunk, on_progress, should_stop, top=top)
    if method is Method.PIPELINE:
        return run_pipeline(grid, params, config, on_progress, should_stop)
    return refine(method, grid, params, params.design.xi, config, on_progress, should_stop)
