"""The files of a finished sweep: ``sweep.parquet``, ``sweep.csv``, ``summary.md`` and ``figures/``.

Pure functions of the rows (one dict per run, as :mod:`eatrun.sweeps` saves them); nothing here
simulates. "Success" is a run that completed and converged (its position error stays below
``metrics.tolerance`` until the end: ``convergence_time`` is not NaN).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.io.output import atomic_write, write_text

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

ECDF_POINTS = 2000
"""Most order statistics an ECDF curve of the Monte Carlo figure is drawn through (evenly
spaced, first and last included): consecutive drawn points are at most ceil((N - 1) / 1999)
runs apart (6 of 10,000: 0.06 % of the fraction axis), every drawn point is on the exact
curve, and a 10,000-run figure draws in a fraction of the time (the table has every value)."""
STATUS_COLS = ("engine", "status", "message", "t_event")


def columns(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> list[str]:
    """Column order: run, method, the swept keys, engine, status, message, t_event, then the
    metrics in :func:`eatrun.analysis.metrics.compute_metrics` order (nested ones dotted)."""

    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    head = [*FIXED_HEAD, *keys, *STATUS_COLS, *METRIC_KEYS]
    sat = [k for k in seen if k.startswith("saturation_time_by_signal.")]
    peak = [k for k in seen if k.startswith("peak_inputs.")]
    tail = [k for k in TAIL_KEYS if k in seen]
    cols = head + sat + peak + tail
    return cols + [k for k in seen if k not in cols]


def frame(rows: Sequence[dict[str, Any]], keys: Sequence[str], cols: Sequence[str] | None = None) -> Any:
    """The rows as a pandas DataFrame sorted by run index (missing values NaN); ``cols``:
    :func:`columns` of the rows, if known."""
    import pandas as pd

    cols = list(cols) if cols is not None else columns(rows, keys)
    df = pd.DataFrame(list(rows), columns=cols)
    df = df.sort_values("run", kind="stable").reset_index(drop=True)
    for k in keys:  # a swept column mixing text and numbers (choice(sine, 1)) is stored as text
        vals = df[k].tolist()
        if not (_numeric(vals) or all(isinstance(v, str) for v in vals) or all(isinstance(v, bool) for v in vals)):
            df[k] = [v if isinstance(v, str) else _yaml_text(v) for v in vals]
    df["run"] = df["run"].astype("int64")
    for c in ("nfev", "n_steps"):
        if c in df and not df[c].isna().any():
            df[c] = df[c].astype("int64")
    return df


def csv_text(df: Any) -> str:
    """``df.to_csv(index=False, lineterminator="\\n")``, byte for byte (tested), through the csv
    module: 0.36 s instead of 0.47 s for 10,000 rows. NaN and None are empty fields, floats
    their shortest repr, text quoted where it must be."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([str(c) for c in df.columns])
    data = [df[c].tolist() for c in df.columns]
    w.writerows(["" if isinstance(v, float) and v != v else v for v in row] for row in zip(*data))
    return buf.getvalue()


def _yaml_text(v: Any) -> str:
    import json

    return json.dumps(v) if isinstance(v, (dict, list, bool)) or v is None else str(v)


def write_results(out: Path, rows: Sequence[dict[str, Any]], spec: Any, info: dict[str, Any],
                  formats: Sequence[str] = ("png", "svg"), painter: Painter | None = None) -> Any:
    """Write ``sweep.parquet``, ``sweep.csv``, ``summary.md`` and the figures into ``out``.

    Parameters
    ----------
    out
        The sweep folder.
    rows
        One dict per run.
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
    pandas.DataFrame
        The table written.
    """
    # the painter builds its own table from the rows: it starts drawing while this process
    # imports pandas (0.35 s) and writes the tables
    drawing = painter.submit(out / "figures", rows, spec, formats) if painter is not None else None
    df = frame(rows, spec.keys)
    atomic_write(out / "sweep.parquet", lambda f: df.to_parquet(f, index=False, engine="pyarrow"), mode="wb")
    write_text(out / "sweep.csv", csv_text(df))
    figures = drawing.result() if drawing is not None else write_figures(out / "figures", df, spec, formats)
    write_text(out / "summary.md", summary(df, spec, info, figures))
    return df


def _painter_imports() -> None:
    """What drawing needs: matplotlib, and pandas to build the table."""
    import gc

    import matplotlib.figure  # noqa: F401
    import pandas  # noqa: F401


    gc.freeze()  # the modules' objects need no collection: neither while drawing nor at exit


def _draw_rows(folder: Path, rows: Sequence[dict[str, Any]], spec: Any, formats: Sequence[str]) -> list[Path]:
    """In the painter: :func:`write_figures` of the rows' table."""
    return write_figures(folder, frame(rows, spec.keys, spec.cols), spec, formats)


class Painter:
    """A spawned process that imports matplotlib and pandas as soon as it starts (about 1 s,
    while the sweep validates and integrates) and later draws the figures (:func:`write_figures`) while
    this process writes the tables. Worth it for large sweeps only; :func:`eatrun.sweeps.execute.run_sweep`
    starts one from :data:`eatrun.sweeps.spec.PAINTER_RUNS` runs."""

    def __init__(self) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_painter_imports)
        self.pool.submit(int)  # start the process (and its import) now

    def submit(self, folder: Path, rows: Sequence[dict[str, Any]], spec: Any, formats: Sequence[str]) -> Any:
        from types import SimpleNamespace as NS

        # what write_figures reads of the SweepSpec, and the column order, as plain objects:
        # unpickling the spec itself (or calling columns() there) would import eatrun.sweeps and
        # the scenario models there (0.3 s)
        light = NS(keys=tuple(spec.keys), monte_carlo=spec.monte_carlo, grid=[NS(key=a.key) for a in spec.grid],
                   draws=[NS(key=d.key, spec=d.spec) for d in spec.draws], cols=columns(rows, spec.keys))
        return self.pool.submit(_draw_rows, folder, rows, light, tuple(formats))

    def close(self, cancel: bool) -> None:
        """Stop the process (idempotent). Not waited for: once the figures are written it only has
        to exit, which the interpreter's exit joins."""
        self.pool.shutdown(wait=False, cancel_futures=cancel)


# --------------------------------------------------------------------------- tables


def _success(df: Any) -> Any:
    """Completed and settled (the error below metrics.tolerance over the last metrics.hold_time s)."""
    return (df["status"] == "completed") & (df["settled"] == True)  # noqa: E712 (NaN in rows of older sweeps)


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


def method_table(df: Any) -> list[dict[str, Any]]:
    """Per method: runs, completed, converged, success rate, median and 95th percentile of the
    convergence time (over converged runs), median and max saturation time, lowest min_y."""
    out = []
    for method, g in df.groupby("method", sort=False):
        ok = _success(g)
        conv = g.loc[ok, "convergence_time"].to_numpy(float)
        row = {
            "method": method,
            "runs": len(g),
            "completed": int((g["status"] == "completed").sum()),
            "converged": int(ok.sum()),
            "success_rate": float(ok.mean()) if len(g) else math.nan,
            "conv_median": float(np.median(conv)) if conv.size else math.nan,
            "conv_p95": float(np.percentile(conv, 95)) if conv.size else math.nan,
            "sat_median": float(g["saturation_time"].median()),
            "sat_max": float(g["saturation_time"].max()),
            "iae_median": float(g["iae"].median()),
            "min_y": float(g["min_y"].min()) if "min_y" in g and g["min_y"].notna().any() else math.nan,
        }
        out.append(row)
    return out


def _md_table(head: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines) + "\n"


def _axis_values(df: Any, key: str) -> list[Any]:
    vals = list(dict.fromkeys(df[key].tolist()))
    try:
        return sorted(vals)
    except TypeError:
        return vals


def summary(df: Any, spec: Any, info: dict[str, Any], figures: Sequence[Path] = ()) -> str:
    """The text of ``summary.md``."""
    n = len(df)
    lines = [f"# Sweep of {info.get('scenario_file', '')}", ""]
    what = []
    for a in spec.grid:
        what.append(f"`--grid {a.key}={a.spec}` ({len(a.values)} values)")
    if spec.monte_carlo:
        what.append(f"`--monte-carlo {spec.monte_carlo}` (seed {spec.seed}) of "
                    + ", ".join(f"`{d.key}={d.spec}`" for d in spec.draws))
    lines.append(f"{n} runs: methods {', '.join(spec.methods)}" + (" over " + "; ".join(what) if what else "") + ".")
    if info.get("overrides"):
        lines.append("Base overrides: " + ", ".join(f"`{o}`" for o in info["overrides"]) + ".")
    lines.append("")
    engines = df["engine"].value_counts().to_dict()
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
    lines += ["", ("Success = the run completed and its position error stays below `metrics.tolerance` until the "
                   "end (a convergence time exists). Convergence-time statistics are over the successful runs."), ""]
    lines.append("## Per method")
    lines.append("")
    head = ["method", "runs", "completed", "converged", "success rate", "median conv. time (s)",
            "p95 conv. time (s)", "median saturation time (s)", "max saturation time (s)", "median iae (m s)",
            "lowest min_y (m)"]
    body = [[r["method"], str(r["runs"]), str(r["completed"]), str(r["converged"]), f"{100 * r['success_rate']:.1f} %",
             _fmt(r["conv_median"]), _fmt(r["conv_p95"]), _fmt(r["sat_median"]), _fmt(r["sat_max"]),
             _fmt(r["iae_median"]), _fmt(r["min_y"])] for r in method_table(df)]
    lines.append(_md_table(head, body))
    diverged = df[df["status"] != "completed"]
    if len(diverged):
        lines.append(f"{len(diverged)} runs did not complete (status and message in the table), e.g. run "
                     f"{int(diverged['run'].iloc[0])}: {diverged['message'].iloc[0]}.")
        lines.append("")
    methods = list(dict.fromkeys(df["method"]))
    for a in spec.grid:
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
        for v in _axis_values(df, a.key):
            sel = df[df[a.key] == v]
            row = [_fmt(v, 6)]
            conv = []
            for m in methods:
                g = sel[sel["method"] == m]
                ok = _success(g)
                row.append(f"{100 * ok.mean():.0f} %" if len(g) else "-")
                c = g.loc[ok, "convergence_time"]
                conv.append(_fmt(c.median()) if len(c) else "-")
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


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def write_figures(folder: Path, df: Any, spec: Any, formats: Sequence[str]) -> list[Path]:
    """Grids: per swept key, metrics against it per method (medians over the other keys).
    Monte Carlo: empirical CDFs of the metrics per method. Returns the first file of each
    (none without ``formats``: the Python API's sweeps draw no figures unless asked)."""
    if not formats:
        return []
    from matplotlib.figure import Figure

    from eatrun.report.plots import method_styles, save_figure

    written: list[Path] = []
    methods = list(dict.fromkeys(df["method"]))
    styles = method_styles(methods)
    ordered = [m for m in styles if m in methods]
    for a in spec.grid:
        xs = _axis_values(df, a.key)
        if len(xs) < 2:
            continue
        numeric = _numeric(xs)
        fig = Figure(figsize=(10, 6.5))
        fig.subplots_adjust(**GRID_MARGINS)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        for ax, (metric, label) in zip(axes, GRID_PANELS):
            for m in ordered:
                ys = []
                for v in xs:
                    g = df[(df["method"] == m) & (df[a.key] == v)]
                    if metric == "success":
                        ys.append(float(_success(g).mean()) if len(g) else math.nan)
                    else:
                        col = g.loc[_success(g), metric] if metric == "convergence_time" else g[metric]
                        ys.append(float(col.median()) if col.notna().any() else math.nan)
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
        panels = [(k, lab) for k, lab in MC_PANELS if k in df and df[k].notna().any()]
        fig = Figure(figsize=(11, 6.5))
        fig.subplots_adjust(**MC_MARGINS)
        ncols = 3
        nrows = math.ceil(len(panels) / ncols)
        axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
        for ax, (metric, label) in zip(axes, panels):
            for m in ordered:
                g = df[df["method"] == m]
                col = g.loc[_success(g), metric] if metric == "convergence_time" else g[metric]
                v, y = ecdf_points(col.dropna().to_numpy(float), len(g))
                if v.size == 0:
                    continue
                ax.step(v, y, where="post", **styles[m].kw())
            ax.set_xlabel(label)
            ax.set_ylabel("fraction of runs")
            ax.set_ylim(0, 1.02)
            ax.grid(True, alpha=0.3)
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        if panels:
            axes[0].legend(loc="lower right", fontsize=8)
        fig.suptitle(f"empirical CDFs over {spec.monte_carlo} draws per method ("
                     + ", ".join(f"{d.key}={d.spec}" for d in spec.draws) + ")", fontsize=10)
        written.append(save_figure(fig, folder / "distributions", formats)[0])
    return written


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


def _safe(key: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in key)
