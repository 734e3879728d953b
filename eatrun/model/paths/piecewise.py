"""Paths made of pieces: straight segments between corners (velocity jumps) and the smooth
C4 waypoint mission (degree-9 splines), with the waypoint CSV reader.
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

from eatrun.errors import ScenarioError
from eatrun.model.paths.analytic import Flat, KernelPath, _set
from eatrun.model.paths.yaw import PlanarPathKeys
from eatrun.util.inputs import read_parsed
from eatrun.util.xp import kernel_helper, segment, where

# ----------------------------------------------------------------------------------- polylines


def _check_points(points: Any, where: str = "", dims: int = 2) -> tuple[tuple[float, ...], ...]:
    """At least two finite points of ``dims`` coordinates, no two consecutive ones equal (each
    segment has a length).

    ``where`` prefixes the error messages (the file the points come from).
    """
    pts = tuple(tuple(float(p[k]) for k in range(dims)) for p in points)
    if len(pts) < 2:
        raise ValueError(f"{where}{len(pts)} point(s) given; at least 2 are needed")
    for i, (a, b) in enumerate(pairwise(pts)):
        if not all(math.isfinite(v) for v in (*a, *b)):
            raise ValueError(f"{where}point {i + 1} or {i + 2} is not finite")
        if a == b:
            raise ValueError(f"{where}points {i + 1} and {i + 2} are both ({', '.join(f'{v:g}' for v in a)}); "
                             "consecutive points must differ")
    return pts


def _segment_times(pts: tuple[tuple[float, float], ...], speed: float) -> list[float]:
    """Breakpoints r_i: cumulative chord length / speed, r_0 = 0 (unit r)."""
    t = [0.0]
    for (x0, y0), (x1, y1) in pairwise(pts):
        t.append(t[-1] + math.hypot(x1 - x0, y1 - y0) / speed)
    return t


def corner_flat(p: Any, o: int, r: Any) -> Flat:
    """Straight segments: p[o] = n segments, p[o + 1 .. o + n + 1] = the corner times r_0..r_n,
    then per segment (x_i, y_i, vx_i, vy_i). The segment holding r (the first before r_0, the
    last after r_n; right-continuous at a corner) gives position and velocity."""
    n = int(p[o])
    i = segment(p, o + 1, n, r)
    k = o + n + 2 + 4 * i
    s = r - p[o + 1 + i]
    vx, vy = p[k + 2], p[k + 3]
    return (p[k] + vx * s, vx, 0.0, 0.0, 0.0), (p[k + 1] + vy * s, vy, 0.0, 0.0, 0.0)


def corner_distance(p: Any, o: int, px: float, py: float, r: float, W: float, planar: bool) -> float:
    """The distance to the corner path over s in [r - W, r + W], exactly: the best clamped
    projection onto its straight pieces (the first and the last extended as lines), as
    eatrun.analysis.metrics projects it (layout of :func:`corner_flat`)."""
    n = int(p[o])
    best = math.inf
    for i in range(n):
        t0 = p[o + 1 + i]
        lo = max(-math.inf if i == 0 else t0, r - W)
        hi = min(math.inf if i == n - 1 else p[o + 2 + i], r + W)
        if lo > hi:
            continue
        k = o + n + 2 + 4 * i
        x0, y0, vx, vy = p[k], p[k + 1], p[k + 2], p[k + 3]
        if not planar:
            vy = 0.0
        v2 = vx * vx + vy * vy
        s = t0 + (((px - x0) * vx + ((py - y0) * vy if planar else 0.0)) / v2 if v2 > 0.0 else 0.0)
        s = min(max(s, lo), hi)
        dx = x0 + vx * (s - t0) - px
        dy = (y0 + vy * (s - t0) - py) if planar else 0.0
        d = dx * dx + dy * dy
        if d < best:
            best = d
    return math.sqrt(best)


@dataclass(frozen=True)
class CornerPath(KernelPath):
    """Straight segments between corner points at a constant speed, with NO smoothing.

    Position is continuous, the velocity jumps at every interior corner and the higher
    derivatives are 0 on each segment (the curvature-discontinuity perturbation of claim C12).
    Segment i spans r in [r_i, r_{i+1}], r_i = (length up to point i) / speed; at a corner the
    derivatives are those of the segment that starts there (right-continuous). Before r = 0 the
    first segment, after the last point (r > duration) the last segment, continue as straight
    lines at the same velocity.
    """

    name: ClassVar[str] = "corner"
    kernel: ClassVar[Any] = staticmethod(corner_flat)
    distance_kernel: ClassVar[Any] = staticmethod(corner_distance)
    closest_point_form: ClassVar[str | None] = "polyline"
    velocity_jumps: ClassVar[bool] = True
    """The reference velocity jumps at the corners: a rate law can trap r there (sigma > 0
    before, < 0 after); both engines then hold r (Filippov sliding: the scipy engine's stepped
    solver, the compiled DP5 loop with ``KernelKey.slides``)."""

    class Config(PlanarPathKeys):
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
        params = [float(len(vel)), *t]
        for i, (vx, vy) in enumerate(vel):
            params += [pts[i][0], pts[i][1], vx, vy]
        _set(self, _t=t, params=tuple(params))

    @property
    def duration(self) -> float:
        """Total length / speed (unit r): the time of the last point."""
        return self._t[-1]

    @property
    def corner_times(self) -> tuple[float, ...]:
        """r at which the reference passes each point (unit r)."""
        return tuple(self._t)

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        X, Y = self.flat(r, 4, xp)
        zeros = (0.0,) * (order - 4)
        return (*X, *zeros), (*Y, *zeros)


def config_points(c: Any, dims: int = 2) -> tuple[tuple[float, ...], ...]:
    """The waypoints of a path config with ``points`` or ``file``: inline, else the bytes the
    loader read (and embeds in the run), else the file read now (a ScenarioError at path.file)."""
    if c.points is not None:
        return c.points
    if c._file_points is not None:
        return c._file_points
    try:
        return read_waypoints_csv(c.file or "", dims=dims)
    except ValueError as exc:
        raise ScenarioError(str(exc), key="path.file") from None


def read_waypoints_csv(file: str | os.PathLike[str], dims: int = 2) -> tuple[tuple[float, ...], ...]:
    """Read waypoints (m) from a CSV file (see :func:`parse_waypoints_csv`).

    Parameters
    ----------
    file
        Path of the file (a relative one from the current directory).
    dims
        2: (x, y) points; 3: (x, y, z) points.

    Raises
    ------
    ValueError
        The file cannot be read or parsed; the message says which and where.
    """
    from eatrun.util.inputs import InputReader

    try:
        data = InputReader().read("path.file", os.path.abspath(os.fspath(file)))
    except ValueError as exc:
        raise ValueError(f"waypoint {exc}") from None
    return parse_waypoints_csv(data, os.fspath(file), dims)


def parse_waypoints_csv(data: bytes, file: str, dims: int = 2) -> tuple[tuple[float, ...], ...]:
    """Waypoints (m) from the bytes of a CSV file.

    The file is either headed (a first row naming the columns, of which ``x`` and ``y`` (and
    ``z`` with ``dims`` 3) are used, case-insensitively; other columns are ignored) or bare
    (every row numeric, the first two (three) columns are x and y (and z)). Blank lines and
    lines starting with ``#`` are skipped.

    Parameters
    ----------
    data
        The file's bytes (UTF-8 text).
    file
        Its name, for the messages.
    dims
        2: (x, y) points; 3: (x, y, z) points.

    Returns
    -------
    tuple of (x, y) or (x, y, z)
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
    axes = ("x", "y", "z")[:dims]
    cols = list(range(dims))
    first = [f.strip() for f in rows[0][1]]
    try:
        [float(f) for f in first[:dims]]
    except ValueError:
        names = [f.lower() for f in first]
        if any(a not in names for a in axes):
            wanted = " and ".join(f"'{a}'" for a in axes) if dims == 2 else "'x', 'y' and 'z'"
            raise ValueError(f"waypoint file '{file}': the header {first} has no {wanted} columns") from None
        cols = [names.index(a) for a in axes]
        rows = rows[1:]
    pts = []
    for n, row in rows:
        try:
            pts.append(tuple(float(row[i]) for i in cols))
        except (ValueError, IndexError):
            raise ValueError(f"waypoint file '{file}', line {n}: {','.join(row)!r} has no numeric "
                             f"{', '.join(axes)}") from None
    return _check_points(pts, f"waypoint file '{file}': ", dims)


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


@kernel_helper
def _taylor4(p: Any, c: Any, s: Any) -> tuple[Any, Any, Any, Any, Any]:
    """Derivatives 0..4 at s of the degree-9 polynomial sum_j p[c + j] s^j (Horner; the k-th
    derivative's coefficient of s^(j - k) is j!/(j - k)! p[c + j])."""
    d0 = p[c + 9]
    for j in range(8, -1, -1):
        d0 = d0 * s + p[c + j]
    d1 = 9.0 * p[c + 9]
    for j in range(8, 0, -1):
        d1 = d1 * s + j * p[c + j]
    d2 = 72.0 * p[c + 9]
    for j in range(8, 1, -1):
        d2 = d2 * s + (j * (j - 1)) * p[c + j]
    d3 = 504.0 * p[c + 9]
    for j in range(8, 2, -1):
        d3 = d3 * s + (j * (j - 1) * (j - 2)) * p[c + j]
    d4 = 3024.0 * p[c + 9]
    for j in range(8, 3, -1):
        d4 = d4 * s + (j * (j - 1) * (j - 2) * (j - 3)) * p[c + j]
    return d0, d1, d2, d3, d4


def waypoints_flat(p: Any, o: int, r: Any) -> Flat:
    """The waypoint spline: p[o] = n legs, p[o + 1] = r_end, (x, y, vx, vy) at the start and at
    the end (p[o + 2 .. o + 9]), the knots r_0..r_n, the leg midpoints, then per leg the 10 Taylor
    coefficients of x and of y about its midpoint. Outside [0, r_end]: the straight lines."""
    n, r_end = int(p[o]), p[o + 1]
    x0, y0, vx0, vy0, x1, y1, vx1, vy1 = p[o + 2], p[o + 3], p[o + 4], p[o + 5], p[o + 6], p[o + 7], p[o + 8], p[o + 9]
    knots = o + 10
    i = segment(p, knots, n, r)
    s = r - p[knots + n + 1 + i]
    c = knots + 2 * n + 1 + 20 * i
    X0, X1, X2, X3, X4 = _taylor4(p, c, s)
    Y0, Y1, Y2, Y3, Y4 = _taylor4(p, c + 10, s)
    before, after = r < 0.0, r > r_end
    out = before | after
    X = (where(before, x0 + vx0 * r, where(after, x1 + vx1 * (r - r_end), X0)),
         where(before, vx0, where(after, vx1, X1)), where(out, 0.0, X2), where(out, 0.0, X3), where(out, 0.0, X4))
    Y = (where(before, y0 + vy0 * r, where(after, y1 + vy1 * (r - r_end), Y0)),
         where(before, vy0, where(after, vy1, Y1)), where(out, 0.0, Y2), where(out, 0.0, Y3), where(out, 0.0, Y4))
    return X, Y


@dataclass(frozen=True)
class WaypointsPath(KernelPath):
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
    kernel: ClassVar[Any] = staticmethod(waypoints_flat)

    class Config(PlanarPathKeys):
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
        """The waypoints read from ``file`` when the model was validated (see :mod:`eatrun.util.inputs`)."""

        @field_validator("file")
        @classmethod
        def _file(cls, v: str | None, info: ValidationInfo) -> str | None:
            return None if v is None else read_parsed(info, "path.file", v, parse_waypoints_csv, "waypoint")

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
        pts = config_points(c)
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
        params = [float(n_legs), t[-1], *p0, *v0, *p1, *v1, *t, *mids.tolist()]
        for leg in range(n_legs):
            params += (D[:, leg, 0] / np.asarray(_FACT)).tolist() + (D[:, leg, 1] / np.asarray(_FACT)).tolist()
        _set(self, _t=t, _inner=t[1:-1], _mids=mids.tolist(), _M=[np.ascontiguousarray(m) for m in M],
             _r_end=t[-1], params=tuple(params))

    @property
    def duration(self) -> float:
        """r at the last waypoint (unit r): the sum of the leg durations (see the class docstring)."""
        return self._r_end

    @property
    def waypoint_times(self) -> tuple[float, ...]:
        """r at which the reference passes each waypoint (unit r)."""
        return tuple(self._t)

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat:
        """Every derivative (the smoothness tests): the leg's full 10 x 10 coefficients."""
        if np.ndim(r):
            per = [self.flat_high(float(v), order, xp) for v in np.ravel(r)]
            return tuple(tuple(np.reshape([f[c][k] for f in per], np.shape(r)) for k in range(order + 1))
                         for c in range(2))  # type: ignore[return-value]
        r = float(r)
        if r < 0.0 or r > self._r_end:
            X, Y = waypoints_flat(self.params, 0, r)
            zeros = (0.0,) * (order - 4)
            return (*X, *zeros), (*Y, *zeros)
        i = bisect_right(self._inner, r)
        s = r - self._mids[i]
        o = self._M[i].dot([s**j for j in range(_DEG + 1)]).tolist()
        n = _DEG + 1
        if order < n:
            return tuple(o[: order + 1]), tuple(o[n: n + order + 1])
        extra = (0.0,) * (order - _DEG)
        return (*o[:n], *extra), (*o[n:], *extra)
