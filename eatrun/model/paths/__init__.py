"""The path library and its registry ``PATHS``.

Every path is planar. ``flat(r, order, xp)`` returns ``(X, Y)`` where ``X[k]`` is the k-th
derivative of x_des with respect to r (likewise Y), for k = 0 .. order. Analytic paths
(sine, circle, line, arc, lemniscate) are in :mod:`~eatrun.model.paths.analytic`, paths made
of pieces (corner, waypoints) in :mod:`~eatrun.model.paths.piecewise`.

Adding a path: write a class with a pydantic ``Config`` and ``flat`` in one of those files
(or a new one), and add one ``PATHS.register`` line here.
"""

from __future__ import annotations

from eatrun.model.paths.analytic import ArcPath, CirclePath, Flat, LemniscatePath, LinePath, SinePath
from eatrun.model.paths.piecewise import CornerPath, WaypointsPath, read_waypoints_csv
from eatrun.util.registry import Registry

PATHS: Registry[type] = Registry("path type")
PATHS.register("sine", SinePath, "x = x0 + A sin(w r), y = y0 (paper Test 1)")
PATHS.register("circle", CirclePath, "constant-speed circle (paper Test 2: equidistant path)")
PATHS.register("line", LinePath, "straight line at constant velocity")
PATHS.register("arc", ArcPath, "constant-speed circular arc (sweep in rad), continuing on its circle")
PATHS.register("lemniscate", LemniscatePath, "figure eight (lemniscate of Gerono), one loop per period")
PATHS.register("corner", CornerPath, "straight segments between corner points, unsmoothed (velocity jumps; C12)")
PATHS.register("waypoints", WaypointsPath, "smooth C4 mission through waypoints (inline or CSV) at a cruise speed")


__all__ = ["PATHS", "ArcPath", "CirclePath", "CornerPath", "Flat", "LemniscatePath", "LinePath", "SinePath",
           "WaypointsPath", "read_waypoints_csv"]
