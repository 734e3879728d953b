"""3D reference paths: the helix and the Lissajous curve (the 3D ``line`` and ``min_snap`` are in
:mod:`~eatrun.model.paths.analytic` and :mod:`~eatrun.model.paths.min_snap`).

A 3D path has ``dims = 3`` and a kernel function ``<name>_flat3(p, o, r) -> (X, Y, Z)``: three
5-tuples, the derivatives 0..4 in r of x_des, y_des, z_des (m / unit-r^k), written against the
polymorphic primitives of :mod:`eatrun.util.xp` under the same rules as the planar kernels
(:mod:`~eatrun.model.paths.analytic`). No closed-form distance kernel: the compiled engine
grid-searches 3D paths. z points up (the quadrotor's world frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field, model_validator

from eatrun.model.paths.analytic import Flat3, KernelPath3, _eval_terms, _set, _trig_terms, fill_defaults
from eatrun.model.paths.extent import OTHER_PATH_SEARCH
from eatrun.model.paths.yaw import SpatialPathKeys
from eatrun.util.xp import kernel_helper, sincos

# ----------------------------------------------------------------------------------- helix


def helix_flat3(p: Any, o: int, r: Any) -> Flat3:
    """(x, y) = (cx, cy) + R (cos phi, sin phi), phi = phi0 + w r; z = cz + vz r.
    p[o:o + 7] = (cx, cy, cz, R, w, phi0, vz)."""
    cx, cy, cz, R, w, phi0, vz = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4], p[o + 5], p[o + 6]
    s, c = sincos(phi0 + w * r)
    a1, a2 = R * w, R * w * w
    a3, a4 = a2 * w, a2 * w * w
    return ((cx + R * c, -a1 * s, -a2 * c, a3 * s, a4 * c),
            (cy + R * s, a1 * c, -a2 * s, -a3 * c, a4 * s),
            (cz + vz * r, vz, 0.0, 0.0, 0.0))


@dataclass(frozen=True)
class HelixPath(KernelPath3):
    """A helix about a vertical axis at constant speed.

    (x, y) = center_xy + radius (cos phi, sin phi), phi = start_angle + dir w r,
    z = center_z + (climb / 2 pi) w r, with w = speed / sqrt(radius^2 + (climb / 2 pi)^2) (rad
    per unit r), so the speed along the helix is ``speed`` and z rises by ``climb`` per turn
    (whatever the direction; climb < 0 descends, 0 is a horizontal circle). At r = 0 the
    reference is at center_xy + radius (cos start_angle, sin start_angle), altitude center_z.
    Defined for every r (``duration`` None); derivatives of every order are analytic.
    """

    name: ClassVar[str] = "helix"
    kernel: ClassVar[Any] = staticmethod(helix_flat3)

    class Config(SpatialPathKeys):
        type: Literal["helix"] = "helix"
        center: tuple[float, float, float] = Field(
            (0.0, 0.0, 1.0), description="[x, y, z] of the axis at the start altitude, m")
        radius: float = Field(1.0, gt=0, description="m")
        climb: float = Field(0.5, description="climb per turn (per 2 pi of phi), m; < 0 descends")
        speed: float = Field(1.0, gt=0, description="speed along the helix, m per unit r")
        start_angle: float = Field(0.0, description="phi at r = 0, rad")
        direction: Literal["ccw", "cw"] = Field("ccw", description="turning seen from above (+z)")

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        h = c.climb / (2.0 * math.pi)
        w_abs = c.speed / math.hypot(c.radius, h)
        w = w_abs if c.direction == "ccw" else -w_abs
        _set(self, params=(c.center[0], c.center[1], c.center[2], c.radius, w, c.start_angle, h * w_abs))

    def default_search(self) -> float:
        """Default closest-point window (units of r): half a turn."""
        return math.pi / abs(self.params[4])

    @property
    def duration(self) -> float | None:
        """None: the helix is defined for every r."""
        return None

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat3:  # type: ignore[override]
        cx, cy, cz, R, w, phi0, vz = self.params
        phi = phi0 + w * r
        s, c = xp.sin(phi), xp.cos(phi)
        return (_eval_terms(_trig_terms(R, w, order, "cos"), s, c, cx),
                _eval_terms(_trig_terms(R, w, order, "sin"), s, c, cy),
                (cz + vz * r, vz) + (0.0,) * (order - 1))


# ----------------------------------------------------------------------------------- lissajous


@kernel_helper
def _sinusoid4(c: Any, a: Any, w: Any, ph: Any, r: Any) -> tuple[Any, Any, Any, Any, Any]:
    """Derivatives 0..4 in r of c + a sin(w r + ph)."""
    s, co = sincos(w * r + ph)
    w2 = w * w
    return c + a * s, a * w * co, -a * w2 * s, -a * w2 * w * co, a * w2 * w2 * s


def lissajous_flat3(p: Any, o: int, r: Any) -> Flat3:
    """x = cx + ax sin(wx r + phx), likewise y and z.
    p[o:o + 12] = (cx, cy, cz, ax, ay, az, wx, wy, wz, phx, phy, phz)."""
    return (_sinusoid4(p[o], p[o + 3], p[o + 6], p[o + 9], r),
            _sinusoid4(p[o + 1], p[o + 4], p[o + 7], p[o + 10], r),
            _sinusoid4(p[o + 2], p[o + 5], p[o + 8], p[o + 11], r))


FIGURE8: dict[str, tuple[float, float, float]] = {
    "amplitudes": (1.5, 0.75, 0.0),
    "frequencies": (2.0 * math.pi / 12.0, 4.0 * math.pi / 12.0, 0.0),
    "phases": (0.0, 0.0, 0.0),
}
"""``preset: figure8``: the planar ``lemniscate`` path's default figure eight (Gerono, size 1.5 m,
one loop per 12 s) at the constant altitude center[2]."""


@dataclass(frozen=True)
class LissajousPath(KernelPath3):
    """A 3D Lissajous curve: each coordinate a sinusoid about the center.

    x = c_x + A_x sin(w_x r + phi_x), y = c_y + A_y sin(w_y r + phi_y), z = c_z + A_z sin(w_z r + phi_z).
    ``preset: figure8`` fills the keys among amplitudes, frequencies, phases that are not given
    with the horizontal figure eight at constant altitude (:data:`FIGURE8`: A = (1.5, 0.75, 0) m,
    w = (pi / 6, pi / 3, 0) rad/s, phases 0), the planar ``lemniscate`` path's default at
    z = center[2]; keys given explicitly are kept. Defined for every r (``duration`` None).
    """

    name: ClassVar[str] = "lissajous"
    kernel: ClassVar[Any] = staticmethod(lissajous_flat3)

    class Config(SpatialPathKeys):
        type: Literal["lissajous"] = "lissajous"
        preset: Literal["figure8"] | None = Field(
            None, description="figure8: the horizontal figure eight at altitude center[2] (fills the amplitudes, "
                              "frequencies and phases not given)")
        center: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="[x, y, z], m")
        amplitudes: tuple[float, float, float] = Field((1.0, 1.0, 0.25), description="[A_x, A_y, A_z], m")
        frequencies: tuple[float, float, float] = Field(
            (0.5, 1.0, 1.5), description="[w_x, w_y, w_z], rad per unit r")
        phases: tuple[float, float, float] = Field((math.pi / 2, 0.0, 0.0), description="[phi_x, phi_y, phi_z], rad")

        @model_validator(mode="after")
        def _preset(self) -> LissajousPath.Config:
            if self.preset == "figure8":
                fill_defaults(self, **{k: v for k, v in FIGURE8.items() if k not in self.model_fields_set})
            return self

    config: Config

    def __post_init__(self) -> None:
        c = self.config
        _set(self, params=(*c.center, *c.amplitudes, *c.frequencies, *c.phases))

    def default_search(self) -> float:
        """Default closest-point window (units of r): half the longest period of the moving axes
        (the figure eight's whole loop); :data:`~eatrun.model.paths.extent.OTHER_PATH_SEARCH`
        when no axis moves."""
        moving = [abs(w) for a, w in zip(self.config.amplitudes, self.config.frequencies) if a != 0.0 and w != 0.0]
        return math.pi / min(moving) if moving else OTHER_PATH_SEARCH

    @property
    def duration(self) -> float | None:
        """None: the curve is defined for every r."""
        return None

    def flat_high(self, r: Any, order: int, xp: Any) -> Flat3:  # type: ignore[override]
        c = self.config
        out = []
        for k in range(3):
            th = c.frequencies[k] * r + c.phases[k]
            terms = _trig_terms(c.amplitudes[k], c.frequencies[k], order, "sin")
            out.append(_eval_terms(terms, xp.sin(th), xp.cos(th), c.center[k]))
        return out[0], out[1], out[2]
