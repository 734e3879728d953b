"""One run's data as read back from its folder: the input of figures, tables and claims.

Reading only: nothing here simulates or plots, so claims and reports can load runs without
importing matplotlib.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from eatrun.errors import OutputError
from eatrun.io.output import read_csv


def load_columns(run_dir: Path) -> dict[str, np.ndarray]:
    """The run's time-series columns from ``timeseries.csv`` or, when absent, ``log.mcap``.

    Raises
    ------
    OutputError
        Neither file is there, or the CSV cannot be read (not UTF-8, ragged or non-numeric
        rows, no ``t`` column, no sample).
    McapLogError
        The MCAP log cannot be read.
    """
    csv = run_dir / "timeseries.csv"
    if csv.exists():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # numpy's "empty input file"
                columns = read_csv(csv)
        except (OSError, ValueError) as exc:  # UnicodeDecodeError is a ValueError
            raise OutputError(f"{csv}: cannot read: {exc}") from None
        if "t" not in columns or not len(columns["t"]):
            raise OutputError(f"{csv}: no samples (a header with 't' and at least one row are needed)")
        return columns
    if (run_dir / "log.mcap").exists():
        from eatrun.io.mcap.reader import read_mcap_columns

        return read_mcap_columns(run_dir / "log.mcap")
    raise OutputError(f"{run_dir}: neither timeseries.csv nor log.mcap")


def read_mapping(path: Path) -> dict[str, Any]:
    """A run folder's ``metrics.json`` or ``scenario.resolved.yaml`` (JSON or safe YAML), which
    must hold a mapping.

    Raises
    ------
    OutputError
        The file is missing, unreadable, not valid JSON/YAML or not a mapping.
    """
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f) if path.suffix == ".json" else yaml.safe_load(f)
    except FileNotFoundError:
        raise OutputError(f"{path}: missing; not a complete run folder") from None
    except (OSError, ValueError, yaml.YAMLError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise OutputError(f"{path}: cannot read: {reason}") from None
    if not isinstance(data, dict):
        raise OutputError(f"{path}: holds {type(data).__name__}, not a mapping")
    return data




@dataclass(frozen=True)
class RunData:
    """One run: its time-series columns, its metrics and its resolved scenario."""

    columns: dict[str, np.ndarray]
    metrics: dict[str, Any]
    scenario: dict[str, Any]

    def col(self, name: str) -> np.ndarray:
        try:
            return np.asarray(self.columns[name], dtype=float)
        except KeyError:
            raise KeyError(f"run {self.name!r} has no column {name!r} (has: {', '.join(self.columns)})") from None

    def has(self, *names: str) -> bool:
        return all(n in self.columns for n in names)

    @property
    def name(self) -> str:
        return str(self.scenario.get("name", "?"))

    @property
    def plant_type(self) -> str | None:
        return (self.scenario.get("plant") or {}).get("type")

    @property
    def path_type(self) -> str | None:
        return (self.scenario.get("path") or {}).get("type")


def load_run_data(run_dir: Path) -> RunData:
    """Read a run folder: its time series (``timeseries.csv``, else ``log.mcap``), ``metrics.json``
    and ``scenario.resolved.yaml``."""
    run_dir = Path(run_dir)
    columns = load_columns(run_dir)
    metrics = read_mapping(run_dir / "metrics.json")
    scenario = read_mapping(run_dir / "scenario.resolved.yaml")
    return RunData(columns=columns, metrics=metrics, scenario=scenario)


def load_runs(run_dirs: Iterable[Path]) -> dict[str, RunData]:
    """Load several run folders keyed by their ``tracking.method``; two runs of one method is an error."""
    runs: dict[str, RunData] = {}
    for d in run_dirs:
        run = load_run_data(d)
        method = str((run.scenario.get("tracking") or {}).get("method", Path(d).name))
        if method in runs:
            raise ValueError(f"{d}: a second run of method {method!r}; give one run per method")
        runs[method] = run
    return runs
