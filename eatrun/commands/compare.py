"""``eatrun compare``: one scenario under several tracking methods, side by side.

Runs go in parallel processes into ``OUT/<method>/`` run folders; then ``compare.json`` (the
order of ``--methods``), ``comparison.csv``, ``comparison.md`` (best value per column in bold,
rows in the order of ``--methods``), ``figures/`` and ``report.md`` are written
from the run folders (see :mod:`eatrun.report.tables`). The whole OUT folder is assembled under a
temporary name and renamed into place.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from eatrun.errors import ScenarioError
from eatrun.io.output import RunFolder, command_line, utc_stamp
from eatrun.model.plugins import load_plugins, loaded_plugins
from eatrun.model.tracking import METHODS
from eatrun.scenario.load import with_overrides
from eatrun.scenario.sections import LoadedScenario
from eatrun.util.progress import Progress
from eatrun.util.registry import UnknownNameError


@dataclass
class CompareOutcome:
    folder: Path
    metrics: dict[str, dict[str, Any]]

    @property
    def all_completed(self) -> bool:
        return all(m["status"] == "completed" for m in self.metrics.values())


def parse_methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    if not methods:
        raise ScenarioError("no tracking method given", file="<--methods>", allowed="one of: " + ", ".join(METHODS))
    for m in methods:
        if m not in METHODS:
            exc = UnknownNameError("tracking method", m, METHODS.names())
            raise ScenarioError(exc.message, file="<--methods>", allowed=exc.allowed_text)
    if len(set(methods)) != len(methods):
        raise ScenarioError("a method is listed twice", file="<--methods>")
    return methods


def method_variants(loaded: LoadedScenario, methods: list[str]) -> dict[str, LoadedScenario]:
    """``loaded`` with ``tracking.method`` set to each method, every one validated (before anything runs)."""
    return {m: with_overrides(loaded, [f"tracking.method={m}"]) for m in methods}


def default_compare_dir(loaded: LoadedScenario) -> Path:
    """``results/runs/<name>/compare-<UTC>``: where ``eatrun compare`` writes without ``--out``."""
    return Path("results") / "runs" / loaded.scenario.name / f"compare-{utc_stamp()}"


def _run_one(text: str, source: str, overrides: list[str], folder: str, command: list[str],
             mcap: bool | None, inputs: dict[str, Any] | None = None,
             base_dir: str | None = None, provenance: dict[str, Any] | None = None) -> tuple[str, dict[str, Any], float]:
    from eatrun.io.runs import simulate_to_folder
    from eatrun.scenario.load import load_scenario_text

    t0 = time.perf_counter()
    loaded = load_scenario_text(text, source, overrides, inputs=inputs, base_dir=base_dir)  # the files as read
    out = simulate_to_folder(loaded, Path(folder), command=command, mcap=mcap, provenance=provenance)
    return folder, out.metrics, time.perf_counter() - t0


def compare(loaded: LoadedScenario, methods: list[str], out: Path | None = None, force: bool = False,
            jobs: int = 0, mcap: bool | None = None, formats: tuple[str, ...] = ("png", "svg"),
            progress: bool = True, figures: bool = True, provenance: dict[str, Any] | None = None) -> CompareOutcome:
    """Run ``loaded`` under each method and write the comparison folder.

    Parameters
    ----------
    loaded
        The scenario.
    methods
        Tracking methods, in the order of the tables (:func:`parse_methods`).
    out
        The comparison folder (default :func:`default_compare_dir`).
    force
        Replace an existing folder.
    jobs
        Processes (0: one per method, at most 2).
    mcap
        Write the runs' ``log.mcap``; None: as ``outputs.mcap`` says.
    formats, figures
        Figure formats, and whether to draw the figures at all.
    progress
        Show a progress bar (a terminal) or progress lines.
    provenance
        More entries for each run's ``manifest.json`` and log metadata.
    """
    from eatrun.report.tables import write_method_order, write_report

    variants = method_variants(loaded, methods)  # validate every variant before anything is written
    target = Path(out) if out is not None else default_compare_dir(loaded)
    command = command_line()
    metrics: dict[str, dict[str, Any]] = {}
    with RunFolder(target, force=force) as folder, Progress("compare", len(methods), "runs", enabled=progress) as bar:
        n_jobs = jobs if jobs > 0 else min(len(methods), 2)
        tasks = [(v.text, v.source, v.overrides, str(folder.path(m)), command, mcap, v.inputs, v.base_dir, provenance)
                 for m, v in variants.items()]

        def done(f: str, m: dict[str, Any], dt: float) -> None:
            metrics[Path(f).name] = m
            bar.advance(note=f"{Path(f).name}: {m['status']} in {dt:.2f} s")

        if n_jobs == 1:
            for t in tasks:
                done(*_run_one(*t))
        else:
            # the workers load this process's plugins (a spawned or forkserver worker has none)
            with ProcessPoolExecutor(max_workers=n_jobs, initializer=load_plugins,
                                     initargs=(loaded_plugins(),)) as pool:
                for fut in as_completed([pool.submit(_run_one, *t) for t in tasks]):
                    done(*fut.result())
        metrics = {m: metrics[m] for m in methods}
        write_method_order(folder.tmp, methods)
        write_report(folder.tmp, formats=formats, figures=figures, jobs=n_jobs)
        final = folder.commit()
    return CompareOutcome(final, metrics)
