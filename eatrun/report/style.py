"""What every figure shares: method styles, figure titles, the line-per-method helper and
atomic, reproducible saving (:func:`save_figure`). Pure functions of run data, no pyplot."""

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
from eatrun.io.rundata import RunData, perturbations_in_effect

PNG_DPI = 150
CAPTION_GID = "eatrun-caption"
"""The ``gid`` of a figure's bottom caption text (:func:`eatrun.report.inputs.fig_inputs`), to find
it in the figure or SVG."""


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
    "pf": MethodStyle("PF", "#9467bd", ":", 2.05),
}
_FALLBACK_COLORS = ("#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22")
_FALLBACK_LINESTYLES: tuple[Any, ...] = (":", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)), (0, (1, 1)))


def method_styles(names: Iterable[str]) -> dict[str, MethodStyle]:
    """The style of each method, in plotting order (NDEAT, SDEAT, TT, PF, then the others sorted).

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
    """"<what>: <scenario>; initial error ...", and on a second line the perturbations in effect."""
    names = list(dict.fromkeys(r.name for r in runs.values()))
    errors = list(dict.fromkeys(_format_error(r) for r in runs.values()))
    errors = [e for e in errors if e]
    title = f"{what}: {', '.join(names)}"
    if errors:
        title += f"; initial error {' | '.join(errors)}"
    perturbed = list(dict.fromkeys("; ".join(perturbations_in_effect(r.scenario)) for r in runs.values()))
    perturbed = [p for p in perturbed if p]
    title += "\n" + (" | ".join(perturbed) if perturbed else "no perturbation")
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


def failure_text(run: RunData) -> str | None:
    """"<status> at t = ... s" for a run that did not complete, else None."""
    status = run.metrics.get("status", "completed")
    if status == "completed":
        return None
    t = run.metrics.get("t_event", run.metrics.get("t_end"))
    return f"{status} at t = {float(t):.4g} s" if t is not None else str(status)


def _plot_methods(ax: Axes, runs: Mapping[str, RunData],
                  xy: Callable[[RunData], tuple[np.ndarray, np.ndarray] | None], **kw: Any) -> None:
    """One line per method through ``xy(run) -> (x, y)`` (None skips the run); a run that did
    not complete ends in a black-edged X marker where it stopped, labelled with its status and
    time. ``kw`` overrides the line style (e.g. a thinner line for the applied inputs)."""
    for method, style in method_styles(runs).items():
        data = xy(runs[method])
        if data is None:
            continue
        line = {**style.kw(), **kw}
        ax.plot(*data, **line)
        stop = failure_text(runs[method])
        x, y = np.asarray(data[0], dtype=float), np.asarray(data[1], dtype=float)
        if stop is not None and x.size and not kw:
            ax.plot(x[-1:], y[-1:], marker="X", markersize=10, color=style.color, markeredgecolor="k",
                    linestyle="none", zorder=4, label=f"{style.label} {stop}")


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
