"""A quadrotor in 3D with first-order rotor dynamics (issue 17): parameters, plant kernel, mixer.

State (17), all in SI units::

    q = (x, y, z, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, w1, w2, w3, w4)

position (m) and velocity (m/s) in the world frame (z up), the attitude as a unit quaternion
(qw, qx, qy, qz) rotating body vectors into the world frame (R = R(q)), body rates (rad/s, body
frame) and the four rotor speeds (rad/s). Actuator signals a = (a1, a2, a3, a4): the commanded
rotor speeds (rad/s); their limits [rotor_speed_min, rotor_speed_max] are the saturation
perturbation's business, not the plant's (RotorPy's ``Multirotor`` clips them itself).

Equations (:func:`quadrotor_rhs`), as RotorPy's ``Multirotor`` with its rotor aerodynamics off
(``k_d = k_z = k_h = k_flap = 0``)::

    T_i   = k_eta w_i^2                                 rotor thrust along body z, N
    f     = sum_i T_i                                   collective thrust, N
    M     = (sum_i y_i T_i, -sum_i x_i T_i, k_m sum_i d_i w_i^2)   body moment, N m
    v_a   = R^T (v - v_wind)                            airspeed in the body frame, m/s
    D     = -(d_lin + |v_a| c_D) . v_a                   frame drag, body frame, N (per axis)
    x'    = v
    m v'  = R ((0, 0, f) + D) - m g e_3
    q'    = 1/2 q (x) (0, Omega) + k_quat (1 - |q|^2) q
    J Omega' = M - Omega x J Omega
    w_i'  = (a_i - w_i) / tau_m

(x_i, y_i) are the rotor positions in the body frame and d_i = +-1 the rotor directions (the sign
of each rotor's reaction moment about body z), RotorPy's ``rotor_directions``. The moment of
thrust T_i e_3 at r_i = (x_i, y_i, 0) is r_i x T_i e_3 = (y_i T_i, -x_i T_i, 0).

Frame drag: RotorPy's parasitic drag is quadratic, D = -|v_a| diag(c_Dx, c_Dy, c_Dz) v_a with c_D in
N/(m/s)^2 (the parameter files' unit); a linear term -diag(d_x, d_y, d_z) v_a (N/(m/s), 0 in both
parameter sets) is added for linear-drag studies. The wind velocity v_wind (world frame, m/s) is the
kernel's argument ``vw``: the loop passes ``perturbations.wind``'s velocity at t (constant, gusts,
random, Dryden turbulence: :mod:`eatrun.model.perturbations`), or (0, 0, 0) without wind. So the
wind acts only through the frame drag, on the airspeed (with c_D = d_lin = 0 it has no effect).

Quaternion norm: the exact flow of q' = 1/2 q (x) (0, Omega) keeps |q| = 1, but an integrator does
not (RotorPy renormalises after each step, which an ODE right-hand side cannot do). The added
term k_quat (1 - |q|^2) q vanishes on the unit sphere, so it changes no solution that starts
there; off it, n = |q|^2 obeys n' = 2 k_quat n (1 - n) (the rotation part is orthogonal to q), so
the sphere attracts at the rate 2 k_quat and integration error cannot accumulate. k_quat = 1/s is
far below the vehicle's dynamics (tens of rad/s), so it adds no stiffness.
R(q) is the standard unit-quaternion matrix, evaluated on q as integrated (|q| - 1 stays below
1e-9, so the error in R is of that order).

Parameter sets, from RotorPy (github.com/spencerfolk/rotorpy) vehicle files:

- ``crazyflie``: ``rotorpy/vehicles/crazyflie_params.py`` (commit 2499cab): mass 0.03 kg,
  Ixx = Iyy = 1.43e-5, Izz = 2.89e-5 kg m^2 (products 0), arm d = 0.043 m with rotors at
  d (+-1/sqrt 2, +-1/sqrt 2) in the order (+,+), (+,-), (-,-), (-,+), directions (1, -1, 1, -1),
  k_eta = 2.3e-8 N/(rad/s)^2, k_m = 7.8e-10 N m/(rad/s)^2, tau_m = 0.072 s, rotor speeds
  [0, 2500] rad/s, c_D = (0, 0, 0). (Its rotor-drag k_d = 1.02506e-6, k_z = 7.553e-7 are not
  modelled.)
- ``hummingbird`` (AscTec): ``rotorpy/vehicles/hummingbird_params.py`` (commit 4d7fca1): mass
  0.5 kg, Ixx = 3.65e-3, Iyy = 3.68e-3, Izz = 7.03e-3 kg m^2, arm 0.17 m, same rotor layout and
  directions, k_eta = 5.57e-6, k_m = 1.36e-7, tau_m = 0.005 s, rotor speeds [0, 1500] rad/s,
  c_D = (0.005, 0.005, 0.01) N/(m/s)^2. (k_d = 1.19e-4, k_z = 2.32e-4 and the motor noise
  50 rad/s are not modelled.)

Both use g = 9.81 m/s^2 (RotorPy's constant).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from eatrun.util.strict import Strict
from eatrun.util.xp import kernel_helper, sqrt, where

_S = 0.70710678118  # RotorPy's 1/sqrt(2), as printed in its files

PRESETS: dict[str, dict[str, Any]] = {
    "crazyflie": {
        "mass": 0.03, "Ixx": 1.43e-5, "Iyy": 1.43e-5, "Izz": 2.89e-5, "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "arm_length": 0.043, "k_eta": 2.3e-08, "k_m": 7.8e-10, "tau_m": 0.072,
        "rotor_speed_min": 0.0, "rotor_speed_max": 2500.0, "c_D": (0.0, 0.0, 0.0),
    },
    "hummingbird": {
        "mass": 0.5, "Ixx": 3.65e-3, "Iyy": 3.68e-3, "Izz": 7.03e-3, "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "arm_length": 0.17, "k_eta": 5.57e-06, "k_m": 1.36e-07, "tau_m": 0.005,
        "rotor_speed_min": 0.0, "rotor_speed_max": 1500.0, "c_D": (0.5e-2, 0.5e-2, 1e-2),
    },
}
"""RotorPy's vehicle files (see the module docstring for the files and commits)."""

X_LAYOUT: tuple[tuple[float, float], ...] = ((_S, _S), (_S, -_S), (-_S, -_S), (-_S, _S))
"""Rotor directions from the centre in RotorPy's X configuration (times the arm length)."""


def _tuples(v: Any) -> Any:
    """Lists (nested) as tuples."""
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


class QuadrotorConfig(Strict):
    """The quadrotor's physical parameters: a parameter set (``preset``) with any field overridden.

    Fields left out take the preset's value (``preset: hummingbird, mass: 0.55`` is the
    Hummingbird with a heavier battery)."""

    type: Literal["quadrotor"] = "quadrotor"
    preset: Literal["crazyflie", "hummingbird"] = Field("crazyflie", description="parameter set (RotorPy's vehicle files)")
    mass: float = Field(0.03, gt=0, description="mass m, kg")
    Ixx: float = Field(1.43e-5, gt=0, description="moment of inertia about body x, kg m^2")
    Iyy: float = Field(1.43e-5, gt=0, description="moment of inertia about body y, kg m^2")
    Izz: float = Field(2.89e-5, gt=0, description="moment of inertia about body z, kg m^2")
    Ixy: float = Field(0.0, description="product of inertia xy, kg m^2")
    Ixz: float = Field(0.0, description="product of inertia xz, kg m^2")
    Iyz: float = Field(0.0, description="product of inertia yz, kg m^2")
    arm_length: float = Field(0.043, gt=0, description="rotor distance from the centre of mass, m (X configuration)")
    rotor_xy: tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]] | None = Field(
        None, description="rotor positions (x_i, y_i) in the body frame, m; default: the X configuration of arm_length")
    rotor_directions: tuple[float, float, float, float] = Field(
        (1.0, -1.0, 1.0, -1.0), description="sign of each rotor's reaction moment about body z (RotorPy's)")
    k_eta: float = Field(2.3e-08, gt=0, description="thrust coefficient, N/(rad/s)^2")
    k_m: float = Field(7.8e-10, gt=0, description="yaw moment coefficient, N m/(rad/s)^2")
    tau_m: float = Field(0.072, gt=0, description="motor time constant, s")
    rotor_speed_min: float = Field(0.0, ge=0, description="lowest rotor speed, rad/s (the saturation's default)")
    rotor_speed_max: float = Field(2500.0, gt=0, description="highest rotor speed, rad/s (the saturation's default)")
    c_D: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="quadratic frame drag per body axis, N/(m/s)^2")
    d_lin: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="linear frame drag per body axis, N/(m/s)")
    g: float = Field(9.81, gt=0, description="gravity, m/s^2")
    max_tilt: float = Field(math.radians(60.0), gt=0, le=math.pi / 2, description=(
        "largest tilt of the thrust axis the nominal reference may need, rad (the feasibility check)"))
    k_quat: float = Field(1.0, ge=0, description="gain of the quaternion norm-restoring term, 1/s")

    @model_validator(mode="before")
    @classmethod
    def _fill_from_preset(cls, data: Any) -> Any:
        """The preset's values under the fields the input leaves out."""
        if not isinstance(data, dict):
            return data
        name = data.get("preset", "crazyflie")
        if not isinstance(name, str) or name not in PRESETS:
            return data  # the Literal reports the allowed names
        # The merged dict is validated as Python data, where strict mode (the scenario loader's)
        # takes only tuples for tuple fields: the JSON lists of the input become tuples.
        return {**PRESETS[name], **{k: _tuples(v) for k, v in data.items()}}

    @model_validator(mode="after")
    def _check(self) -> QuadrotorConfig:
        if self.rotor_speed_max <= self.rotor_speed_min:
            raise ValueError(f"rotor_speed_max {self.rotor_speed_max:g} must exceed rotor_speed_min {self.rotor_speed_min:g}")
        J = inertia_matrix(self)
        if np.min(np.linalg.eigvalsh(J)) <= 0:
            raise ValueError("the inertia matrix [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] must be positive definite")
        if abs(np.linalg.det(force_moment_matrix(self))) < 1e-300:
            raise ValueError("rotor positions and directions give a singular thrust/moment map: "
                             "the four rotors cannot set thrust and three moments independently")
        return self


def inertia_matrix(p: QuadrotorConfig) -> np.ndarray:
    """J, kg m^2 (symmetric 3 x 3)."""
    return np.array([[p.Ixx, p.Ixy, p.Ixz], [p.Ixy, p.Iyy, p.Iyz], [p.Ixz, p.Iyz, p.Izz]], dtype=float)


def rotor_positions(p: QuadrotorConfig) -> tuple[tuple[float, float], ...]:
    """(x_i, y_i) of the four rotors, m."""
    if p.rotor_xy is not None:
        return tuple((float(a), float(b)) for a, b in p.rotor_xy)
    return tuple((p.arm_length * a, p.arm_length * b) for a, b in X_LAYOUT)


def force_moment_matrix(p: QuadrotorConfig) -> np.ndarray:
    """The 4 x 4 map from rotor thrusts T_i (N) to (f, Mx, My, Mz) (N, N m): RotorPy's ``f_to_TM``.

    Rows: (1, 1, 1, 1); (y_i); (-x_i); (k_m / k_eta) d_i."""
    pos = rotor_positions(p)
    k = p.k_m / p.k_eta
    return np.array([[1.0] * 4, [y for _, y in pos], [-x for x, _ in pos],
                     [k * d for d in p.rotor_directions]], dtype=float)


def hover_rotor_speed(p: QuadrotorConfig) -> float:
    """sqrt(m g / (4 k_eta)), rad/s: the speed at which four equal rotors carry the weight."""
    return math.sqrt(p.mass * p.g / (4.0 * p.k_eta))


def quadrotor_params(p: QuadrotorConfig) -> tuple[float, ...]:
    """The parameter vector of :func:`quadrotor_rhs` (42 floats)::

        0 m, 1 g, 2-10 J (row-major), 11-19 J^-1 (row-major), 20-23 x_i, 24-27 y_i,
        28-31 d_i, 32 k_eta, 33 k_m, 34 tau_m, 35-37 c_D, 38-40 d_lin, 41 k_quat
    """
    J = inertia_matrix(p)
    Ji = np.linalg.inv(J)
    pos = rotor_positions(p)
    return (p.mass, p.g, *(float(v) for v in J.ravel()), *(float(v) for v in Ji.ravel()),
            *(x for x, _ in pos), *(y for _, y in pos), *(float(d) for d in p.rotor_directions),
            p.k_eta, p.k_m, p.tau_m, *p.c_D, *p.d_lin, p.k_quat)


N_QUADROTOR_PARAMS = 42


# ----------------------------------------------------------------------------------- kernel functions


@kernel_helper
def quat_to_rot(qw: Any, qx: Any, qy: Any, qz: Any) -> tuple[Any, ...]:
    """R(q) row-major (R00, R01, R02, R10, ..., R22) for a unit quaternion (body -> world)."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    return (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
            2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
            2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy))


def quadrotor_actuators(q: Any, u: Any) -> tuple[Any, Any, Any, Any]:
    """The actuator signals are the demanded rotor speeds themselves (rad/s)."""
    return (u[0], u[1], u[2], u[3])


def quadrotor_rhs(p: Any, o: int, q: Any, a: Any, vw: Any) -> tuple[Any, ...]:
    """dq/dt (17) for the applied rotor speed commands a (4, rad/s) in the wind velocity vw (3,
    world frame, m/s); p[o:o + 42] as :func:`quadrotor_params` lays them out. The equations are
    in the module docstring."""
    m, grav = p[o], p[o + 1]
    J00, J01, J02, J10, J11, J12, J20, J21, J22 = (p[o + 2], p[o + 3], p[o + 4], p[o + 5], p[o + 6],
                                                  p[o + 7], p[o + 8], p[o + 9], p[o + 10])
    K00, K01, K02, K10, K11, K12, K20, K21, K22 = (p[o + 11], p[o + 12], p[o + 13], p[o + 14], p[o + 15],
                                                  p[o + 16], p[o + 17], p[o + 18], p[o + 19])
    k_eta, k_m, tau_m = p[o + 32], p[o + 33], p[o + 34]
    qw, qx, qy, qz = q[6], q[7], q[8], q[9]
    ox, oy, oz = q[10], q[11], q[12]
    w1, w2, w3, w4 = q[13], q[14], q[15], q[16]
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    T1, T2, T3, T4 = k_eta * s1, k_eta * s2, k_eta * s3, k_eta * s4
    f = T1 + T2 + T3 + T4
    Mx = p[o + 24] * T1 + p[o + 25] * T2 + p[o + 26] * T3 + p[o + 27] * T4
    My = -(p[o + 20] * T1 + p[o + 21] * T2 + p[o + 22] * T3 + p[o + 23] * T4)
    Mz = k_m * (p[o + 28] * s1 + p[o + 29] * s2 + p[o + 30] * s3 + p[o + 31] * s4)
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = quat_to_rot(qw, qx, qy, qz)
    ux, uy, uz = q[3] - vw[0], q[4] - vw[1], q[5] - vw[2]
    bx = R00 * ux + R10 * uy + R20 * uz  # v_a = R^T (v - v_wind)
    by = R01 * ux + R11 * uy + R21 * uz
    bz = R02 * ux + R12 * uy + R22 * uz
    speed = sqrt(bx * bx + by * by + bz * bz)
    Dx = -(p[o + 38] + speed * p[o + 35]) * bx
    Dy = -(p[o + 39] + speed * p[o + 36]) * by
    Dz = -(p[o + 40] + speed * p[o + 37]) * bz + f
    ax = (R00 * Dx + R01 * Dy + R02 * Dz) / m
    ay = (R10 * Dx + R11 * Dy + R12 * Dz) / m
    az = (R20 * Dx + R21 * Dy + R22 * Dz) / m - grav
    k = p[o + 41] * (1.0 - (qw * qw + qx * qx + qy * qy + qz * qz))
    dqw = -0.5 * (qx * ox + qy * oy + qz * oz) + k * qw
    dqx = 0.5 * (qw * ox + qy * oz - qz * oy) + k * qx
    dqy = 0.5 * (qw * oy + qz * ox - qx * oz) + k * qy
    dqz = 0.5 * (qw * oz + qx * oy - qy * ox) + k * qz
    Lx = J00 * ox + J01 * oy + J02 * oz  # J Omega
    Ly = J10 * ox + J11 * oy + J12 * oz
    Lz = J20 * ox + J21 * oy + J22 * oz
    nx = Mx - (oy * Lz - oz * Ly)
    ny = My - (oz * Lx - ox * Lz)
    nz = Mz - (ox * Ly - oy * Lx)
    return (q[3], q[4], q[5], ax, ay, az, dqw, dqx, dqy, dqz,
            K00 * nx + K01 * ny + K02 * nz, K10 * nx + K11 * ny + K12 * nz, K20 * nx + K21 * ny + K22 * nz,
            (a[0] - w1) / tau_m, (a[1] - w2) / tau_m, (a[2] - w3) / tau_m, (a[3] - w4) / tau_m)


@kernel_helper
def mix(p: Any, o: int, f: Any, Mx: Any, My: Any, Mz: Any) -> tuple[Any, Any, Any, Any]:
    """Rotor speed commands (rad/s) for collective thrust f (N) and body moments M (N m).

    p[o:o + 17] = the inverse of :func:`force_moment_matrix` (row-major) and k_eta. Each rotor's
    thrust T_i = (TM_to_f (f, M))_i is clipped at 0 before w_i = sqrt(T_i / k_eta): a rotor
    cannot push down. (RotorPy takes sign(T_i) sqrt(|T_i| / k_eta) and its ``Multirotor`` then
    clips at rotor_speed_min; with rotor_speed_min >= 0 both give the same applied speed.)"""
    k_eta = p[o + 16]
    T1 = p[o] * f + p[o + 1] * Mx + p[o + 2] * My + p[o + 3] * Mz
    T2 = p[o + 4] * f + p[o + 5] * Mx + p[o + 6] * My + p[o + 7] * Mz
    T3 = p[o + 8] * f + p[o + 9] * Mx + p[o + 10] * My + p[o + 11] * Mz
    T4 = p[o + 12] * f + p[o + 13] * Mx + p[o + 14] * My + p[o + 15] * Mz
    return (sqrt(where(T1 > 0.0, T1, 0.0) / k_eta), sqrt(where(T2 > 0.0, T2, 0.0) / k_eta),
            sqrt(where(T3 > 0.0, T3, 0.0) / k_eta), sqrt(where(T4 > 0.0, T4, 0.0) / k_eta))


def mixer_params(p: QuadrotorConfig) -> tuple[float, ...]:
    """The parameters of :func:`mix`: TM_to_f (16, row-major) and k_eta."""
    return (*_inverse(tuple(force_moment_matrix(p).ravel().tolist())), p.k_eta)


@functools.lru_cache(maxsize=64)
def _inverse(a: tuple[float, ...]) -> tuple[float, ...]:
    """The inverse of the 4 x 4 matrix ``a`` (row-major), row-major: once per parameter set (a
    sweep builds every run's initial state through it; 0.11 ms a time)."""
    return tuple(float(v) for v in np.linalg.inv(np.array(a).reshape(4, 4)).ravel())


def thrust_and_moments(p: QuadrotorConfig, w: Any) -> tuple[Any, Any, Any, Any]:
    """(f, Mx, My, Mz) of rotor speeds w (4; floats or arrays): the forward map :func:`mix` inverts."""
    A = force_moment_matrix(p)
    T = [p.k_eta * w[i] * w[i] for i in range(4)]
    return tuple(A[j, 0] * T[0] + A[j, 1] * T[1] + A[j, 2] * T[2] + A[j, 3] * T[3] for j in range(4))  # type: ignore[return-value]


# ----------------------------------------------------------------------------------- frames and flatness
# Vector jets shared by the controllers (eatrun.model.plants.quadrotor_control) and the flat map.


@kernel_helper
def cross3(a: Any, b: Any) -> tuple[Any, Any, Any]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel_helper
def dot3(a: Any, b: Any) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel_helper
def cross_jet(a: Any, at: Any, as_: Any, ats: Any, b: Any, bt: Any, bs: Any, bts: Any) -> tuple[Any, Any, Any, Any]:
    """c = a x b with its derivatives along t, along s and the mixed one (product rule)."""
    c = cross3(a, b)
    ct1, ct2 = cross3(at, b), cross3(a, bt)
    cs1, cs2 = cross3(as_, b), cross3(a, bs)
    d1, d2, d3, d4 = cross3(ats, b), cross3(at, bs), cross3(as_, bt), cross3(a, bts)
    return (c, (ct1[0] + ct2[0], ct1[1] + ct2[1], ct1[2] + ct2[2]),
            (cs1[0] + cs2[0], cs1[1] + cs2[1], cs1[2] + cs2[2]),
            (d1[0] + d2[0] + d3[0] + d4[0], d1[1] + d2[1] + d3[1] + d4[1], d1[2] + d2[2] + d3[2] + d4[2]))


@kernel_helper
def unit_jet(A: Any, At: Any, As: Any, Ats: Any) -> tuple[Any, Any, Any, Any, Any]:
    """u = A / |A| with its t, s and mixed derivatives, and |A|:
    u_t = (A_t - u n_t) / n, u_ts = (A_ts - u_t n_s - u_s n_t - u n_ts) / n, n_t = u . A_t,
    n_ts = u_s . A_t + u . A_ts (|A| = 0 is replaced by 1: the caller flags it singular)."""
    n0 = sqrt(dot3(A, A))
    n = where(n0 > 0.0, n0, 1.0)
    u = (A[0] / n, A[1] / n, A[2] / n)
    nt, ns = dot3(u, At), dot3(u, As)
    ut = ((At[0] - u[0] * nt) / n, (At[1] - u[1] * nt) / n, (At[2] - u[2] * nt) / n)
    us = ((As[0] - u[0] * ns) / n, (As[1] - u[1] * ns) / n, (As[2] - u[2] * ns) / n)
    nts = dot3(us, At) + dot3(u, Ats)
    uts = ((Ats[0] - ut[0] * ns - us[0] * nt - u[0] * nts) / n,
           (Ats[1] - ut[1] * ns - us[1] * nt - u[1] * nts) / n,
           (Ats[2] - ut[2] * ns - us[2] * nt - u[2] * nts) / n)
    return u, ut, us, uts, n0


@kernel_helper
def frame_jet(A: Any, At: Any, As: Any, Ats: Any, c: Any, ct: Any, cs: Any, cts: Any) -> tuple[Any, ...]:
    """R_c = [b_1c b_2c b_3c] of the thrust direction A and heading c, each column with its t, s
    and mixed derivatives (12 vectors: b1, b1_t, b1_s, b1_ts, b2, ..., b3, ...), |A| and |b_3c x c|."""
    b3, b3t, b3s, b3ts, nA = unit_jet(A, At, As, Ats)
    C, Ct, Cs, Cts = cross_jet(b3, b3t, b3s, b3ts, c, ct, cs, cts)
    b2, b2t, b2s, b2ts, nC = unit_jet(C, Ct, Cs, Cts)
    b1, b1t, b1s, b1ts = cross_jet(b2, b2t, b2s, b2ts, b3, b3t, b3s, b3ts)
    return b1, b1t, b1s, b1ts, b2, b2t, b2s, b2ts, b3, b3t, b3s, b3ts, nA, nC



def rot_to_quat(R: Any) -> tuple[float, float, float, float]:
    """The unit quaternion (qw, qx, qy, qz), qw >= 0, of a rotation matrix (Shepperd's method)."""
    tr = R[0][0] + R[1][1] + R[2][2]
    cands = (tr, R[0][0], R[1][1], R[2][2])
    k = max(range(4), key=lambda i: cands[i])
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        qv = (0.25 * s, (R[2][1] - R[1][2]) / s, (R[0][2] - R[2][0]) / s, (R[1][0] - R[0][1]) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + R[0][0] - R[1][1] - R[2][2])
        qv = ((R[2][1] - R[1][2]) / s, 0.25 * s, (R[0][1] + R[1][0]) / s, (R[0][2] + R[2][0]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + R[1][1] - R[0][0] - R[2][2])
        qv = ((R[0][2] - R[2][0]) / s, (R[0][1] + R[1][0]) / s, 0.25 * s, (R[1][2] + R[2][1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + R[2][2] - R[0][0] - R[1][1])
        qv = ((R[1][0] - R[0][1]) / s, (R[0][2] + R[2][0]) / s, (R[1][2] + R[2][1]) / s, 0.25 * s)
    sign = -1.0 if qv[0] < 0 else 1.0
    return tuple(sign * v for v in qv)  # type: ignore[return-value]


def flat_to_state(plant: QuadrotorConfig, X: Any, Y: Any, Z: Any, PSI: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The state on the reference at r (floats) and the body angular acceleration there.

    The differential flatness of the quadrotor, in Lee's construction (so that the attitude is
    the R_c that :func:`se3_control` computes with zero errors): b_3 = (a_d + g e_3) / |a_d + g e_3|,
    R = R_c, Omega = Omega_c, f = m |a_d + g e_3|, M = J Omega_c' + Omega_c x J Omega_c, and the
    rotor speeds the nominal ones of (f, M) (the motor lag ignored: w_i = the command). Returns
    (q (17), Omega_c' (3)); X, Y, Z need derivatives 0..4 and PSI 0..2."""
    grav = plant.g
    A = (X[2], Y[2], Z[2] + grav)
    At = (X[3], Y[3], Z[3])
    Att = (X[4], Y[4], Z[4])
    sp, cp = math.sin(PSI[0]), math.cos(PSI[0])
    c, ct = (cp, sp, 0.0), (-PSI[1] * sp, PSI[1] * cp, 0.0)
    w2 = PSI[1] * PSI[1]
    ctt = (-PSI[2] * sp - w2 * cp, PSI[2] * cp - w2 * sp, 0.0)
    b1, b1t, _, b1tt, b2, b2t, _, b2tt, b3, b3t, _, b3tt, nA, _ = frame_jet(A, At, At, Att, c, ct, ct, ctt)
    Oc = (dot3(b3, b2t), dot3(b1, b3t), dot3(b2, b1t))
    Ocd = (dot3(b3t, b2t) + dot3(b3, b2tt), dot3(b1t, b3t) + dot3(b1, b3tt), dot3(b2t, b1t) + dot3(b2, b1tt))
    R = [[b1[i], b2[i], b3[i]] for i in range(3)]
    J = inertia_matrix(plant)
    M = J @ Ocd + cross3(Oc, tuple(J @ Oc))
    w = mix(mixer_params(plant), 0, plant.mass * nA, float(M[0]), float(M[1]), float(M[2]))
    q = (X[0], Y[0], Z[0], X[1], Y[1], Z[1], *rot_to_quat(R), *Oc, *w)
    return tuple(float(v) for v in q), tuple(float(v) for v in Ocd)


NO_WIND = (0.0, 0.0, 0.0)
"""The wind velocity argument of :func:`quadrotor_rhs` without wind, m/s."""


@dataclass(frozen=True)
class QuadrotorPlant:
    """The quadrotor (:func:`quadrotor_rhs`) with actuator signals = commanded rotor speeds.

    A 3D plant: the loop hands its controller the reference (X, Y, Z, PSI) (``path_dims`` = 3)
    and its wind perturbation is a velocity (``wind_velocity``), passed to the kernel's ``vw``."""

    name: ClassVar[str] = "quadrotor"
    Config: ClassVar[type] = QuadrotorConfig
    config: QuadrotorConfig
    state_names: tuple[str, ...] = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz",
                                    "wx", "wy", "wz", "w1", "w2", "w3", "w4")
    input_names: tuple[str, ...] = ("w1_cmd", "w2_cmd", "w3_cmd", "w4_cmd")
    actuator_names: tuple[str, ...] = ("w1_cmd", "w2_cmd", "w3_cmd", "w4_cmd")
    position_names: tuple[str, ...] = ("x", "y", "z")
    input_units: ClassVar[dict[str, str]] = {f"w{i}_cmd": "rad/s" for i in range(1, 5)}
    path_order: int = 4
    path_dims: ClassVar[int] = 3
    """The reference is (X, Y, Z, PSI): position in 3D and the yaw (planar paths are lifted)."""
    wind_velocity: ClassVar[bool] = True
    """The wind reaches the plant as a velocity (through the frame drag), not as a force."""
    actuator_groups: ClassVar[dict[str, tuple[str, ...]]] = {"rotor_speed": ("w1_cmd", "w2_cmd", "w3_cmd", "w4_cmd")}
    """``perturbations.saturation.limits.rotor_speed`` and ``delta.rotor_speed`` act on all four."""
    kernel: ClassVar[Any] = staticmethod(quadrotor_rhs)
    actuator_kernel: ClassVar[Any] = staticmethod(quadrotor_actuators)
    params: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", quadrotor_params(self.config))

    @property
    def windup(self) -> dict[str, str]:
        return {}

    @property
    def rotor_speed_limits(self) -> tuple[float, float]:
        """[rotor_speed_min, rotor_speed_max], rad/s: the saturation's default limits."""
        return (self.config.rotor_speed_min, self.config.rotor_speed_max)

    def default_limits(self) -> dict[str, tuple[float, float]]:
        """The saturation's limits when the scenario names none: every rotor speed command in
        [rotor_speed_min, rotor_speed_max] (rad/s) of the parameter set."""
        return {n: self.rotor_speed_limits for n in self.actuator_names}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        return quadrotor_actuators(q, u)

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any = None, wind: Any = NO_WIND) -> tuple[Any, ...]:
        """dq/dt for applied rotor speed commands ``a`` in the wind velocity ``wind`` (m/s)."""
        return quadrotor_rhs(self.params, 0, q, a, wind)

    def wind_force(self, q: Any, a: Any, wind: Any) -> tuple[Any, Any, Any]:
        """The force (N, world frame) the wind velocity ``wind`` adds: m times the change it makes
        in v' (through the drag on the airspeed), from :func:`quadrotor_rhs` with and without it."""
        m = self.config.mass
        d1, d0 = quadrotor_rhs(self.params, 0, q, a, wind), quadrotor_rhs(self.params, 0, q, a, NO_WIND)
        return (m * (d1[3] - d0[3]), m * (d1[4] - d0[4]), m * (d1[5] - d0[5]))

    def initial_state(self, ref: Any, error: dict[str, float], mode: str) -> tuple[float, ...]:
        """Initial state from the reference (X, Y, Z, PSI) at r0.

        ``reference``: the reference's full state through the flat map (:func:`flat_to_state`:
        attitude, body rates and the nominal rotor speeds), offset in x, y, z. ``hover``: at rest,
        level, heading psi_des(r0), every rotor at the hover speed sqrt(m g / (4 k_eta)), at the
        offset position."""
        X, Y, Z, PSI = ref
        off = (error.get("x", 0.0), error.get("y", 0.0), error.get("z", 0.0))
        pos = (float(X[0]) + off[0], float(Y[0]) + off[1], float(Z[0]) + off[2])
        if mode == "hover":
            s, c = math.sin(0.5 * float(PSI[0])), math.cos(0.5 * float(PSI[0]))
            w = hover_rotor_speed(self.config)
            return (*pos, 0.0, 0.0, 0.0, c, 0.0, 0.0, s, 0.0, 0.0, 0.0, w, w, w, w)
        q, _ = flat_to_state(self.config, tuple(float(v) for v in X), tuple(float(v) for v in Y),
                             tuple(float(v) for v in Z), tuple(float(v) for v in PSI))
        return (*pos, *q[3:])

    def world_pose(self, q: Any) -> tuple[tuple[Any, Any, Any], tuple[Any, Any, Any, Any]]:
        """((X, Y, Z), (qx, qy, qz, qw)): position and body -> world attitude (Foxglove's order)."""
        return (q[0], q[1], q[2]), (q[7], q[8], q[9], q[6])

    def world_point(self, p: Any) -> tuple[Any, Any, Any]:
        """A point (x, y, z) of the path is already in the world frame (z up)."""
        return (p[0], p[1], p[2])


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "flat_dynamic"},
    "path": {"type": "sine"},
    "initial": {"error": {"x": -1.5, "z": 0.0}},
    "perturbations": {"saturation": {"enabled": True}},
    "simulation": {"duration": 10.0},
}
"""The paper's design carried to 3D (flat_dynamic, :mod:`eatrun.model.plants.quadrotor_flat`) on the
paper's sine (Test 1) flown at the path's altitude z (1 m), with the PVTOL's default initial
error on x; the saturation is on with the parameter set's rotor speed range
(:meth:`QuadrotorPlant.default_limits`); 10 s runs (issue 17). The rate-law gains K_sigma, A_rt
are the generic ones (the paper's PVTOL values): the paper gives none for a quadrotor."""
