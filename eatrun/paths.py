"""Reference paths q_des(r): planar flat outputs and their analytic r-derivatives.

Every path is planar. ``flat(r, order, xp)`` returns ``(X, Y)`` where ``X[k]`` is the k-th
derivative of the x coordinate with respect to the path parameter r (m / unit-r^k), for
k = 0..order; likewise ``Y``. One-dimensional plants use ``X`` only. With the scalar namespace
(:data:`eatrun.xp.SCALAR`) r is a float and every element a float (the solver's inner loop:
each scalar call costs about 1-5 microseconds); with :data:`eatrun.xp.ARRAY` r is a numpy array
and the elements are arrays of its shape (or floats, for a coordinate that is constant).

The parameter r has the units of time on the reference (r = t under trajectory tracking),
so a derivative with respect to r is a velocity, acceleration, ... of the reference robot.

Every path also has a ``duration`` (unit r, or ``None``): the interval [0, duration] over
which its data define it (an arc's sweep, a polyline's or a waypoint mission's last point).
Outside that interval each path documents its extension; :mod:`eatrun.feasibility` checks a
path with a finite duration against the plant's input limits over that interval.

Adding a path: write a class with a pydantic ``Config`` and ``flat``, and register it in
:data:`PATHS` at the bottom of this file.
"""

from __future__ import annotations

import csv
import io
import math
import os
from bisect import bisect_right
from dataclasses import dataclass
from itertools import pairwise
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from .errors import ScenarioError
from .registry import Registry
from .schema_base import Strict

Flat = tuple[tuple[Any, ...], tuple[Any, ...]]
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


def _set(obj: Any, **values: Any) -> None:
    """Set precomputed attributes on a frozen dataclass."""
    for k, v in values.items():
        object.__setattr__(obj, k, v)


# ----------------------------------------------------------------------------------- sine, circle


@dataclass(frozen=True)
class SinePath:
    """x_des(r) = x0 + A sin(omega r), y_des(r) = y0 (the paper's Test 1 path, Figures 4-6).

    ``axis: y`` swaps the roles of x and y. Defined for every r (``duration`` None).
    """

    name: ClassVar[str] = "sine"

    class Config(Strict):
        type: Literal["sine"] = "sine"
        amplitude: float = Field(1.857 * math.pi / 2, description="A, m (paper: 1.857 pi/2)")
        omega: float = Field(2 * math.pi / 5, gt=0, description="w_ref, rad per unit r (paper: 2 pi/5)")
        offset: tuple[float, float] = Field((0.0, 0.0), description="(x0, y0), m")
        axis: Literal["x", "y"] = "x"

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        A, w = c.amplitude, c.omega
        x0, y0 = c.offset
        moving0, still0 = (x0, y0) if c.axis == "x" else (y0, x0)
        _set(self, _k=(A, A * w, -A * w * w, -A * w**3, A * w**4), _w=w, _base=moving0,
             _still=_constant(still0, 4), _still0=still0, _is_x=c.axis == "x")

    @property
    def duration(self) -> float | None:
        """None: the sine is defined for every r."""
        return None

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r (m / unit-r^k).

        Parameters
        ----------
        r
            Path parameter (unit r): a float (``xp.SCALAR``) or an array (``xp.ARRAY``).
        order
            Highest derivative returned.
        xp
            Array namespace (:mod:`eatrun.xp`).
        """
        th = self._w * r
        s, c = xp.sin(th), xp.cos(th)
        if order <= 4:
            k0, k1, k2, k3, k4 = self._k
            moving: tuple[Any, ...] = (self._base + k0 * s, k1 * c, k2 * s, k3 * c, k4 * s)
            still: tuple[Any, ...] = self._still
            if order < 4:
                moving, still = moving[: order + 1], still[: order + 1]
        else:
            moving = _eval_terms(_trig_terms(self.config.amplitude, self._w, order, "sin"), s, c, self._base)
            still = _constant(self._still0, order)
        return (moving, still) if self._is_x else (still, moving)


def _circle_flat(path: Any, r: Any, order: int, xp: Any) -> Flat:
    """(x, y) = center + R (cos phi, sin phi), phi = phi0 + w r, for CirclePath and ArcPath."""
    phi = path._phi0 + path._w * r
    s, c = xp.sin(phi), xp.cos(phi)
    if order <= 4:
        a0, a1, a2, a3, a4 = path._k
        X: tuple[Any, ...] = (path._cx + a0 * c, -a1 * s, -a2 * c, a3 * s, a4 * c)
        Y: tuple[Any, ...] = (path._cy + a0 * s, a1 * c, -a2 * s, -a3 * c, a4 * s)
        if order < 4:
            return X[: order + 1], Y[: order + 1]
        return X, Y
    R, w = path._k[0], path._w
    return (_eval_terms(_trig_terms(R, w, order, "cos"), s, c, path._cx),
            _eval_terms(_trig_terms(R, w, order, "sin"), s, c, path._cy))


def _circle_setup(path: Any, center: tuple[float, float], radius: float, w: float, phi0: float) -> None:
    _set(path, _k=tuple(radius * w**k for k in range(5)), _w=w, _phi0=phi0, _cx=center[0], _cy=center[1])


@dataclass(frozen=True)
class CirclePath:
    """A circle at constant speed: (x, y) = center + radius (cos phi, sin phi), phi = phi0 + dir w r.

    w = speed / radius. The default is the paper's Test 2 path (Figure 8): the points
    equidistant (1.5 m) from the origin, starting at (-1.5, 0). The paper gives no speed;
    1.5 m/s (w = 1 rad/s) on this vertical circle needs a nominal thrust
    m sqrt(g^2 + w^4 R^2 - 2 g w^2 R sin(phi)) between m (g - v^2/R) = 7.5 N (top) and
    m (g + v^2/R) = 13.9 N (bottom), inside [0, 16] N. Defined for every r (``duration`` None).
    """

    name: ClassVar[str] = "circle"

    class Config(Strict):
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
        _circle_setup(self, c.center, c.radius, w, c.start_angle)

    @property
    def duration(self) -> float | None:
        """None: the circle is defined for every r."""
        return None

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r; see :meth:`SinePath.flat`."""
        return _circle_flat(self, r, order, xp)


@dataclass(frozen=True)
class LinePath:
    """A straight line at constant velocity: (x, y) = start + velocity r (``duration`` None)."""

    name: ClassVar[str] = "line"

    class Config(Strict):
        type: Literal["line"] = "line"
        start: tuple[float, float] = Field((0.0, 0.0), description="m")
        velocity: tuple[float, float] = Field((1.0, 0.0), description="m per unit r")

    config: Config

    def __post_init__(self) -> None:
        (x0, y0), (vx, vy) = self.config.start, self.config.velocity
        _set(self, _x0=x0, _y0=y0, _vx=vx, _vy=vy)

    @property
    def duration(self) -> float | None:
        """None: the line is defined for every r."""
        return None

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r; see :meth:`SinePath.flat`."""
        vx, vy = self._vx, self._vy
        if order == 4:
            return (self._x0 + vx * r, vx, 0.0, 0.0, 0.0), (self._y0 + vy * r, vy, 0.0, 0.0, 0.0)
        zeros = (0.0,) * max(order - 1, 0)
        return (self._x0 + vx * r, vx, *zeros)[: order + 1], (self._y0 + vy * r, vy, *zeros)[: order + 1]


# ----------------------------------------------------------------------------------- arc


@dataclass(frozen=True)
class ArcPath:
    """A circular arc at constant speed: a ``sweep`` (rad, > 0 counter-clockwise) of a circle.

    (x, y) = center + radius (cos phi, sin phi), phi = start_angle + sign(sweep) (speed / radius) r.
    The data define the path for r in [0, duration], duration = |sweep| radius / speed; outside
    that interval it continues on the same circle at the same speed (so it is smooth for every
    r, and the feasibility check over the sweep covers the whole path).
    """

    name: ClassVar[str] = "arc"

    class Config(Strict):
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
        _circle_setup(self, c.center, c.radius, w, c.start_angle)

    @property
    def duration(self) -> float:
        """|sweep| radius / speed (unit r): the end of the arc."""
        c = self.config
        return abs(c.sweep) * c.radius / c.speed

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r; see :meth:`SinePath.flat`."""
        return _circle_flat(self, r, order, xp)


# ----------------------------------------------------------------------------------- lemniscate


@dataclass(frozen=True)
class LemniscatePath:
    """A figure eight, the lemniscate of Gerono, one loop per ``period``.

    x = x_c + a sin(phi), y = y_c + (a / 2) sin(2 phi), phi = phase + 2 pi r / period, with
    a = ``size``: the figure is 2a wide (along x) and a high, crossing itself at the center
    (phi = 0, pi), where the speed is largest: a w sqrt(2), w = 2 pi / period. Periodic,
    defined for every r (``duration`` None); derivatives of every order are analytic.
    """

    name: ClassVar[str] = "lemniscate"

    class Config(Strict):
        type: Literal["lemniscate"] = "lemniscate"
        center: tuple[float, float] = Field((0.0, 0.0), description="crossing point, m")
        size: float = Field(1.5, gt=0, description="a: half-width along x, m (height: a)")
        period: float = Field(12.0, gt=0, description="one loop of the eight, unit r (s on the reference)")
        phase: float = Field(0.0, description="phi at r = 0, rad (0: at the center, heading up-right)")

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        a, w = c.size, 2.0 * math.pi / c.period
        _set(self, _w=w, _phase=c.phase, _cx=c.center[0], _cy=c.center[1],
             _kx=tuple(a * w**k for k in range(5)), _ky=tuple(0.5 * a * (2.0 * w) ** k for k in range(5)))

    @property
    def duration(self) -> float | None:
        """None: the figure eight repeats for every r."""
        return None

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r; see :meth:`SinePath.flat`."""
        phi = self._phase + self._w * r
        s, c = xp.sin(phi), xp.cos(phi)
        s2, c2 = 2.0 * s * c, c * c - s * s  # sin, cos of 2 phi
        if order <= 4:
            a0, a1, a2, a3, a4 = self._kx
            b0, b1, b2, b3, b4 = self._ky
            X: tuple[Any, ...] = (self._cx + a0 * s, a1 * c, -a2 * s, -a3 * c, a4 * s)
            Y: tuple[Any, ...] = (self._cy + b0 * s2, b1 * c2, -b2 * s2, -b3 * c2, b4 * s2)
            if order < 4:
                return X[: order + 1], Y[: order + 1]
            return X, Y
        a = self.config.size
        return (_eval_terms(_trig_terms(a, self._w, order, "sin"), s, c, self._cx),
                _eval_terms(_trig_terms(0.5 * a, 2.0 * self._w, order, "sin"), s2, c2, self._cy))


# ----------------------------------------------------------------------------------- polylines


def _check_points(points: Any, where: str = "") -> tuple[tuple[float, float], ...]:
    """At least two finite points, no two consecutive ones equal (each segment has a length).

    ``where`` prefixes the error messages (the file the points come from).
    """
    pts = tuple((float(p[0]), float(p[1])) for p in points)
    if len(pts) < 2:
        raise ValueError(f"{where}{len(pts)} point(s) given; at least 2 are needed")
    for i, (a, b) in enumerate(pairwise(pts)):
        if not all(math.isfinite(v) for v in (*a, *b)):
            raise ValueError(f"{where}point {i + 1} or {i + 2} is not finite")
        if a == b:
            raise ValueError(f"{where}points {i + 1} and {i + 2} are both ({a[0]:g}, {a[1]:g}); "
                             "consecutive points must differ")
    return pts


def _segment_times(pts: tuple[tuple[float, float], ...], speed: float) -> list[float]:
    """Breakpoints r_i: cumulative chord length / speed, r_0 = 0 (unit r)."""
    t = [0.0]
    for (x0, y0), (x1, y1) in pairwise(pts):
        t.append(t[-1] + math.hypot(x1 - x0, y1 - y0) / speed)
    return t


@dataclass(frozen=True)
class CornerPath:
    """Straight segments between corner points at a constant speed, with NO smoothing.

    Position is continuous, the velocity jumps at every interior corner and the higher
    derivatives are 0 on each segment (the curvature-discontinuity perturbation of claim C12).
    Segment i spans r in [r_i, r_{i+1}], r_i = (length up to point i) / speed; at a corner the
    derivatives are those of the segment that starts there (right-continuous). Before r = 0 the
    first segment, after the last point (r > duration) the last segment, continue as straight
    lines at the same velocity.
    """

    name: ClassVar[str] = "corner"

    class Config(Strict):
        type: Literal["corner"] = "corner"
        points: tuple[tuple[float, float], ...] = Field(
            ((0.0, 0.0), (3.0, 0.0), (3.0, 3.0)), description="corner points [[x, y], ...], m (at least 2)")
        speed: float = Field(1.0, gt=0, description="speed along every segment, m per unit r (m/s)")

        @field_validator("points")
        @classmethod
        def _points(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
            return _check_points(v)

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        pts = c.points
        t = _segment_times(pts, c.speed)
        vel = [((x1 - x0) / (t1 - t0), (y1 - y0) / (t1 - t0))
               for (x0, y0), (x1, y1), t0, t1 in zip(pts, pts[1:], t, t[1:])]
        rows = tuple((t[i], pts[i][0], pts[i][1], vel[i][0], vel[i][1]) for i in range(len(vel)))
        _set(self, _t=t, _inner=t[1:-1], _rows=rows,
             _arr=np.array(rows, dtype=float).T.copy())

    @property
    def duration(self) -> float:
        """Total length / speed (unit r): the time of the last point."""
        return self._t[-1]

    @property
    def corner_times(self) -> tuple[float, ...]:
        """r at which the reference passes each point (unit r)."""
        return tuple(self._t)

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r; see :meth:`SinePath.flat`."""
        if xp.is_array:
            r = np.asarray(r, dtype=float)
            t0, x0, y0, vx, vy = self._arr[:, np.searchsorted(self._inner, r, side="right")]
        else:
            t0, x0, y0, vx, vy = self._rows[bisect_right(self._inner, r)]
        s = r - t0
        if order == 4:
            return (x0 + vx * s, vx, 0.0, 0.0, 0.0), (y0 + vy * s, vy, 0.0, 0.0, 0.0)
        zeros = (0.0,) * max(order - 1, 0)
        return (x0 + vx * s, vx, *zeros)[: order + 1], (y0 + vy * s, vy, *zeros)[: order + 1]


# ----------------------------------------------------------------------------------- waypoints


def read_waypoints_csv(file: str | os.PathLike[str]) -> tuple[tuple[float, float], ...]:
    """Read waypoints (m) from a CSV file (see :func:`parse_waypoints_csv`).

    Parameters
    ----------
    file
        Path of the file (a relative one from the current directory).

    Raises
    ------
    ValueError
        The file cannot be read or parsed; the message says which and where.
    """
    from .inputs import InputReader

    try:
        data = InputReader().read("path.file", os.path.abspath(os.fspath(file)))
    except ValueError as exc:
        raise ValueError(f"waypoint {exc}") from None
    return parse_waypoints_csv(data, os.fspath(file))


def parse_waypoints_csv(data: bytes, file: str) -> tuple[tuple[float, float], ...]:
    """Waypoints (m) from the bytes of a CSV file.

    The file is either headed (a first row naming the columns, of which ``x`` and ``y`` are
    used, case-insensitively; other columns are ignored) or bare (every row numeric, the first
    two columns are x and y). Blank lines and lines starting with ``#`` are skipped.

    Parameters
    ----------
    data
        The file's bytes (UTF-8 text).
    file
        Its name, for the messages.

    Returns
    -------
    tuple of (x, y)
        At least two points, consecutive points distinct.

    Raises
    ------
    ValueError
        The text cannot be parsed; the message says which and where.
    """
    try:
        text = data.decode("utf-8-sig")
        rows = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1)
                if row and any(f.strip() for f in row) and not row[0].lstrip().startswith("#")]
    except UnicodeDecodeError as exc:
        raise ValueError(f"cannot read waypoint file '{file}': not UTF-8 text ({exc.reason})") from None
    except csv.Error as exc:
        raise ValueError(f"waypoint file '{file}' is not valid CSV: {exc}") from None
    if not rows:
        raise ValueError(f"waypoint file '{file}' is empty")
    ix, iy = 0, 1
    first = [f.strip() for f in rows[0][1]]
    try:
        [float(f) for f in first[:2]]
    except ValueError:
        names = [f.lower() for f in first]
        if "x" not in names or "y" not in names:
            raise ValueError(f"waypoint file '{file}': the header {first} has no 'x' and 'y' columns") from None
        ix, iy = names.index("x"), names.index("y")
        rows = rows[1:]
    pts = []
    for n, row in rows:
        try:
            pts.append((float(row[ix]), float(row[iy])))
        except (ValueError, IndexError):
            raise ValueError(f"waypoint file '{file}', line {n}: {','.join(row)!r} has no numeric x, y") from None
    return _check_points(pts, f"waypoint file '{file}': ")


def _waypoint_times(pts: tuple[tuple[float, float], ...], speed: float, v_start: tuple[float, float],
                    v_end: tuple[float, float]) -> list[float]:
    """Breakpoints r_i of a waypoint mission (unit r), r_0 = 0.

    Each leg lasts length / speed; the first leg lasts an extra (1 - min(|v_start| / speed, 1))
    length / speed to accelerate from rest, the last leg likewise to stop (a single
    rest-to-rest leg lasts 3 length / speed).
    """
    legs = [math.hypot(x1 - x0, y1 - y0) / speed for (x0, y0), (x1, y1) in pairwise(pts)]
    d = list(legs)
    d[0] += legs[0] * (1.0 - min(math.hypot(*v_start) / speed, 1.0))
    d[-1] += legs[-1] * (1.0 - min(math.hypot(*v_end) / speed, 1.0))
    t = [0.0]
    for di in d:
        t.append(t[-1] + di)
    return t


_DEG = 9
"""Degree of the waypoint spline: C8 inside, and 4 end conditions per end (C4 onto the extensions)."""
_FACT = [math.factorial(k) for k in range(_DEG + 1)]


@dataclass(frozen=True)
class WaypointsPath:
    """A smooth mission through waypoints at a cruise speed: an interpolating spline of degree 9.

    Time allocation: each leg lasts its chord length / speed, so ``speed`` is the mean speed
    of the inner legs; the first leg gets an extra (1 - min(|start_velocity| / speed, 1)) of its
    length / speed to accelerate from rest, the last leg likewise to stop (from rest, a leg's
    mean speed is speed / 2). The reference's peak speed is then near ``speed`` (about 1.25
    speed for a zig-zag mission; a sharp turn between short legs needs more).
    x(r) and y(r) are each the degree-9 spline with knots at the waypoint times r_i that
    passes through the waypoints and has, at both ends, the given velocity and zero
    acceleration, jerk and snap. It is C8 at interior waypoints; among all functions with
    these end conditions it minimises the integral of the squared 5th derivative (the complete
    spline of degree 2 * 5 - 1). Outside [0, duration] the reference continues
    as a straight line at the end velocity (holds the end point when it is 0, the default):
    since derivatives 2..4 vanish at both ends, the whole reference is C4, as the PVTOL's
    flat map needs.

    Evaluation: per leg, the Taylor coefficients about the leg's midpoint are precomputed;
    a scalar call is one 10x10 matrix-vector product (about 4 us); arrays use Horner's rule.
    """

    name: ClassVar[str] = "waypoints"

    class Config(Strict):
        type: Literal["waypoints"] = "waypoints"
        points: tuple[tuple[float, float], ...] | None = Field(
            None, description="waypoints [[x, y], ...], m, at least 2; give either points or file")
        file: str | None = Field(
            None, description="CSV file of waypoints (columns x, y, m): an absolute path, or a path relative "
                              "to the scenario file's folder (given with --set: to the current directory); "
                              "stored resolved to an absolute path, its content embedded in the run")
        speed: float = Field(1.0, gt=0, description="cruise speed, m/s: each leg lasts its length / speed, "
                                                    "the first/last leg longer to start/stop at rest")
        start_velocity: tuple[float, float] = Field((0.0, 0.0), description="velocity at the first waypoint, m/s")
        end_velocity: tuple[float, float] = Field((0.0, 0.0), description="velocity at the last waypoint, m/s")

        @field_validator("points")
        @classmethod
        def _points(cls, v: tuple[tuple[float, float], ...] | None) -> tuple[tuple[float, float], ...] | None:
            return None if v is None else _check_points(v)

        _file_points: tuple[tuple[float, float], ...] | None = PrivateAttr(None)
        """The waypoints read from ``file`` when the model was validated (see :mod:`eatrun.inputs`)."""

        @field_validator("file")
        @classmethod
        def _file(cls, v: str | None, info: ValidationInfo) -> str | None:
            if v is None:
                return None
            from .inputs import InputReader

            absolute = os.path.abspath(os.path.expanduser(v))
            reader = (info.context or {}).get("inputs") or InputReader()
            try:
                data = reader.read("path.file", absolute)
            except ValueError as exc:
                raise ValueError(f"waypoint {exc}") from None
            reader.parsed[("path.file", absolute)] = parse_waypoints_csv(data, absolute)
            return absolute

        @model_validator(mode="after")
        def _one_source(self, info: ValidationInfo) -> WaypointsPath.Config:
            if (self.points is None) == (self.file is None):
                raise ValueError("give the waypoints either inline (points: [[x, y], ...]) or as a CSV file "
                                 "(file: name.csv); " + ("both are" if self.points is not None else "neither is")
                                 + " given")
            reader = (info.context or {}).get("inputs")
            if self.file is not None and reader is not None:
                self._file_points = reader.parsed.get(("path.file", self.file))
            return self

    config: Config

    def __post_init__(self) -> None:
        from scipy.interpolate import make_interp_spline

        c = self.config
        if c.points is not None:
            pts = c.points
        elif c._file_points is not None:  # the bytes the loader read (and embeds in the run)
            pts = c._file_points
        else:
            try:
                pts = read_waypoints_csv(c.file or "")
            except ValueError as exc:
                raise ScenarioError(str(exc), key="path.file") from None
        t = _waypoint_times(pts, c.speed, c.start_velocity, c.end_velocity)
        zero = np.zeros(2)
        ends = [[(1, np.asarray(v, dtype=float)), (2, zero), (3, zero), (4, zero)]
                for v in (c.start_velocity, c.end_velocity)]
        spline = make_interp_spline(np.asarray(t), np.asarray(pts, dtype=float), k=_DEG, bc_type=(ends[0], ends[1]))
        mids = 0.5 * (np.asarray(t[:-1]) + np.asarray(t[1:]))
        D = np.array([spline(mids, nu=j) for j in range(_DEG + 1)])  # (derivative j, leg, coordinate)
        # M[leg, coordinate * 10 + k, p]: coefficient of s^p in the k-th derivative, s = r - mid.
        n_legs = len(mids)
        M = np.zeros((n_legs, 2 * (_DEG + 1), _DEG + 1))
        for k in range(_DEG + 1):
            for p in range(_DEG + 1 - k):
                M[:, k, p] = D[k + p, :, 0] / _FACT[p]
                M[:, _DEG + 1 + k, p] = D[k + p, :, 1] / _FACT[p]
        p0, p1 = pts[0], pts[-1]
        v0, v1 = c.start_velocity, c.end_velocity
        rows4 = [0, 1, 2, 3, 4, _DEG + 1, _DEG + 2, _DEG + 3, _DEG + 4, _DEG + 5]
        _set(self, _t=t, _inner=t[1:-1], _mids=mids.tolist(), _M=[np.ascontiguousarray(m) for m in M],
             _M4=[np.ascontiguousarray(m[rows4]) for m in M],
             _M_all=M, _mids_arr=mids, _r_end=t[-1], _p0=p0, _p1=p1, _v0=v0, _v1=v1)

    @property
    def duration(self) -> float:
        """r at the last waypoint (unit r): the sum of the leg durations (see the class docstring)."""
        return self._r_end

    @property
    def waypoint_times(self) -> tuple[float, ...]:
        """r at which the reference passes each waypoint (unit r)."""
        return tuple(self._t)

    def _line(self, r: float, order: int, start: bool) -> Flat:
        (x, y), (vx, vy), r_ref = (self._p0, self._v0, 0.0) if start else (self._p1, self._v1, self._r_end)
        zeros = (0.0,) * max(order - 1, 0)
        d = r - r_ref
        return (x + vx * d, vx, *zeros)[: order + 1], (y + vy * d, vy, *zeros)[: order + 1]

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        """Derivatives 0..order of (x_des, y_des) at r; see :meth:`SinePath.flat`."""
        if xp.is_array:
            return self._flat_array(np.asarray(r, dtype=float), order)
        if r < 0.0:
            return self._line(r, order, True)
        if r > self._r_end:
            return self._line(r, order, False)
        i = bisect_right(self._inner, r)
        s = r - self._mids[i]
        s2 = s * s
        s3 = s2 * s
        s4 = s2 * s2
        s5 = s4 * s
        s6 = s3 * s3
        s7 = s6 * s
        s8 = s4 * s4
        powers = (1.0, s, s2, s3, s4, s5, s6, s7, s8, s8 * s)
        if order <= 4:
            o = self._M4[i].dot(powers).tolist()
            if order == 4:
                return (o[0], o[1], o[2], o[3], o[4]), (o[5], o[6], o[7], o[8], o[9])
            return tuple(o[: order + 1]), tuple(o[5: 6 + order])
        o = self._M[i].dot(powers).tolist()
        n = _DEG + 1
        if order < n:
            return tuple(o[: order + 1]), tuple(o[n: n + order + 1])
        extra = (0.0,) * (order - _DEG)
        return (*o[:n], *extra), (*o[n:], *extra)

    def _flat_array(self, r: np.ndarray, order: int) -> Flat:
        i = np.searchsorted(self._inner, r, side="right")
        s = r - self._mids_arr[i]
        M = self._M_all
        n = _DEG + 1
        out: list[list[np.ndarray]] = [[], []]
        before, after = r < 0.0, r > self._r_end
        outside = before | after
        for coord, (p0, v0, p1, v1) in enumerate(((self._p0[0], self._v0[0], self._p1[0], self._v1[0]),
                                                   (self._p0[1], self._v0[1], self._p1[1], self._v1[1]))):
            for k in range(order + 1):
                if k > _DEG:
                    out[coord].append(np.zeros_like(r))
                    continue
                row = M[:, coord * n + k, :]
                v = row[i, _DEG - k]
                for p in range(_DEG - k - 1, -1, -1):
                    v = v * s + row[i, p]
                if k == 0:
                    v = np.where(before, p0 + v0 * r, np.where(after, p1 + v1 * (r - self._r_end), v))
                elif k == 1:
                    v = np.where(before, v0, np.where(after, v1, v))
                else:
                    v = np.where(outside, 0.0, v)
                out[coord].append(v)
        return tuple(out[0]), tuple(out[1])


PATHS: Registry[type] = Registry("path type")
PATHS.register("sine", SinePath, "x = x0 + A sin(w r), y = y0 (paper Test 1)")
PATHS.register("circle", CirclePath, "constant-speed circle (paper Test 2: equidistant path)")
PATHS.register("line", LinePath, "straight line at constant velocity")
PATHS.register("arc", ArcPath, "constant-speed circular arc (sweep in rad), continuing on its circle")
PATHS.register("lemniscate", LemniscatePath, "figure eight (lemniscate of Gerono), one loop per period")
PATHS.register("corner", CornerPath, "straight segments between corner points, unsmoothed (velocity jumps; C12)")
PATHS.register("waypoints", WaypointsPath, "smooth C4 mission through waypoints (inline or CSV) at a cruise speed")
