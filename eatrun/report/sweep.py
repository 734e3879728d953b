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
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.io.output import write_text
from eatrun.report.sweep_rows import merge_blocks
from eatrun.report.sweep_stats import ECDF_POINTS, SweepStats, ecdf_points, sweep_stats, values_numeric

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
    head = [*FIXED_HEAD, *keys, *STATUS_COLS, *METRIC_KEYS]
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
    merge_blocks(partial, out / "sweep.parquet", out / "sweep.csv", lambda names: columns(names, keys))
    stats = sweep_stats(out / "sweep.parquet", spec, ECDF_POINTS)
    if painter is not None:
        figures = painter.draw(out / "figures", stats, spec, formats)
    else:
        figures = write_figures(out / "figures", stats, spec, formats)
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

    def draw(self, folder: Path, stats: SweepStats, spec: Any, formats: Sequence[str]) -> list[Path]:
        """:func:`write_figures` in the painter's process; returns its result."""
        from types import SimpleNamespace as NS

        # what write_figures reads of the SweepSpec, as plain objects: unpickling the spec itself
        # would import eatrun.sweeps and the scenario models there (0.3 s)
        light = NS(keys=tuple(spec.keys), monte_carlo=spec.monte_carlo, grid=[NS(key=a.key) for a in spec.grid],
                   draws=[NS(key=d.key, spec=d.spec) for d in spec.draws])
        return self.pool.submit(write_figures, folder, stats, light, tuple(formats)).result()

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
               "the compiled kernels do not cover their loop (model, path, method, rate-law form or perturbation), "
               "so they ran one by one on the scipy engine (eatrun.scenario.build.run, LSODA), in a process pool: "
               "slower, but the reference engine")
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
    lines += ["", ("Success = the run completed and settled: its position error stays below `metrics.tolerance` "
                   "over at least the last `metrics.hold_time` s (`settled`). Convergence-time statistics are over "
                   "the successful runs; every count, median and percentile is exact (over every run)."), ""]
    lines.append("## Per method")
    lines.append("")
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
        if others:
            lines.append(f"Over every value of {', '.join(f'`{k}`' for k in others)}: success rate, and median "
                         "convergence time of the successful runs (s).")
        else:
            lines.append("Success, and convergence time (s).")
        lines.append("")
        head = [a.key] + [f"{m} success" for m in methods] + [f"{m} conv. time" for m in methods]
        body = []
        for j, v in enumerate(ax.values):
            row = [_fmt(v, 6)]
            conv = []
            for k in range(len(methods)):
                runs = ax.runs[j][k]
                rate = ax.panels["success"][k][j]
                row.append(f"{100 * rate:.0f} %" if runs else "-")
                c = ax.panels["convergence_time"][k][j]
                conv.append(_fmt(c) if runs and not math.isnan(c) else "-")
            body.append(row + conv)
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


# --------------------------------------------------------------------------- figures

GRID_PANELS = (("success", "success rate"), ("convergence_time", "median convergence time (s)"),
               ("saturation_time", "median saturation time (s)"), ("iae", "median iae (m s)"))
MC_PANELS = (("convergence_time", "convergence time (s)"), ("iae", "iae (m s)"), ("max_error", "max error (m)"),
             ("min_y", "min y (m)"), ("saturation_time", "saturation time (s)"))
# Fixed margins (fractions of the figure) instead of the constrained layout, which took 0.47 s
# of a 10,000-run sweep's 1.5 s of figures: the panels and their labels are always these.
GRID_MARGINS = {"left": 0.075, "right": 0.965, "bottom": 0.08, "top": 0.93, "wspace": 0.22, "hspace": 0.12}
MC_MARGINS = {"left": 0.055, "right": 0.975, "bottom": 0.075, "top": 0.93, "wspace": 0.2, "hspace": 0.28}


def write_figures(folder: Path, stats: SweepStats, spec: Any, formats: Sequence[str]) -> list[Path]:
    """Grids: per swept key, metrics against it per method (medians over the other keys).
    Monte Carlo: empirical CDFs of the metrics per method. Returns the first file of each
    (none without ``formats``: the Python API's sweeps draw no figures unless asked)."""
    if not formats:
        return []
    from matplotlib.figure import Figure

    from eatrun.report.plots import method_styles, save_figure

    written: list[Path] = []
    methods = stats.methods
    styles = method_styles(methods)
    ordered = [m for m in styles if m in methods]
    for a, st in zip(spec.grid, stats.axes):
        xs = st.values
        if len(xs) < 2:
            continue
        numeric = values_numeric(xs)
        fig = Figure(figsize=(10, 6.5))
        fig.subplots_adjust(**GRID_MARGINS)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        for ax, (metric, label) in zip(axes, GRID_PANELS):
            for m in ordered:
                ys = st.panels[metric][methods.index(m)]
                pos = xs if numeric else list(range(len(xs)))
                ax.plot(pos, ys, marker="o", markersize=3, **styles[m].kw())
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            if not numeric:
                ax.set_xticks(range(len(xs)), [str(v) for v in xs])
        for ax in axes[2:]:
            ax.set_xlabel(a.key)
        axes[0].legend(loc="best", fontsize=8)
        others = [k for k in spec.keys if k != a.key]
        fig.suptitle(f"metrics against {a.key}" + (f" (medians over {', '.join(others)})" if others else ""),
                     fontsize=10)
        written.append(save_figure(fig, folder / f"vs_{_safe(a.key)}", formats)[0])
    if spec.monte_carlo:
        panels = [(k, lab) for k, lab in MC_PANELS if k in stats.ecdfs]
        fig = Figure(figsize=(11, 6.5))
        fig.subplots_adjust(**MC_MARGINS)
        ncols = 3
        nrows = max(math.ceil(len(panels) / ncols), 1)
        axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
        most = 0
        for ax, (metric, label) in zip(axes, panels):
            for m in ordered:
                v, y, _ = stats.ecdfs[metric][m]
                if v.size == 0:
                    continue
                most = max(most, v.size)
                ax.step(v, y, where="post", **styles[m].kw())
            ax.set_xlabel(label)
            ax.set_ylabel("fraction of runs")
            ax.set_ylim(0, 1.02)
            ax.grid(True, alpha=0.3)
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        if panels:
            axes[0].legend(loc="lower right", fontsize=8)
        thinned = f"; each curve through at most {ECDF_POINTS} of its exact order statistics" \
            if most >= ECDF_POINTS else ""
        fig.suptitle(f"empirical CDFs over {spec.monte_carlo} draws per method ("
                     + ", ".join(f"{d.key}={d.spec}" for d in spec.draws) + f"){thinned}", fontsize=10)
        written.append(save_figure(fig, folder / "distributions", formats)[0])
    return written


def _safe(key: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in key)
