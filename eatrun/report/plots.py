"""Figures of runs in the layout of the paper's Figures 3-8, as pure functions of run data.

Nothing here simulates: every figure function takes ``runs``, a mapping from a method name
("tt", "ndeat", "sdeat" or any other) to :class:`RunData` (the columns of a ``timeseries.csv``,
the ``metrics.json`` and the ``scenario.resolved.yaml`` of one run folder), and returns a
:class:`matplotlib.figure.Figure`. Figures are built on ``Figure`` directly, without pyplot, so no
global backend or figure registry is touched; :func:`save_figure` writes them atomically.

Styles follow the paper (NDEAT solid, SDEAT dashed, TT dash-dotted) with a fixed colour per
method; any other method gets a fallback style by its rank among the unknown names (sorted), so
the same set of names always gets the same styles (:func:`method_styles`).

Figures:

- :func:`fig_pvtol_comparison` (Figures 4-6): Y vs X with the desired path, X-dot vs X, T_d vs t
  with the saturation band, V vs t (log), sigma vs t and the position-error norm vs t.
- :func:`fig_integrator_comparison` (Figure 3): (a) e_x vs r, (b) r-dot = sigma vs t.
- :func:`fig_inputs` (Figure 7): the demanded inputs vs t, one row per input, with the early
  transient clipped by :func:`input_clip_time` and the clip stated in a caption.
- :func:`fig_xy_sigma` (Figure 8): desired and real XY trajectories (equal aspect), sigma vs t.
- :func:`fig_unicycle_comparison` (unicycle, Section 2): Y vs X with the desired path, the heading
  error theta - theta_des(r) vs t, V vs t (log), sigma vs t, the position-error norm vs t and
  r - t vs t.
- :func:`figures_for` picks the set for the runs' plant type.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.layout_engine import PlaceHolderLayoutEngine

from eatrun.io.output import atomic_write
from eatrun.io.rundata import RunData, load_run_data, load_runs

__all__ = [
    "RunData",
    "MethodStyle",
    "load_run_data",
    "load_runs",
    "method_styles",
    "input_clip_time",
    "fig_pvtol_comparison",
    "fig_integrator_comparison",
    "fig_inputs",
    "fig_xy_sigma",
    "fig_unicycle_comparison",
    "heading_error",
    "figures_for",
    "save_figure",
    "CLIP_FACTOR",
    "CAPTION_GID",
    "PNG_DPI",
]

PNG_DPI = 150
CLIP_FACTOR = 5.0
""":func:`input_clip_time` hides the start while any |u| exceeds this many times its run's median |u|."""

CAPTION_GID = "eatrun-caption"
"""The ``gid`` of a figure's bottom caption text (:func:`fig_inputs`), to find it in the figure or SVG."""

DEFAULT_T_D_LIMITS = (0.0, 16.0)


# --------------------------------------------------------------------------- styles


@dataclass(frozen=True)
class MethodStyle:
    label: str
    color: str
    linestyle: Any
    zorder: float

    def kw(self) -> dict[str, Any]:
        return {"label": self.label, "color": self.color, "linestyle": self.linestyle, "zorder": self.zorder,
                "linewidth": 1.6}


_KNOWN: dict[str, MethodStyle] = {
    "ndeat": MethodStyle("NDEAT", "#1f77b4", "-", 2.3),
    "sdeat": MethodStyle("SDEAT", "#2ca02c", "--", 2.2),
    "tt": MethodStyle("TT", "#d62728", "-.", 2.1),
}
_FALLBACK_COLORS = ("#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22")
_FALLBACK_LINESTYLES: tuple[Any, ...] = (":", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)), (0, (1, 1)))


def method_styles(names: Iterable[str]) -> dict[str, MethodStyle]:
    """The style of each method, in plotting order (NDEAT, SDEAT, TT, then the others sorted).

    Known methods have fixed styles; the k-th unknown name (sorted) gets fallback colour k and
    fallback line style k (each cycling), so a given set of names always maps to the same styles.
    """
    names = list(dict.fromkeys(names))
    out = {n: _KNOWN[n] for n in _KNOWN if n in names}
    for k, n in enumerate(sorted(n for n in names if n not in _KNOWN)):
        out[n] = MethodStyle(n, _FALLBACK_COLORS[k % len(_FALLBACK_COLORS)],
                             _FALLBACK_LINESTYLES[k % len(_FALLBACK_LINESTYLES)], 2.0 - 0.01 * k)
    return out


# --------------------------------------------------------------------------- shared helpers


def _check(runs: Mapping[str, RunData]) -> None:
    if not runs:
        raise ValueError("no runs to plot")


def _title(runs: Mapping[str, RunData], what: str) -> str:
    names = list(dict.fromkeys(r.name for r in runs.values()))
    errors = list(dict.fromkeys(_format_error(r) for r in runs.values()))
    errors = [e for e in errors if e]
    title = f"{what}: {', '.join(names)}"
    if errors:
        title += f"; initial error {' | '.join(errors)}"
    return title


def _format_error(run: RunData) -> str:
    """scenario['initial']['error'], restricted to the coordinates the run has an ``e_<k>`` column for."""
    err = (run.scenario.get("initial") or {}).get("error")
    if not isinstance(err, Mapping):
        return ""
    known = [k for k in err if f"e_{k}" in run.columns] or [k for k in err if k != "theta"]
    if float(err.get("theta") or 0.0) != 0.0:
        known.append("theta")  # a heading error (unicycle), in rad
    return ", ".join(f"e_{k}(0) = {float(err[k]):g} {'rad' if k == 'theta' else 'm'}" for k in known)


def _new_figure(runs: Mapping[str, RunData], what: str, nrows: int, ncols: int,
                size: tuple[float, float], caption_room: bool = False) -> tuple[Figure, np.ndarray]:
    _check(runs)
    fig = Figure(figsize=size, layout="constrained")
    if caption_room:
        fig.get_layout_engine().set(rect=(0.0, 0.05, 1.0, 0.95))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False).ravel())
    fig.suptitle(_title(runs, what), fontsize=11)
    return fig, axes


def _plot_methods(ax: Axes, runs: Mapping[str, RunData],
                  xy: Callable[[RunData], tuple[np.ndarray, np.ndarray] | None]) -> None:
    """One line per method through ``xy(run) -> (x, y)`` (None skips the run)."""
    for method, style in method_styles(runs).items():
        data = xy(runs[method])
        if data is not None:
            ax.plot(*data, **style.kw())


def _finish(ax: Axes, xlabel: str, ylabel: str, title: str = "", legend: bool = False,
            unit_line: bool = False) -> None:
    if unit_line:
        ax.axhline(1.0, color="0.5", linewidth=0.8, linestyle=":", zorder=1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(fontsize=8, loc="best")


def _reference(runs: Mapping[str, RunData]) -> RunData:
    """The run whose reference covers the widest span of r (usually TT's): its x_des, y_des draw the path."""
    def span(run: RunData) -> float:
        r = run.col("r") if run.has("r") else np.zeros(1)
        return float(np.nanmax(r) - np.nanmin(r)) if r.size else 0.0

    return max(runs.values(), key=span)


def _draw_desired_path(ax: Axes, runs: Mapping[str, RunData]) -> None:
    ref = _reference(runs)
    if ref.has("x_des", "y_des"):
        ax.plot(ref.col("x_des"), ref.col("y_des"), color="0.55", linewidth=5, alpha=0.6, zorder=1,
                solid_capstyle="round", label="desired path")


def _mark_start(ax: Axes, runs: Mapping[str, RunData], xname: str, yname: str) -> None:
    for method, style in method_styles(runs).items():
        run = runs[method]
        if run.has(xname, yname) and len(run.col(xname)):
            ax.plot(run.col(xname)[0], run.col(yname)[0], marker="o", markersize=5, color=style.color,
                    linestyle="none", zorder=3)


def _error_norm(run: RunData) -> np.ndarray:
    names = [n for n in ("e_x", "e_y") if n in run.columns]
    if not names:
        raise KeyError(f"run {run.name!r} has no position-error column (e_x, e_y)")
    return np.sqrt(sum(run.col(n) ** 2 for n in names))


def _positive(v: np.ndarray) -> np.ndarray:
    return np.where(v > 0, v, np.nan)


def _t_d_limits(runs: Mapping[str, RunData]) -> tuple[float, float]:
    for run in runs.values():
        sat = (run.scenario.get("perturbations") or {}).get("saturation") or {}
        lim = (sat.get("limits") or {}).get("T_d")
        if lim is not None and len(lim) == 2:
            return float(lim[0]), float(lim[1])
    return DEFAULT_T_D_LIMITS


def _saturation_band(ax: Axes, lo: float, hi: float) -> None:
    """Shade the region outside [lo, hi] and draw the limits, keeping both limits in view."""
    y0, y1 = ax.get_ylim()
    pad = 0.05 * (max(y1, hi) - min(y0, lo))
    y0, y1 = min(y0, lo - pad), max(y1, hi + pad)
    ax.axhspan(hi, y1, color="#d62728", alpha=0.08, zorder=0, label="saturated (outside limits)")
    ax.axhspan(y0, lo, color="#d62728", alpha=0.08, zorder=0)
    for v in (lo, hi):
        ax.axhline(v, color="#d62728", linewidth=0.9, linestyle=(0, (4, 2)), zorder=1)
    ax.plot([], [], color="#d62728", linewidth=0.9, linestyle=(0, (4, 2)), label=f"limits [{lo:g}, {hi:g}] N")
    ax.set_ylim(y0, y1)


def _vs_t(name: str) -> Callable[[RunData], tuple[np.ndarray, np.ndarray]]:
    return lambda run: (run.col("t"), run.col(name))


# --------------------------------------------------------------------------- figures


def fig_pvtol_comparison(runs: Mapping[str, RunData]) -> Figure:
    """Figures 4-6 layout (2x3): Y/X, X-dot/X, T_d/t with saturation, V/t (log), sigma/t, |e|/t."""
    fig, ax = _new_figure(runs, "PVTOL", 2, 3, (15.0, 8.5))

    _draw_desired_path(ax[0], runs)
    _plot_methods(ax[0], runs, lambda r: (r.col("x"), r.col("y")))
    _mark_start(ax[0], runs, "x", "y")
    if any(run.path_type == "circle" for run in runs.values()):
        ax[0].set_aspect("equal", adjustable="datalim")
    _finish(ax[0], "X [m]", "Y [m]", "Y vs X", legend=True)

    ref = _reference(runs)
    desired = ref.has("x_des", "r") and len(ref.col("r")) > 1 and bool(np.all(np.diff(ref.col("r")) > 0))
    if desired:
        ax[1].plot(ref.col("x_des"), np.gradient(ref.col("x_des"), ref.col("r")), color="0.55", linewidth=5,
                   alpha=0.6, zorder=1, label="desired, dx_des/dr")
    _plot_methods(ax[1], runs, lambda r: (r.col("x"), r.col("x_dot")))
    _mark_start(ax[1], runs, "x", "x_dot")
    _finish(ax[1], "X [m]", "X-dot [m/s]", "X-dot vs X", legend=desired)

    lo, hi = _t_d_limits(runs)
    _plot_methods(ax[2], runs, lambda r: (r.col("t"), r.col("T_d" if r.has("T_d") else "T_d_applied")))
    _saturation_band(ax[2], lo, hi)
    _finish(ax[2], "t [s]", "T_d [N]", "desired thrust T_d (state, before clipping)", legend=True)

    _plot_methods(ax[3], runs, lambda r: (r.col("t"), _positive(r.col("V"))))
    ax[3].set_yscale("log")
    _finish(ax[3], "t [s]", "V [-]", "Lyapunov function V")

    _plot_methods(ax[4], runs, _vs_t("sigma"))
    _finish(ax[4], "t [s]", "sigma = dr/dt [-]", "tracking rate sigma", unit_line=True)

    _plot_methods(ax[5], runs, lambda r: (r.col("t"), _error_norm(r)))
    _finish(ax[5], "t [s]", "||e|| = sqrt(e_x^2 + e_y^2) [m]", "position error norm")
    return fig


def fig_integrator_comparison(runs: Mapping[str, RunData]) -> Figure:
    """Figure 3 layout: (a) e_x vs r (r = t for TT), (b) r-dot (sigma) vs t."""
    fig, ax = _new_figure(runs, "one-state system", 1, 2, (12.0, 4.8))
    _plot_methods(ax[0], runs, lambda r: (r.col("r"), r.col("e_x")))
    ax[0].axhline(0.0, color="0.5", linewidth=0.8, linestyle=":", zorder=1)
    _finish(ax[0], "r [s]", "e = x - x_des(r) [m]", "(a) error vs path parameter r", legend=True)
    _plot_methods(ax[1], runs, _vs_t("sigma"))
    _finish(ax[1], "t [s]", "r-dot = sigma [-]", "(b) r-dot", legend=True, unit_line=True)
    return fig


_INPUT_UNITS = {"pvtol": {"u1": "N/s", "u2": "-"}, "integrator": {"u": "m/s"},
                "unicycle": {"u1": "m/s", "u2": "rad/s"}}


def _input_names(runs: Mapping[str, RunData]) -> list[str]:
    """Demanded-input columns: ``u``, ``u1``, ``u2``, ... (not the ``*_applied`` ones), in any run."""
    names = {n for run in runs.values() for n in run.columns if n == "u" or (n[:1] == "u" and n[1:].isdigit())}
    return sorted(names, key=lambda n: (len(n), n))


def input_clip_time(runs: Mapping[str, RunData], factor: float = CLIP_FACTOR) -> float | None:
    """The start of the clip of :func:`fig_inputs`, or None when nothing needs hiding.

    Rule: for every run and demanded input u, the threshold is ``factor`` times the median of
    |u| over the whole run; the clip time is the first sample time after which |u| stays at or
    below its threshold until the end, and the figure starts at the latest such time over all
    runs and inputs. Inputs whose median |u| is 0 are ignored. No clip (None) when no sample
    exceeds its threshold, or when the rule would leave nothing (an exceedance at the last sample).
    """
    found = _input_clip(runs, factor)
    return found[0] if found else None


def _input_clip(runs: Mapping[str, RunData], factor: float) -> tuple[float, str] | None:
    """(clip time, "<METHOD> <input>" that sets it) by the rule of :func:`input_clip_time`."""
    _check(runs)
    best: tuple[float, str] | None = None
    for method, style in method_styles(runs).items():
        run = runs[method]
        t = run.col("t")
        for name in _input_names(runs):
            if name not in run.columns:
                continue
            a = np.abs(run.col(name))
            med = float(np.nanmedian(a)) if a.size else 0.0
            if not med > 0:
                continue
            above = np.nonzero(~(a <= factor * med))[0]
            if not len(above):
                continue
            if above[-1] + 1 >= len(t):
                return None
            start = float(t[above[-1] + 1])
            if best is None or start > best[0]:
                best = (start, f"{style.label} {name}")
    return best


def fig_inputs(runs: Mapping[str, RunData], clip_start: float | None = None) -> Figure:
    """Figure 7 layout: each demanded input vs t (one row per input), all methods overlaid.

    The plot starts at ``clip_start`` if given, else at :func:`input_clip_time` (TT's first
    instants would otherwise crush the scale); a caption at the bottom states what is hidden.
    Pass ``clip_start=0`` (or any time at or before the start) to show everything.
    """
    names = _input_names(runs)
    if not names:
        raise KeyError("no demanded-input column (u, u1, u2, ...) in the runs")
    if clip_start is None:
        clip, setter = _input_clip(runs, CLIP_FACTOR) or (None, "")
        why = f"set by {setter}: after it every |u| stays within {CLIP_FACTOR:g}x the median |u| of its run"
    else:
        clip, why = float(clip_start), "clip_start given"
    t0 = min(float(run.col("t")[0]) for run in runs.values())
    clip = clip if clip is not None and clip > t0 else None
    fig, ax = _new_figure(runs, "demanded inputs", len(names), 1, (10.0, 3.2 * len(names) + 1.0),
                          caption_room=clip is not None)
    units = _INPUT_UNITS.get(next(iter(runs.values())).plant_type or "", {})

    def window(name: str) -> Callable[[RunData], tuple[np.ndarray, np.ndarray] | None]:
        def xy(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
            if name not in run.columns:
                return None
            t = run.col("t")
            keep = t >= clip if clip is not None else np.ones(t.shape, bool)
            return t[keep], run.col(name)[keep]
        return xy

    for k, name in enumerate(names):
        _plot_methods(ax[k], runs, window(name))
        ax[k].axhline(0.0, color="0.5", linewidth=0.8, linestyle=":", zorder=1)
        _finish(ax[k], "t [s]", f"{name} [{units.get(name, '?')}]", f"demanded input {name}", legend=k == 0)
    if clip is not None:
        styles = method_styles(runs)
        peaks = "; ".join(
            f"peak |{n}|: " + ", ".join(f"{styles[m].label} {float(np.nanmax(np.abs(runs[m].col(n)))):.3g}"
                                       for m in styles if n in runs[m].columns)
            for n in names)
        fig.text(0.5, 0.012, f"first {clip:.3g} s not shown ({why}). {peaks}",
                 ha="center", va="bottom", fontsize=8, wrap=True, gid=CAPTION_GID)
    return fig


def fig_xy_sigma(runs: Mapping[str, RunData]) -> Figure:
    """Figure 8 layout: desired and real XY trajectories (equal aspect), sigma vs t."""
    fig, ax = _new_figure(runs, "PVTOL", 1, 2, (13.0, 5.6))
    _draw_desired_path(ax[0], runs)
    _plot_methods(ax[0], runs, lambda r: (r.col("x"), r.col("y")))
    _mark_start(ax[0], runs, "x", "y")
    ref = _reference(runs)
    if ref.has("x_des", "y_des"):
        ax[0].plot(ref.col("x_des")[0], ref.col("y_des")[0], marker="s", markersize=7, color="0.3",
                   linestyle="none", zorder=3, label="desired start")
    ax[0].set_aspect("equal", adjustable="datalim")
    _finish(ax[0], "X [m]", "Y [m]", "XY: desired (thick) and real trajectories (o: robot start)", legend=True)
    _plot_methods(ax[1], runs, _vs_t("sigma"))
    _finish(ax[1], "t [s]", "sigma = dr/dt [-]", "tracking rate sigma", legend=True, unit_line=True)
    return fig


def heading_error(run: RunData) -> np.ndarray | None:
    """theta - theta_des(r) wrapped to [-pi, pi) rad, with theta_des = atan2(y_des', x_des') from the
    run's path (rebuilt from its resolved scenario, evaluated at the logged r); None when the run has
    no ``theta`` and ``r`` columns or its scenario has no valid path."""
    from eatrun.errors import EatrunError
    from eatrun.model.paths import PATHS
    from eatrun.util.xp import ARRAY

    path = run.scenario.get("path")
    if not run.has("theta", "r") or not isinstance(path, Mapping) or path.get("type") not in PATHS:
        return None
    cls = PATHS.get(path["type"])
    try:
        X, Y = cls(cls.Config.model_validate(dict(path))).flat(run.col("r"), 1, ARRAY)
    except (ValueError, OSError, EatrunError):  # invalid path data, or a waypoint file not found from here
        return None
    th_des = np.arctan2(np.broadcast_to(Y[1], run.col("r").shape), np.broadcast_to(X[1], run.col("r").shape))
    d = run.col("theta") - th_des
    return (d + np.pi) % (2.0 * np.pi) - np.pi


def fig_unicycle_comparison(runs: Mapping[str, RunData]) -> Figure:
    """Unicycle (Section 2) layout (2x3): Y/X with the desired path, heading error/t, V/t (log),
    sigma/t, position-error norm/t, r - t/t. NDEAT solid, SDEAT dashed, TT dash-dotted."""
    fig, ax = _new_figure(runs, "unicycle", 2, 3, (15.0, 8.5))

    _draw_desired_path(ax[0], runs)
    _plot_methods(ax[0], runs, lambda r: (r.col("x"), r.col("y")))
    _mark_start(ax[0], runs, "x", "y")
    ax[0].set_aspect("equal", adjustable="datalim")
    _finish(ax[0], "X [m]", "Y [m]", "Y vs X (o: robot start)", legend=True)

    def heading(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
        h = heading_error(run)
        return None if h is None else (run.col("t"), h)

    _plot_methods(ax[1], runs, heading)
    ax[1].axhline(0.0, color="0.5", linewidth=0.8, linestyle=":", zorder=1)
    _finish(ax[1], "t [s]", "theta - theta_des(r) [rad]", "heading error")

    _plot_methods(ax[2], runs, lambda r: (r.col("t"), _positive(r.col("V"))))
    ax[2].set_yscale("log")
    _finish(ax[2], "t [s]", "V [m^2]", "Lyapunov function V = (z1^2 + z2^2 + z3^2/k2)/2")

    _plot_methods(ax[3], runs, _vs_t("sigma"))
    _finish(ax[3], "t [s]", "sigma = dr/dt [-]", "tracking rate sigma", unit_line=True)

    _plot_methods(ax[4], runs, lambda r: (r.col("t"), _error_norm(r)))
    _finish(ax[4], "t [s]", "||e|| = sqrt(e_x^2 + e_y^2) [m]", "position error norm")

    _plot_methods(ax[5], runs, lambda r: (r.col("t"), r.col("r") - r.col("t")))
    ax[5].axhline(0.0, color="0.5", linewidth=0.8, linestyle=":", zorder=1)
    _finish(ax[5], "t [s]", "r - t [s]", "reference lag r - t")
    return fig


FIGURES: dict[str, Callable[[Mapping[str, RunData]], Figure]] = {
    "pvtol_comparison": fig_pvtol_comparison,
    "inputs": fig_inputs,
    "xy_sigma": fig_xy_sigma,
    "integrator_comparison": fig_integrator_comparison,
    "unicycle_comparison": fig_unicycle_comparison,
}
"""Every figure by name (the file stem under ``figures/``)."""


def figure_names(runs: Mapping[str, RunData]) -> list[str]:
    """The figure set for the runs' plant: pvtol -> pvtol_comparison, inputs (and xy_sigma on a
    circle path); integrator -> integrator_comparison; unicycle -> unicycle_comparison, inputs.
    Mixed or unknown plants are an error."""
    _check(runs)
    plants = {run.plant_type for run in runs.values()}
    if len(plants) != 1:
        raise ValueError(f"runs of different plant types cannot share a figure: {sorted(map(str, plants))}")
    plant = plants.pop()
    if plant == "pvtol":
        names = ["pvtol_comparison", "inputs"]
        if any(run.path_type == "circle" for run in runs.values()):
            names.append("xy_sigma")
        return names
    if plant == "integrator":
        return ["integrator_comparison"]
    if plant == "unicycle":
        return ["unicycle_comparison", "inputs"]
    raise ValueError(f"no figures defined for plant type {plant!r}")


def figures_for(runs: Mapping[str, RunData]) -> dict[str, Figure]:
    """Every figure of :func:`figure_names`, built."""
    return {name: FIGURES[name](runs) for name in figure_names(runs)}


# --------------------------------------------------------------------------- saving

_METADATA = {"svg": {"Date": None, "Creator": None}, "pdf": {"CreationDate": None, "ModDate": None, "Creator": None,
                                                             "Producer": None},
             "png": {"Software": None}}


def save_figure(fig: Figure, out_base: Path, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Write ``out_base.<fmt>`` for each format (PNG at 150 dpi; SVG/PDF vector), atomically.

    The files carry no date or software stamp and SVG ids use a fixed hash salt, so saving the
    same figure twice gives identical bytes. The figure's layout is computed once and frozen.
    """
    out_base = Path(out_base)
    out_base.parent.mkdir(parents=True, exist_ok=True)
    paths = []
    engine = fig.get_layout_engine()
    if engine is not None and not isinstance(engine, PlaceHolderLayoutEngine):
        # Lay the figure out once and freeze it: every format then shares one layout (about
        # 0.4 s less per extra format) and saving the figure again gives the same bytes.
        engine.execute(fig)
        fig.set_layout_engine("none")
    for fmt in formats:
        fmt = fmt.lower().lstrip(".")
        if fmt not in _METADATA:
            raise ValueError(f"unsupported figure format {fmt!r} (use one of {', '.join(_METADATA)})")
        buf = io.BytesIO()
        with matplotlib.rc_context({"svg.hashsalt": "eatrun", "svg.id": None}):
            fig.savefig(buf, format=fmt, dpi=PNG_DPI, metadata=_METADATA[fmt])
        path = out_base.with_name(f"{out_base.name}.{fmt}")
        atomic_write(path, lambda f, data=buf.getvalue(): f.write(data), mode="wb")
        paths.append(path)
    return paths
