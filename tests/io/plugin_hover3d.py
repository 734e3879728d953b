"""A test plugin: a vehicle in 3D that supplies its own pose (``world_pose``, ``world_point``).

A double integrator in the horizontal plane (x, y, m; inputs ax, ay, m/s^2) at a constant
altitude z = ``altitude`` m, yawing at ``yaw_rate`` rad/s (state psi) and rolled by a constant
``roll`` rad, tracked by u = p_des'' - K_p e - K_v e' (K_p = 1, K_v = 2 1/s) with
V = |e|^2 + |e'|^2 / 2. Its attitude, body to world, is q = q_z(psi) q_x(roll):

    (x, y, z, w) = (cos(psi/2) sin(roll/2), sin(psi/2) sin(roll/2), sin(psi/2) cos(roll/2),
                    cos(psi/2) cos(roll/2)).

``eatrun --plugin tests/io/plugin_hover3d.py simulate ...`` with ``plant: {type: hover3d}``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from eatrun.model.plugins import LyapunovController, register_plant
from eatrun.util.strict import Strict
from eatrun.util.xp import sincos

K_P, K_V = 1.0, 2.0


def hover_control(p: Any, o: int, q: Any, X: Any, Y: Any, r: Any, t: Any) -> tuple[Any, Any]:
    return (X[2] - K_P * (q[0] - X[0]) - K_V * (q[1] - X[1]), Y[2] - K_P * (q[2] - Y[0]) - K_V * (q[3] - Y[1]))


def hover_lyapunov(p: Any, o: int, q: Any, X: Any, Y: Any) -> Any:
    ex, ev, ey, ew = q[0] - X[0], q[1] - X[1], q[2] - Y[0], q[3] - Y[1]
    return ex * ex + ey * ey + 0.5 * (ev * ev + ew * ew)


class Hover3DConfig(Strict):
    type: Literal["hover3d"] = "hover3d"
    altitude: float = Field(1.5, description="height of the flight, m")
    yaw_rate: float = Field(0.8, description="yaw rate, rad/s")
    roll: float = Field(0.2, description="constant roll, rad")


class PDConfig(Strict):
    type: Literal["pd"] = "pd"


@dataclass(frozen=True)
class Hover3DPlant:
    name: ClassVar[str] = "hover3d"
    Config: ClassVar[type] = Hover3DConfig
    config: Hover3DConfig
    state_names: tuple[str, ...] = ("x", "vx", "y", "vy", "psi")
    input_names: tuple[str, ...] = ("ax", "ay")
    actuator_names: tuple[str, ...] = ("ax", "ay")
    position_names: tuple[str, ...] = ("x", "y")
    path_order: int = 2
    params: tuple[float, ...] = ()
    vehicle_box: ClassVar[tuple[float, float, float]] = (0.4, 0.3, 0.1)

    @property
    def windup(self) -> dict[str, str]:
        return {}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return (u[0], u[1])

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        return (q[1], a[0], q[3], a[1], self.config.yaw_rate + 0.0 * q[4])

    def initial_state(self, ref: Any, error: dict[str, float], mode: str) -> tuple[float, ...]:
        X, Y = ref
        return (float(X[0]) + error.get("x", 0.0), float(X[1]), float(Y[0]) + error.get("y", 0.0), float(Y[1]), 0.0)

    def world_point(self, p: tuple[Any, ...]) -> tuple[Any, Any, Any]:
        return (p[0], p[1], np.full(np.shape(p[0]), self.config.altitude))

    def world_pose(self, q: tuple[Any, ...]) -> tuple[tuple[Any, Any, Any], tuple[Any, Any, Any, Any]]:
        s, c = sincos(0.5 * np.asarray(q[4], dtype=float))
        sr, cr = np.sin(0.5 * self.config.roll), np.cos(0.5 * self.config.roll)
        return self.world_point((q[0], q[2])), (c * sr, s * sr, s * cr, c * cr)


class PDController(LyapunovController):
    name: ClassVar[str] = "pd"
    Config: ClassVar[type] = PDConfig
    control_kernel: ClassVar[Any] = staticmethod(hover_control)
    lyapunov_kernel: ClassVar[Any] = staticmethod(hover_lyapunov)


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "pd"},
    "path": {"type": "circle", "center": [0.0, 0.0], "radius": 2.0, "speed": 1.0},
    "tracking": {"k_sigma": 0.5, "a_rt": 1.0},
    "initial": {"error": {"x": -0.5, "y": 0.3}},
    "perturbations": {"saturation": {"enabled": False}},
    "simulation": {"duration": 2.0, "output_dt": 0.01},
}


def register() -> None:
    register_plant("hover3d", Hover3DPlant, {"pd": PDController}, DEFAULTS, initial_error_keys=("x", "y"),
                   doc="test plugin: a vehicle in 3D with its own pose")
