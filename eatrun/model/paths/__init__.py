"""The path library and its registry ``PATHS``.

A planar path (``dims`` 2) has ``flat(r, order, xp)`` returning ``(X, Y)`` where ``X[k]`` is
the k-th derivative of x_des with respect to r (likewise Y), for k = 0 .. order; a 3D path
(``dims`` 3) returns ``(X, Y, Z)``. Analytic planar paths (sine, circle, line, arc, lemniscate)
are in :mod:`~eatrun.model.paths.analytic`, paths made of pieces (corner, waypoints) in
:mod:`~eatrun.model.paths.piecewise`, the 3D paths in :mod:`~eatrun.model.paths.spatial`
(helix, lissajous; ``line`` is 3D with a 3-element start and velocity) and
:mod:`~eatrun.model.paths.min_snap`. A 3D plant flies a planar path at the altitude ``z`` of
its config (:func:`~eatrun.model.paths.yaw.lift_z`) and every path with the yaw reference of
its ``yaw`` key (:mod:`~eatrun.model.paths.yaw`).

Adding a path: write a class with a pydantic ``Config`` and ``flat`` in one of those files
(or a new one), and add one ``PATHS.register`` line here naming it (``"module:Class"``): its
module is imported when a scenario names the path type (the first ``PATHS.get``), so a run
imports only its own path's module. The classes and helpers below are importable from here
too; they are loaded from their module on first use (PEP 562).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from eatrun.errors import EatrunError
from eatrun.model.paths.extent import default_path_search, path_end
from eatrun.util.lazy import lazy_names
from eatrun.util.registry import Registry

if TYPE_CHECKING:
    from eatrun.model.paths.analytic import ArcPath, CirclePath, Flat, LemniscatePath, LinePath, SinePath
    from eatrun.model.paths.min_snap import MinSnapPath
    from eatrun.model.paths.piecewise import CornerPath, WaypointsPath, read_waypoints_csv
    from eatrun.model.paths.spatial import HelixPath, LissajousPath
    from eatrun.model.paths.yaw import Yaw, YawConfig, lift_z, yaw_fixed, yaw_tangent

PATHS: Registry[type] = Registry("path type")
PATHS.register("sine", "eatrun.model.paths.analytic:SinePath", "x = x0 + A sin(w r), y = y0 (paper Test 1)")
PATHS.register("circle", "eatrun.model.paths.analytic:CirclePath",
               "constant-speed circle (paper Test 2: equidistant path)")
PATHS.register("line", "eatrun.model.paths.analytic:LinePath",
               "straight line at constant velocity (3D with a 3-element start and velocity)")
PATHS.register("arc", "eatrun.model.paths.analytic:ArcPath",
               "constant-speed circular arc (sweep in rad), continuing on its circle")
PATHS.register("lemniscate", "eatrun.model.paths.analytic:LemniscatePath",
               "figure eight (lemniscate of Gerono), one loop per period")
PATHS.register("corner", "eatrun.model.paths.piecewise:CornerPath",
               "straight segments between corner points, unsmoothed (velocity jumps; C12)")
PATHS.register("waypoints", "eatrun.model.paths.piecewise:WaypointsPath",
               "smooth C4 mission through waypoints (inline or CSV) at a cruise speed")
PATHS.register("helix", "eatrun.model.paths.spatial:HelixPath",
               "3D: helix about a vertical axis at constant speed, climb per turn")
PATHS.register("lissajous", "eatrun.model.paths.spatial:LissajousPath",
               "3D: a sinusoid per axis (preset figure8: horizontal figure eight)")
PATHS.register("min_snap", "eatrun.model.paths.min_snap:MinSnapPath",
               "3D: minimum-snap degree-7 mission through waypoints, rest to rest")


def path_positions(path: Any, r: np.ndarray, dims: int = 2) -> tuple[np.ndarray, ...] | None:
    """The reference position of a path at the path parameters ``r``, m.

    Parameters
    ----------
    path
        A path section: the validated config of a registered path type (a loaded scenario's
        ``scenario.path``) or the mapping of a ``scenario.resolved.yaml``.
    r
        Path parameters (s of reference time).
    dims
        Coordinates wanted: 2 gives (x_des, y_des); 3 gives (x_des, y_des, z_des), a planar
        path at the altitude of its section's ``z`` (1 m when it has none), as a 3D plant flies it.

    Returns
    -------
    tuple of arrays or None
        Every array has the shape of ``r``; None when the path cannot be rebuilt (an unknown
        type, invalid data, or a waypoint file that is not found from here).
    """
    from eatrun.util.xp import ARRAY

    r = np.asarray(r, dtype=float)
    ptype = path.get("type") if isinstance(path, Mapping) else getattr(path, "type", None)
    if not isinstance(ptype, str) or ptype not in PATHS:
        return None
    cls = PATHS.get(ptype)
    try:
        cfg = cls.Config.model_validate(dict(path)) if isinstance(path, Mapping) else path
        flat = cls(cfg).flat(r, 0, ARRAY)
    except (ValueError, OSError, EatrunError):
        return None
    coords = [axis[0] for axis in flat]
    if dims == 3 and len(coords) == 2:
        coords.append(float(getattr(cfg, "z", 1.0)))
    return tuple(np.array(np.broadcast_to(np.asarray(c, float), r.shape)) for c in coords[:dims])


_MODULE_OF = {
    **dict.fromkeys(("ArcPath", "CirclePath", "Flat", "LemniscatePath", "LinePath", "SinePath"), ".analytic"),
    "MinSnapPath": ".min_snap",
    **dict.fromkeys(("CornerPath", "WaypointsPath", "read_waypoints_csv"), ".piecewise"),
    **dict.fromkeys(("HelixPath", "LissajousPath"), ".spatial"),
    **dict.fromkeys(("Yaw", "YawConfig", "lift_z", "yaw_fixed", "yaw_tangent"), ".yaw"),
}
"""The names defined in a submodule -> that module (of this package), loaded on first use."""

__all__ = ["PATHS", "path_positions", "ArcPath", "CirclePath", "CornerPath", "Flat", "HelixPath", "LemniscatePath",
           "LinePath", "LissajousPath", "MinSnapPath", "SinePath", "WaypointsPath", "Yaw", "YawConfig",
           "default_path_search", "lift_z", "path_end", "read_waypoints_csv", "yaw_fixed", "yaw_tangent"]
__getattr__, __dir__ = lazy_names(__name__, _MODULE_OF)
