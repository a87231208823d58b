"""Design optimisation (section 5.2 of the report): grid searches and local refinement.

- `DesignGrid`, `make_grid`: the admissible designs of eq. (69).
- `optimise_brute_force` (Algorithm 1) and `optimise_culling` (Algorithm 2) search a grid;
  `brute_force` and `cull` do the same on any J matrix (`CriterionMatrix`, `ArrayMatrix`).
- `refine_nelder_mead` (Algorithm 3) and `refine_epigraph` (SLSQP on the epigraph form)
  refine a design; `run_pipeline` is culling then one of them; `optimise` runs any method.
- `table3` recomputes the report's Table 3.

Every optimiser takes `on_progress(Progress)` and `should_stop() -> bool` and returns a
frozen `OptimisationResult`.
"""

from .brute import brute_force, optimise_brute_force
from .culling import cull, optimise_culling
from .grid import DesignGrid, make_grid
from .local import refine_epigraph, refine_nelder_mead
from .matrix import ArrayMatrix, CriterionMatrix
from .pipeline import optimise, refine, run_pipeline
from .results import (GridSearch, Method, OptimisationResult, Phase, Progress,
                      summarise_design)
from .settings import (Bounds, EpigraphSettings, GridSpec, load_optimise_config,
                       NelderMeadSettings, OptimiseConfig, SearchSettings)
from .table import REPORTED, ReportedValues, table3, TableRow
from ..criteria.criterion import DesignSummary

__all__ = [
    'ArrayMatrix', 'Bounds', 'brute_force', 'CriterionMatrix', 'cull', 'DesignGrid',
    'DesignSummary', 'EpigraphSettings', 'GridSearch', 'GridSpec', 'load_optimise_config',
    'make_grid', 'Method', 'NelderMeadSettings', 'OptimisationResult', 'optimise',
    'optimise_brute_force', 'optimise_culling', 'OptimiseConfig', 'Phase', 'Progress',
    'refine', 'refine_epigraph', 'refine_nelder_mead', 'REPORTED', 'ReportedValues',
    'run_pipeline', 'SearchSettings', 'summarise_design', 'table3', 'TableRow',
]
