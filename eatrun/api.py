"""eatrun from Python: load a scenario, simulate it, compare methods, sweep, read runs back.

The same steps as the CLI, without files unless asked, for notebooks and scripts::

    import eatrun

    sc = eatrun.load_scenario("scenarios/pvtol_delayed.yaml", overrides={"tracking.method": "ndeat"})
    run = eatrun.simulate(sc)                 # no files written
    run.timeseries                            # pandas DataFrame, the columns of timeseries.csv
    run.metrics, run.status, run.scenario     # dict, str, the resolved Scenario
    run.save("runs/x")                        # the same run folder as `eatrun simulate`
    table = eatrun.compare(sc, methods=["tt", "ndeat", "sdeat"])  # DataFrame, a row per method
    rows = eatrun.sweep(sc, grid={"perturbations.delta": [-0.2, 0, 0.2]})  # DataFrame, a row per run
    again = eatrun.read_run("runs/x")         # a run folder or a log.mcap, read back

The command line is a thin layer on these functions (``eatrun simulate`` is :func:`simulate` with
``out``, ``--rerun`` is ``load_scenario(..., rerun=True)``, ``eatrun compare`` is :func:`compare`
with ``out``, ``eatrun sweep`` is :func:`run_sweep`), so a folder written here is the folder the
CLI writes.

Errors are the CLI's: :class:`~eatrun.errors.ScenarioError` (with ``file``, ``line``,
``col``, ``key`` and ``allowed``; overrides are reported as ``<--set>``) for a bad scenario,
:class:`~eatrun.errors.OutputError` for an unusable output location. A numerical failure is
not an error: ``run.status`` says how the run ended and ``run.metrics["t_event"]`` when.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from eatrun.commands.compare import compare as _compare_to_folder
from eatrun.commands.compare import default_compare_dir, method_variants, parse_methods
from eatrun.engine.simulate import SimulationResult
from eatrun.errors import EatrunError, OutputError, ScenarioError
from eatrun.io.output import utc_stamp
from eatrun.io.rundata import load_columns, read_mapping
from eatrun.io.runs import RunOutcome, default_run_dir, load_run_input, save_run, simulate_run, simulate_to_folder
from eatrun.model.plugins import load_plugins
from eatrun.model.provenance import check_recorded
from eatrun.report.tables import table_rows
from eatrun.scenario.load import load_scenario_text, with_overrides
from eatrun.scenario.sections import LoadedScenario, Scenario

if TYPE_CHECKING:
    import pandas as pd

    from eatrun.sweeps.execute import SweepOutcome
    from eatrun.sweeps.spec import SweepSpec

__all__ = ["load_scenario", "simulate", "compare", "sweep", "read_run", "Run", "LoadedScenario", "Scenario",
           "EatrunError", "ScenarioError", "OutputError"]

Record = Mapping[str, Any] | None
"""More entries for each written ``manifest.json`` (and the log's metadata); None: ``{"api": "eatrun.api.<function>"}``
(the CLI passes ``{}``: its folders record the command line instead)."""

Figures = Sequence[str] | bool
"""Figure formats (``("png", "svg")``), True for PNG and SVG, False or ``()`` for none."""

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
            # (mappings in their order: perturbations.custom applies its entries in the order given)
            text = yaml.safe_dump(value, default_flow_style=True, width=10**9, sort_keys=False).strip()
            if text.endswith("\n...") or text.endswith("..."):  # a plain scalar's document end marker
                text = text[: text.rfind("...")].strip()
            out.append(f"{key}={text}")
        return out
    if isinstance(overrides, str):
        raise TypeError("overrides: a mapping {key: value} or a list of 'key=value' texts, not one string")
    return [str(o) for o in overrides]


def load_scenario(source: str | Path | LoadedScenario, overrides: Overrides = None, *,
                  text: str | None = None, plugins: Plugins = None, rerun: bool = False) -> LoadedScenario:
    """A validated scenario from a YAML file (or ``text=``), with overrides applied.

    Parameters
    ----------
    source
        The scenario file; with ``text``, the name its errors are reported under; with
        ``rerun``, an earlier run (a ``log.mcap`` or a run folder). A :class:`LoadedScenario`
        gets the overrides laid over its own.
    overrides
        ``{"tracking.method": "ndeat"}`` or ``["tracking.method=ndeat"]``, applied as
        ``--set`` is (the values must be valid for their keys).
    text
        The scenario's YAML text, instead of reading ``source``.
    plugins
        Plugins to load first (``.py`` files or module names, as ``eatrun --plugin``); installed
        plugins (entry points ``eatrun.plugins``) load by themselves. Loaded plugins stay loaded.
    rerun
        Replay the resolved scenario an earlier run stored (``eatrun simulate --rerun``), every
        file it read from the run's own copies; ``loaded.provenance["rerun_of"]`` says what was
        replayed, and a run of it records that.

    Raises
    ------
    ScenarioError
        Invalid YAML, unknown key, wrong type or value, infeasible path: with the file, line,
        column and key.
    OutputError
        ``rerun`` of something that is neither a log nor a run folder.
    """
    load_plugins(plugins)
    sets = _override_texts(overrides)
    if isinstance(source, LoadedScenario):
        return with_overrides(source, sets) if sets else source
    if text is not None:
        return load_scenario_text(text, str(source), sets)
    return load_run_input(Path(source), sets, rerun=rerun)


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

    def save(self, out: str | Path, *, force: bool = False, mcap: bool | None = None, figures: Figures = False,
             record: Record = None) -> Path:
        """Write the run folder ``eatrun simulate --out OUT`` writes (CSV, MCAP, metrics,
        resolved scenario, manifest; with ``figures``, also ``figures/`` and ``report.md`` as
        ``--plot``), atomically; returns its path.

        Raises
        ------
        OutputError
            ``out`` exists (without ``force``) or cannot be written.
        EatrunError
            The run was read back from files (it has no simulation result to log).
        """
        if self.result is None or self.loaded is None:
            raise EatrunError("this run was read back from files; copy its folder instead of saving it")
        outcome = RunOutcome(None, self.result, self.metrics, self.columns)
        self.folder = save_run(outcome, self.loaded, Path(out), force=force, mcap=mcap,
                               provenance=_record(record, "Run.save"), before_commit=_report_writer(figures))
        return self.folder


def default_out(loaded: LoadedScenario, command: str) -> Path:
    """Where the CLI writes without ``--out``: ``results/runs/<name>/<method>-<UTC>`` for
    ``simulate``, ``.../compare-<UTC>`` for ``compare`` and ``.../sweep-<UTC>`` for ``sweep``."""
    if command == "simulate":
        return default_run_dir(loaded)
    if command == "compare":
        return default_compare_dir(loaded)
    return Path("results") / "runs" / loaded.scenario.name / f"{command}-{utc_stamp()}"


def _record(record: Record, function: str) -> dict[str, Any]:
    return {"api": f"eatrun.api.{function}"} if record is None else dict(record)


def _formats(figures: Figures) -> tuple[str, ...]:
    if figures is True:
        return ("png", "svg")
    return tuple(figures or ())


def _report_writer(figures: Figures) -> Callable[[Path], None] | None:
    """What ``simulate --plot`` writes into the run folder before it is put in place: the run's
    figures and report (``figures/``, ``report.md``, ``comparison.*``), as ``eatrun report``."""
    formats = _formats(figures)
    if not formats:
        return None

    def write(folder: Path) -> None:
        from eatrun.report.tables import write_report

        write_report(folder, formats=formats, figures=True, jobs=2)

    return write


def _as_loaded(scenario: str | Path | LoadedScenario, overrides: Overrides, plugins: Plugins = None) -> LoadedScenario:
    return load_scenario(scenario, overrides, plugins=plugins)


def _run(loaded: LoadedScenario, outcome: RunOutcome) -> Run:
    assert outcome.columns is not None
    return Run(metrics=outcome.metrics, columns=outcome.columns, loaded=loaded, result=outcome.result,
               folder=outcome.folder)


def simulate(scenario: str | Path | LoadedScenario, overrides: Overrides = None, *, plugins: Plugins = None,
             out: str | Path | None = None, force: bool = False, mcap: bool | None = None, figures: Figures = False,
             record: Record = None) -> Run:
    """Simulate one scenario; no file is written unless ``out`` is given (or :meth:`Run.save`).

    Parameters
    ----------
    scenario
        A :class:`LoadedScenario` (:func:`load_scenario`) or a scenario file.
    overrides
        Laid over the scenario first, as :func:`load_scenario` does.
    plugins
        Plugins to load first, as :func:`load_scenario`.
    out
        Also write the run folder there (``eatrun simulate --out``); the location is checked
        before the run (an existing folder without ``force`` costs no simulation).
    force, mcap, figures, record
        As :meth:`Run.save`.
    """
    loaded = _as_loaded(scenario, overrides, plugins)
    if out is None:
        return _run(loaded, simulate_run(loaded))
    outcome = simulate_to_folder(loaded, Path(out), force=force, mcap=mcap, provenance=_record(record, "simulate"),
                                 before_commit=_report_writer(figures))
    return _run(loaded, outcome)


def compare(scenario: str | Path | LoadedScenario, methods: Sequence[str] = ("tt", "ndeat", "sdeat"),
            overrides: Overrides = None, *, plugins: Plugins = None, out: str | Path | None = None,
            force: bool = False, jobs: int = 0, mcap: bool | None = None, figures: Figures = True,
            progress: bool = False, record: Record = None) -> pd.DataFrame:
    """Run the scenario under each method; a DataFrame with one row per method, in the order
    given, with the columns of ``comparison.csv``. ``table.attrs["runs"]`` holds each
    method's :class:`Run`. ``plugins``: as :func:`load_scenario`.

    Without ``out`` the runs are simulated here, one after the other, and nothing is written.
    With ``out`` the comparison folder of ``eatrun compare --out`` is written (the methods in
    ``jobs`` processes, 0: up to 2; ``figures``: the figure formats, as ``--format``; ``mcap``,
    ``force``, ``progress`` as the CLI's options); ``table.attrs["folder"]`` is its path and
    the runs are read back from it.
    """
    import pandas as pd

    loaded = _as_loaded(scenario, overrides, plugins)
    names = parse_methods(",".join(methods))
    if out is None:
        runs = {m: _run(v, simulate_run(v)) for m, v in method_variants(loaded, names).items()}  # all valid first
        folder = None
    else:
        formats = _formats(figures)
        outcome = _compare_to_folder(loaded, names, Path(out), force=force, jobs=jobs, mcap=mcap,
                                     formats=formats or ("png",), figures=bool(formats), progress=progress,
                                     provenance=_record(record, "compare"))
        folder = outcome.folder
        runs = {m: read_run(folder / m) for m in names}
    head, rows = table_rows({m: r.metrics for m, r in runs.items()})
    table = pd.DataFrame(rows, columns=head)
    table.attrs["runs"] = runs
    if folder is not None:
        table.attrs["folder"] = folder
    return table


def _grid_text(key: str, values: Any) -> str:
    if isinstance(values, str):
        return f"{key}={values}"  # the CLI's forms: a:b:n or v1,v2
    items = [yaml.safe_dump(v, default_flow_style=True, width=10**9, sort_keys=False)
             .strip().removesuffix("...").strip() for v in values]
    return f"{key}=" + ",".join(items)


def _option_texts(given: Mapping[str, Any] | Sequence[str] | None, text: Callable[[str, Any], str]) -> list[str]:
    """``--grid`` / ``--draw`` texts from a mapping (key -> values) or from the texts themselves."""
    if given is None:
        return []
    if isinstance(given, Mapping):
        return [text(k, v) for k, v in given.items()]
    if isinstance(given, str):
        raise TypeError("a mapping {key: values} or a list of 'KEY=...' texts, not one string")
    return [str(g) for g in given]


def sweep_spec(methods: Sequence[str], grid: Mapping[str, Any] | Sequence[str] | None = None,
               draws: Mapping[str, str] | Sequence[str] | None = None, monte_carlo: int | None = None,
               seed: int | None = None, metrics: Sequence[str] = ()) -> SweepSpec:
    """The sweep's options (methods, grid, draws, seed, the metrics its summary shows), checked.

    ``grid``: key -> values (a list, or the CLI's ``"a:b:n"`` / ``"v1,v2"`` text), or the
    ``--grid`` texts themselves; ``draws``: key -> ``"uniform(a,b)"``, ... or the ``--draw`` texts.

    Raises
    ------
    ScenarioError
        A malformed option, an unknown method or metric (``<--grid>``, ``<--methods>``, ...).
    """
    from eatrun.sweeps.spec import make_spec

    return make_spec(parse_methods(",".join(methods)), _option_texts(grid, _grid_text),
                     _option_texts(draws, lambda k, v: f"{k}={v}"), monte_carlo, seed, list(metrics))


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during :func:`run_sweep`; ``folder``: the sweep folder, whose finished
    rows are kept in ``folder/.partial`` (``resume=True`` continues)."""

    def __init__(self, folder: Path) -> None:
        super().__init__(str(folder))
        self.folder = folder


def run_sweep(scenario: str | Path | LoadedScenario, spec: SweepSpec, out: str | Path | None = None, *,
              overrides: Overrides = None, plugins: Plugins = None, resume: bool = False, force: bool = False,
              keep_logs: bool = False, scheduler: str | None = None, jobs: int = 0, block: int = 512,
              scheme: str = "dp5", figures: Figures = True, progress: Any = None, figure_process: bool = False,
              ) -> SweepOutcome:
    """Run a sweep into its folder (``eatrun sweep``) and return its outcome (the folder, counts
    by status and engine, wall time), without reading its rows back (for sweeps of any size).

    Parameters
    ----------
    scenario, overrides, plugins
        As :func:`load_scenario`.
    spec
        The options, :func:`sweep_spec`.
    out
        The sweep folder (default ``results/runs/<name>/sweep-<UTC>``).
    resume, force, keep_logs, scheduler, jobs, block, scheme
        As the CLI's options (README's sweeps section).
    figures
        Figure formats (as :data:`Figures`).
    progress
        A callback ``(done, total, note)`` (:func:`eatrun.sweeps.execute.progress_printer`), or None.
    figure_process
        Draw the figures of a large sweep in a process started at the outset (before the
        scenario is loaded, so its imports overlap); a script doing so needs an
        ``if __name__ == "__main__":`` guard.

    Raises
    ------
    SweepInterrupted
        On Ctrl-C or SIGTERM, with the folder that keeps the finished rows.
    """
    from eatrun.report.sweep import Painter
    from eatrun.sweeps.execute import run_sweep as _run
    from eatrun.sweeps.spec import PAINTER_RUNS

    painter: Painter | bool = False
    target = Path(out) if out is not None else None
    try:
        if figure_process:
            painter = Painter() if spec.n_runs >= PAINTER_RUNS and not resume else True
        loaded = _as_loaded(scenario, overrides, plugins)
        if target is None:
            target = default_out(loaded, "sweep")
        formats = _formats(figures)
        return _run(loaded, spec, target, resume=resume, force=force, keep_logs=keep_logs, scheduler=scheduler,
                    jobs=jobs, block=block, progress=progress, formats=formats, scheme=scheme,
                    figure_process=painter)
    except KeyboardInterrupt:
        raise SweepInterrupted(target if target is not None else Path(".")) from None
    finally:
        if isinstance(painter, Painter):  # idempotent; run_sweep has closed it unless it failed early
            painter.close(cancel=True)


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

    For the other options of ``eatrun sweep`` (resume, a Dask scheduler, ...) and sweeps too
    large to hold as a DataFrame: :func:`run_sweep`.
    """
    import pandas as pd

    loaded = _as_loaded(scenario, overrides, plugins)
    spec = sweep_spec(methods or [loaded.scenario.tracking.method], grid, draws, monte_carlo, seed)
    formats: tuple[str, ...] = ("png",) if figures else ()
    if out is not None:
        outcome = run_sweep(loaded, spec, out, force=force, scheme=scheme, figures=formats)
        return pd.read_parquet(Path(outcome.folder) / "sweep.parquet")
    with tempfile.TemporaryDirectory(prefix="eatrun-sweep-") as tmp:
        outcome = run_sweep(loaded, spec, Path(tmp) / "sweep", scheme=scheme, figures=formats)
        return pd.read_parquet(Path(outcome.folder) / "sweep.parquet")


def _json_or_none(text: str | None) -> Any:
    try:
        return json.loads(text) if text is not None else None
    except ValueError:
        return None


def read_run(path: str | Path, *, plugins: Plugins = None) -> Run:
    """A run back from its folder (``timeseries.csv``, else ``log.mcap``) or from a
    ``log.mcap`` alone (its metrics and resolved scenario are in the log).

    Raises
    ------
    OutputError
        Not a run folder or a readable log.
    MissingPluginError
        The run used a plugin's component and that plugin is not loaded (it is named).

    ``plugins``: those the run's scenario needs, as :func:`load_scenario`.
    """
    load_plugins(plugins)
    from eatrun.io.mcap.reader import (is_mcap_file, iter_mcap_json, mcap_eatrun_metadata, mcap_inputs,
                                       mcap_scenario_text, read_mcap_columns)
    from eatrun.util.inputs import folder_copies

    path = Path(path)
    if path.is_file() and is_mcap_file(path):
        cols = read_mcap_columns(path)
        metrics: dict[str, Any] = {}
        for _, _, msg in iter_mcap_json(path, ["/metrics"]):
            metrics = msg
        meta = mcap_eatrun_metadata(path)
        check_recorded(_json_or_none(meta.get("plugins")), str(path))
        # the files the run read: its embedded copies, not their paths
        loaded = load_scenario_text(mcap_scenario_text(path), str(path), [], provided=mcap_inputs(path)[1])
        return Run(metrics=metrics, columns=cols, loaded=loaded, folder=path)
    if not path.is_dir():
        raise OutputError(f"{path}: neither a run folder nor a log.mcap")
    cols = load_columns(path)
    metrics = read_mapping(path / "metrics.json")
    manifest = read_mapping(path / "manifest.json") if (path / "manifest.json").is_file() else {}
    check_recorded(manifest.get("plugins"), str(path))
    try:
        copies = folder_copies(path, manifest.get("inputs"))
    except ValueError as exc:
        raise OutputError(str(exc)) from None
    loaded = load_scenario_text((path / "scenario.resolved.yaml").read_text(encoding="utf-8"),
                                str(path / "scenario.resolved.yaml"), [], provided=copies)
    return Run(metrics=metrics, columns=cols, loaded=loaded, folder=path)
