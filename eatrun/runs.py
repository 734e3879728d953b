"""Run a loaded scenario and write its run folder (the I/O side of ``eatrun simulate``)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .build import run
from .metrics import compute_metrics
from .output import RunFolder, command_line, manifest, utc_now, utc_stamp, write_csv, write_json, write_text
from .scenario import LoadedScenario
from .simulate import SimulationResult
from .timeseries import columns

RESULTS_ROOT = Path("results") / "runs"


def default_run_dir(loaded: LoadedScenario) -> Path:
    s = loaded.scenario
    return RESULTS_ROOT / s.name / f"{s.tracking.method}-{utc_stamp()}"


@dataclass
class RunOutcome:
    folder: Path
    result: SimulationResult
    metrics: dict[str, Any]


def write_run(folder: RunFolder, loaded: LoadedScenario, res: SimulationResult, metrics: dict[str, Any],
              started: str, wall0: float, command: list[str] | None, mcap: bool | None = None) -> None:
    """Write every file of a run folder into ``folder`` (not yet committed)."""
    s = loaded.scenario
    cols = columns(res)
    if s.outputs.csv:
        write_csv(folder.path("timeseries.csv"), cols)
    write_json(folder.path("metrics.json"), metrics)
    write_text(folder.path("scenario.resolved.yaml"), loaded.resolved_yaml())
    want_mcap = s.outputs.mcap if mcap is None else mcap
    if want_mcap:
        from .mcaplog import write_mcap

        write_mcap(folder.path("log.mcap"), loaded, res, cols, metrics, command=command or command_line())
    write_json(folder.path("manifest.json"), manifest(
        command or command_line(), loaded.source, loaded.text, loaded.overrides, started,
        time.perf_counter() - wall0,
        {"solver": {"method": s.simulation.solver, "rtol": s.simulation.rtol, "atol": s.simulation.atol,
                    "nfev": res.nfev, "n_steps": res.n_steps, "simulation_wall_time_s": res.wall_time}}))


def simulate_to_folder(loaded: LoadedScenario, out: Path | None = None, force: bool = False,
                       command: list[str] | None = None, mcap: bool | None = None) -> RunOutcome:
    """Simulate ``loaded`` and write its run folder; returns the folder, result and metrics."""
    started = utc_now()
    wall0 = time.perf_counter()
    target = Path(out) if out is not None else default_run_dir(loaded)
    with RunFolder(target, force=force) as folder:
        res = run(loaded.scenario)
        metrics = compute_metrics(res, loaded.scenario.metrics.tolerance)
        write_run(folder, loaded, res, metrics, started, wall0, command, mcap)
        final = folder.commit()
    return RunOutcome(final, res, metrics)
