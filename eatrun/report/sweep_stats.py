"""Exact statistics of a finished sweep, read back from ``sweep.parquet`` one column at a time.

Nothing here holds a row: each statistic reads the columns it needs (a float column is 8 bytes
per run, a text column its dictionary codes, 4 bytes per run), so the summary and the figures
of a 1,000,000-run sweep need tens of MiB, not the table. Counts, medians and percentiles are
exact (numpy's, over every run); an ECDF curve is drawn through at most
:data:`ECDF_POINTS` exact order statistics of its values (:func:`ecdf_points`).

"Success" is a run that completed and settled (``settled``: its error stays below
``metrics.tolerance`` over at least the last ``metrics.hold_time`` s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.report.sweep_tradeoff import CLOUD_POINTS, Cloud, CloudSampler

ECDF_POINTS = 2000
"""Most order statistics an ECDF curve of the Monte Carlo figure is drawn through (evenly
spaced, first and last included): consecutive drawn points are at most ceil((N - 1) / 1999)
runs apart (6 of 10,000: 0.06 % of the fraction axis), every drawn point is on the exact
curve, and a figure of any number of runs draws in a fraction of a second (the table has every
value)."""


def ecdf_points(values: np.ndarray, n_runs: int, most: int = ECDF_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """The empirical CDF of ``values`` over ``n_runs`` runs (a curve that stops below 1 has runs
    without a value) as step points (x sorted, y = rank / n_runs), thinned to at most ``most``
    evenly spaced order statistics, the first and the last included."""
    v = np.sort(values)
    y = np.arange(1, v.size + 1) / max(n_runs, 1)
    if v.size > most:
        keep = np.unique(np.linspace(0, v.size - 1, most).round().astype(np.int64))
        v, y = v[keep], y[keep]
    return v, y


class Columns:
    """Columns of a parquet table, read whole, one at a time.

    Parameters
    ----------
    path
        The table (``sweep.parquet``).
    """

    def __init__(self, path: Path) -> None:
        import pyarrow.parquet as pq

        self.path = Path(path)
        self.file = pq.ParquetFile(self.path)
        self.schema = self.file.schema_arrow
        self.names = list(self.schema.names)
        self.n = self.file.metadata.num_rows

    def __contains__(self, name: str) -> bool:
        return name in self.names

    def _read(self, name: str, dictionary: bool = False) -> Any:
        import pyarrow.parquet as pq

        return pq.read_table(self.path, columns=[name], read_dictionary=[name] if dictionary else None)

    def floats(self, name: str) -> np.ndarray:
        """A numeric column as float64 (null as NaN)."""
        col = self._read(name)[name]
        return np.asarray(col.to_numpy(zero_copy_only=False), dtype=float) if col.null_count == 0 else \
            np.asarray(col.fill_null(math.nan).to_numpy(zero_copy_only=False), dtype=float)

    def bools(self, name: str) -> np.ndarray:
        """A boolean column as a numpy bool array (null as False); all False if there is no such column."""
        if name not in self.names:
            return np.zeros(self.n, dtype=bool)
        col = self._read(name)[name]
        return np.asarray(col.fill_null(False).to_numpy(zero_copy_only=False), dtype=bool)

    def codes(self, name: str) -> tuple[np.ndarray, list[Any]]:
        """A column as (codes, labels): labels[codes[i]] is row i's value. Text columns in the
        order of their first row, other columns sorted (numbers, booleans)."""
        import pyarrow as pa

        t = self.schema.field(name).type
        if pa.types.is_string(t) or pa.types.is_large_string(t):
            col = self._read(name, dictionary=True).unify_dictionaries()[name]
            if col.num_chunks == 0:
                return np.zeros(0, dtype=np.int64), []
            labels = col.chunks[0].dictionary.to_pylist()
            codes = np.concatenate([c.indices.fill_null(len(labels)).to_numpy(zero_copy_only=False)
                                    for c in col.chunks]).astype(np.int64)
            if col.null_count:
                labels = [*labels, None]
            present, first = np.unique(codes, return_index=True)
            order = present[np.argsort(first)]
            remap = np.full(len(labels), -1, dtype=np.int64)
            remap[order] = np.arange(order.size)
            return remap[codes], [labels[i] for i in order]
        values = self._read(name)[name].to_numpy(zero_copy_only=False)
        labels_arr, codes = np.unique(values, return_inverse=True)
        return codes.astype(np.int64), labels_arr.tolist()

    def value(self, name: str, row: int) -> Any:
        """Row ``row``'s value of a column (reads only the row group holding it)."""
        md = self.file.metadata
        start = 0
        for g in range(md.num_row_groups):
            k = md.row_group(g).num_rows
            if row < start + k:
                return self.file.read_row_group(g, columns=[name])[name][row - start].as_py()
            start += k
        raise IndexError(row)


def _segments(group: np.ndarray, n_groups: int) -> tuple[np.ndarray, np.ndarray]:
    """(order, bounds): rows of group g are order[bounds[g]:bounds[g + 1]], in row order."""
    order = np.argsort(group, kind="stable")
    bounds = np.searchsorted(group[order], np.arange(n_groups + 1))
    return order, bounds


def grouped(group: np.ndarray, n_groups: int, values: np.ndarray, fn: Callable[[np.ndarray], float],
            where: np.ndarray | None = None) -> list[float]:
    """``fn`` of the non-NaN ``values`` of each group (rows with ``where`` only); NaN for a group
    with none."""
    keep = ~np.isnan(values) if where is None else (~np.isnan(values) & where)
    g = np.where(keep, group, n_groups)
    order, bounds = _segments(g, n_groups + 1)
    out = []
    for k in range(n_groups):
        seg = values[order[bounds[k]:bounds[k + 1]]]
        out.append(float(fn(seg)) if seg.size else math.nan)
    return out


def _median(v: np.ndarray) -> float:
    return float(np.median(v))


@dataclass
class MethodRow:
    method: str
    runs: int
    completed: int
    converged: int
    success_rate: float
    conv_median: float
    conv_p95: float
    sat_median: float
    sat_max: float
    iae_median: float
    min_y: float
    chosen: dict[str, tuple[float, float]] = field(default_factory=dict)
    """``--metric`` name -> (median, 95th percentile) over the runs that have it (convergence_time:
    the successful runs; a true/false metric such as ``settled``: (share true, NaN))."""


@dataclass
class AxisStats:
    """Per value of one ``--grid`` key (sorted) and method: runs, success rate, and the medians
    drawn in its figure."""

    key: str
    values: list[Any]
    runs: list[list[int]]
    """[value][method]"""
    panels: dict[str, list[list[float]]] = field(default_factory=dict)
    """metric (``success``, ``convergence_time``, ...) -> [method][value]"""
    positions: list[float] | None = None
    """Numeric positions of the values on a figure's axis, when the values are not numbers
    themselves but lists of numbers of which one component varies (that component)."""
    label: str | None = None
    """The axis label when it is not the key (``perturbations.saturation.limits.T_d[1]``)."""


@dataclass
class HeatStats:
    """A two-key grid: per method, a metric over the (first key, second key) values."""

    keys: tuple[str, str]
    values: tuple[list[Any], list[Any]]
    maps: dict[str, list[list[list[float]]]] = field(default_factory=dict)
    """metric -> [method][first value][second value]"""


@dataclass
class SweepStats:
    n: int
    methods: list[str]
    method_rows: list[MethodRow]
    engines: dict[str, int]
    status_counts: dict[str, int]
    incomplete: int
    first_incomplete: tuple[int, str] | None
    axes: list[AxisStats]
    ecdfs: dict[str, dict[str, tuple[np.ndarray, np.ndarray, int]]]
    """metric -> method -> (x, y, runs) of its thinned ECDF (Monte Carlo sweeps)."""
    heat: HeatStats | None = None
    chosen: tuple[str, ...] = ()
    """The ``--metric`` names (empty: the default set)."""
    tradeoff: dict[str, Cloud] | None = None
    """Method -> its runs drawn in the trade-off figure (a bounded sample; None: the table has no
    path and schedule metrics)."""


GRID_METRICS = ("success", "convergence_time", "saturation_time", "iae")
MC_METRICS = ("convergence_time", "iae", "max_error", "min_y", "saturation_time")


def _counts(codes: np.ndarray, labels: list[Any]) -> dict[str, int]:
    c = np.bincount(codes, minlength=len(labels))
    return {str(labels[i]): int(c[i]) for i in range(len(labels))}


def _metric(cols: Columns, name: str) -> np.ndarray | None:
    """A metric column as floats (true/false as 1/0), or None if the table has none."""
    if name not in cols:
        return None
    import pyarrow as pa

    if pa.types.is_boolean(cols.schema.field(name).type):
        b = cols._read(name)[name]
        return np.asarray(b.cast(pa.float64()).fill_null(math.nan).to_numpy(zero_copy_only=False), dtype=float)
    return cols.floats(name)


def _is_bool(cols: Columns, name: str) -> bool:
    import pyarrow as pa

    return name in cols and pa.types.is_boolean(cols.schema.field(name).type)


def sweep_stats(path: Path, spec: Any, most: int = ECDF_POINTS, cloud: int = CLOUD_POINTS) -> SweepStats:
    """Every statistic the summary and the figures show, from the table at ``path``.

    Parameters
    ----------
    path
        ``sweep.parquet``.
    spec
        The :class:`eatrun.sweeps.spec.SweepSpec` (its grid keys, whether it is a Monte Carlo
        sweep, and its ``--metric`` names).
    most
        Most points of an ECDF curve.
    cloud
        Most runs per method in the trade-off figure.
    """
    cols = Columns(path)
    n = cols.n
    chosen = tuple(getattr(spec, "metrics", ()) or ())
    mcode, methods = cols.codes("method")
    methods = [str(m) for m in methods]
    M = len(methods)
    scode, statuses = cols.codes("status")
    completed = scode == statuses.index("completed") if "completed" in statuses else np.zeros(n, dtype=bool)
    conv = cols.floats("convergence_time")
    ok = completed & cols.bools("settled")  # settled: the error below the tolerance over the last hold_time s
    runs_per = np.bincount(mcode, minlength=M)
    n_completed = np.bincount(mcode, weights=completed, minlength=M)
    n_ok = np.bincount(mcode, weights=ok, minlength=M)
    conv_median = grouped(mcode, M, conv, _median, ok)
    conv_p95 = grouped(mcode, M, conv, lambda v: float(np.percentile(v, 95)), ok)
    del conv
    sat = cols.floats("saturation_time")
    sat_median = grouped(mcode, M, sat, _median)
    sat_max = grouped(mcode, M, sat, np.max)
    del sat
    iae_median = grouped(mcode, M, cols.floats("iae"), _median)
    min_y = grouped(mcode, M, cols.floats("min_y"), np.min) if "min_y" in cols else [math.nan] * M
    extra: list[dict[str, tuple[float, float]]] = [{} for _ in range(M)]
    for name in chosen:
        vals = _metric(cols, name)
        for k in range(M):
            extra[k][name] = (math.nan, math.nan)
        if vals is None:
            continue
        where = ok if name == "convergence_time" else None
        if _is_bool(cols, name):
            share = grouped(mcode, M, vals, lambda v: float(np.mean(v)), where)
            for k in range(M):
                extra[k][name] = (share[k], math.nan)
        else:
            med = grouped(mcode, M, vals, _median, where)
            p95 = grouped(mcode, M, vals, lambda v: float(np.percentile(v, 95)), where)
            for k in range(M):
                extra[k][name] = (med[k], p95[k])
    rows = [MethodRow(methods[k], int(runs_per[k]), int(n_completed[k]), int(n_ok[k]),
                      float(n_ok[k] / runs_per[k]) if runs_per[k] else math.nan, conv_median[k], conv_p95[k],
                      sat_median[k], sat_max[k], iae_median[k], min_y[k], extra[k]) for k in range(M)]
    ecode, engines = cols.codes("engine")
    engine_counts = dict(sorted(_counts(ecode, engines).items(), key=lambda kv: -kv[1]))
    del ecode
    status_counts = dict(sorted(_counts(scode, statuses).items()))
    bad = np.flatnonzero(~completed)
    first = None
    if bad.size:
        i = int(bad[0])
        first = (int(cols.value("run", i)), str(cols.value("message", i)))
    panel_metrics = ["success", *(chosen or GRID_METRICS[1:])]
    axes = []
    codes_of: dict[str, tuple[np.ndarray, list[Any]]] = {}
    for a in spec.grid:
        vcode, values, positions, label = _axis(cols, a.key)
        codes_of[a.key] = (vcode, values)
        V = len(values)
        group = mcode * V + vcode  # [method][value]
        count = np.bincount(group, minlength=M * V).reshape(M, V)
        ax = AxisStats(a.key, values, [[int(count[m, v]) for m in range(M)] for v in range(V)], {}, positions, label)
        for metric in dict.fromkeys(["success", *GRID_METRICS[1:], *panel_metrics]):
            ax.panels[metric] = _by_group(cols, metric, group, M * V, ok, count.ravel())
            ax.panels[metric] = [ax.panels[metric][m * V:(m + 1) * V] for m in range(M)]
        axes.append(ax)
    heat = None
    if len(spec.grid) == 2:
        (c1, v1), (c2, v2) = codes_of[spec.grid[0].key], codes_of[spec.grid[1].key]
        V1, V2 = len(v1), len(v2)
        group = (mcode * V1 + c1) * V2 + c2
        count = np.bincount(group, minlength=M * V1 * V2)
        heat = HeatStats((spec.grid[0].key, spec.grid[1].key), (v1, v2))
        for metric in ("success", (chosen or ("convergence_time",))[0]):
            flat = _by_group(cols, metric, group, M * V1 * V2, ok, count)
            heat.maps[metric] = [[flat[(m * V1 + i) * V2:(m * V1 + i + 1) * V2] for i in range(V1)] for m in range(M)]
    ecdfs: dict[str, dict[str, tuple[np.ndarray, np.ndarray, int]]] = {}
    if spec.monte_carlo:
        for metric in (chosen or MC_METRICS):
            vals = _metric(cols, metric)
            if vals is None or not np.any(~np.isnan(vals)):
                continue
            per: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
            keep = ~np.isnan(vals) & (ok if metric == "convergence_time" else True)
            g = np.where(keep, mcode, M)
            order, bounds = _segments(g, M + 1)
            for k in range(M):
                seg = vals[order[bounds[k]:bounds[k + 1]]]
                x, y = ecdf_points(seg, int(runs_per[k]), most)
                per[methods[k]] = (x, y, int(runs_per[k]))
            ecdfs[metric] = per
    clouds = _clouds(cols, mcode, methods, completed, ok, cloud)
    return SweepStats(n, methods, rows, engine_counts, status_counts, int(bad.size), first, axes, ecdfs, heat, chosen,
                      clouds)


def _clouds(cols: Columns, mcode: np.ndarray, methods: list[str], completed: np.ndarray, ok: np.ndarray,
            most: int) -> dict[str, Cloud] | None:
    """The trade-off figure's runs (:class:`eatrun.report.sweep_tradeoff.CloudSampler`), read one
    row group at a time: at most ``most`` runs per method are held, whatever the table's size."""
    if "path_iae" not in cols or "schedule_iae" not in cols:
        return None
    names = [c for c in ("run", "same_as", "path_iae", "schedule_iae", "max_abs_r_minus_t") if c in cols]
    sampler = CloudSampler(methods, most)
    start = 0
    for g in range(cols.file.metadata.num_row_groups):
        t = cols.file.read_row_group(g, columns=names)
        k = t.num_rows
        run = np.asarray(t["run"].to_numpy(), dtype=np.int64)
        copied = None
        if "same_as" in t.column_names:
            same = _group_floats(t, "same_as")
            copied = ~np.isnan(same) & (same != run)
        sl = slice(start, start + k)
        sampler.add(run, mcode[sl], completed[sl], ok[sl], _group_floats(t, "path_iae"),
                    _group_floats(t, "schedule_iae"), _group_floats(t, "max_abs_r_minus_t"), copied)
        start += k
    return sampler.clouds()


def _group_floats(t: Any, name: str) -> np.ndarray:
    """A column of a row group's table as float64 (null as NaN; all NaN if the table has none)."""
    if name not in t.column_names:
        return np.full(t.num_rows, math.nan)
    c = t[name]
    return np.asarray((c.fill_null(math.nan) if c.null_count else c).to_numpy(), dtype=float)


def _by_group(cols: Columns, metric: str, group: np.ndarray, n_groups: int, ok: np.ndarray,
              count: np.ndarray) -> list[float]:
    """Per group: the success rate (``success``), else the median of the metric (convergence
    time: over the successful runs; a true/false metric: the share true); NaN where none."""
    if metric == "success":
        succ = np.bincount(group, weights=ok, minlength=n_groups)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, succ / np.maximum(count, 1), math.nan).tolist()
    vals = _metric(cols, metric)
    if vals is None:
        return [math.nan] * n_groups
    fn = (lambda v: float(np.mean(v))) if _is_bool(cols, metric) else _median
    return grouped(group, n_groups, vals, fn, ok if metric == "convergence_time" else None)


def _axis(cols: Columns, key: str) -> tuple[np.ndarray, list[Any], list[float] | None, str | None]:
    """(codes, sorted values, numeric positions, label) of a grid key's column. Lists of numbers
    (stored as their JSON text) sort as numbers, component by component, and when exactly one
    component varies it is the axis (``KEY[1]``), not the text."""
    vcode, values = cols.codes(key)
    parsed = [_number_list(v) for v in values]
    positions = label = None
    if values and all(p is not None for p in parsed) and len({len(p) for p in parsed}) == 1:  # type: ignore[arg-type]
        order = sorted(range(len(values)), key=lambda i: parsed[i])  # type: ignore[arg-type,return-value]
        varying = [j for j in range(len(parsed[0])) if len({p[j] for p in parsed}) > 1]  # type: ignore[index]
        if len(varying) == 1:
            positions = [float(parsed[i][varying[0]]) for i in order]  # type: ignore[index]
            label = f"{key}[{varying[0]}]"
    else:
        order = sorted(range(len(values)), key=lambda i: _sort_key(values[i]))
    remap = np.empty(len(values), dtype=np.int64)
    remap[order] = np.arange(len(values))
    return remap[vcode], [_py(values[i]) for i in order], positions, label


def _number_list(v: Any) -> tuple[float, ...] | None:
    if not isinstance(v, str) or not v.startswith("["):
        return None
    import json

    try:
        x = json.loads(v)
    except ValueError:
        return None
    if isinstance(x, list) and x and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in x):
        return tuple(float(e) for e in x)
    return None


def _py(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def _sort_key(v: Any) -> tuple[int, Any]:
    if v is None:
        return (2, "")
    if isinstance(v, (bool, int, float, np.number)):
        return (0, float(v))
    return (1, str(v))


def values_numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


__all__ = ["ECDF_POINTS", "AxisStats", "Columns", "HeatStats", "ecdf_points", "MethodRow", "SweepStats", "grouped", "sweep_stats", "values_numeric"]
