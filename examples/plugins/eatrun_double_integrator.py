"""An eatrun plugin: a planar double integrator with an LQR controller (V = e^T P e).

Plant: x'' = a_x, y'' = a_y; states (x, vx, y, vy), inputs (ax, ay), m and m/s^2. Per axis the
error e = (p - p_des(r), v - p_des'(r)) and the controller

    u = p_des''(r) - K e,    K = R^-1 B^T P,

with P > 0 the solution of the continuous algebraic Riccati equation
A^T P + P A - P B R^-1 B^T P + Q = 0 (A = [[0, 1], [0, 0]], B = [0, 1]^T, Q = diag(q_position,
q_velocity), R = r_input). Its Lyapunov function V = sum over the axes of e^T P e has, under
TT, dV/dt = -e^T (Q + K^T R K) e < 0, and g = dV/dr at fixed state = -2 e^T P (p_des', p_des'').

Two controllers are registered, the same law with g given analytically (``lqr``) or left to
eatrun's derivation (``lqr_auto``: the complex-step derivative of V along the path).

Use it with ``eatrun --plugin examples/plugins/eatrun_double_integrator.py simulate
examples/plugins/double_integrator.yaml``, ``plugins=[...]`` in the Python API, or install it
(``pip install ./examples/plugins``: an ``eatrun.plugins`` entry point calls :func:`register`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field

from eatrun.model.plugins import LyapunovController, register_controller, register_plant
from eatrun.util.strict import Strict

# ----------------------------------------------------------------------------------- kernel functions
# p: (k_p, k_v, P11, P12, P22); X, Y: the path's derivatives 0..2 at r.


def double_integrator_actuators(q: Any, u: Any) -> tuple[Any, Any]:
    return (u[0], u[1])


def double_integrator_rhs(p: Any, o: int, q: Any, a: Any) -> tuple[Any, Any, Any, Any]:
    """(x, vx, y, vy)' = (vx, a_x, vy, a_y) (no parameters)."""
    return (q[1], a[0], q[3], a[1])


def lqr_control(p: Any, o: int, q: Any, X: Any, Y: Any, r: Any, t: Any) -> tuple[Any, Any]:
    """u = p_des'' - k_p e_p - k_v e_v per axis."""
    kp, kv = p[o], p[o + 1]
    return (X[2] - kp * (q[0] - X[0]) - kv * (q[1] - X[1]),
            Y[2] - kp * (q[2] - Y[0]) - kv * (q[3] - Y[1]))


def lqr_lyapunov(p: Any, o: int, q: Any, X: Any, Y: Any) -> Any:
    """V = sum over the axes of e^T P e, m^2 (P = [[P11, P12], [P12, P22]])."""
    P11, P12, P22 = p[o + 2], p[o + 3], p[o + 4]
    ex, evx, ey, evy = q[0] - X[0], q[1] - X[1], q[2] - Y[0], q[3] - Y[1]
    return (P11 * ex * ex + 2.0 * P12 * ex * evx + P22 * evx * evx
            + P11 * ey * ey + 2.0 * P12 * ey * evy + P22 * evy * evy)


def lqr_g(p: Any, o: int, q: Any, X: Any, Y: Any) -> Any:
    """g = dV/dr = -2 e^T P (p_des', p_des'') summed over the axes."""
    P11, P12, P22 = p[o + 2], p[o + 3], p[o + 4]
    ex, evx, ey, evy = q[0] - X[0], q[1] - X[1], q[2] - Y[0], q[3] - Y[1]
    return -2.0 * ((P11 * ex + P12 * evx) * X[1] + (P12 * ex + P22 * evx) * X[2]
                   + (P11 * ey + P12 * evy) * Y[1] + (P12 * ey + P22 * evy) * Y[2])


# ----------------------------------------------------------------------------------- classes


class DoubleIntegratorConfig(Strict):
    type: Literal["double_integrator"] = "double_integrator"


class LQRConfig(Strict):
    type: Literal["lqr"] = "lqr"
    q_position: float = Field(1.0, gt=0, description="Q weight of the position error, 1/m^2 (per axis)")
    q_velocity: float = Field(1.0, gt=0, description="Q weight of the velocity error, s^2/m^2 (per axis)")
    r_input: float = Field(1.0, gt=0, description="R weight of the input, s^4/m^2 (per axis)")


class LQRAutoConfig(LQRConfig):
    type: Literal["lqr_auto"] = "lqr_auto"  # type: ignore[assignment]


@dataclass(frozen=True)
class DoubleIntegratorPlant:
    """x'' = a_x, y'' = a_y (m, m/s, m/s^2)."""

    name: ClassVar[str] = "double_integrator"
    Config: ClassVar[type] = DoubleIntegratorConfig
    config: DoubleIntegratorConfig
    state_names: tuple[str, ...] = ("x", "vx", "y", "vy")
    input_names: tuple[str, ...] = ("ax", "ay")
    actuator_names: tuple[str, ...] = ("ax", "ay")
    position_names: tuple[str, ...] = ("x", "y")
    path_order: int = 2
    input_units: ClassVar[dict[str, str]] = {"ax": "m/s^2", "ay": "m/s^2"}
    """Units of the inputs, for the figures' axes."""
    kernel: ClassVar[Any] = staticmethod(double_integrator_rhs)
    actuator_kernel: ClassVar[Any] = staticmethod(double_integrator_actuators)
    params: tuple[float, ...] = ()

    @property
    def windup(self) -> dict[str, str]:
        return {}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return double_integrator_actuators(q, u)

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        return double_integrator_rhs(self.params, 0, q, a)

    def initial_state(self, ref: Any, error: dict[str, float], mode: str) -> tuple[float, ...]:
        """``reference``: the reference's position and velocity at r0, offset in position;
        ``hover``: at rest at the offset position."""
        X, Y = ref
        ex, ey = error.get("x", 0.0), error.get("y", 0.0)
        if mode == "hover":
            return (float(X[0]) + ex, 0.0, float(Y[0]) + ey, 0.0)
        return (float(X[0]) + ex, float(X[1]), float(Y[0]) + ey, float(Y[1]))


def lqr_gains(q_position: float, q_velocity: float, r_input: float) -> tuple[float, ...]:
    """(k_p, k_v, P11, P12, P22) of one axis from the continuous algebraic Riccati equation."""
    import numpy as np
    from scipy.linalg import solve_continuous_are

    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    P = solve_continuous_are(A, B, np.diag([q_position, q_velocity]), np.array([[r_input]]))
    K = (B.T @ P) / r_input
    return (float(K[0, 0]), float(K[0, 1]), float(P[0, 0]), float(P[0, 1]), float(P[1, 1]))


class LQRController(LyapunovController):
    """u = p_des'' - K e per axis, V = e^T P e; g analytic (:func:`lqr_g`)."""

    name: ClassVar[str] = "lqr"
    Config: ClassVar[type] = LQRConfig
    control_kernel: ClassVar[Any] = staticmethod(lqr_control)
    lyapunov_kernel: ClassVar[Any] = staticmethod(lqr_lyapunov)
    g_kernel: ClassVar[Any] = staticmethod(lqr_g)

    def make_params(self) -> Sequence[float]:
        c = self.config
        return lqr_gains(c.q_position, c.q_velocity, c.r_input)


class LQRAutoController(LQRController):
    """The same law, g derived by eatrun from V (complex step)."""

    name: ClassVar[str] = "lqr_auto"
    Config: ClassVar[type] = LQRAutoConfig
    g_kernel: ClassVar[Any] = None


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "lqr"},
    "path": {"type": "circle", "center": [0.0, 0.0], "radius": 2.0, "speed": 1.0},
    "tracking": {"k_sigma": 0.5, "a_rt": 1.0},
    "initial": {"error": {"x": -1.0, "y": 0.5}},
    "perturbations": {"saturation": {"enabled": True, "limits": {"ax": [-2.0, 2.0], "ay": [-2.0, 2.0]}}},
    "simulation": {"duration": 10.0},
}
"""A circle of radius 2 m at 1 m/s (0.5 m/s^2 centripetal), inputs limited to 2 m/s^2, 10 s."""


def register() -> None:
    """Register the plant ``double_integrator`` with its controllers ``lqr`` and ``lqr_auto``."""
    register_plant("double_integrator", DoubleIntegratorPlant, {"lqr": LQRController}, DEFAULTS,
                   initial_error_keys=("x", "y"), doc="planar double integrator (plugin example)")
    register_controller("double_integrator", "lqr_auto", LQRAutoController)
