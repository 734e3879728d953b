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

Adding a path: write a class with a pydantic ``Config`` and ``flat``, and register it in
:data:`PATHS` at the bottom of this file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from eatrun.util.strict import Strict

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
            Array namespace (:mod:`eatrun.util.xp`).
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
