"""eatrun from Python: load a scenario, simulate it, compare methods, sweep, read runs back.

The same steps as the CLI, without files unless asked, for notebooks and scripts::

    import eatrun

    sc = eatrun.load_scenario("scenarios/pvtol_delayed.yaml", overrides={"tracking.method": "ndeat"})
    run = eatrun.simulate(sc)                 # no files written
    run.timeseries                            # pandas DataFrame, the columns of timeseries.csv
    run.metrics, run.status, run.scenario     # dict, str, the resolved Scenario
    run.save("runs/x")                        # the same run folder as `eatrun simulate`
    table = eatrun.compare(sc, methods=["tt", "ndeat", "sdeat"])  # DataFrame, a row per method
    rows = eatrun.sweeps(sc, grid={"perturbations.delta": [-0.2, 0, 0.2]})  # DataFrame, a row per run
    again = eatrun.read_run("runs/x")         # a run folder or a log.mcap, read back

Errors are the CLI's: :class:`~eatrun.errors.ScenarioError` (with ``file``, ``line``,
``col``, ``key`` and ``allowed``; overrides are reported as ``<--set>``) for a bad scenario,
:class:`~eatrun.errors.OutputError` for an unusable output location. A numerical failure is
not an error: ``run.status`` says how the run ended and ``run.metrics["t_event"]`` when.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from eatrun.analysis.metrics import compute_metrics
from eatrun.commands.compare import parse_methods
from eatrun.engine.simulate import SimulationResult
from eatrun.errors import EatrunError, OutputError, ScenarioError
from eatrun.io.output import RunFolder, utc_now
from eatrun.io.rundata import load_columns, read_mapping
from eatrun.io.runs import write_run
from eatrun.io.timeseries import columns
from eatrun.model.plugins import load_plugins
from eatrun.report.tables import table_rows
from eatrun.scenario.build import run as run_scenario
from eatrun.scenario.load import load_scenario as _load_file
from eatrun.scenario.load import load_scenario_text, with_overrides
from eatrun.scenario.sections import LoadedScenario, Scenario

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["load_scenario", "simulate", "compare", "sweep", "read_run", "Run", "LoadedScenario", "Scenario",
           "EatrunError", "ScenarioError", "OutputError"]

Overrides = Mapping[str, Any] | Sequence[str] | None
"""``{"tracking.k_sigma": 1e-3}`` (values as Python objects) or ``["tracking.k_sigma=1e-3"]``
(the CLI's ``--set`` texts)."""

Plugins = Sequence[str | Path] | None
"""Plugin ``.py`` files or module names (see :mod:`eatrun.model.plugins`)."""


def _override_texts(overrides: Overrides) -> list[str]:
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        out = []
        for key, value in overrides.items():
            text = yaml.safe_dump(value, default_flow_style=True, width=10**9).strip()
            if text.endswith("\n...") or text.endswith("..."):  # a plain scalar's document end marker
                text = text[: text.rfind("...")].strip()
            out.append(f"{key}={text}")
        return out
    if isinstance(overrides, str):
        raise TypeError("overrides: a mapping {key: value} or a list of 'key=value' texts, not one string")
    return [str(o) for o in overrides]


def load_scenario(source: str | Path | LoadedScenario, overrides: Overrides = None, *,
                  text: str | None = None, plugins: Plugins = None) -> LoadedScenario:
    """A validated scenario from a YAML file (or ``text=``), with overrides applied.

    Parameters
    ----------
    source
        The scenario file; with ``text``, the name its errors are reported under. A
        :class:`LoadedScenario` gets the overrides laid over its own.
    overrides
        ``{"tracking.method": "ndeat"}`` or ``["tracking.method=ndeat"]``, applied as
        ``--set`` is (the values must be valid for their keys).
    text
        The scenario's YAML text, instead of reading ``source``.
    plugins
        Plugins to load first (``.py`` files or module names, as ``eatrun --plugin``); installed
        plugins (entry points ``eatrun.plugins``) load by themselves. Loaded plugins stay loaded.

    Raises
    ------
    ScenarioError
        Invalid YAML, unknown key, wrong type or value, infeasible path: with the file, line,
        column and key.
    """
    load_plugins(plugins)
    sets = _override_texts(overrides)
    if isinstance(source, LoadedScenario):
        return with_overrides(source, sets) if sets else source
    if text is not None:
        return load_scenario_text(text, str(source), sets)
    return _load_file(source, sets)


@dataclass
class Run:
    """One simulated (or read back) run.

    Attributes
    ----------
    metrics
        The metrics of ``metrics.json`` (README's metrics table; units there).
    columns
        The time series, name -> array (the columns of ``timeseries.csv``).
    loaded
        The scenario it ran, with its source (None for a run read back from a log without it).
    result
        The simulation result (None for a run read back from files).
    folder
        Where it was saved or read from, if anywhere.
    """

    metrics: dict[str, Any]
    columns: dict[str, np.ndarray]
    loaded: LoadedScenario | None = None
    result: SimulationResult | None = None
    folder: Path | None = None
    _frame: Any = field(default=None, repr=False)

    @property
    def status(self) -> str:
        """``completed``, ``diverged``, ``solver_failed`` or ``projection_undefined``."""
        return str(self.metrics["status"])

    @property
    def scenario(self) -> Scenario | None:
        """The resolved scenario (every default filled in)."""
        return self.loaded.scenario if self.loaded is not None else None

    @property
    def timeseries(self) -> pd.DataFrame:
        """The time series as a pandas DataFrame, one row per output sample."""
        if self._frame is None:
            import pandas as pd

            self._frame = pd.DataFrame({k: np.asarray(v) for k, v in self.columns.items()})
        return self._frame

    def save(self, out: str | Path, *, force: bool = False, mcap: bool | None = None) -> Path:
        """Write the run folder ``eatrun simulate --out OUT`` writes (CSV, MCAP, metrics,
        resolved scenario, manifest), atomically; returns its path.

        Raises
        ------
        OutputError
            ``out`` exists (without ``force``) or cannot be written.
        EatrunError
            The run was read back from files (it has no simulation result to log).
        """
        if self.result is None or self.loaded is None:
            raise EatrunError("this run was read back from files; copy its folder instead of saving it")
        started, wall0 = utc_now(), time.perf_counter()
        with RunFolder(Path(out), force=force) as folder:
            write_run(folder, self.loaded, self.result, self.metrics, started, wall0, None, mcap,
                      {"api": "eatrun.api.Run.save"})
            self.folder = folder.commit()
        return self.folder


def _as_loaded(scenario: str | Path | LoadedScenario, overrides: Overrides, plugins: Plugins = None) -> LoadedScenario:
    return load_scenario(scenario, overrides, plugins=plugins)


def simulate(scenario: str | Path | LoadedScenario, overrides: Overrides = None, *,
             plugins: Plugins = None) -> Run:
    """Simulate one scenario; no file is written (see :meth:`Run.save`).

    Parameters
    ----------
    scenario
        A :class:`LoadedScenario` (:func:`load_scenario`) or a scenario file.
    overrides
        Laid over the scenario first, as :func:`load_scenario` does.
    plugins
        Plugins to load first, as :func:`load_scenario`.
    """
    loaded = _as_loaded(scenario, overrides, plugins)
    res = run_scenario(loaded.scenario)
    metrics = compute_metrics(res, loaded.scenario.metrics.tolerance)
    return Run(metrics=metrics, columns=columns(res), loaded=loaded, result=res)


def compare(scenario: str | Path | LoadedScenario, methods: Sequence[str] = ("tt", "ndeat", "sdeat"),
            overrides: Overrides = None, *, plugins: Plugins = None) -> pd.DataFrame:
    """Run the scenario under each method; a DataFrame with one row per method, in the order
    given, with the columns of ``comparison.csv``. ``table.attrs["runs"]`` holds each
    method's :class:`Run`. ``plugins``: as :func:`load_scenario`."""
    import pandas as pd

    loaded = _as_loaded(scenario, overrides, plugins)
    names = parse_methods(",".join(methods))
    variants = {m: with_overrides(loaded, [f"tracking.method={m}"]) for m in names}  # all valid first
    runs = {m: simulate(v) for m, v in variants.items()}
    head, rows = table_rows({m: r.metrics for m, r in runs.items()})
    table = pd.DataFrame(rows, columns=head)
    table.attrs["runs"] = runs
    return table


def _grid_text(key: str, values: Any) -> str:
    if isinstance(values, str):
        return f"{key}={values}"  # the CLI's forms: a:b:n or v1,v2
    items = [yaml.safe_dump(v, default_flow_style=True, width=10**9).strip().removesuffix("...").strip()
             for v in values]
    return f"{key}=" + ",".join(items)


def sweep(scenario: str | Path | LoadedScenario, grid: Mapping[str, Any] | None = None, *,
          draws: Mapping[str, str] | None = None, monte_carlo: int | None = None, seed: int | None = None,
          methods: Sequence[str] | None = None, overrides: Overrides = None, out: str | Path | None = None,
          force: bool = False, scheme: str = "dp5", figures: bool = False, plugins: Plugins = None) -> pd.DataFrame:
    """Run a sweep (as ``eatrun sweep``) and return its rows, one per run.

    Parameters
    ----------
    grid
        Key -> values (a list, or the CLI's ``"a:b:n"`` / ``"v1,v2"`` text); several keys give
        the Cartesian product.
    draws, monte_carlo, seed
        Key -> ``"uniform(a,b)"``, ``"normal(mu,sigma)"`` or ``"choice(v1,...)"``, ``monte_carlo``
        points drawn with ``seed`` (default 0).
    methods
        Tracking methods (default: the scenario's own).
    out
        Keep the sweep folder there (``sweep.parquet``, ``sweep.csv``, ``summary.md``,
        ``manifest.json``; figures with ``figures=True``); default: a temporary folder,
        removed afterwards.
    scheme
        ``dp5`` or ``rk4`` (see the README's sweeps section).
    plugins
        Plugins to load first, as :func:`load_scenario`; the sweep's worker processes load them too.
    """
    import pandas as pd

    from eatrun.sweeps.execute import run_sweep
    from eatrun.sweeps.spec import make_spec

    loaded = _as_loaded(scenario, overrides, plugins)
    names = parse_methods(",".join(methods)) if methods else [loaded.scenario.tracking.method]
    spec = make_spec(names, [_grid_text(k, v) for k, v in (grid or {}).items()],
                     [f"{k}={v}" for k, v in (draws or {}).items()], monte_carlo, seed)
    formats: tuple[str, ...] = ("png",) if figures else ()
    if out is not None:
        outcome = run_sweep(loaded, spec, Path(out), force=force, scheme=scheme, formats=formats)
        return pd.read_parquet(Path(outcome.folder) / "sweep.parquet")
    with tempfile.TemporaryDirectory(prefix="eatrun-sweep-") as tmp:
        outcome = run_sweep(loaded, spec, Path(tmp) / "sweep", scheme=scheme, formats=formats)
        return pd.read_parquet(Path(outcome.folder) / "sweep.parquet")


def read_run(path: str | Path, *, plugins: Plugins = None) -> Run:
    """A run back from its folder (``timeseries.csv``, else ``log.mcap``) or from a
    ``log.mcap`` alone (its metrics and resolved scenario are in the log).

    Raises
    ------
    OutputError
        Not a run folder or a readable log.

    ``plugins``: those the run's scenario needs, as :func:`load_scenario`.
    """
    load_plugins(plugins)
    from eatrun.io.mcap.reader import is_mcap_file, iter_mcap_json, mcap_inputs, mcap_scenario_text, read_mcap_columns
    from eatrun.util.inputs import folder_copies

    path = Path(path)
    if path.is_file() and is_mcap_file(path):
        cols = read_mcap_columns(path)
        metrics: dict[str, Any] = {}
        for _, _, msg in iter_mcap_json(path, ["/metrics"]):
            metrics = msg
        # the files the run read: its embedded copies, not their paths
        loaded = load_scenario_text(mcap_scenario_text(path), str(path), [], provided=mcap_inputs(path)[1])
        return Run(metrics=metrics, columns=cols, loaded=loaded, folder=path)
    if not path.is_dir():
        raise OutputError(f"{path}: neither a run folder nor a log.mcap")
    cols = load_columns(path)
    metrics = read_mapping(path / "metrics.json")
    manifest = read_mapping(path / "manifest.json") if (path / "manifest.json").is_file() else {}
    try:
        copies = folder_copies(path, manifest.get("inputs"))
    except ValueError as exc:
        raise OutputError(str(exc)) from None
    loaded = load_scenario_text((path / "scenario.resolved.yaml").read_text(encoding="utf-8"),
                                str(path / "scenario.resolved.yaml"), [], provided=copies)
    return Run(metrics=metrics, columns=cols, loaded=loaded, folder=path)
