"""The PVTOL aircraft of the paper's Section 3 (Hauser & Hindman 1995) and its controller.

Plant, eq. (3), with the saturations sigma_1, sigma_2 left to perturbation wrappers:
    m x''  = -sin(theta) T
    m y''  = -m g + cos(theta) T
    theta'' = -omega_n^2 sin(theta) + k_s T a_u2          a_u2 = sigma_2(u2)
    T'      = -k_t (T - a_Td)                              a_Td = sigma_1(T_d)
    T_d'    = a_u1                                          a_u1 = u1 (or 0 under anti-windup)
State q = (x, x_dot, y, y_dot, theta, theta_dot, T, T_d) in m, m/s, rad, rad/s, N, N.

Controller: feedback linearisation, eq. (4)-(6). With s = sin(theta), c = cos(theta),
w = theta_dot and the nominal T' = -k_t (T - T_d) (measured T_d, unclipped):
    z_x = (x, x', -s T/m, -(c w T + s T')/m),  z_y = (y, y', -g + c T/m, (-s w T + c T')/m)
    [x''''; y''''] = b(q) + M(q) [u1; u2],   M = (1/m) [[-s k_t, -c k_s T^2], [c k_t, -s k_s T^2]]
    b_x = (s w^2 T - 2 c w T' + k_t s T' + omega_n^2 s c T) / m
    b_y = (-c w^2 T + omega_n^2 s^2 T - 2 s w T' - k_t c T') / m
    v = v_des(r) + K (z - z_des(r)),   u = M^-1 (v - b),  det M = k_t k_s T^2 / m^2.
V = e_z^T P e_z with A_c^T P + P A_c + Q = 0 (P computed, Q = I), so g = -2 z'_des^T P e_z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from ..schema_base import Strict
from scipy.linalg import solve_continuous_lyapunov

from ..xp import SCALAR
from .base import ControlOutput




class PVTOLConfig(Strict):
    type: Literal["pvtol"] = "pvtol"
    m: float = Field(2.15, gt=0, description="mass, kg")
    g: float = Field(4.98, gt=0, description="effective gravity, m/s^2")
    omega_n: float = Field(math.sqrt(33.0), gt=0, description="pitch natural frequency, 1/s")
    k_s: float = Field(5.4, gt=0, description="stabilator constant, 1/(kg m)")
    k_t: float = Field(4.0, gt=0, description="thrust constant, 1/s")


class FlatLinearConfig(Strict):
    type: Literal["flat_linear"] = "flat_linear"
    K_o: tuple[float, float, float, float] = Field(
        (-3604.0, -2328.0, -509.25, -39.0),
        description="per-axis gain on (e, e', e'', e'''), eq. (6); paper's values",
    )
    q_scale: float = Field(1.0, gt=0, description="Q = q_scale I in the Lyapunov equation")
    thrust_min: float = Field(
        1e-3, gt=0, description="T below this (N) makes the linearising map singular: run ends"
    )


def closed_loop_matrix(K_o: tuple[float, ...]) -> np.ndarray:
    """A_c = A_o + B_o K_o for one axis (4x4 chain of integrators)."""
    A = np.diag(np.ones(3), 1)
    A[3, :] += np.asarray(K_o, dtype=float)
    return A


def lyapunov_P(K_o: tuple[float, ...], q_scale: float = 1.0) -> np.ndarray:
    """The per-axis P_o solving A_c^T P + P A_c + q_scale I = 0."""
    A_c = closed_loop_matrix(K_o)
    P = solve_continuous_lyapunov(A_c.T, -q_scale * np.eye(4))
    return 0.5 * (P + P.T)


def _thrust_rate(p: PVTOLConfig, T: Any, T_d: Any) -> Any:
    return -p.k_t * (T - T_d)


def state_to_flat(q: tuple[Any, ...], p: PVTOLConfig, xp: Any) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """z = (x, x', x'', x''') and (y, y', y'', y''') from the state (nominal model)."""
    x, xd, y, yd, th, w, T, T_d = q
    s, c = xp.sin(th), xp.cos(th)
    Tdot = _thrust_rate(p, T, T_d)
    zx = (x, xd, -s * T / p.m, -(c * w * T + s * Tdot) / p.m)
    zy = (y, yd, -p.g + c * T / p.m, (-s * w * T + c * Tdot) / p.m)
    return zx, zy


def flat_to_state(zx: tuple[Any, ...], zy: tuple[Any, ...], p: PVTOLConfig, xp: Any) -> tuple[Any, ...]:
    """Inverse of :func:`state_to_flat` (requires T > 0, i.e. (x'', y'' + g) != 0)."""
    x, xd, xdd, xddd = zx
    y, yd, ydd, yddd = zy
    T = p.m * xp.sqrt(xdd * xdd + (ydd + p.g) * (ydd + p.g))
    th = xp.atan2(-xdd, ydd + p.g)
    s, c = xp.sin(th), xp.cos(th)
    w = p.m * (-c * xddd - s * yddd) / T
    Tdot = p.m * (-s * xddd + c * yddd)
    T_d = T + Tdot / p.k_t
    return (x, xd, y, yd, th, w, T, T_d)


def drift_and_decoupling(q: tuple[Any, ...], p: PVTOLConfig, xp: Any) -> tuple[Any, Any, tuple[Any, ...]]:
    """b(q) and M(q) of [x''''; y''''] = b + M u (M as (M11, M12, M21, M22))."""
    _, _, _, _, th, w, T, T_d = q
    s, c = xp.sin(th), xp.cos(th)
    Tdot = _thrust_rate(p, T, T_d)
    wn2 = p.omega_n * p.omega_n
    bx = (s * w * w * T - 2.0 * c * w * Tdot + p.k_t * s * Tdot + wn2 * s * c * T) / p.m
    by = (-c * w * w * T + wn2 * s * s * T - 2.0 * s * w * Tdot - p.k_t * c * Tdot) / p.m
    T2 = T * T
    M = (-s * p.k_t / p.m, -c * p.k_s * T2 / p.m, c * p.k_t / p.m, -s * p.k_s * T2 / p.m)
    return bx, by, M


def inputs_from_flat_input(q: tuple[Any, ...], vx: Any, vy: Any, p: PVTOLConfig, xp: Any) -> tuple[Any, Any]:
    """u = M^-1 (v - b): the inputs that give x'''' = vx, y'''' = vy."""
    bx, by, _ = drift_and_decoupling(q, p, xp)
    th, T = q[4], q[6]
    s, c = xp.sin(th), xp.cos(th)
    wx, wy = vx - bx, vy - by
    u1 = p.m * (-s * wx + c * wy) / p.k_t
    u2 = -p.m * (c * wx + s * wy) / (p.k_s * T * T)
    return u1, u2


@dataclass(frozen=True)
class PVTOLPlant:
    """Eq. (3) with applied actuator signals a = (u1, T_d, u2) (saturations are wrappers)."""

    name: ClassVar[str] = "pvtol"
    Config: ClassVar[type] = PVTOLConfig
    config: PVTOLConfig
    state_names: tuple[str, ...] = ("x", "x_dot", "y", "y_dot", "theta", "theta_dot", "T", "T_d")
    input_names: tuple[str, ...] = ("u1", "u2")
    actuator_names: tuple[str, ...] = ("u1", "T_d", "u2")
    position_names: tuple[str, ...] = ("x", "y")
    path_order: int = 4

    @property
    def windup(self) -> dict[str, str]:
        return {"T_d": "u1"}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return (u[0], q[7], u[1])

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        p = self.config
        _, xd, _, yd, th, w, T, _ = q
        s, c = xp.sin(th), xp.cos(th)
        return (
            xd,
            -s * T / p.m,
            yd,
            -p.g + c * T / p.m,
            w,
            -p.omega_n * p.omega_n * s + p.k_s * T * a[2],
            -p.k_t * (T - a[1]),
            a[0],
        )

    def initial_state(self, ref: Any, error: dict[str, float], mode: str) -> tuple[float, ...]:
        """Initial state (NOTES section 4).

        ``reference``: the reference's full state at r0 through the flat map, offset in x, y.
        ``hover``: at rest, level, T = T_d = m g, at the offset position.
        """
        X, Y = ref
        ex, ey = error.get("x", 0.0), error.get("y", 0.0)
        if mode == "hover":
            mg = self.config.m * self.config.g
            return (float(X[0]) + ex, 0.0, float(Y[0]) + ey, 0.0, 0.0, 0.0, mg, mg)
        zx = tuple(float(v) for v in X[:4])
        zy = tuple(float(v) for v in Y[:4])
        q = list(flat_to_state(zx, zy, self.config, SCALAR))
        q[0] += ex
        q[2] += ey
        return tuple(q)


@dataclass(frozen=True)
class FlatLinearController:
    """v = v_des + K (z - z_des), u = M^-1 (v - b); eq. (4)-(6) with K = blkdiag(K_o, K_o)."""

    name: ClassVar[str] = "flat_linear"
    Config: ClassVar[type] = FlatLinearConfig
    config: FlatLinearConfig
    plant: PVTOLConfig
    """The controller's model of the plant (nominal parameters)."""
    e_rt_gain: float | None = None
    P: tuple[tuple[float, ...], ...] = field(init=False)

    def __post_init__(self) -> None:
        P = lyapunov_P(self.config.K_o, self.config.q_scale)
        object.__setattr__(self, "P", tuple(tuple(float(v) for v in row) for row in P))

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput:
        p = self.plant
        K = self.config.K_o
        P = self.P
        X, Y = ref
        zx, zy = state_to_flat(q, p, xp)
        ex = [zx[i] - X[i] for i in range(4)]
        ey = [zy[i] - Y[i] for i in range(4)]
        vx = X[4] + K[0] * ex[0] + K[1] * ex[1] + K[2] * ex[2] + K[3] * ex[3]
        vy = Y[4] + K[0] * ey[0] + K[1] * ey[1] + K[2] * ey[2] + K[3] * ey[3]
        u1, u2 = inputs_from_flat_input(q, vx, vy, p, xp) if not _tiny(q[6], self.config.thrust_min, xp) \
            else (0.0, 0.0)
        V = 0.0
        g = 0.0
        for i in range(4):
            Pex = P[i][0] * ex[0] + P[i][1] * ex[1] + P[i][2] * ex[2] + P[i][3] * ex[3]
            Pey = P[i][0] * ey[0] + P[i][1] * ey[1] + P[i][2] * ey[2] + P[i][3] * ey[3]
            V = V + ex[i] * Pex + ey[i] * Pey
            g = g + X[i + 1] * Pex + Y[i + 1] * Pey
        return ControlOutput(u=(u1, u2), V=V, g=-2.0 * g, singular=xp.abs(q[6]) < self.config.thrust_min)

    def singular_reason(self, q: tuple[float, ...]) -> str | None:
        """Why the linearising map is singular at state q (det M = k_t k_s T^2 / m^2), or None."""
        if abs(q[6]) < self.config.thrust_min:
            return f"singular linearising map: thrust T = {q[6]:.3g} N below {self.config.thrust_min:g} N"
        return None


def _tiny(T: Any, thrust_min: float, xp: Any) -> bool:
    """Scalar guard only: with arrays the division is left to produce inf where T = 0."""
    return (not xp.is_array) and abs(T) < thrust_min


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "flat_linear"},
    "path": {"type": "sine"},
    "tracking": {"k_sigma": 0.001, "a_rt": 400.0},
    "initial": {"error": {"x": -1.5, "y": 0.0}},
    "perturbations": {"saturation": {"enabled": True, "limits": {"T_d": [0.0, 16.0], "u2": [-1.0, 1.0]}}},
    "simulation": {"duration": 7.5},
}
"""Paper Section 4: K_sigma = 0.001, A_rt = 400, T_d in [0, 16] N, u2 in [-1, 1], 7.5 s."""
