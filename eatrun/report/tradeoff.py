"""The trade-off figure of a comparison: each method as a point of path error against schedule error.

EAT slows its reference to stay near the robot: it lowers the error against its own reference
and the distance to the path (the path error), and pays in schedule, where the reference is
at time t (the schedule error, the error TT is judged by) and |r - t|. Two panels, one point
per method: (a) path error IAE against schedule error IAE, with the line where they are equal
(TT's schedule error is its error, so TT lies on or above the path error); (b) path error IAE
against max |r - t|. A filled marker: the run completed and settled; hollow: completed, not
settled; X: did not complete (its integrals cover the run until it stopped).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from matplotlib.figure import Figure

from eatrun.io.rundata import RunData
from eatrun.report.style import _finish, _new_figure, failure_text, method_styles
from eatrun.report.sweep_tradeoff import PANELS, PATH_LABEL


def _value(run: RunData, key: str) -> float | None:
    v = run.metrics.get(key)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def tradeoff_points(runs: Mapping[str, RunData], x_key: str) -> dict[str, tuple[float, float]]:
    """Method -> (x = metric ``x_key``, y = path_iae) for the runs whose metrics have both."""
    out = {}
    for method in method_styles(runs):
        x, y = _value(runs[method], x_key), _value(runs[method], "path_iae")
        if x is not None and y is not None:
            out[method] = (x, y)
    return out


def fig_tradeoff(runs: Mapping[str, RunData]) -> Figure:
    """Path error (IAE) against schedule error (IAE) and against max |r - t|, one point per method."""
    fig, ax = _new_figure(runs, "path error against schedule error", 1, 2, (12.0, 5.4))
    styles = method_styles(runs)
    for a, (key, xlabel, title) in zip(ax, PANELS):
        pts = tradeoff_points(runs, key)
        for i, (method, (x, y)) in enumerate(pts.items()):
            st, run = styles[method], runs[method]
            stop = failure_text(run)
            settled = run.metrics.get("settled") is True
            marker = "X" if stop else "o"
            face = st.color if (stop or settled) else "white"
            label = st.label + (f" ({stop})" if stop else "" if settled else " (not settled)")
            a.plot([x], [y], marker=marker, markersize=11, color=st.color, markerfacecolor=face,
                   markeredgecolor=st.color if not stop else "k", linestyle="none", label=label, zorder=3)
            a.annotate(st.label, (x, y), xytext=(8, 6 + 11 * (i % 3)), textcoords="offset points", fontsize=9,
                       color=st.color)
        if pts:
            xmax = max(x for x, _ in pts.values()) or 1.0
            ymax = max(y for _, y in pts.values()) or 1.0
            a.set_xlim(-0.04 * xmax, 1.2 * xmax)
            a.set_ylim(-0.06 * ymax, 1.3 * ymax)
            if key == "schedule_iae":
                big = 2.0 * max(xmax, ymax)
                a.plot([0, big], [0, big], color="0.6", linewidth=0.9, linestyle=":", zorder=1, scalex=False,
                       scaley=False, label="path error = schedule error")
        else:
            a.text(0.5, 0.5, "no path_iae in these runs' metrics (made before eatrun logged it)",
                   ha="center", va="center", transform=a.transAxes, fontsize=9)
        if pts and key == "schedule_iae" and all(r.plant_type == "integrator" for r in runs.values()):
            a.text(0.03, 0.5, "one-coordinate plant: the path (its x axis) holds every x,\nso the path error "
                   "is 0 and only the schedule differs", transform=a.transAxes, fontsize=9, color="0.3")
        _finish(a, xlabel, PATH_LABEL, title, legend=bool(pts))
    return fig
