"""A sweep's trade-off figure: each method's runs as a cloud of path error against schedule error.

The comparison's figure (:func:`eatrun.report.tradeoff.fig_tradeoff`) draws each method as one
point; a sweep draws each run as one, so that the trade-off EAT makes (a smaller path error, a
larger schedule error and |r - t|) is seen over every perturbation and initial error swept. Two
panels, as in the comparison: (a) path error IAE against schedule error IAE, with the line where
they are equal; (b) path error IAE against max |r - t|.

A sweep of any size draws a bounded cloud: per method at most :data:`CLOUD_POINTS` runs, those of
smallest :func:`run_hash` of their run index (a fixed bijection of the integers, so the sample
is the same on every machine and numpy version, does not depend on the order the rows were
read, and is uniform over the runs whatever the grid's structure). The figure's title says when
a method's cloud is such a sample. Markers as in the comparison: filled, the run completed and
settled; hollow, completed and not settled; X (black edge), did not complete (its integrals
cover the run until it stopped). A row that repeats another run (``same_as``, a rate-law key
the method does not read) is not drawn again, and a run without the two metrics is not drawn;
the title counts both. A method drawn under another has larger markers (NDEAT smallest, on top),
so runs of two methods that land on the same point show as concentric markers.

Computing the clouds (:func:`tradeoff_clouds`) is numpy only; drawing (:func:`draw_tradeoff`)
imports matplotlib.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CLOUD_POINTS = 1000
"""Most runs drawn per method in a sweep's trade-off figure (enough for the cloud's shape; 4,000
markers per panel for four methods save in about 0.3-0.6 s per format on this machine)."""

PATH_LABEL = "path error IAE = integral of distance to the path dt [m s]"
PANELS = (("schedule_iae", "schedule error IAE = integral of ||p - p_des(r(0) + t)|| dt [m s]",
           "(a) path error against schedule error"),
          ("max_abs_r_minus_t", "max |r - t| [s]", "(b) path error against the reference's lag or lead"))
"""(metric on the x axis, its label, the panel's title), shared with the comparison's figure."""

SETTLED, NOT_SETTLED, FAILED = 0, 1, 2
"""Kinds of a drawn run: completed and settled; completed, not settled; did not complete."""

_KIND_TEXT = {SETTLED: "completed and settled", NOT_SETTLED: "completed, not settled",
              FAILED: "did not complete"}


@dataclass
class Cloud:
    """The runs of one method drawn in a sweep's trade-off figure (arrays in run order)."""

    method: str
    runs: int
    """Rows of this method in the table."""
    candidates: int
    """Of those, the runs that can be drawn: simulated (not a ``same_as`` copy of another run)
    and with a finite path_iae and schedule_iae."""
    failed: int
    """Runs of this method (copies excluded) that did not complete, drawn or not."""
    copies: int
    """Rows repeating another run (``same_as``), not drawn."""
    run: np.ndarray
    """Run indices drawn (int64, increasing): all candidates, or :data:`CLOUD_POINTS` of them."""
    path_iae: np.ndarray
    schedule_iae: np.ndarray
    max_abs_r_minus_t: np.ndarray
    """NaN where a drawn run has no value (it is then left out of panel (b) only)."""
    kind: np.ndarray
    """:data:`SETTLED`, :data:`NOT_SETTLED` or :data:`FAILED` per drawn run (int8)."""

    @property
    def sampled(self) -> bool:
        """Whether the cloud is a sample (fewer runs drawn than can be drawn)."""
        return self.run.size < self.candidates


def run_hash(run: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer of each run index (uint64): a bijection, so distinct runs never tie.

    Parameters
    ----------
    run
        Run indices (non-negative integers).
    """
    z = np.asarray(run).astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


class CloudSampler:
    """Each method's cloud, fed a slice of rows at a time (a row group of ``sweep.parquet``):
    it keeps at most ``most`` runs per method, those of smallest :func:`run_hash` so far, so the
    clouds are the same whatever the slices (the ``most`` runs of smallest hash over every run)
    and the memory is bounded by ``most`` plus one slice.

    Parameters
    ----------
    methods
        The method names (``methods[mcode]``).
    most
        Most runs per method.
    """

    FIELDS = ("run", "path_iae", "schedule_iae", "max_abs_r_minus_t", "kind")

    def __init__(self, methods: Sequence[str], most: int = CLOUD_POINTS) -> None:
        self.methods = list(methods)
        self.most = most
        self.counts = np.zeros((len(self.methods), 4), dtype=np.int64)
        """[method] -> rows, candidates, failed, copies"""
        self.kept: list[dict[str, np.ndarray]] = [
            {"hash": np.zeros(0, dtype=np.uint64), "run": np.zeros(0, dtype=np.int64),
             "path_iae": np.zeros(0), "schedule_iae": np.zeros(0), "max_abs_r_minus_t": np.zeros(0),
             "kind": np.zeros(0, dtype=np.int8)} for _ in self.methods]

    def add(self, run: np.ndarray, mcode: np.ndarray, completed: np.ndarray, settled: np.ndarray,
            path_iae: np.ndarray, schedule_iae: np.ndarray, max_abs_r_minus_t: np.ndarray,
            copied: np.ndarray | None = None) -> None:
        """Add a slice of rows (the arguments as in :func:`tradeoff_clouds`)."""
        run = np.asarray(run, dtype=np.int64)
        own = np.ones(run.size, dtype=bool) if copied is None else ~np.asarray(copied, dtype=bool)
        drawable = own & np.isfinite(path_iae) & np.isfinite(schedule_iae)
        for k in range(len(self.methods)):
            mine = mcode == k
            self.counts[k] += (int(mine.sum()), int((mine & drawable).sum()), int((mine & own & ~completed).sum()),
                               int((mine & ~own).sum()))
            rows = np.flatnonzero(mine & drawable)
            if rows.size == 0:
                continue
            kind = np.where(~completed[rows], FAILED, np.where(settled[rows], SETTLED, NOT_SETTLED)).astype(np.int8)
            new = {"hash": run_hash(run[rows]), "run": run[rows], "path_iae": np.asarray(path_iae[rows], dtype=float),
                   "schedule_iae": np.asarray(schedule_iae[rows], dtype=float),
                   "max_abs_r_minus_t": np.asarray(max_abs_r_minus_t[rows], dtype=float), "kind": kind}
            both = {f: np.concatenate([self.kept[k][f], new[f]]) for f in new}
            if both["hash"].size > self.most:
                keep = np.argpartition(both["hash"], self.most - 1)[:self.most] if self.most > 0 else \
                    np.zeros(0, dtype=np.int64)
                both = {f: v[keep] for f, v in both.items()}
            self.kept[k] = both

    def clouds(self) -> dict[str, Cloud] | None:
        """Method -> :class:`Cloud` (its runs in run order); None when no run can be drawn."""
        if not self.counts[:, 1].any():
            return None
        out = {}
        for k, method in enumerate(self.methods):
            kept = self.kept[k]
            order = np.argsort(kept["run"], kind="stable")
            rows, candidates, failed, copies = (int(c) for c in self.counts[k])
            out[method] = Cloud(method, rows, candidates, failed, copies, *(kept[f][order] for f in self.FIELDS))
        return out


def tradeoff_clouds(run: np.ndarray, mcode: np.ndarray, methods: Sequence[str], completed: np.ndarray,
                    settled: np.ndarray, path_iae: np.ndarray, schedule_iae: np.ndarray,
                    max_abs_r_minus_t: np.ndarray, copied: np.ndarray | None = None,
                    most: int = CLOUD_POINTS) -> dict[str, Cloud] | None:
    """Each method's cloud of the trade-off figure, from the columns of a sweep's table (all at
    once; :class:`CloudSampler` takes them a slice at a time, with the same result).

    Parameters
    ----------
    run, mcode
        Each row's run index (distinct) and method code (``methods[mcode[i]]``).
    methods
        The method names.
    completed, settled
        Whether each row's run completed, and whether it settled (booleans).
    path_iae, schedule_iae, max_abs_r_minus_t
        The metrics (m s, m s, s; NaN where a row has none).
    copied
        Whether each row repeats another run (``same_as``); None: no row does.
    most
        Most runs per method.

    Returns
    -------
    dict or None
        Method -> :class:`Cloud`, in the order of ``methods``; None when no run can be drawn
        (a table without the path and schedule metrics).
    """
    sampler = CloudSampler(methods, most)
    sampler.add(run, mcode, completed, settled, path_iae, schedule_iae, max_abs_r_minus_t, copied)
    return sampler.clouds()


def caption(clouds: Mapping[str, Cloud]) -> str:
    """The figure's title: what is drawn, whether it is a sample, what the markers mean, what is left out."""
    sampled = [c for c in clouds.values() if c.sampled]
    most = max((c.run.size for c in sampled), default=0)
    lines = ["path error against schedule error, each run a point" + ("" if sampled else ": every run")]
    if sampled:
        lines.append(f"a deterministic sample of {most:,} runs per method with more (the runs of smallest hashed "
                     "run index); the tables have every run")
    lines.append("filled: completed and settled; hollow: completed, not settled; X: did not complete (its "
                 "integrals up to where it stopped)")
    left = []
    failed = sum(c.failed for c in clouds.values())
    if failed:
        left.append(f"{failed:,} runs did not complete")
    copies = sum(c.copies for c in clouds.values())
    if copies:
        left.append(f"{copies:,} rows repeat another run (same_as) and are not drawn again")
    missing = sum(c.runs - c.copies - c.candidates for c in clouds.values())
    if missing:
        left.append(f"{missing:,} runs without path_iae or schedule_iae are not drawn")
    if left:
        lines.append("; ".join(left))
    return "\n".join(lines)


def fig_tradeoff_cloud(clouds: Mapping[str, Cloud], styles: Mapping[str, Any], ordered: Sequence[str]) -> Figure:
    """The trade-off figure of a sweep, the methods in the order ``ordered``.

    Each drawn group of runs is one scatter collection with ``gid``
    ``tradeoff:<method>:<kind>:<metric on x>`` (kind ``settled``, ``not_settled`` or ``failed``),
    its offsets the (x, path_iae) of those runs in run order.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    text = caption(clouds)
    fig = Figure(figsize=(12.0, 6.0))
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.1, top=0.925 - 0.042 * text.count("\n"), wspace=0.2)
    axes = fig.subplots(1, 2)
    names = {SETTLED: "settled", NOT_SETTLED: "not_settled", FAILED: "failed"}
    for ax, (key, xlabel, title) in zip(axes, PANELS):
        xmax = ymax = 0.0
        handles = []
        for rank, m in enumerate(ordered):
            c = clouds[m]
            st = styles[m]
            x = getattr(c, key)
            grow = 1.0 + rank  # a method drawn under another has larger markers: equal runs stay visible
            for kind in (SETTLED, NOT_SETTLED, FAILED):
                sel = (c.kind == kind) & np.isfinite(x)
                if not sel.any():
                    continue
                xs, ys = x[sel], c.path_iae[sel]
                xmax, ymax = max(xmax, float(xs.max())), max(ymax, float(ys.max()))
                if kind == FAILED:
                    kw: dict[str, Any] = {"marker": "X", "s": 40 * grow, "facecolors": st.color, "edgecolors": "k",
                                          "linewidths": 0.6}
                elif kind == SETTLED:
                    kw = {"marker": "o", "s": 12 * grow, "facecolors": st.color, "edgecolors": "none", "alpha": 0.75}
                else:
                    kw = {"marker": "o", "s": 16 * grow, "facecolors": "none", "edgecolors": st.color,
                          "linewidths": 0.8}
                ax.scatter(xs, ys, zorder=st.zorder + (1 if kind == FAILED else 0),
                           gid=f"tradeoff:{m}:{names[kind]}:{key}", rasterized=c.run.size > 500, **kw)
            drawn = f"{c.run.size:,} of {c.candidates:,} runs" if c.sampled else f"{c.run.size:,} runs"
            handles.append(Line2D([], [], marker="o", linestyle="none", color=st.color, label=f"{st.label} ({drawn})"))
        for kind in (NOT_SETTLED, FAILED):
            if any(bool((clouds[m].kind == kind).any()) for m in ordered):
                marker = {"marker": "o", "markerfacecolor": "none"} if kind == NOT_SETTLED else \
                    {"marker": "X", "markerfacecolor": "0.6", "markeredgecolor": "k"}
                handles.append(Line2D([], [], linestyle="none", color="0.3", label=_KIND_TEXT[kind], **marker))
        if key == "schedule_iae" and xmax > 0:
            big = 2.0 * max(xmax, ymax)
            ax.plot([0, big], [0, big], color="0.6", linewidth=0.9, linestyle=":", zorder=1, scalex=False,
                    scaley=False)
            handles.append(Line2D([], [], color="0.6", linewidth=0.9, linestyle=":",
                                  label="path error = schedule error"))
        if xmax > 0 or ymax > 0:
            ax.set_xlim(-0.04 * (xmax or 1.0), 1.08 * (xmax or 1.0))
            ax.set_ylim(-0.06 * (ymax or 1.0), 1.12 * (ymax or 1.0))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(PATH_LABEL)
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(text, fontsize=10)
    return fig


def draw_tradeoff(folder: Path, clouds: Mapping[str, Cloud], styles: Mapping[str, Any], ordered: Sequence[str],
                  formats: Sequence[str]) -> Path:
    """Save :func:`fig_tradeoff_cloud` as ``folder/tradeoff.<fmt>``; returns the first file."""
    from eatrun.report.style import save_figure

    return save_figure(fig_tradeoff_cloud(clouds, styles, ordered), folder / "tradeoff", formats)[0]


__all__ = ["CLOUD_POINTS", "Cloud", "CloudSampler", "FAILED", "NOT_SETTLED", "PANELS", "SETTLED", "caption",
           "draw_tradeoff", "fig_tradeoff_cloud", "run_hash", "tradeoff_clouds"]
