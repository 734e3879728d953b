"""The files of a finished sweep: ``sweep.parquet``, ``sweep.csv``, ``summary.md`` and ``figures/``.

The tables are merged from the saved blocks in run order (:mod:`eatrun.report.sweep_rows`); the summary
and the figures are drawn from exact statistics read back from ``sweep.parquet`` one column at a
time (:mod:`eatrun.report.sweep_stats`), so no step holds every row. Nothing here simulates. "Success"
is a run that completed and settled (``settled``: its position error stays below
``metrics.tolerance`` over at least the last ``metrics.hold_time`` s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from eatrun.io.output import write_text
from eatrun.report.sweep_figures import write_figures
from eatrun.report.sweep_rows import merge_blocks, parquet_csv
from eatrun.report.sweep_stats import ECDF_POINTS, SweepStats, ecdf_points, sweep_stats

__all__ = ["ECDF_POINTS", "FIXED_HEAD", "METRIC_KEYS", "STATUS_COLS", "TAIL_KEYS", "Painter", "columns", "csv_text",
           "ecdf_points", "summary", "write_figures", "write_results"]

METRIC_KEYS = ("t_end", "iae", "ise", "max_error", "final_error", "convergence_time", "settled", "V_initial",
               "V_final", "time_to_1pct_V", "final_r", "final_r_minus_t", "sigma_min", "sigma_max", "path_iae",
               "path_rms", "path_max_error", "path_final_error", "schedule_iae", "schedule_rms",
               "schedule_max_error", "schedule_final_error", "max_abs_r_minus_t", "time_to_complete",
               "saturation_time")
"""Scalar metrics of :func:`eatrun.analysis.metrics.compute_metrics`, in its order (then
``saturation_time_by_signal.<signal>``, ``peak_inputs.<input>``, ``min_y``, ``max_T_d``,
``min_T_d``, ``nfev``, ``n_steps``)."""

TAIL_KEYS = ("min_y", "max_T_d", "min_T_d", "nfev", "n_steps")

FIXED_HEAD = ("run", "method")

STATUS_COLS = ("engine", "status", "message", "t_event")


def columns(names: Any, keys: Sequence[str]) -> list[str]:
    """Column order: run, method, the swept keys, engine, status, message, t_event, then the
    metrics in :func:`eatrun.analysis.metrics.compute_metrics` order (nested ones dotted), then
    any other. ``names``: the column names seen (or rows, whose keys are)."""
    seen: dict[str, None] = {}
    for n in names:
        for k in (n if isinstance(n, dict) else (n,)):
            seen.setdefault(k, None)
    head = [*FIXED_HEAD, *keys, *(["same_as"] if "same_as" in seen else []), *STATUS_COLS, *METRIC_KEYS]
    sat = [k for k in seen if k.startswith("saturation_time_by_signal.")]
    peak = [k for k in seen if k.startswith("peak_inputs.")]
    tail = [k for k in TAIL_KEYS if k in seen]
    cols = head + sat + peak + tail
    return cols + [k for k in seen if k not in cols]

def csv_text(df: Any) -> str:
    """``df.to_csv(index=False, lineterminator="\\n")``, byte for byte (tested), through the csv
    module. NaN and None are empty fields, floats their shortest repr, text quoted where it must be."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([str(c) for c in df.columns])
    data = [df[c].tolist() for c in df.columns]
    w.writerows(["" if isinstance(v, float) and v != v else v for v in row] for row in zip(*data))
    return buf.getvalue()


def write_results(out: Path, partial: Path, spec: Any, info: dict[str, Any],
                  formats: Sequence[str] = ("png", "svg"), painter: Painter | None = None) -> SweepStats:
    """Write ``sweep.parquet``, ``sweep.csv``, ``summary.md`` and the figures into ``out`` from
    the block files in ``partial``.

    Parameters
    ----------
    out
        The sweep folder.
    partial
        The folder of the saved blocks (``OUT/.partial``).
    spec
        The :class:`eatrun.sweeps.spec.SweepSpec`.
    info
        The manifest entries (engine, wall time, ...), quoted in the summary.
    formats
        Figure formats (PNG and a vector format).
    painter
        A :class:`Painter` to draw the figures in, or None (here).

    Returns
    -------
    SweepStats
        The statistics of the summary.
    """
    keys = tuple(spec.keys)
    # with a painter, the CSV is written from the parquet while it draws
    merge_blocks(partial, out / "sweep.parquet", out / "sweep.csv" if painter is None else None,
                 lambda names: columns(names, keys))
    stats = sweep_stats(out / "sweep.parquet", spec, ECDF_POINTS)
    if painter is None:
        figures = write_figures(out / "figures", stats, spec, formats)
    else:
        drawn = painter.submit(out / "figures", stats, spec, formats)
        parquet_csv(out / "sweep.parquet", out / "sweep.csv")
        figures = drawn.result()
    write_text(out / "summary.md", summary(stats, spec, info, figures))
    return stats


def _painter_imports() -> None:
    """What drawing needs: matplotlib and the plot styles."""
    import gc

    import matplotlib.figure  # noqa: F401

    import eatrun.report.plots  # noqa: F401
    from eatrun.util.signals import ignore_sigint

    ignore_sigint()
    gc.freeze()  # the modules' objects need no collection: neither while drawing nor at exit


class Painter:
    """A spawned process that imports matplotlib as soon as it starts (about 1 s, while the sweep
    validates and integrates) and later draws the figures (:func:`write_figures`) from the
    statistics. Worth it for large sweeps only; :func:`eatrun.sweeps.execute.run_sweep` starts one
    from :data:`eatrun.sweeps.spec.PAINTER_RUNS` runs."""

    def __init__(self) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_painter_imports)
        self.pool.submit(int)  # start the process (and its import) now

    def submit(self, folder: Path, stats: SweepStats, spec: Any, formats: Sequence[str]) -> Future[list[Path]]:
        """:func:`write_figures` started in the painter's process; the future of its result."""
        from types import SimpleNamespace as NS

        # what write_figures reads of the SweepSpec, as plain objects: unpickling the spec itself
        # would import eatrun.sweeps and the scenario models there (0.3 s)
        light = NS(keys=tuple(spec.keys), monte_carlo=spec.monte_carlo, grid=[NS(key=a.key) for a in spec.grid],
                   draws=[NS(key=d.key, spec=d.spec) for d in spec.draws])
        return self.pool.submit(write_figures, folder, stats, light, tuple(formats))

    def close(self, cancel: bool) -> None:
        """Stop the process (idempotent) and wait for it to exit (so that no semaphore of its pool
        is left for the resource tracker to warn about)."""
        self.pool.shutdown(wait=True, cancel_futures=cancel)


# --------------------------------------------------------------------------- tables


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(xf):
        return "-"
    return f"{xf:.{digits}g}"


def _share(stats: SweepStats, metric: str) -> bool:
    """Whether ``metric`` is true/false (its statistic is the share of true)."""
    return metric == "settled"


def _pct(x: float) -> str:
    return "-" if x is None or math.isnan(x) else f"{100 * x:.1f} %"


def _md_table(head: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines) + "\n"


def summary(stats: SweepStats, spec: Any, info: dict[str, Any], figures: Sequence[Path] = ()) -> str:
    """The text of ``summary.md``."""
    lines = [f"# Sweep of {info.get('scenario_file', '')}", ""]
    what = []
    for a in spec.grid:
        what.append(f"`--grid {a.key}={a.spec}` ({len(a.values)} values)")
    if spec.monte_carlo:
        what.append(f"`--monte-carlo {spec.monte_carlo}` (seed {spec.seed}) of "
                    + ", ".join(f"`{d.key}={d.spec}`" for d in spec.draws))
    lines.append(f"{stats.n} runs: methods {', '.join(spec.methods)}" + (" over " + "; ".join(what) if what else "")
                 + ".")
    if info.get("overrides"):
        lines.append("Base overrides: " + ", ".join(f"`{o}`" for o in info["overrides"]) + ".")
    lines.append("")
    engines = stats.engines
    lines.append(f"Engine: {info.get('engine', '')}. Wall time {info.get('wall_time_s', math.nan):.1f} s"
                 + (f" ({info['resumed_rows']} rows from an interrupted run, resumed)" if info.get("resumed_rows") else "")
                 + ".")
    if engines.get("scipy"):
        why = ("--keep-logs asks for full run folders, which the scipy engine writes"
               if info.get("keep_logs") else
               "the compiled kernels do not cover their loop (model, path, method, rate-law form or perturbation"
               + ("; under --scheme rk4 also a transport delay or a path whose velocity jumps, which need dp5"
                  if info.get("scheme", "dp5") == "rk4" else "")
               + "), so they ran one by one on the scipy engine (eatrun.scenario.build.run, LSODA), in a process "
               "pool: slower, but the reference engine")
        lines.append(f"{engines['scipy']} runs used the scipy engine: {why}.")
    if engines.get("compiled"):
        if info.get("scheme", "dp5") == "rk4":
            how = ("fixed-step RK4 (dt = simulation.output_dt, or a divisor of it <= 1 ms); a divergence is timed "
                   "to one RK4 step")
        else:
            how = ("the Dormand-Prince 5(4) pair with error control at simulation.rtol / atol, each output sample "
                   "taken from its dense output; a divergence is timed to one output sample")
        lines.append(f"{engines['compiled']} runs used the compiled engine (numba): {how}. Metrics are computed on "
                     "the fly from the samples at simulation.output_dt, as eatrun.analysis.metrics.compute_metrics does.")
    for method, keys in (info.get("inert_keys") or {}).items():
        names = ", ".join(f"`{k}`" for k in keys)
        lines.append(f"{names} {'has' if len(keys) == 1 else 'have'} no effect under {method} (its rate law does not "
                     f"read {'it' if len(keys) == 1 else 'them'}): {method} ran once per value of the other keys, and "
                     "its rows for the other values repeat that run (`same_as` names it).")
    lines += ["", ("Success = the run completed and settled: its position error stays below `metrics.tolerance` "
                   "over at least the last `metrics.hold_time` s (`settled`). Convergence-time statistics are over "
                   "the successful runs; every count, median and percentile is exact (over every run)."), ""]
    lines.append("## Per method")
    lines.append("")
    chosen = stats.chosen
    if chosen:  # --metric: the median and 95th percentile of each
        head = ["method", "runs", "completed", "converged", "success rate"]
        for m in chosen:
            head += [f"share {m}"] if _share(stats, m) else [f"median {m}", f"p95 {m}"]
        body = []
        for r in stats.method_rows:
            row = [r.method, str(r.runs), str(r.completed), str(r.converged), f"{100 * r.success_rate:.1f} %"]
            for m in chosen:
                med, p95 = r.chosen.get(m, (math.nan, math.nan))
                row += [_pct(med)] if _share(stats, m) else [_fmt(med), _fmt(p95)]
            body.append(row)
    else:
        head = ["method", "runs", "completed", "converged", "success rate", "median conv. time (s)",
                "p95 conv. time (s)", "median saturation time (s)", "max saturation time (s)", "median iae (m s)",
                "lowest min_y (m)"]
        body = [[r.method, str(r.runs), str(r.completed), str(r.converged), f"{100 * r.success_rate:.1f} %",
                 _fmt(r.conv_median), _fmt(r.conv_p95), _fmt(r.sat_median), _fmt(r.sat_max),
                 _fmt(r.iae_median), _fmt(r.min_y)] for r in stats.method_rows]
    lines.append(_md_table(head, body))
    if stats.incomplete and stats.first_incomplete is not None:
        run, message = stats.first_incomplete
        lines.append(f"{stats.incomplete} runs did not complete (status and message in the table), e.g. run "
                     f"{run}: {message}.")
        lines.append("")
    methods = stats.methods
    for a, ax in zip(spec.grid, stats.axes):
        lines.append(f"## Against `{a.key}`")
        lines.append("")
        others = [k for k in spec.keys if k != a.key]
        shown = list(chosen) or ["convergence_time"]
        what = "convergence time of the successful runs (s)" if not chosen else \
            ", ".join(f"{'share' if _share(stats, m) else 'median'} {m}" for m in shown)
        if others:
            lines.append(f"Over every value of {', '.join(f'`{k}`' for k in others)}: success rate, and "
                         f"{'median ' if not chosen else ''}{what}.")
        else:
            lines.append("Success, and convergence time (s)." if not chosen else f"Success, and {what}.")
        lines.append("")
        head = [a.key] + [f"{m} success" for m in methods]
        for metric in shown:
            head += [f"{m} conv. time" if not chosen else f"{m} {metric}" for m in methods]
        body = []
        for j, v in enumerate(ax.values):
            row = [_fmt(v, 6)]
            for k in range(len(methods)):
                row.append(f"{100 * ax.panels['success'][k][j]:.0f} %" if ax.runs[j][k] else "-")
            for metric in shown:
                for k in range(len(methods)):
                    c = ax.panels[metric][k][j]
                    text = _pct(c) if _share(stats, metric) else _fmt(c)
                    row.append(text if ax.runs[j][k] and not math.isnan(c) else "-")
            body.append(row)
        lines.append(_md_table(head, body))
    if figures:
        lines.append("## Figures")
        lines.append("")
        for f in figures:
            lines.append(f"- [`figures/{f.name}`](figures/{f.name})")
        lines.append("")
    lines.append("Every run is a row of `sweep.parquet` / `sweep.csv` (run index, method, the swept values, "
                 "engine, status, message, t_event and every metric of `eatrun.analysis.metrics`); `manifest.json` "
                 "records the command, scenario hash, seed and options.")
    return "\n".join(lines).rstrip() + "\n"
