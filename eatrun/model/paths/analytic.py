"""Reference paths q_des(r): planar flat outputs and their analytic r-derivatives.

Every path is planar. ``flat(r, order, xp)`` returns ``(X, Y)`` where ``X[k]`` is the k-th
derivative of the x coordinate with respect to the path parameter r (m / unit-r^k), for
k = 0..order; likewise ``Y``. One-dimensional plants use ``X`` only. With the scalar namespace
(:data:`eatrun.util.xp.SCALAR`) r is a float and every element a float (the solver's inner loop:
each scalar call costs about 1-5 microseconds); with :data:`eatrun.util.xp.ARRAY` r is a numpy array
and the elements are arrays of its shape (or floats, for a coordinate that is constant).

The parameter r has the units of time on the reference (r = t under trajectory tracking),
so a derivative with respect to r is a velocity, acceleration, ... of the reference robot.

Every path also has a ``duration`` (unit r, or ``None``): the interval [0, duration] over
which its data define it (an arc's sweep, a polyline's or a waypoint mission's last point).
Outside that interval each path documents its extension; :mod:`eatrun.scenario.feasibility` checks a
path with a finite duration against the plant's input limits over that interval.

Each path's equations are written once, as a *kernel function* ``<name>_flat(p, o, r)`` of its
parameter vector (``p[o], p[o + 1], ...``, the class's ``params``) that returns the derivatives
0..4 of (x_des, y_des) at r, against the polymorphic primitives of :mod:`eatrun.util.xp`: the
same function serves the scipy engine (floats), post-processing (arrays) and, compiled, the batch
engine (:mod:`eatrun.engine.compiled`). ``flat(r, order, xp)`` is the class's interface to it
(orders above 4, used only by the smoothness tests, have their own formula).

Adding a path: write a class with a pydantic ``Config``, ``params`` and a ``kernel`` function,
and register it in :data:`eatrun.model.paths.PATHS`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from eatrun.model.paths.extent import OTHER_PATH_SEARCH
from eatrun.model.paths.yaw import PlanarPathKeys, SpatialPathKeys
from eatrun.util.xp import kernel_helper, sincos

Flat = tuple[tuple[Any, ...], tuple[Any, ...]]
Flat3 = tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]]
Terms = tuple[tuple[float, bool], ...]
"""(coefficient, use_sin) per derivative order: the k-th derivative is coef_k * (sin or cos)(theta)."""


def _trig_terms(amplitude: float, omega: float, order: int, base: Literal["sin", "cos"]) -> Terms:
    """Derivatives 0..order of ``amplitude * base(theta)`` with d theta / dr = omega, as terms.

    d/dr sin = w cos, d/dr cos = -w sin: the cycle (s, c, -s, -c) for sin, (c, -s, -c, s) for cos.
    """
    cycle = ((1.0, True), (1.0, False), (-1.0, True), (-1.0, False)) if base == "sin" else \
        ((1.0, False), (-1.0, True), (-1.0, False), (1.0, True))
    return tuple((amplitude * omega**k * cycle[k % 4][0], cycle[k % 4][1]) for k in range(order + 1))


def _eval_terms(terms: Terms, s: Any, c: Any, offset: float) -> tuple[Any, ...]:
    """Evaluate :func:`_trig_terms` at sin(theta) = s, cos(theta) = c, adding ``offset`` to order 0."""
    out = [a * (s if use_sin else c) for a, use_sin in terms]
    out[0] = out[0] + offset
    return tuple(out)


def _trig_derivatives(theta: Any, omega: float, amplitude: float, order: int, xp: Any,
                      base: str) -> tuple[Any, ...]:
    """Derivatives 0..order of ``amplitude * base(theta)`` with d theta / dr = omega."""
    terms = _trig_terms(amplitude, omega, order, "sin" if base == "sin" else "cos")
    return _eval_terms(terms, xp.sin(theta), xp.cos(theta), 0.0)


def _constant(value: float, order: int) -> tuple[float, ...]:
    return (value,) + (0.0,) * order


def fill_defaults(model: Any, **values: Any) -> None:
    """Replace field values of a frozen pydantic model in its after-validator (defaults that
    depend on other fields: a model-level before-validator would turn off pydantic's strict
    JSON validation of the loader, where a JSON list is a tuple). The keys stay unset
    (``model_fields_set``); a dump holds the filled values, so it validates to the same model."""
    for k, v in values.items():
        model.__dict__[k] = v


def _set(obj: Any, **values: Any) -> None:
    """Set precomputed attributes on a frozen dataclass."""
    for k, v in values.items():
        object.__setattr__(obj, k, v)


KERNEL_ORDER = 4
"""Every kernel function returns the derivatives 0..KERNEL_ORDER of x_des and y_des."""


class KernelPath:
    """``flat`` through the class's kernel function (``kernel(params, 0, r)``)."""

    dims: ClassVar[int] = 2
    """Coordinates of the path: 2 (planar: the kernel returns (X, Y)) or 3 (:class:`KernelPath3`)."""
    kernel: ClassVar[Any]
    distance_kernel: ClassVar[Any] = None
    """The closed-form distance to the path over a search window (the compiled engine's path
    error), or None: the compiled engine searches a grid (see ``line_distance``)."""
    closest_point_form: ClassVar[str | None] = None
    """The exact closest point the path error uses instead of a grid search
    (:func:`eatrun.analysis.metrics.closest_point`): ``"line"`` (a line, also in 3D),
    ``"polyline"`` (straight pieces: the corner path), ``"sine"`` (the segment the sine path
    flies back and forth), or None."""
    params: tuple[float, ...]

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r (m / unit-r^k).

        Parameters
        ----------
        r
            Path parameter (unit r): a float or a numpy array.
        order
            Highest derivative returned.
        xp
            Kept for the callers' interface (the kernel functions are polymorphic).
        """
        if order > KERNEL_ORDER:
            return self.flat_high(r, order, xp)
        X, Y = type(self).kernel(self.params if type(r) is float else self.params_array, 0, r)
        return X[: order + 1], Y[: order + 1]

    @functools.cached_property
    def params_array(self) -> np.ndarray:
        """``params`` as an array (index arrays over samples need one)."""
        return np.asarray(self.params, dtype=float)

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        raise ValueError(f"path '{getattr(self, 'name', '?')}' has derivatives up to order {KERNEL_ORDER} only")


class KernelPath3(KernelPath):
    """A 3D path: ``kernel(params, 0, r) -> (X, Y, Z)``, ``flat`` returns the three tuples.

    No closed-form distance (``distance_kernel`` None): the compiled engine grid-searches 3D paths.
    """

    dims: ClassVar[int] = 3

    def flat(self, r: Any, order: int, xp: Any) -> Flat3:  # type: ignore[override]
        """Derivatives 0..order of (x_des, y_des, z_des) at r (m / unit-r^k); see :meth:`KernelPath.flat`."""
        if order > KERNEL_ORDER:
            return self.flat_high(r, order, xp)
        X, Y, Z = type(self).kernel(self.params if type(r) is float else self.params_array, 0, r)
        return X[: order + 1], Y[: order + 1], Z[: order + 1]

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat3:  # type: ignore[override]
        raise ValueError(f"path '{getattr(self, 'name', '?')}' has derivatives up to order {KERNEL_ORDER} only")


def sine_flat(p: Any, o: int, r: Any) -> Flat:
    """x_des = x0 + A sin(w r), y_des = y0 (axis x; swapped for axis y).
    p[o:o + 5] = (A, w, x0, y0, axis: 0 for x, 1 for y)."""
    A, w, x0, y0, axis = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4]
    s, c = sincos(w * r)
    w2 = w * w
    m1, m2, m3, m4 = A * w * c, -A * w2 * s, -A * w2 * w * c, A * w2 * w2 * s
    if axis == 0.0:
        return (x0 + A * s, m1, m2, m3, m4), (y0, 0.0, 0.0, 0.0, 0.0)
    return (x0, 0.0, 0.0, 0.0, 0.0), (y0 + A * s, m1, m2, m3, m4)


def circle_flat(p: Any, o: int, r: Any) -> Flat:
    """(x, y) = center + R (cos phi, sin phi), phi = phi0 + w r (circle and arc).
    p[o:o + 5] = (cx, cy, R, w, phi0)."""
    cx, cy, R, w, phi0 = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4]
    s, c = sincos(phi0 + w * r)
    a1, a2 = R * w, R * w * w
    a3, a4 = a2 * w, a2 * w * w
    return ((cx + R * c, -a1 * s, -a2 * c, a3 * s, a4 * c),
            (cy + R * s, a1 * c, -a2 * s, -a3 * c, a4 * s))


def line_flat(p: Any, o: int, r: Any) -> Flat:
    """(x, y) = start + velocity r. p[o:o + 4] = (x0, y0, vx, vy)."""
    x0, y0, vx, vy = p[o], p[o + 1], p[o + 2], p[o + 3]
    return (x0 + vx * r, vx, 0.0, 0.0, 0.0), (y0 + vy * r, vy, 0.0, 0.0, 0.0)


def line_flat3(p: Any, o: int, r: Any) -> Flat3:
    """(x, y, z) = start + velocity r. p[o:o + 6] = (x0, y0, z0, vx, vy, vz)."""
    x0, y0, z0, vx, vy, vz = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4], p[o + 5]
    return ((x0 + vx * r, vx, 0.0, 0.0, 0.0), (y0 + vy * r, vy, 0.0, 0.0, 0.0),
            (z0 + vz * r, vz, 0.0, 0.0, 0.0))


def lemniscate_flat(p: Any, o: int, r: Any) -> Flat:
    """x = xc + a sin(phi), y = yc + (a / 2) sin(2 phi), phi = phase + w r.
    p[o:o + 5] = (xc, yc, a, w, phase)."""
    cx, cy, a, w, phase = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4]
    s, c = sincos(phase + w * r)
    s2, c2 = 2.0 * s * c, c * c - s * s  # sin, cos of 2 phi
    w2 = w * w
    b, v = 0.5 * a, 2.0 * w
    v2 = v * v
    return ((cx + a * s, a * w * c, -a * w2 * s, -a * w2 * w * c, a * w2 * w2 * s),
            (cy + b * s2, b * v * c2, -b * v2 * s2, -b * v2 * v * c2, b * v2 * v2 * s2))


# ----------------------------------------------------------------------------------- sine, circle


# --------------------------------------------------------------------------- closest-point distances
# The compiled engine's path error: the distance from a position to the path over the search
# window s in [r - W, r + W], in closed form (eatrun.analysis.metrics.closest_point, a grid
# search with Newton refinement, is the reference; tests hold them together). Signature
# ``<name>_distance(p, o, px, py, r, W, planar)``: with ``planar`` False the position is px
# alone, against the path's x. Scalar code (the compiled engine's), declared by a path class
# as ``distance_kernel``; a path without one is searched on a grid (eatrun.engine.compiled.generate).


@kernel_helper
def _sinusoid_dist(u: float, v: float, A: float, w: float, ph: float, r: float, W: float) -> float:
    """min over s in [r - W, r + W] of sqrt((u - A sin(w s + ph))^2 + v^2), exactly.

    The interior minima are where sin(w s + ph) = clip(u / A, -1, 1) (the roots, or the nearer
    turning point beyond the segment); the value there is the global one. When no such point
    is in the window (a window shorter than a period), the minimum is at a window end."""
    if A == 0.0:
        return math.sqrt(u * u + v * v)
    c = min(max(u / A, -1.0), 1.0)
    m = u - A * c
    best = math.sqrt(m * m + v * v)
    if 2.0 * W * abs(w) >= 2.0 * math.pi:
        return best
    th_a, th_b = w * (r - W) + ph, w * (r + W) + ph
    lo, hi = min(th_a, th_b), max(th_a, th_b)
    b1 = math.asin(c)
    if b1 + 2.0 * math.pi * math.ceil((lo - b1) / (2.0 * math.pi)) <= hi:
        return best
    b2 = math.pi - b1
    if b2 + 2.0 * math.pi * math.ceil((lo - b2) / (2.0 * math.pi)) <= hi:
        return best
    d1 = u - A * math.sin(lo)
    d2 = u - A * math.sin(hi)
    return math.sqrt(min(d1 * d1, d2 * d2) + v * v)


def sine_distance(p: Any, o: int, px: float, py: float, r: float, W: float, planar: bool) -> float:
    """The sine path: the segment it flies back and forth (a window holding a period), else
    the roots or turning points inside the window, else its ends."""
    A, w, x0, y0 = p[o], p[o + 1], p[o + 2], p[o + 3]
    if p[o + 4] == 0.0:
        return _sinusoid_dist(px - x0, (py - y0) if planar else 0.0, A, w, 0.0, r, W)
    if not planar:  # the path's x is the constant x0
        return abs(px - x0)
    return _sinusoid_dist(py - y0, px - x0, A, w, 0.0, r, W)


def circle_distance(p: Any, o: int, px: float, py: float, r: float, W: float, planar: bool) -> float:
    """Circle and arc (on its circle): |rho - R| when the window holds a lap or the closest
    angle lies in it, else its ends."""
    cx, cy, R, w, phi0 = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4]
    if not planar:  # x = cx + R cos(phi) = cx + R sin(phi + pi/2)
        return _sinusoid_dist(px - cx, 0.0, R, w, phi0 + 0.5 * math.pi, r, W)
    dx, dy = px - cx, py - cy
    rho = math.sqrt(dx * dx + dy * dy)
    best = abs(rho - R)
    if 2.0 * W * abs(w) >= 2.0 * math.pi:
        return best
    th_a, th_b = phi0 + w * (r - W), phi0 + w * (r + W)
    lo, hi = min(th_a, th_b), max(th_a, th_b)
    psi = math.atan2(dy, dx)
    if psi + 2.0 * math.pi * math.ceil((lo - psi) / (2.0 * math.pi)) <= hi:
        return best
    ax, ay = dx - R * math.cos(lo), dy - R * math.sin(lo)
    bx, by = dx - R * math.cos(hi), dy - R * math.sin(hi)
    return math.sqrt(min(ax * ax + ay * ay, bx * bx + by * by))


def line_distance(p: Any, o: int, px: float, py: float, r: float, W: float, planar: bool) -> float:
    """The line: the projection, clamped to the window."""
    x0, y0, vx, vy = p[o], p[o + 1], p[o + 2], p[o + 3]
    if not planar:
        vy = 0.0
    v2 = vx * vx + vy * vy
    s = r
    if v2 > 0.0:
        s = ((px - x0) * vx + ((py - y0) * vy if planar else 0.0)) / v2
        s = min(max(s, r - W), r + W)
    dx = x0 + vx * s - px
    dy = (y0 + vy * s - py) if planar else 0.0
    return math.sqrt(dx * dx + dy * dy)


@dataclass(frozen=True)
class SinePath(KernelPath):
    """x_des(r) = x0 + A sin(omega r), y_des(r) = y0 (the paper's Test 1 path, Figures 4-6).

    ``axis: y`` swaps the roles of x and y. Defined for every r (``duration`` None).
    """

    name: ClassVar[str] = "sine"
    kernel: ClassVar[Any] = staticmethod(sine_flat)
    distance_kernel: ClassVar[Any] = staticmethod(sine_distance)
    closest_point_form: ClassVar[str | None] = "sine"

    class Config(PlanarPathKeys):
        type: Literal["sine"] = "sine"
        amplitude: float = Field(1.857 * math.pi / 2, description="A, m (paper: 1.857 pi/2)")
        omega: float = Field(2 * math.pi / 5, gt=0, description="w_ref, rad per unit r (paper: 2 pi/5)")
        offset: tuple[float, float] = Field((0.0, 0.0), description="(x0, y0), m")
        axis: Literal["x", "y"] = "x"

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        _set(self, params=(c.amplitude, c.omega, c.offset[0], c.offset[1], 0.0 if c.axis == "x" else 1.0))

    def default_search(self) -> float:
        """Default closest-point window (units of r): half a period, pi / omega (the window holds the
        whole segment flown back and forth)."""
        return math.pi / self.config.omega

    @property
    def duration(self) -> float | None:
        """None: the sine is defined for every r."""
        return None

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        c = self.config
        x0, y0 = c.offset
        moving0, still0 = (x0, y0) if c.axis == "x" else (y0, x0)
        th = c.omega * r
        moving = _eval_terms(_trig_terms(c.amplitude, c.omega, order, "sin"), xp.sin(th), xp.cos(th), moving0)
        still = _constant(still0, order)
        return (moving, still) if c.axis == "x" else (still, moving)


def _circle_high(path: Any, r: Any, order: int, xp: Any) -> Flat:
    """Derivatives of every order of the circle (and arc) at r."""
    cx, cy, R, w, phi0 = path.params
    phi = phi0 + w * r
    s, c = xp.sin(phi), xp.cos(phi)
    return (_eval_terms(_trig_terms(R, w, order, "cos"), s, c, cx),
            _eval_terms(_trig_terms(R, w, order, "sin"), s, c, cy))


@dataclass(frozen=True)
class CirclePath(KernelPath):
    """A circle at constant speed: (x, y) = center + radius (cos phi, sin phi), phi = phi0 + dir w r.

    w = speed / radius. The default is the paper's Test 2 path (Figure 8): the points
    equidistant (1.5 m) from the origin, starting at (-1.5, 0). The paper gives no speed;
    1.5 m/s (w = 1 rad/s) on this vertical circle needs a nominal thrust
    m sqrt(g^2 + w^4 R^2 - 2 g w^2 R sin(phi)) between m (g - v^2/R) = 7.5 N (top) and
    m (g + v^2/R) = 13.9 N (bottom), inside [0, 16] N. Defined for every r (``duration`` None).
    """

    name: ClassVar[str] = "circle"
    kernel: ClassVar[Any] = staticmethod(circle_flat)
    distance_kernel: ClassVar[Any] = staticmethod(circle_distance)

    class Config(PlanarPathKeys):
        type: Literal["circle"] = "circle"
        center: tuple[float, float] = Field((0.0, 0.0), description="m")
        radius: float = Field(1.5, gt=0, description="m")
        speed: float = Field(1.5, gt=0, description="m per unit r")
        start_angle: float = Field(math.pi, description="phi0, rad (pi: start at the left)")
        direction: Literal["ccw", "cw"] = "ccw"

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        w = (c.speed / c.radius) * (1.0 if c.direction == "ccw" else -1.0)
        _set(self, params=(c.center[0], c.center[1], c.radius, w, c.start_angle))

    def default_search(self) -> float:
        """Default closest-point window (units of r): half a lap."""
        return math.pi * self.config.radius / self.config.speed

    @property
    def duration(self) -> float | None:
        """None: the circle is defined for every r."""
        return None

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        return _circle_high(self, r, order, xp)


@dataclass(frozen=True)
class LinePath(KernelPath):
    """A straight line at constant velocity: (x, y) = start + velocity r; in 3D with a
    3-element ``start`` and ``velocity``: (x, y, z) = start + velocity r.

    With ``length`` (m) the line is a mission with an end: ``duration`` = length / |velocity|
    (the end point is start + velocity duration, used by ``time_to_complete``); the reference
    goes on straight beyond it, so the dynamics do not change. Without it ``duration`` is None.
    A 3D line is built as a :class:`Line3Path` (``dims`` 3, kernel :func:`line_flat3`, no
    closed-form distance; a ``z`` other than its default is then refused: the altitude is ``start[2]``).
    """

    name: ClassVar[str] = "line"
    kernel: ClassVar[Any] = staticmethod(line_flat)
    distance_kernel: ClassVar[Any] = staticmethod(line_distance)
    closest_point_form: ClassVar[str | None] = "line"

    class Config(PlanarPathKeys):
        type: Literal["line"] = "line"
        start: tuple[float, float] | tuple[float, float, float] = Field(
            (0.0, 0.0), description="m: [x, y], or [x, y, z] for a 3D line")
        velocity: tuple[float, float] | tuple[float, float, float] = Field(
            (1.0, 0.0), description="m per unit r: as many elements as start (3D default [1, 0, 0])")
        length: float | None = Field(None, gt=0, description="m: the line's end (a mission end for "
                                     "time_to_complete) at length / |velocity| s; the reference goes on beyond it")

        @field_validator("velocity")
        @classmethod
        def _same_length(cls, v: tuple[float, ...], info: ValidationInfo) -> tuple[float, ...]:
            start = info.data.get("start")
            if start is not None and len(start) != len(v):
                raise ValueError(f"velocity has {len(v)} elements and start {len(start)}: give both as [x, y] "
                                 "(planar line) or both as [x, y, z] (3D line)")
            return v

        @model_validator(mode="after")
        def _moving(self) -> LinePath.Config:
            if len(self.start) == 3 and "velocity" not in self.model_fields_set:
                fill_defaults(self, velocity=(1.0, 0.0, 0.0))  # the default velocity of a 3D line
            if len(self.start) == 3 and self.z != 1.0:  # (not model_fields_set: a dump holds the default)
                raise ValueError("z is the altitude of a planar path; a 3D line starts at start[2] (remove z)")
            if self.length is not None and all(v == 0.0 for v in self.velocity):
                raise ValueError("a line with a length needs a non-zero velocity (it never reaches its end)")
            return self

    config: Config

    def __new__(cls, config: Any = None, *args: Any, **kwargs: Any) -> LinePath:
        """A :class:`Line3Path` for a 3D config (so its class-level ``kernel`` and ``dims`` are the 3D ones)."""
        if cls is LinePath and config is not None and len(config.start) == 3:
            cls = Line3Path
        return object.__new__(cls)

    def __post_init__(self) -> None:
        (x0, y0), (vx, vy) = self.config.start, self.config.velocity
        _set(self, params=(x0, y0, vx, vy))

    def default_search(self) -> float:
        """Default closest-point window: infinite (the exact projection onto the whole line)."""
        return math.inf

    @property
    def duration(self) -> float | None:
        """length / |velocity| (unit r) with a ``length``; else None (defined for every r)."""
        c = self.config
        return None if c.length is None else c.length / math.hypot(*c.velocity)

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        x0, y0, vx, vy = self.params
        zeros = (0.0,) * (order - 1)
        return (x0 + vx * r, vx, *zeros), (y0 + vy * r, vy, *zeros)


@dataclass(frozen=True)
class Line3Path(LinePath, KernelPath3):
    """The 3D ``line``: (x, y, z) = start + velocity r (what ``LinePath`` builds for a 3D config).

    params = (x0, y0, z0, vx, vy, vz); no closed-form distance (grid search)."""

    kernel: ClassVar[Any] = staticmethod(line_flat3)
    distance_kernel: ClassVar[Any] = None

    def __post_init__(self) -> None:
        (x0, y0, z0), (vx, vy, vz) = self.config.start, self.config.velocity  # type: ignore[misc]
        _set(self, params=(x0, y0, z0, vx, vy, vz))

    def default_search(self) -> float:
        """Default closest-point window (units of r): :data:`~eatrun.model.paths.extent.OTHER_PATH_SEARCH`
        (a 3D line has no closed-form distance; it is grid-searched)."""
        return OTHER_PATH_SEARCH

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat3:  # type: ignore[override]
        x0, y0, z0, vx, vy, vz = self.params
        zeros = (0.0,) * (order - 1)
        return (x0 + vx * r, vx, *zeros), (y0 + vy * r, vy, *zeros), (z0 + vz * r, vz, *zeros)


# ----------------------------------------------------------------------------------- arc


@dataclass(frozen=True)
class ArcPath(KernelPath):
    """A circular arc at constant speed: a ``sweep`` (rad, > 0 counter-clockwise) of a circle.

    (x, y) = center + radius (cos phi, sin phi), phi = start_angle + sign(sweep) (speed / radius) r.
    The data define the path for r in [0, duration], duration = |sweep| radius / speed; outside
    that interval it continues on the same circle at the same speed (so it is smooth for every
    r, and the feasibility check over the sweep covers the whole path).
    """

    name: ClassVar[str] = "arc"
    kernel: ClassVar[Any] = staticmethod(circle_flat)
    distance_kernel: ClassVar[Any] = staticmethod(circle_distance)

    class Config(PlanarPathKeys):
        type: Literal["arc"] = "arc"
        center: tuple[float, float] = Field((0.0, 0.0), description="m")
        radius: float = Field(1.5, gt=0, description="m")
        speed: float = Field(1.0, gt=0, description="m per unit r (m/s on the reference)")
        start_angle: float = Field(math.pi, description="phi at r = 0, rad (pi: start at the left)")
        sweep: float = Field(math.pi, description="swept angle, rad, non-zero; > 0 counter-clockwise, "
                                                  "< 0 clockwise")

        @field_validator("sweep")
        @classmethod
        def _nonzero(cls, v: float) -> float:
            if v == 0.0:
                raise ValueError("sweep must be non-zero (rad; > 0 counter-clockwise, < 0 clockwise)")
            return v

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        w = math.copysign(c.speed / c.radius, c.sweep)
        _set(self, params=(c.center[0], c.center[1], c.radius, w, c.start_angle))

    def default_search(self) -> float:
        """Default closest-point window (units of r): half a lap of its circle."""
        return math.pi * self.config.radius / self.config.speed

    @property
    def duration(self) -> float:
        """|sweep| radius / speed (unit r): the end of the arc."""
        c = self.config
        return abs(c.sweep) * c.radius / c.speed

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        return _circle_high(self, r, order, xp)


# ----------------------------------------------------------------------------------- lemniscate


@dataclass(frozen=True)
class LemniscatePath(KernelPath):
    """A figure eight, the lemniscate of Gerono, one loop per ``period``.

    x = x_c + a sin(phi), y = y_c + (a / 2) sin(2 phi), phi = phase + 2 pi r / period, with
    a = ``size``: the figure is 2a wide (along x) and a high, crossing itself at the center
    (phi = 0, pi), where the speed is largest: a w sqrt(2), w = 2 pi / period. Periodic,
    defined for every r (``duration`` None); derivatives of every order are analytic.
    """

    name: ClassVar[str] = "lemniscate"
    kernel: ClassVar[Any] = staticmethod(lemniscate_flat)

    class Config(PlanarPathKeys):
        type: Literal["lemniscate"] = "lemniscate"
        center: tuple[float, float] = Field((0.0, 0.0), description="crossing point, m")
        size: float = Field(1.5, gt=0, description="a: half-width along x, m (height: a)")
        period: float = Field(12.0, gt=0, description="one loop of the eight, unit r (s on the reference)")
        phase: float = Field(0.0, description="phi at r = 0, rad (0: at the center, heading up-right)")

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        _set(self, params=(c.center[0], c.center[1], c.size, 2.0 * math.pi / c.period, c.phase))

    def default_search(self) -> float:
        """Default closest-point window (units of r): half a period."""
        return 0.5 * self.config.period

    @property
    def duration(self) -> float | None:
        """None: the figure eight repeats for every r."""
        return None

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        cx, cy, a, w, phase = self.params
        phi = phase + w * r
        s, c = xp.sin(phi), xp.cos(phi)
        s2, c2 = 2.0 * s * c, c * c - s * s
        return (_eval_terms(_trig_terms(a, w, order, "sin"), s, c, cx),
                _eval_terms(_trig_terms(0.5 * a, 2.0 * w, order, "sin"), s2, c2, cy))
