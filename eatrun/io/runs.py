"""Run a loaded scenario and write its run folder (the I/O side of ``eatrun simulate``)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from eatrun.analysis.metrics import ErrorSeries, compute_metrics, error_series
from eatrun.engine.simulate import SimulationResult
from eatrun.errors import OutputError, ScenarioError
from eatrun.io.output import (RunFolder, atomic_write, command_line, manifest, utc_now, utc_stamp, write_csv,
                              write_json, write_text)
from eatrun.io.timeseries import columns
from eatrun.model.provenance import check_recorded, plugin_provenance
from eatrun.scenario.build import run
from eatrun.scenario.load import load_scenario, load_scenario_text
from eatrun.scenario.sections import LoadedScenario

RESULTS_ROOT = Path("results") / "runs"


def default_run_dir(loaded: LoadedScenario) -> Path:
    s = loaded.scenario
    return RESULTS_ROOT / s.name / f"{s.tracking.method}-{utc_stamp()}"


@dataclass
class RunOutcome:
    """A simulated run: its result, metrics and ``timeseries.csv`` columns, and its folder once written."""

    folder: Path | None
    result: SimulationResult
    metrics: dict[str, Any]
    columns: dict[str, Any] | None


def simulate_run(loaded: LoadedScenario, with_columns: bool = True) -> RunOutcome:
    """Simulate ``loaded`` and compute its metrics and columns (no I/O): the one definition of a
    run that ``eatrun simulate``, ``compare``, a sweep's scipy engine and the Python API share.

    Parameters
    ----------
    loaded
        The scenario.
    with_columns
        Also build the columns (a sweep's scipy engine keeps only the metrics).

    Returns
    -------
    RunOutcome
        With ``folder`` None (and ``columns`` None without ``with_columns``).
    """
    s = loaded.scenario
    res = run(s)
    series = error_series(res, s.metrics.path_search)
    metrics = compute_metrics(res, s.metrics, series)
    return RunOutcome(None, res, metrics, columns(res, series) if with_columns else None)


def write_run(folder: RunFolder, loaded: LoadedScenario, res: SimulationResult, metrics: dict[str, Any],
              started: str, wall0: float, command: list[str] | None, mcap: bool | None = None,
              provenance: dict[str, Any] | None = None, series: ErrorSeries | None = None,
              cols: dict[str, Any] | None = None) -> None:
    """Write every file of a run folder into ``folder`` (not yet committed).

    Parameters
    ----------
    folder
        The run folder being assembled.
    loaded
        The scenario that was run.
    res
        Its simulation result.
    metrics
        Its metrics (:func:`eatrun.analysis.metrics.compute_metrics`).
    started, wall0
        UTC start time (text) and ``time.perf_counter()`` at the start, for the manifest.
    command
        The command line to record (default: this process's).
    mcap
        Write ``log.mcap``; None: as ``outputs.mcap`` of the scenario says.
    provenance
        More entries for ``manifest.json`` (and, JSON-encoded, the log's metadata), after the
        scenario's own (``loaded.provenance``: ``{"rerun_of": {...}}`` for ``eatrun simulate --rerun``)
        and ``plugins`` (:func:`eatrun.model.provenance.plugin_provenance`: the plugins loaded and
        which one provided each component of the scenario).
    series
        The run's :func:`eatrun.analysis.metrics.error_series` (computed here if not given).
    cols
        The run's columns (:func:`eatrun.io.timeseries.columns`; computed here if not given).
    """
    s = loaded.scenario
    if cols is None:
        cols = columns(res, series, s.metrics.path_search)
    provenance = {**loaded.provenance, "plugins": plugin_provenance(s), **(provenance or {})}
    if s.outputs.csv:
        write_csv(folder.path("timeseries.csv"), cols)
    for f in loaded.inputs.values():  # every file the scenario read, as it was read
        target = folder.path(f.copy_name)
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(target, lambda fh, data=f.data: fh.write(data), mode="wb")
    write_json(folder.path("metrics.json"), metrics)
    write_text(folder.path("scenario.resolved.yaml"), loaded.resolved_yaml())
    want_mcap = s.outputs.mcap if mcap is None else mcap
    if want_mcap:
        from eatrun.io.mcap.writer import write_mcap

        write_mcap(folder.path("log.mcap"), loaded, res, cols, metrics, command=command or command_line(),
                   provenance=provenance)
    write_json(folder.path("manifest.json"), manifest(
        command or command_line(), loaded.source, loaded.text, loaded.overrides, started,
        time.perf_counter() - wall0,
        {"solver": {"method": s.simulation.solver, "rtol": s.simulation.rtol, "atol": s.simulation.atol,
                    "nfev": res.nfev, "n_steps": res.n_steps, "simulation_wall_time_s": res.wall_time},
         **provenance}, scenario_sha256=loaded.sha256(),
        inputs=[f.record() for _, f in sorted(loaded.inputs.items())]))


def save_run(outcome: RunOutcome, loaded: LoadedScenario, out: Path, *, force: bool = False,
             command: list[str] | None = None, mcap: bool | None = None, provenance: dict[str, Any] | None = None,
             before_commit: Callable[[Path], None] | None = None, started: str | None = None,
             wall0: float | None = None) -> Path:
    """Write the run folder of a simulated run (``outcome``, from :func:`simulate_run`) at ``out``;
    returns its final path. Parameters as :func:`simulate_to_folder`; ``started`` and ``wall0``:
    when the run started (default: now)."""
    started = started or utc_now()
    wall0 = time.perf_counter() if wall0 is None else wall0
    with RunFolder(Path(out), force=force) as folder:
        write_run(folder, loaded, outcome.result, outcome.metrics, started, wall0, command, mcap, provenance,
                  cols=outcome.columns)
        if before_commit is not None:
            before_commit(folder.tmp)
        return folder.commit()


def simulate_to_folder(loaded: LoadedScenario, out: Path | None = None, force: bool = False,
                       command: list[str] | None = None, mcap: bool | None = None,
                       provenance: dict[str, Any] | None = None,
                       before_commit: Callable[[Path], None] | None = None) -> RunOutcome:
    """Simulate ``loaded`` (:func:`simulate_run`) and write its run folder; the output location is
    checked first, so a folder that exists costs no simulation.

    Parameters
    ----------
    loaded
        The scenario to run.
    out
        The run folder (default :func:`default_run_dir`); an existing one is an error unless
        ``force``.
    force
        Replace an existing run folder.
    command
        The command line to record (default: this process's).
    mcap
        Write ``log.mcap``; None: as ``outputs.mcap`` of the scenario says.
    provenance
        More manifest entries (see :func:`write_run`).
    before_commit
        Called with the temporary folder once the logs are in it, before the folder is put in
        place (``simulate --plot`` writes the figures and report there), so an interrupted or
        failed call leaves no folder.
    """
    started = utc_now()
    wall0 = time.perf_counter()
    target = Path(out) if out is not None else default_run_dir(loaded)
    with RunFolder(target, force=force) as folder:
        outcome = simulate_run(loaded)
        write_run(folder, loaded, outcome.result, outcome.metrics, started, wall0, command, mcap, provenance,
                  cols=outcome.columns)
        if before_commit is not None:
            before_commit(folder.tmp)
        outcome.folder = folder.commit()
    return outcome


def _read_manifest(run_dir: Path) -> dict[str, Any]:
    try:
        data = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


_ORIGINAL_KEYS = ("scenario_file", "scenario_sha256", "overrides", "command", "eatrun_version", "started_utc")


def load_for_rerun(path: Path, overrides: list[str] | None = None) -> LoadedScenario:
    """The resolved scenario of an earlier run, to simulate it again, and where it came from.

    Parameters
    ----------
    path
        A ``log.mcap`` (its ``scenario.resolved.yaml`` attachment is replayed) or a run folder
        (its ``scenario.resolved.yaml``; if the folder has none, its ``log.mcap``).
    overrides
        ``--set KEY=VALUE`` overrides applied on top, as for a scenario file.

    Returns
    -------
    LoadedScenario
        The loaded scenario, with the provenance ``{"rerun_of": {"path", "kind",
        "scenario_sha256", "original", "embedded_inputs"}}`` (``loaded.provenance``) that the new
        run's manifest and log record; ``original`` is what the earlier run recorded of its own source (scenario file,
        overrides, command, version, input files), from its manifest or its log's metadata;
        ``embedded_inputs`` the files taken from the run's copies (its folder's ``inputs/`` or
        the log's attachments) instead of their paths, which are not read.

    Raises
    ------
    OutputError
        ``path`` is missing, or is neither an MCAP file nor a run folder with something to rerun.
    McapLogError
        The log cannot be read or has no embedded scenario.
    MissingPluginError
        The run used a component (plant, controller, path, method, perturbation) of a plugin
        that this process has not loaded: names the plugin (its file and SHA-256, or its
        entry point and distribution). A plugin loaded from a file whose SHA-256 differs from
        the recorded one is listed in ``rerun_of["plugins_changed"]``.
    ScenarioError
        The embedded scenario (with the overrides) is invalid.
    """
    from eatrun.io.mcap.reader import is_mcap_file, mcap_eatrun_metadata, mcap_inputs, mcap_scenario_text
    from eatrun.io.mcap.schemas import RESOLVED_ATTACHMENT
    from eatrun.util.inputs import folder_copies, scenario_sha256

    path = Path(path)
    original: dict[str, Any] = {}
    plugins: Any = None
    provided: dict[str, tuple[bytes, str | None]] = {}
    if path.is_dir():
        resolved = path / "scenario.resolved.yaml"
        if resolved.is_file():
            try:
                text = resolved.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise OutputError(f"{resolved}: cannot read: {exc}") from None
            source, kind = str(resolved), "run folder"
            m = _read_manifest(path)
            plugins = m.get("plugins")
            original = {k: m[k] for k in _ORIGINAL_KEYS if k in m}
            if "rerun_of" in m:
                original["rerun_of"] = m["rerun_of"]
            records = m.get("inputs") if isinstance(m.get("inputs"), list) else []
            try:
                provided = folder_copies(path, records)
            except ValueError as exc:
                raise OutputError(str(exc)) from None
            missing = [r for r in records if isinstance(r, dict) and r.get("path") not in provided]
            if missing and (path / "log.mcap").is_file():  # a copy removed from the folder: the log's
                provided = {**mcap_inputs(path / "log.mcap")[1], **provided}
            original["inputs"] = records
        elif (path / "log.mcap").is_file():
            path = path / "log.mcap"
        else:
            raise OutputError(f"{path}: neither scenario.resolved.yaml nor log.mcap in this folder; nothing to rerun")
    elif not path.exists():
        raise OutputError(f"{path}: no such file or folder")
    elif not (path.suffix == ".mcap" or is_mcap_file(path)):
        raise OutputError(f"{path}: --rerun takes a log.mcap or a run folder, and this is neither "
                          "(to run a scenario file, leave out --rerun)")
    if path.is_file():
        text = mcap_scenario_text(path)
        source, kind = f"{path}#{RESOLVED_ATTACHMENT}", "log.mcap"
        meta = mcap_eatrun_metadata(path)
        try:
            plugins = json.loads(meta["plugins"]) if "plugins" in meta else None
        except ValueError:
            plugins = None
        for key in _ORIGINAL_KEYS + ("rerun_of", "inputs"):
            if key in meta:
                try:
                    original[key] = json.loads(meta[key]) if key in ("overrides", "command", "rerun_of", "inputs") \
                        else meta[key]
                except ValueError:
                    original[key] = meta[key]
        provided = mcap_inputs(path)[1]
    changed = check_recorded(plugins, str(path))  # a plugin the run used and this process lacks: exit 2
    loaded = load_scenario_text(text, file=source, overrides=list(overrides or []), provided=provided)
    used = [{"key": f.key, "path": f.path, "sha256": f.sha256, "from": f.embedded}
            for _, f in sorted(loaded.inputs.items()) if f.embedded is not None]
    rerun_of = {"path": str(path), "kind": kind, "scenario_sha256": scenario_sha256(text, loaded.inputs),
                "original": original, **({"embedded_inputs": used} if used else {}),
                **({"plugins_changed": changed} if changed else {})}
    loaded.provenance["rerun_of"] = rerun_of
    return loaded


def load_run_input(path: Path, overrides: list[str] | None = None, rerun: bool = False) -> LoadedScenario:
    """What ``eatrun simulate PATH`` runs: a scenario file, or with ``rerun`` an earlier run.

    Parameters
    ----------
    path
        A scenario YAML file; with ``rerun``, a ``log.mcap`` or a run folder.
    overrides
        ``--set`` overrides.
    rerun
        Replay the resolved scenario of an earlier run (:func:`load_for_rerun`).

    Returns
    -------
    LoadedScenario
        The loaded scenario (for a rerun, with its ``provenance``).

    Raises
    ------
    ScenarioError
        An invalid scenario, or an MCAP log given without ``rerun``.
    """
    if rerun:
        return load_for_rerun(path, overrides)
    from eatrun.io.mcap.schemas import is_mcap_file

    if Path(path).is_file() and is_mcap_file(Path(path)):
        raise ScenarioError("this is an MCAP log, not a scenario", file=str(path),
                            allowed="a scenario YAML file; to replay the scenario stored in a log, add --rerun")
    return load_scenario(path, list(overrides or []))
