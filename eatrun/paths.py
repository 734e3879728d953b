"""Reference paths q_des(r): planar flat outputs and their analytic r-derivatives.

Every path is planar. ``flat(r, order, xp)`` returns ``(X, Y)`` where ``X[k]`` is the k-th
derivative of the x coordinate with respect to the path parameter r (m / unit-r^k), for
k = 0..order; likewise ``Y``. One-dimensional plants use ``X`` only.

The parameter r has the units of time on the reference (r = t under trajectory tracking),
so a derivative with respect to r is a velocity, acceleration, ... of the reference robot.

Adding a path: write a class with a pydantic ``Config`` and ``flat``, and register it in
:data:`PATHS` at the bottom of this file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field

from .schema_base import Strict

from .registry import Registry

Flat = tuple[tuple[Any, ...], tuple[Any, ...]]




def _trig_derivatives(theta: Any, omega: float, amplitude: float, order: int, xp: Any,
                      base: str) -> tuple[Any, ...]:
    """Derivatives 0..order of ``amplitude * base(theta)`` with d theta / dr = omega."""
    s, c = xp.sin(theta), xp.cos(theta)
    # d/dr sin = w cos, d/dr cos = -w sin: the cycle (s, c, -s, -c) for sin, (c, -s, -c, s) for cos.
    cycle = (s, c, -s, -c) if base == "sin" else (c, -s, -c, s)
    out = []
    wk = 1.0
    for k in range(order + 1):
        out.append(amplitude * wk * cycle[k % 4])
        wk *= omega
    return tuple(out)


@dataclass(frozen=True)
class SinePath:
    """x_des(r) = x0 + A sin(omega r), y_des(r) = y0 (the paper's Test 1 path, Figures 4-6).

    ``axis: y`` swaps the roles of x and y.
    """

    name: ClassVar[str] = "sine"

    class Config(Strict):
        type: Literal["sine"] = "sine"
        amplitude: float = Field(1.857 * math.pi / 2, description="A, m (paper: 1.857 pi/2)")
        omega: float = Field(2 * math.pi / 5, gt=0, description="w_ref, rad per unit r (paper: 2 pi/5)")
        offset: tuple[float, float] = Field((0.0, 0.0), description="(x0, y0), m")
        axis: Literal["x", "y"] = "x"

    config: Config

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        c = self.config
        moving = list(_trig_derivatives(c.omega * r, c.omega, c.amplitude, order, xp, "sin"))
        still = [0.0] * (order + 1)
        if c.axis == "x":
            moving[0] = moving[0] + c.offset[0]
            still[0] = c.offset[1]
            return tuple(moving), tuple(still)
        moving[0] = moving[0] + c.offset[1]
        still[0] = c.offset[0]
        return tuple(still), tuple(moving)


@dataclass(frozen=True)
class CirclePath:
    """A circle at constant speed: (x, y) = center + radius (cos phi, sin phi), phi = phi0 + dir w r.

    w = speed / radius. The default is the paper's Test 2 path (Figure 8): the points
    equidistant (1.5 m) from the origin, starting at (-1.5, 0). The paper gives no speed;
    1.5 m/s (w = 1 rad/s) needs a constant nominal thrust of m sqrt(g^2 + v^4/R^2) = 11.2 N,
    well inside [0, 16] N.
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

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        c = self.config
        w = (c.speed / c.radius) * (1.0 if c.direction == "ccw" else -1.0)
        phi = c.start_angle + w * r
        X = list(_trig_derivatives(phi, w, c.radius, order, xp, "cos"))
        Y = list(_trig_derivatives(phi, w, c.radius, order, xp, "sin"))
        X[0] = X[0] + c.center[0]
        Y[0] = Y[0] + c.center[1]
        return tuple(X), tuple(Y)


@dataclass(frozen=True)
class LinePath:
    """A straight line at constant velocity: (x, y) = start + velocity r."""

    name: ClassVar[str] = "line"

    class Config(Strict):
        type: Literal["line"] = "line"
        start: tuple[float, float] = Field((0.0, 0.0), description="m")
        velocity: tuple[float, float] = Field((1.0, 0.0), description="m per unit r")

    config: Config

    def flat(self, r: Any, order: int, xp: Any) -> Flat:
        c = self.config
        X = [c.start[0] + c.velocity[0] * r, c.velocity[0]] + [0.0] * max(order - 1, 0)
        Y = [c.start[1] + c.velocity[1] * r, c.velocity[1]] + [0.0] * max(order - 1, 0)
        return tuple(X[: order + 1]), tuple(Y[: order + 1])


PATHS: Registry[type] = Registry("path type")
PATHS.register("sine", SinePath, "x = x0 + A sin(w r), y = y0 (paper Test 1)")
PATHS.register("circle", CirclePath, "constant-speed circle (paper Test 2: equidistant path)")
PATHS.register("line", LinePath, "straight line at constant velocity")
