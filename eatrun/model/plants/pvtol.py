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

import functools
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator

from eatrun.model.base import ControlOutput, PlantSpec
from eatrun.util.strict import Strict
from eatrun.util.xp import SCALAR, fabs, sincos, where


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

    @field_validator("K_o")
    @classmethod
    def _hurwitz(cls, v: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """A_c = A_o + B_o K_o must be Hurwitz: only then does A_c^T P + P A_c + Q = 0 give the
        P > 0 of the Lyapunov function V = e_z^T P e_z that the rate laws use."""
        return check_hurwitz(v, "V = e_z^T P e_z")


def check_hurwitz(K_o: tuple[float, ...], V: str) -> tuple[float, ...]:
    """``K_o`` unchanged if A_c = A_o + B_o K_o is Hurwitz, else ValueError naming the Lyapunov
    function ``V`` (text) that needs it (the flat controllers' validators)."""
    with np.errstate(all="ignore"):
        eig = np.linalg.eigvals(closed_loop_matrix(K_o)) if all(map(math.isfinite, K_o)) else None
    if eig is None or not np.all(np.isfinite(eig)) or np.max(eig.real) >= 0:
        worst = "" if eig is None else f" (largest real part of an eigenvalue: {np.max(eig.real):.3g})"
        raise ValueError(f"K_o {list(K_o)} does not make A_c = A_o + B_o K_o stable{worst}; the Lyapunov "
                         f"function {V} needs A_c Hurwitz")
    return K_o


def closed_loop_matrix(K_o: tuple[float, ...]) -> np.ndarray:
    """A_c = A_o + B_o K_o for one axis (4x4 chain of integrators)."""
    A = np.diag(np.ones(3), 1)
    A[3, :] += np.asarray(K_o, dtype=float)
    return A


def lyapunov_P(K_o: tuple[float, ...], q_scale: float = 1.0) -> np.ndarray:
    """The per-axis P_o solving A_c^T P + P A_c + q_scale I = 0 (a new array each call)."""
    return np.array(_lyapunov_P(tuple(float(k) for k in K_o), float(q_scale)))


@functools.lru_cache(maxsize=256)
def _lyapunov_P(K_o: tuple[float, ...], q_scale: float) -> tuple[tuple[float, ...], ...]:
    """Cached solve (sweeps build thousands of controllers with the same gains)."""
    A_c = closed_loop_matrix(K_o)
    P = solve_lyapunov(A_c.T, -q_scale * np.eye(4))
    return tuple(tuple(float(v) for v in row) for row in 0.5 * (P + P.T))


def solve_lyapunov(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """X with A X + X A^T = Q, by the Kronecker form (I (x) A + A (x) I) vec(X) = vec(Q).

    The same equation and convention as ``scipy.linalg.solve_continuous_lyapunov(A, Q)``
    (a test holds them together); a dense n^2 x n^2 solve, meant for the 4 x 4 per-axis
    P_o, where it needs no scipy import (which would cost sweeps 0.3 s of start-up).
    """
    n = A.shape[0]
    eye = np.eye(n)
    L = np.kron(eye, A) + np.kron(A, eye)
    return np.linalg.solve(L, Q.reshape(-1)).reshape(n, n)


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


# ----------------------------------------------------------------------------------- kernel functions
# The equations, written once (see eatrun.model.paths.analytic for the convention): p[o + k] are the
# component's parameters (its ``params``), q the state, X and Y the path's derivatives 0..4 at r.


def pvtol_actuators(q: Any, u: Any) -> tuple[Any, Any, Any]:
    """The actuator signals (u1, T_d, u2): the thrust-command rate, the thrust command T_d (a
    state) that reaches the motor, the stabilator."""
    return (u[0], q[7], u[1])


def pvtol_rhs(p: Any, o: int, q: Any, a: Any) -> tuple[Any, ...]:
    """Eq. (3) with the applied signals a = (u1, T_d, u2); p[o:o + 5] = (m, g, omega_n^2, k_s, k_t)."""
    m, grav, wn2, k_s, k_t = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4]
    s, c = sincos(q[4])
    T = q[6]
    return (q[1], -s * T / m, q[3], -grav + c * T / m, q[5], -wn2 * s + k_s * T * a[2], -k_t * (T - a[1]), a[0])


def flat_linear_control(p: Any, o: int, q: Any, X: Any, Y: Any, r: Any, t: Any) -> tuple[Any, Any, Any, Any]:
    """Eq. (4)-(6): ((u1, u2), V, g, singular). p[o:o + 26] = (m, g, k_t, k_s, omega_n^2) of the
    controller's model, K_o (4), P_o (16, row-major), thrust_min.

    One pass over the algebra of :func:`state_to_flat`, :func:`drift_and_decoupling` and
    :func:`inputs_from_flat_input` (a test holds them together). Where |T| < thrust_min the map
    is singular: u = 0 and ``singular`` is set (the engine ends the run there)."""
    m, grav, k_t, k_s, wn2 = p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4]
    K0, K1, K2, K3 = p[o + 5], p[o + 6], p[o + 7], p[o + 8]
    thrust_min = p[o + 25]
    x, xd, y, yd, th, w, T, T_d = q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7]
    s, c = sincos(th)
    Tdot = -k_t * (T - T_d)
    sT, cT = s * T, c * T
    ex0, ex1, ex2, ex3 = x - X[0], xd - X[1], -sT / m - X[2], -(cT * w + s * Tdot) / m - X[3]
    ey0, ey1 = y - Y[0], yd - Y[1]
    ey2, ey3 = -grav + cT / m - Y[2], (-sT * w + c * Tdot) / m - Y[3]
    vx = X[4] + K0 * ex0 + K1 * ex1 + K2 * ex2 + K3 * ex3
    vy = Y[4] + K0 * ey0 + K1 * ey1 + K2 * ey2 + K3 * ey3
    w2 = w * w
    wx = vx - (sT * w2 - 2.0 * c * w * Tdot + k_t * s * Tdot + wn2 * s * cT) / m
    wy = vy - (-cT * w2 + wn2 * s * sT - 2.0 * s * w * Tdot - k_t * c * Tdot) / m
    singular = fabs(T) < thrust_min
    Ts = where(singular, 1.0, T)
    u1 = where(singular, 0.0, m * (-s * wx + c * wy) / k_t)
    u2 = where(singular, 0.0, -m * (c * wx + s * wy) / (k_s * Ts * Ts))
    P = o + 9
    p00, p01, p02, p03 = p[P], p[P + 1], p[P + 2], p[P + 3]
    p11, p12, p13, p22, p23, p33 = p[P + 5], p[P + 6], p[P + 7], p[P + 10], p[P + 11], p[P + 15]
    px0 = p00 * ex0 + p01 * ex1 + p02 * ex2 + p03 * ex3
    px1 = p01 * ex0 + p11 * ex1 + p12 * ex2 + p13 * ex3
    px2 = p02 * ex0 + p12 * ex1 + p22 * ex2 + p23 * ex3
    px3 = p03 * ex0 + p13 * ex1 + p23 * ex2 + p33 * ex3
    py0 = p00 * ey0 + p01 * ey1 + p02 * ey2 + p03 * ey3
    py1 = p01 * ey0 + p11 * ey1 + p12 * ey2 + p13 * ey3
    py2 = p02 * ey0 + p12 * ey1 + p22 * ey2 + p23 * ey3
    py3 = p03 * ey0 + p13 * ey1 + p23 * ey2 + p33 * ey3
    V = ex0 * px0 + ex1 * px1 + ex2 * px2 + ex3 * px3 + ey0 * py0 + ey1 * py1 + ey2 * py2 + ey3 * py3
    g = -2.0 * (X[1] * px0 + X[2] * px1 + X[3] * px2 + X[4] * px3
                + Y[1] * py0 + Y[2] * py1 + Y[3] * py2 + Y[4] * py3)
    return (u1, u2), V, g, singular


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
    force_states: tuple[int, ...] = (1, 3)
    """States whose derivative an external force (F_x, F_y) / m enters (x_dot, y_dot): wind."""
    kernel: ClassVar[Any] = staticmethod(pvtol_rhs)
    actuator_kernel: ClassVar[Any] = staticmethod(pvtol_actuators)
    params: tuple[float, ...] = field(init=False, repr=False, compare=False)
    """(m, g, omega_n^2, k_s, k_t) of the true plant (:func:`pvtol_rhs`)."""

    def __post_init__(self) -> None:
        p = self.config
        object.__setattr__(self, "params", (p.m, p.g, p.omega_n * p.omega_n, p.k_s, p.k_t))

    @property
    def windup(self) -> dict[str, str]:
        return {"T_d": "u1"}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return pvtol_actuators(q, u)

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        return pvtol_rhs(self.params, 0, q, a)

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
    kernel: ClassVar[Any] = staticmethod(flat_linear_control)
    params: tuple[float, ...] = field(init=False, repr=False, compare=False)
    """The parameters of :func:`flat_linear_control`."""

    def __post_init__(self) -> None:
        P = lyapunov_P(self.config.K_o, self.config.q_scale)
        P_t = tuple(tuple(float(v) for v in row) for row in P)
        object.__setattr__(self, "P", P_t)
        p = self.plant
        object.__setattr__(self, "params", (
            p.m, p.g, p.k_t, p.k_s, p.omega_n * p.omega_n, *(float(k) for k in self.config.K_o),
            *(v for row in P_t for v in row), self.config.thrust_min))

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput:
        u, V, g, singular = flat_linear_control(self.params, 0, q, ref[0], ref[1], r, t)
        return ControlOutput(u=u, V=V, g=g, singular=singular)

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """Why the linearising map is singular at state q (det M = k_t k_s T^2 / m^2), or None."""
        if abs(q[6]) < self.config.thrust_min:
            return f"singular linearising map: thrust T = {q[6]:.3g} N below {self.config.thrust_min:g} N"
        return None


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "flat_linear"},
    "path": {"type": "sine"},
    "tracking": {"k_sigma": 0.001, "a_rt": 400.0},
    "initial": {"error": {"x": -1.5, "y": 0.0}},
    "perturbations": {"saturation": {"enabled": True, "limits": {"T_d": [0.0, 16.0], "u2": [-1.0, 1.0]}}},
    "simulation": {"duration": 7.5},
}
"""Paper Section 4: K_sigma = 0.001, A_rt = 400, T_d in [0, 16] N, u2 in [-1, 1], 7.5 s."""

SPEC = PlantSpec(PVTOLPlant, {"flat_linear": FlatLinearController}, DEFAULTS, initial_error_keys=("x", "y"))
"""The registry entry (``PLANTS``, ``plant.type: pvtol``)."""
