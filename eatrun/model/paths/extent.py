"""How much of a path there is: the natural closest-point search window and the end point.

Used by the path error (:mod:`eatrun.analysis.metrics`) and by the compiled kernels that fold
it (:mod:`eatrun.engine.compiled`), so both search the same stretch of the path.
"""

from __future__ import annotations

import math
from typing import Any

from eatrun.util.xp import SCALAR

COARSE_STEP = 0.1
"""Spacing (units of r) of the coarse grid of the closest-point search
(:func:`eatrun.analysis.metrics.closest_point`, and the compiled engine's), within its point limits."""
COARSE_POINTS = (101, 513)
"""Fewest and most points of that grid over the search window."""
REFINED = 3
"""The lowest coarse local minima refined (so a near-tie between two parts of the path is
decided on the refined distances, not on the grid's)."""
NEWTON_STEPS = 60
"""Most refinement steps (each sample stops once its step or its bracket is below 1e-14 s)."""

OTHER_PATH_SEARCH = 5.0
"""Half-width (units of r) for a path type with neither a period nor an end."""


def default_path_search(path: Any) -> float:
    """Half-width (units of r) of the closest-point search when ``metrics.path_search`` is null:
    the whole curve.

    Half a period for a periodic path (sine: pi / omega, so the window [r - w, r + w] holds a
    whole period, i.e. the whole segment flown back and forth; circle and arc: half a lap;
    lemniscate: period / 2), the whole mission (its ``duration``) for another path with an end
    (corner, waypoints, min_snap), and infinity for a planar line (the exact projection onto the
    whole line). 3D paths (grid-searched): half a turn of a helix, half the longest period of a
    lissajous curve's moving axes (the figure eight's whole loop), and for a 3D line (no
    closed-form distance) :data:`OTHER_PATH_SEARCH`. Any other path: :data:`OTHER_PATH_SEARCH`.
    A 3D plant's reference (:class:`~eatrun.model.paths.reference3d.Reference3D`) searches as
    its path (``base``). A path class with a period, or with no end, says its window by a
    ``default_search()`` method; the others (with a ``duration``) need none.
    """
    path = getattr(path, "base", path)
    own = getattr(path, "default_search", None)  # a path class's own window (the analytic and 3D paths)
    if callable(own):
        return float(own())
    duration = getattr(path, "duration", None)
    return float(duration) if duration is not None and duration > 0 else OTHER_PATH_SEARCH


def path_end(path: Any, dims: int) -> tuple[float, tuple[float, ...]] | None:
    """(duration, end point p_des(duration) over the first ``dims`` coordinates, m) of a path
    with an end, or None."""
    duration = getattr(path, "duration", None)
    if duration is None:
        return None
    flat = path.flat(float(duration), 0, SCALAR)
    return float(duration), tuple(float(flat[k][0]) for k in range(dims))
