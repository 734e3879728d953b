"""The one-state system of the paper's Section 1: x' = u, followed with u = u_des(r) - K_p e.

Lyapunov function V = e^2 / 2 with e = x - x_des(r). With dh_e/dq_des = -1 and
f_des = x'_des = u_des the rate-law term is g = -e u_des, so the general NDEAT rate
(e_sigma = -k_sigma g) is sigma = 1 + k_sigma e u_des.

``tracking.form: section1`` selects the paper's Section 1 rates instead:
NDEAT  sigma = 1 + K_r e / u_des                        (k_sigma plays K_r, 1/s)
SDEAT  sigma = 1 + K_rt e_rt / (A_rt + u_des),  e_rt = e + A_rt (t - r)   (k_sigma plays K_rt)
and for Section 1 SDEAT the controller acts on e_rt: u = u_des(r) - K_p e_rt, which is the
reading that makes the printed rate law exact (e_rt' = -(K_p + K_rt) e_rt; NOTES section 2).
This is the one place where a rate law changes the controller; it exists only here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field

from eatrun.model.base import ControlOutput
from eatrun.util.strict import Strict


class IntegratorConfig(Strict):
    type: Literal["integrator"] = "integrator"


class ProportionalConfig(Strict):
    type: Literal["proportional"] = "proportional"
    k_p: float = Field(0.5, gt=0, description="K_p, 1/s (paper Section 1: 0.5)")


@dataclass(frozen=True)
class IntegratorPlant:
    """x' = a_u: a pure integrator; x in m, u in m/s."""

    name: ClassVar[str] = "integrator"
    Config: ClassVar[type] = IntegratorConfig
    config: IntegratorConfig
    state_names: tuple[str, ...] = ("x",)
    input_names: tuple[str, ...] = ("u",)
    actuator_names: tuple[str, ...] = ("u",)
    position_names: tuple[str, ...] = ("x",)
    path_order: int = 1

    @property
    def windup(self) -> dict[str, str]:
        return {}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return (u[0],)

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        return (a[0],)

    def initial_state(self, ref: Any, error: dict[str, float], mode: str) -> tuple[float, ...]:
        """The robot at x_des(r0) + e_x (both modes coincide for a one-state plant)."""
        return (float(ref[0][0]) + error.get("x", 0.0),)


@dataclass(frozen=True)
class ProportionalController:
    """u = u_des(r) - K_p e (Section 1); see the module docstring for the section1 form."""

    name: ClassVar[str] = "proportional"
    Config: ClassVar[type] = ProportionalConfig
    config: ProportionalConfig
    plant: IntegratorConfig
    e_rt_gain: float | None = None
    """A_rt when the Section 1 SDEAT error e_rt = e + A_rt (t - r) is in use, else None."""

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput:
        X = ref[0]
        e = q[0] - X[0]
        if self.e_rt_gain is not None:
            e = e + self.e_rt_gain * (t - r)
        u = X[1] - self.config.k_p * e
        return ControlOutput(u=(u,), V=0.5 * e * e, g=-e * X[1], singular=False)

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """The proportional law is defined everywhere."""
        return None


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "proportional"},
    "path": {"type": "line", "start": [0.0, 0.0], "velocity": [1.0, 0.0]},
    "tracking": {"k_sigma": 0.5, "a_rt": 2.0},
    "initial": {"error": {"x": -1.5}},
    "perturbations": {"saturation": {"enabled": False, "limits": {}}},
    "simulation": {"duration": 10.0},
}
"""Section 1 values: u_des = 1 m/s, e(0) = -1.5 m, K_p = K_r = 0.5 1/s, A_rt = 2, 10 s."""


@dataclass(frozen=True)
class Section1NDEAT:
    """sigma = 1 + K_r e / u_des (paper Section 1); ``k_sigma`` is K_r in 1/s."""

    name: ClassVar[str] = "ndeat"
    k_sigma: float
    a_rt: float = 0.0

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        u_des = ref[0][1]
        # g = -e u_des for this controller, so e / u_des = -g / u_des^2.
        return 1.0 - self.k_sigma * out.g / (u_des * u_des)


@dataclass(frozen=True)
class Section1SDEAT:
    """sigma = 1 + K_rt e_rt / (A_rt + u_des) (paper Section 1); ``k_sigma`` is K_rt in 1/s.

    Requires the controller to act on e_rt (``ProportionalController.e_rt_gain = a_rt``).
    """

    name: ClassVar[str] = "sdeat"
    k_sigma: float
    a_rt: float

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        u_des = ref[0][1]
        e_rt = -out.g / u_des
        return 1.0 + self.k_sigma * e_rt / (self.a_rt + u_des)


SECTION1_METHODS: dict[str, type] = {"ndeat": Section1NDEAT, "sdeat": Section1SDEAT}
"""Section 1 forms of the rate laws (``tracking.form: section1``); TT is unchanged."""
