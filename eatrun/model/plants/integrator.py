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

from eatrun.model.base import ControlOutput, PlantSpec
from eatrun.util.strict import Strict


# ----------------------------------------------------------------------------------- kernel functions
# Written once (convention: eatrun.model.paths.analytic); X, Y are the path's derivatives at r.


def integrator_actuators(q: Any, u: Any) -> tuple[Any]:
    return (u[0],)


def integrator_rhs(p: Any, o: int, q: Any, a: Any) -> tuple[Any]:
    """x' = a_u (no parameters)."""
    return (a[0],)


def proportional_control(p: Any, o: int, q: Any, X: Any, Y: Any, r: Any, t: Any) -> tuple[Any, Any, Any, Any]:
    """u = u_des(r) - K_p e, V = e^2 / 2, g = -e u_des; p[o:o + 2] = (K_p, A_rt of the Section 1
    SDEAT error e_rt = e + A_rt (t - r), 0 otherwise)."""
    e = q[0] - X[0] + p[o + 1] * (t - r)
    return (X[1] - p[o] * e,), 0.5 * e * e, -e * X[1], False


def section1_ndeat_sigma(p: Any, o: int, g: Any, r: Any, t: Any, X: Any, Y: Any) -> Any:
    """sigma = 1 + K_r e / u_des = 1 - K_r g / u_des^2 (g = -e u_des); p[o] = K_r."""
    u_des = X[1]
    return 1.0 - p[o] * g / (u_des * u_des)


def section1_sdeat_sigma(p: Any, o: int, g: Any, r: Any, t: Any, X: Any, Y: Any) -> Any:
    """sigma = 1 + K_rt e_rt / (A_rt + u_des) with e_rt = -g / u_des; p[o:o + 2] = (K_rt, A_rt)."""
    u_des = X[1]
    return 1.0 + p[o] * (-g / u_des) / (p[o + 1] + u_des)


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
    kernel: ClassVar[Any] = staticmethod(integrator_rhs)
    actuator_kernel: ClassVar[Any] = staticmethod(integrator_actuators)
    params: tuple[float, ...] = ()

    @property
    def windup(self) -> dict[str, str]:
        return {}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return integrator_actuators(q, u)

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        return integrator_rhs(self.params, 0, q, a)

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
    kernel: ClassVar[Any] = staticmethod(proportional_control)

    @property
    def params(self) -> tuple[float, ...]:
        return (self.config.k_p, 0.0 if self.e_rt_gain is None else float(self.e_rt_gain))

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput:
        u, V, g, _ = proportional_control(self.params, 0, q, ref[0], ref[1], r, t)
        return ControlOutput(u=u, V=V, g=g, singular=False)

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
    kernel: ClassVar[Any] = staticmethod(section1_ndeat_sigma)

    @property
    def params(self) -> tuple[float, ...]:
        return (self.k_sigma,)

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return section1_ndeat_sigma(self.params, 0, out.g, r, t, ref[0], ref[1])


@dataclass(frozen=True)
class Section1SDEAT:
    """sigma = 1 + K_rt e_rt / (A_rt + u_des) (paper Section 1); ``k_sigma`` is K_rt in 1/s.

    Requires the controller to act on e_rt (``ProportionalController.e_rt_gain = a_rt``).
    """

    name: ClassVar[str] = "sdeat"
    k_sigma: float
    a_rt: float
    kernel: ClassVar[Any] = staticmethod(section1_sdeat_sigma)

    @property
    def params(self) -> tuple[float, ...]:
        return (self.k_sigma, self.a_rt)

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return section1_sdeat_sigma(self.params, 0, out.g, r, t, ref[0], ref[1])


SECTION1_METHODS: dict[str, type] = {"ndeat": Section1NDEAT, "sdeat": Section1SDEAT}
"""Section 1 forms of the rate laws (``tracking.form: section1``); TT is unchanged."""

SPEC = PlantSpec(IntegratorPlant, {"proportional": ProportionalController}, DEFAULTS, SECTION1_METHODS,
                 initial_error_keys=("x",))
"""The registry entry (``PLANTS``, ``plant.type: integrator``)."""
