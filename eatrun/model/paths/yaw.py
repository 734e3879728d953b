"""The yaw reference of a 3D plant and the lift of a planar path to 3D, as kernel functions.

A 3D plant (the quadrotor) flies the reference ``(X, Y, Z, PSI)``: the path's derivatives
0..4 in r of x, y, z (m / unit-r^k) and the yaw reference's derivatives 0..2 (rad, rad per
unit r, rad per unit r^2). This module writes the two pieces every path shares:

- **lift** (:func:`lift_z`): a planar path flies at the constant altitude ``path.z``:
  Z = (z, 0, 0, 0, 0). Parameter layout: ``p[o] = z`` (m).
- **yaw** (:func:`yaw_fixed`, :func:`yaw_tangent`): ``path.yaw`` (:class:`YawConfig`), the
  same for planar and 3D paths. Parameter layout of both kernels (:attr:`Yaw.params`):
  ``p[o] = value`` (rad), ``p[o + 1] = min_speed`` (m per unit r).

``fixed``: PSI = (value, 0, 0).

``tangent``: the heading of the horizontal velocity (v_x, v_y) = (X[1], Y[1]) plus ``value``,

    psi   = atan2(v_y, v_x) + value
    psi'  = N / D,                       N = v_x a_y - v_y a_x,  D = v_x^2 + v_y^2
    psi'' = N' / D - N D' / D^2,         N' = v_x j_y - v_y j_x, D' = 2 (v_x a_x + v_y a_y)

(a = X[2], Y[2]; j = X[3], Y[3]; the a_x a_y terms of N' cancel). atan2 lies in (-pi, pi], so
psi jumps by 2 pi where the heading crosses pi (on every lap of a circle): consumers use psi
through cos/sin (the se3 controller's b_1c) or wrap their yaw error to (-pi, pi].

**Below ``min_speed``** (horizontal speed sqrt(D) < min_speed, where the heading is undefined or
its derivatives blow up as 1 / sqrt(D)) the tangent yaw is the fixed one: PSI = (value, 0, 0).
A kernel has no memory, so it cannot hold the last heading; the yaw reference therefore jumps
where the horizontal speed crosses min_speed: at the start and the end of a mission that starts
or stops at rest (``min_snap``, ``waypoints``), all along a vertical line. Use ``fixed`` for
those, ``tangent`` for paths that keep moving horizontally (circle, helix, lemniscate, ...).

Keys of every path config (:class:`PlanarPathKeys` for planar paths, :class:`SpatialPathKeys`
for 3D ones): ``z`` (planar only) and ``yaw``. Planar plants ignore both; the scenario loader
refuses them for a planar plant when they are set explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from pydantic import Field

from eatrun.util.strict import Strict
from eatrun.util.xp import atan2, kernel_helper, where

Psi = tuple[Any, Any, Any]
"""(psi, psi', psi''): rad, rad per unit r, rad per unit r^2."""


def lift_z(p: Any, o: int) -> tuple[Any, Any, Any, Any, Any]:
    """Z of a planar path flown at the constant altitude p[o] (m): (z, 0, 0, 0, 0)."""
    return p[o], 0.0, 0.0, 0.0, 0.0


@kernel_helper
def shaped_like(v: Any, x: Any) -> Any:
    """v with the shape of x: an array of v for an array x, v itself for a float x.

    (``where(x == x, v, v)``: both branches are v, so the compiled loop folds it to v and v does
    not wait for x, as it would in ``v + 0.0 * x``, a product the compiler may not drop.)"""
    return where(x == x, v, v)


def yaw_fixed(p: Any, o: int, X: Any, Y: Any) -> Psi:
    """The fixed yaw reference (p[o], 0, 0), of the shape of X[0] (Y unused: the signature of
    every yaw kernel). Independent of the path's values: the compiled loop evaluates the yaw
    error's sine and cosine without waiting for the path."""
    zero = shaped_like(0.0, X[0])
    return shaped_like(p[o], X[0]), zero, zero


def yaw_tangent(p: Any, o: int, X: Any, Y: Any) -> Psi:
    """The heading of the horizontal velocity plus p[o], from X[1..3], Y[1..3] (see the module
    docstring); (p[o], 0, 0) where the horizontal speed is below p[o + 1]. Of the shape of X[0]."""
    psi0, vmin = p[o], p[o + 1]
    vx, vy, ax, ay, jx, jy = X[1], Y[1], X[2], Y[2], X[3], Y[3]
    D = vx * vx + vy * vy
    slow = D < vmin * vmin
    Ds = where(slow, 1.0, D)  # no division by zero where the result is not used
    N = vx * ay - vy * ax
    Nd = vx * jy - vy * jx
    Dd = 2.0 * (vx * ax + vy * ay)
    d1 = N / Ds
    d2 = Nd / Ds - N * Dd / (Ds * Ds)
    zero = 0.0 * X[0]
    return (where(slow, psi0, atan2(vy, vx) + psi0) + zero, where(slow, 0.0, d1) + zero,
            where(slow, 0.0, d2) + zero)


class YawConfig(Strict):
    """``path.yaw``: the yaw reference of a 3D plant (planar plants ignore it)."""

    type: Literal["fixed", "tangent"] = Field(
        "fixed", description="fixed: psi = value; tangent: psi = heading of the horizontal velocity + value")
    value: float = Field(0.0, description="rad: the fixed yaw, or the offset added to the tangent heading")
    min_speed: float = Field(0.1, gt=0, description="tangent: below this horizontal speed (m per unit r) the "
                                                    "heading is undefined and psi = value (psi', psi'' = 0)")


@dataclass(frozen=True)
class Yaw:
    """The yaw reference of a path: ``kernel(params, 0, X, Y) -> (psi, psi', psi'')``.

    ``Yaw(config)`` builds a :class:`TangentYaw` for ``type: tangent``, so the kernel is a class
    attribute (as the compiled engine reads components' kernels). ``params`` = (value (rad),
    min_speed (m per unit r)) for both kernels.
    """

    config: YawConfig
    kernel: ClassVar[Any] = staticmethod(yaw_fixed)
    params: tuple[float, ...] = field(init=False)

    def __new__(cls, config: Any = None, *args: Any, **kwargs: Any) -> Yaw:
        if cls is Yaw and config is not None and config.type == "tangent":
            cls = TangentYaw
        return object.__new__(cls)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", (float(self.config.value), float(self.config.min_speed)))

    def psi(self, X: Any, Y: Any) -> Psi:
        """(psi, psi', psi'') from the path's X, Y (derivatives 0..3 at least)."""
        return self.kernel(self.params, 0, X, Y)


@dataclass(frozen=True)
class TangentYaw(Yaw):
    """The ``tangent`` yaw reference (what ``Yaw`` builds for it)."""

    kernel: ClassVar[Any] = staticmethod(yaw_tangent)


class SpatialPathKeys(Strict):
    """The keys every path config has for a 3D plant: ``yaw``."""

    yaw: YawConfig = Field(default_factory=YawConfig, description="yaw reference of a 3D plant (planar plants "
                                                                  "ignore it): type fixed/tangent, value (rad), "
                                                                  "min_speed (m per unit r)")


class PlanarPathKeys(SpatialPathKeys):
    """The keys every planar path config has for a 3D plant: ``z`` and ``yaw``."""

    z: float = Field(1.0, description="altitude at which a 3D plant flies this planar path, m; planar plants "
                                      "ignore it")
