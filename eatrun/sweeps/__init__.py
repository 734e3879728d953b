"""``eatrun sweep``: one scenario over a grid of parameters or Monte Carlo draws, at scale.

The pipeline is described in :mod:`eatrun.sweeps.spec`: options and points
(:mod:`~eatrun.sweeps.spec`), every run validated up front (:mod:`~eatrun.sweeps.validate`),
runs grouped into compiled blocks and scipy chunks (:mod:`~eatrun.sweeps.tasks`), and the
tasks run and their rows saved (:mod:`~eatrun.sweeps.execute`). Tables and figures are in
:mod:`eatrun.report.sweep`.
"""

from __future__ import annotations

from eatrun.sweeps.execute import (
    ProgressFn,
    SweepOutcome,
    SweepProgress,
    progress_printer,
    read_partial,
    run_sweep,
)
from eatrun.sweeps.spec import (
    DASK_RESUBMIT,
    DEFAULT_BLOCK,
    DRAW_FILE,
    FIRST_BLOCK,
    GRID_FILE,
    MAX_RK4_DT,
    MC_FILE,
    PAINTER_RUNS,
    PARTIAL,
    SCHEMES,
    SCIPY_CHUNK,
    Draw,
    GridAxis,
    SweepError,
    PointSource,
    SweepSpec,
    draw_arrays,
    draw_values,
    float_text,
    make_spec,
    parse_draw,
    parse_grid,
    points,
)
from eatrun.sweeps.tasks import (
    CompiledBlock,
    Naming,
    ScipyChunk,
    TaskResult,
    flatten_metrics,
    kernel_metrics,
    plan_tasks,
    rk4_grid,
    run_task,
    step_grid,
)
from eatrun.sweeps.validate import (
    RunDef,
    iter_runs,
    validate_runs,
)

__all__ = [
    "CompiledBlock",
    "DASK_RESUBMIT",
    "DEFAULT_BLOCK",
    "DRAW_FILE",
    "Draw",
    "FIRST_BLOCK",
    "GRID_FILE",
    "GridAxis",
    "MAX_RK4_DT",
    "MC_FILE",
    "Naming",
    "PAINTER_RUNS",
    "PARTIAL",
    "PointSource",
    "ProgressFn",
    "RunDef",
    "SCHEMES",
    "SCIPY_CHUNK",
    "ScipyChunk",
    "SweepError",
    "SweepOutcome",
    "SweepProgress",
    "SweepSpec",
    "TaskResult",
    "draw_arrays",
    "draw_values",
    "flatten_metrics",
    "float_text",
    "iter_runs",
    "kernel_metrics",
    "make_spec",
    "parse_draw",
    "parse_grid",
    "plan_tasks",
    "points",
    "progress_printer",
    "read_partial",
    "rk4_grid",
    "run_sweep",
    "run_task",
    "step_grid",
    "validate_runs",
]
