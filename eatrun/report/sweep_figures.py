"""The figures of a finished sweep, drawn from its statistics (:mod:`eatrun.report.sweep_stats`).

- Grids: per swept key, the success rate and the medians of the metrics against it, one curve
  per method (``vs_<key>``). A key whose values are lists of numbers of which one component
  varies is drawn against that component (``KEY[1]``); values spaced evenly on a log scale get a
  log axis.
- Two-key grids also get a heat map per method (``heat_<key1>_<key2>``): the success rate and the
  median of the first metric over the two keys.
- Monte Carlo: the empirical CDF of each metric per method (``distributions``).
- Every sweep: path error against schedule error, each method's runs a cloud of points
  (``tradeoff``, :mod:`eatrun.report.sweep_tradeoff`; a bounded sample of each method's runs).

What is shown follows ``--metric`` (the summary's default set without it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.report.sweep_stats import ECDF_POINTS, AxisStats, SweepStats, values_numeric
from eatrun.report.sweep_tradeoff import draw_tradeoff

GRID_PANELS = (("success", "success rate"), ("convergence_time", "median convergence time (s)"),
               ("saturation_time", "median saturation time (s)"), ("iae", "median iae (m s)"))
MC_PANELS = (("convergence_time", "convergence time (s)"), ("iae", "iae (m s)"), ("max_error", "max error (m)"),
             ("min_y", "min y (m)"), ("saturation_time", "saturation time (s)"))
# Fixed margins (fractions of the figure) instead of the constrained layout, which took 0.47 s
# of a 10,000-run sweep's 1.5 s of figures: the panels and their labels are always these.
GRID_MARGINS = {"left": 0.075, "right": 0.965, "bottom": 0.08, "top": 0.93, "wspace": 0.22, "hspace": 0.12}
MC_MARGINS = {"left": 0.055, "right": 0.975, "bottom": 0.075, "top": 0.93, "wspace": 0.2, "hspace": 0.28}
HEAT_MARGINS = {"left": 0.09, "right": 0.97, "bottom": 0.1, "top": 0.9, "wspace": 0.35, "hspace": 0.45}


def log_spaced(xs: Sequence[float]) -> bool:
    """Whether numeric axis values are spaced evenly on a log scale (and not on a linear one):
    at least 3, all positive, spanning a factor of 10 or more, with ratios of consecutive values
    within 5 % of each other."""
    v = sorted(float(x) for x in xs)
    if len(v) < 3 or v[0] <= 0 or v[-1] / v[0] < 10:
        return False
    ratios = [b / a for a, b in zip(v, v[1:])]
    return max(ratios) / min(ratios) < 1.05


def _label(metric: str, chosen: bool, share: bool) -> str:
    if not chosen:
        return dict(GRID_PANELS)[metric]
    return "success rate" if metric == "success" else f"{'share' if share else 'median'} {metric}"


def write_figures(folder: Path, stats: SweepStats, spec: Any, formats: Sequence[str]) -> list[Path]:
    """Draw every figure of the sweep into ``folder``; returns the first file of each (none
    without ``formats``: the Python API's sweeps draw no figures unless asked)."""
    if not formats:
        return []
    from eatrun.report.plots import method_styles

    written: list[Path] = []
    styles = method_styles(stats.methods)
    ordered = [m for m in styles if m in stats.methods]
    for a, st in zip(spec.grid, stats.axes):
        if len(st.values) >= 2:
            written.append(_grid_figure(folder, stats, spec, a.key, st, styles, ordered, formats))
    if stats.heat is not None and all(len(v) >= 2 for v in stats.heat.values):
        written.append(_heat_figure(folder, stats, ordered, formats))
    if spec.monte_carlo:
        written.append(_mc_figure(folder, stats, spec, styles, ordered, formats))
    if stats.tradeoff is not None:
        written.append(draw_tradeoff(folder, stats.tradeoff, styles, ordered, formats))
    return written


def _grid_figure(folder: Path, stats: SweepStats, spec: Any, key: str, st: AxisStats, styles: Any,
                 ordered: list[str], formats: Sequence[str]) -> Path:
    from matplotlib.figure import Figure

    from eatrun.report.plots import save_figure

    xs = st.values
    chosen = stats.chosen
    metrics = ["success", *(chosen or [m for m, _ in GRID_PANELS[1:]])]
    numeric = st.positions is not None or values_numeric(xs)
    pos = st.positions if st.positions is not None else (xs if numeric else list(range(len(xs))))
    rows = max(math.ceil(len(metrics) / 2), 1)
    fig = Figure(figsize=(10, 6.5 if rows <= 2 else 3.2 * rows))
    fig.subplots_adjust(**GRID_MARGINS)
    axes = np.atleast_1d(fig.subplots(rows, 2, sharex=True)).ravel()
    log = numeric and log_spaced(pos)
    for ax, metric in zip(axes, metrics):
        for m in ordered:
            ax.plot(pos, st.panels[metric][stats.methods.index(m)], marker="o", markersize=3, **styles[m].kw())
        ax.set_ylabel(_label(metric, bool(chosen), metric == "settled"))
        ax.grid(True, alpha=0.3)
        if log:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(range(len(xs)), [str(v) for v in xs])
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    for ax in axes[max(len(metrics) - 2, 0):len(metrics)]:
        ax.set_xlabel(st.label or key)
    axes[0].legend(loc="best", fontsize=8)
    others = [k for k in spec.keys if k != key]
    fig.suptitle(f"metrics against {st.label or key}" + (f" (medians over {', '.join(others)})" if others else "")
                 + (" (log axis: log-spaced values)" if log else ""), fontsize=10)
    return save_figure(fig, folder / f"vs_{_safe(key)}", formats)[0]


def _heat_figure(folder: Path, stats: SweepStats, ordered: list[str], formats: Sequence[str]) -> Path:
    from matplotlib.figure import Figure

    from eatrun.report.plots import save_figure

    heat = stats.heat
    assert heat is not None
    (k1, k2), (v1, v2) = heat.keys, heat.values
    metrics = list(heat.maps)
    n = len(ordered)
    fig = Figure(figsize=(max(3.6 * n, 6.0), 3.4 * len(metrics) + 0.6))
    fig.subplots_adjust(**HEAT_MARGINS)
    axes = np.atleast_2d(fig.subplots(len(metrics), n, squeeze=False))
    for i, metric in enumerate(metrics):
        data = np.array([heat.maps[metric][stats.methods.index(m)] for m in ordered], dtype=float)
        finite = data[np.isfinite(data)]
        lo, hi = (0.0, 1.0) if metric == "success" else ((float(finite.min()), float(finite.max()))
                                                          if finite.size else (0.0, 1.0))
        for j, m in enumerate(ordered):
            ax = axes[i, j]
            im = ax.imshow(data[j], origin="lower", aspect="auto", vmin=lo, vmax=hi if hi > lo else lo + 1,
                           cmap="viridis")
            if data[j].size <= 100:  # the values themselves, on small grids
                for (yi, xi), val in np.ndenumerate(data[j]):
                    if np.isfinite(val):
                        text = f"{100 * val:.0f}%" if metric in ("success", "settled") else f"{val:.3g}"
                        ax.text(xi, yi, text, ha="center", va="center", fontsize=6,
                                color="white" if val < lo + 0.5 * (hi - lo) else "black")
            ax.set_xticks(range(len(v2)), [_tick(v) for v in v2], fontsize=7, rotation=45)
            ax.set_yticks(range(len(v1)), [_tick(v) for v in v1], fontsize=7)
            ax.set_title(f"{m.upper()}: {_label(metric, True, metric == 'settled')}", fontsize=9)
            ax.set_xlabel(k2, fontsize=8)
            if j == 0:
                ax.set_ylabel(k1, fontsize=8)
        fig.colorbar(im, ax=list(axes[i]), shrink=0.9)
    fig.suptitle(f"{k1} against {k2}, per method", fontsize=10)
    return save_figure(fig, folder / f"heat_{_safe(k1)}_{_safe(k2)}", formats)[0]


def _tick(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _mc_figure(folder: Path, stats: SweepStats, spec: Any, styles: Any, ordered: list[str],
               formats: Sequence[str]) -> Path:
    from matplotlib.figure import Figure

    from eatrun.report.plots import save_figure

    if stats.chosen:
        panels = [(k, k) for k in stats.chosen if k in stats.ecdfs]
    else:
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
    return save_figure(fig, folder / "distributions", formats)[0]


def _safe(key: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in key)


__all__ = ["GRID_PANELS", "MC_PANELS", "log_spaced", "write_figures"]
