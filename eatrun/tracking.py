"""Tracking methods: rate laws sigma = dr/dt for the path parameter (paper, Section 2).

Every law sees only the controller's g = <dV/de, dh_e/dq_des f_des> (see
:class:`eatrun.models.base.ControlOutput`), r and t, so it works with every controller:

TT     sigma = 1                                   (r = t + r0)
NDEAT  sigma = 1 + e_sigma, e_sigma = -k_sigma g             (Lemma 1, Remark 2)
SDEAT  sigma = 1 - k_sigma (g + a_rt (r - t))                (Lemma 2, V2 = V + a_rt (r-t)^2/2)

With e_sigma chosen this way, dV/dt (NDEAT) and dV2/dt (SDEAT) gain a term
-k_sigma g^2 resp. -k_sigma (g + a_rt (r-t))^2 <= 0 over TT's. sigma may be negative during a
large transient (the reference walks back towards the robot): that is allowed.

Units: k_sigma in 1/(unit of g * s) so that sigma is dimensionless; a_rt in units of V per
(unit r)^2 (m^2/s^2 for the PVTOL, as printed). Adding a method: a class with ``sigma`` and a
registry line at the bottom.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .models.base import ControlOutput
from .registry import Registry


@dataclass(frozen=True)
class TT:
    """Trajectory tracking: r advances with time."""

    name: ClassVar[str] = "tt"
    k_sigma: float = 0.0
    a_rt: float = 0.0

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return 1.0 + 0.0 * out.g


@dataclass(frozen=True)
class NDEAT:
    """Non-deterministic error adaptive tracking, sigma = 1 - k_sigma g."""

    name: ClassVar[str] = "ndeat"
    k_sigma: float = 1.0
    a_rt: float = 0.0

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return 1.0 - self.k_sigma * out.g


@dataclass(frozen=True)
class SDEAT:
    """Soft deterministic error adaptive tracking, sigma = 1 - k_sigma (g + a_rt (r - t))."""

    name: ClassVar[str] = "sdeat"
    k_sigma: float = 1.0
    a_rt: float = 1.0

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return 1.0 - self.k_sigma * (out.g + self.a_rt * (r - t))


METHODS: Registry[type] = Registry("tracking method")
METHODS.register("tt", TT, "trajectory tracking, sigma = 1")
METHODS.register("ndeat", NDEAT, "non-deterministic EAT, sigma = 1 - k_sigma g")
METHODS.register("sdeat", SDEAT, "soft deterministic EAT, sigma = 1 - k_sigma (g + a_rt (r - t))")
