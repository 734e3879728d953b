"""``flat_dynamic``: the paper's PVTOL design (:mod:`eatrun.model.plants.pvtol`) carried to the quadrotor.

Controller's model (the rigid body of :func:`eatrun.model.plants.quadrotor.quadrotor_rhs` with no
motor lag and no frame drag): with b_i = R e_i the body axes in the world frame (b_1 = (R00, R10,
R20), b_2 = (R01, R11, R21), b_3 = (R02, R12, R22)), collective thrust f and body moment M::

    m x'' = f b_3 - m g e_3,    R' = R Omega^,    Omega' = J^-1 (M - Omega x J Omega)

Dynamic extension. The thrust enters x'' directly (relative degree 2 in f, but 3 in M), so, as
the paper's T_d integrator does for the PVTOL, the collective thrust is delayed by two
integrators that are the controller's own states: xc = (T, T'), f = T, new input T''. Then
(b_3' = R (Omega x e_3), b_3'' = R (Omega x (Omega x e_3) + Omega' x e_3), the controller's model
taking the thrust as its state T, not from the measured rotor speeds)::

    m x'''  = T' b_3 + T b_3'
    m x'''' = T'' b_3 + 2 T' b_3' + T b_3''
            = T'' b_3 + T (Omega'_y b_1 - Omega'_x b_2)
              + 2 T' (Omega_y b_1 - Omega_x b_2)
              + T (Omega_x Omega_z b_1 + Omega_y Omega_z b_2 - (Omega_x^2 + Omega_y^2) b_3)

affine in (T'', Omega') and so in (T'', M) (Omega' = J^-1 (M - Omega x J Omega)).

Yaw flat output: the ZXY yaw psi = atan2(-R01, R11), the angle for which the heading
b_1d = (cos psi, sin psi, 0) is orthogonal to b_2 (and b_1 . b_1d = R22 > 0). Chosen because the
map flat outputs -> state is then exactly Lee's R_c = [b_1c b_2c b_3c], b_2c = b_3 x b_1d / |.|,
that :func:`eatrun.model.plants.quadrotor.flat_to_state` and ``se3`` use: the reference
state, the initial state and the feasibility check are the same for both controllers (the ZYX
yaw atan2(R10, R00) also has relative degree 2, but gives another attitude for the same psi on
a tilted reference). With n = R01^2 + R11^2 (= R20^2 + R22^2 = 1 - R21^2 on SO(3)) and
R21' = R22 Omega_x - R20 Omega_z (the third row of R' = R Omega^)::

    psi'  = (R20 Omega_x + R22 Omega_z) / n
    psi'' = R21' (2 R21 psi' - Omega_y) / n + (R20 Omega'_x + R22 Omega'_z) / n

so psi has relative degree 2 in M. The relative degrees (4, 4, 4, 2) add up to 14 = 12 (rigid
body) + 2 (extension): the linearisation is exact, with no zero dynamics.

Decoupling matrix. [x''''; psi''] = d(q, xc) + D [T''; Omega'_x; Omega'_y; Omega'_z] with::

    D = [[b_3 / m, -T b_2 / m, T b_1 / m, 0], [0, R20 / n, 0, R22 / n]],   det D = T^2 R22 / (m^3 n)

(in the (T'', M) inputs the 4 x 4 matrix is D blkdiag(1, J^-1), determinant det D / det J).
Singular where T = 0 (no thrust to turn) or R22 = 0 (the thrust axis horizontal: Omega'_z leaves
psi''; the yaw chart's own singularity n = 0, b_2 vertical, lies inside it since n >= R22^2). The
run ends where |T| < thrust_min or R22 < tilt_cos_min (u = 0 there). Solution, with
E = m (v - d_x) = m v - 2 T' b_3' - T R (Omega x (Omega x e_3))::

    T'' = b_3 . E,   Omega'_y = b_1 . E / T,   Omega'_x = -b_2 . E / T
    Omega'_z = (n (w_psi - d_psi) - R20 Omega'_x) / R22,   M = J Omega' + Omega x J Omega

and the rotor speed commands mix(f = T, M) (:func:`eatrun.model.plants.quadrotor.mix`; the
commands are taken as the rotor speeds: the motor lag tau_m acts as unmodelled dynamics, as does
the frame drag and a mixer clipping a rotor at 0).

Outer law, per world axis i in (x, y, z), with e_i = (p_i - p_d, v_i - v_d, a_i - a_d, j_i - j_d)
(a = T b_3 / m - g e_3 and j = (T' b_3 + T b_3') / m from the state and xc; X[k] = d^k x_d / dr^k,
read as time derivatives, as the planar controllers do)::

    v_i = x_d'''' + K_o . e_i            K_o = (-3604, -2328, -509.25, -39) (the paper's eq. (6))

so e_i' = A_c e_i with the characteristic polynomial s^4 - K3 s^3 - K2 s^2 - K1 s - K0: poles
-16 +- 4j, -3.5 +- 1j for the paper's K_o. Yaw (e_psi = psi - psi_d wrapped to (-pi, pi],
e_psi' = psi' - psi_d')::

    w_psi = psi'' = psi_d'' - kp_psi e_psi - kd_psi e_psi'

(positive gains, error = actual - desired as for the position). Default kp_psi = 13.25 1/s^2,
kd_psi = 7 1/s: the polynomial s^2 + 7 s + 13.25 of K_o's dominant pair -3.5 +- 1j, so yaw
settles with the position's slowest mode and adds no faster one.

The wrapped e_psi is the angle from the desired heading (cos psi_d, sin psi_d) to the actual one
(cos psi, sin psi) = (R11, -R01) / sqrt(n): with the sine and cosine of the difference,
sqrt(n) (sin e_psi, cos e_psi) = (-R01 cos psi_d - R11 sin psi_d, R11 cos psi_d - R01 sin psi_d),
so e_psi = atan2 of that pair: the same angle as psi = atan2(-R01, R11) wrapped by
atan2(sin(psi - psi_d), cos(psi - psi_d)), with one arctangent instead of two, and the sine and
cosine taken of psi_d (the reference's, not the state's: off the chain of dependent operations).

Lyapunov function: V = sum_i e_i^T P_o e_i + (e_psi, e_psi') P_psi (e_psi, e_psi')^T with
A_c^T P_o + P_o A_c + q_scale I = 0 (:func:`eatrun.model.plants.pvtol.lyapunov_P`) and likewise
P_psi for A_psi = [[0, 1], [-kp_psi, -kd_psi]]; on the controller's model with r = t,
V' = -q_scale (sum_i |e_i|^2 + e_psi^2 + e_psi'^2). g = dV/dr at fixed state, analytic:
de_i/dr = -(x_d', x_d'', x_d''', x_d''''), de_psi/dr = -(psi_d', psi_d''), so
g = -2 sum_i (X_i[1..4]) . P_o e_i - 2 (PSI[1], PSI[2]) . P_psi (e_psi, e_psi'). (The wrap makes
V jump where e_psi crosses +-pi, through the cross term of P_psi; g is the derivative elsewhere.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator

from eatrun.model.base import ControlOutput
from eatrun.model.plants.pvtol import check_hurwitz, lyapunov_P, solve_lyapunov
from eatrun.model.plants.quadrotor import QuadrotorConfig, inertia_matrix, mix, mixer_params, quat_to_rot
from eatrun.util.strict import Strict
from eatrun.util.xp import atan2, fabs, kernel_helper, sincos, where

N_FLAT_DYNAMIC_PARAMS = 56


class FlatDynamicConfig(Strict):
    """Gains of ``flat_dynamic`` (derivation in the module docstring)."""

    type: Literal["flat_dynamic"] = "flat_dynamic"
    K_o: tuple[float, float, float, float] = Field(
        (-3604.0, -2328.0, -509.25, -39.0),
        description="per-axis gain on (e, e', e'', e''') of x, y, z; the paper's eq. (6) values")
    kp_psi: float = Field(13.25, gt=0, description="yaw gain, 1/s^2 (default: K_o's dominant pair -3.5 +- 1j)")
    kd_psi: float = Field(7.0, gt=0, description="yaw-rate gain, 1/s (default: K_o's dominant pair)")
    q_scale: float = Field(1.0, gt=0, description="Q = q_scale I in the Lyapunov equations")
    thrust_min: float = Field(1e-4, gt=0, description="thrust state T below this (N) is singular: run ends")
    tilt_cos_min: float = Field(
        1e-3, gt=0, lt=1, description="R22 = cos(tilt) below this is singular (thrust axis horizontal): run ends")

    @field_validator("K_o")
    @classmethod
    def _hurwitz(cls, v: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """A_c = A_o + B_o K_o must be Hurwitz (as :class:`eatrun.model.plants.pvtol.FlatLinearConfig`)."""
        return check_hurwitz(v, "V = e^T P_o e")


def yaw_lyapunov_P(kp_psi: float, kd_psi: float, q_scale: float = 1.0) -> np.ndarray:
    """P_psi solving A_psi^T P + P A_psi + q_scale I = 0, A_psi = [[0, 1], [-kp_psi, -kd_psi]]."""
    A = np.array([[0.0, 1.0], [-kp_psi, -kd_psi]])
    P = solve_lyapunov(A.T, -q_scale * np.eye(2))
    return 0.5 * (P + P.T)


def designed_poles(c: FlatDynamicConfig) -> np.ndarray:
    """The 14 closed-loop poles of the design: the roots of s^4 - K3 s^3 - K2 s^2 - K1 s - K0
    three times (x, y, z) and those of s^2 + kd_psi s + kp_psi."""
    K0, K1, K2, K3 = c.K_o
    axis = np.roots([1.0, -K3, -K2, -K1, -K0])
    return np.concatenate([axis, axis, axis, np.roots([1.0, c.kd_psi, c.kp_psi])])


def flat_dynamic_params(c: FlatDynamicConfig, plant: QuadrotorConfig) -> tuple[float, ...]:
    """The parameters of :func:`flat_dynamic_control` (56 floats) for the controller's model ``plant``::

        0 m, 1 g, 2-10 J (row-major), 11-14 K_o, 15-30 P_o (row-major), 31 kp_psi, 32 kd_psi,
        33-36 P_psi (row-major), 37 thrust_min, 38 tilt_cos_min, 39-55 the mixer's (:func:`mix`)
    """
    P = lyapunov_P(c.K_o, c.q_scale)
    Ppsi = yaw_lyapunov_P(c.kp_psi, c.kd_psi, c.q_scale)
    return (plant.mass, plant.g, *(float(v) for v in inertia_matrix(plant).ravel()), *(float(k) for k in c.K_o),
            *(float(v) for v in P.ravel()), c.kp_psi, c.kd_psi, *(float(v) for v in Ppsi.ravel()),
            c.thrust_min, c.tilt_cos_min, *mixer_params(plant))


# ----------------------------------------------------------------------------------- kernel functions


@kernel_helper
def flat_inputs(m: Any, R: Any, ox: Any, oy: Any, oz: Any, T: Any, Td: Any, n: Any, R22: Any,
                vx: Any, vy: Any, vz: Any, wpsi: Any) -> tuple[Any, Any, Any, Any]:
    """(T'', Omega'_x, Omega'_y, Omega'_z) giving x'''' = v and psi'' = w_psi on the controller's
    model (the decoupling solve of the module docstring). R row-major (9); T, n = R01^2 + R11^2
    and R22 passed non-zero by the caller (it flags the singular states)."""
    R00, R01, R02, R10, R11, R12, R20, R21, _ = R
    b3d0, b3d1, b3d2 = oy * R00 - ox * R01, oy * R10 - ox * R11, oy * R20 - ox * R21  # b_3'
    cx, cy, cz = ox * oz, oy * oz, -(ox * ox + oy * oy)  # Omega x (Omega x e_3), body frame
    E0 = m * vx - 2.0 * Td * b3d0 - T * (R00 * cx + R01 * cy + R02 * cz)
    E1 = m * vy - 2.0 * Td * b3d1 - T * (R10 * cx + R11 * cy + R12 * cz)
    E2 = m * vz - 2.0 * Td * b3d2 - T * (R20 * cx + R21 * cy + R22 * cz)
    Tdd = R02 * E0 + R12 * E1 + R22 * E2
    ay = (R00 * E0 + R10 * E1 + R20 * E2) / T
    ax = -(R01 * E0 + R11 * E1 + R21 * E2) / T
    psid = (R20 * ox + R22 * oz) / n
    dpsi = (R22 * ox - R20 * oz) * (2.0 * R21 * psid - oy) / n
    az = (n * (wpsi - dpsi) - R20 * ax) / R22
    return Tdd, ax, ay, az


@kernel_helper
def body_moment(p: Any, o: int, ox: Any, oy: Any, oz: Any, ax: Any, ay: Any, az: Any) -> tuple[Any, Any, Any]:
    """M = J Omega' + Omega x J Omega, N m; p[o:o + 9] = J row-major."""
    J00, J01, J02, J10, J11, J12, J20, J21, J22 = (p[o], p[o + 1], p[o + 2], p[o + 3], p[o + 4],
                                                  p[o + 5], p[o + 6], p[o + 7], p[o + 8])
    Lx = J00 * ox + J01 * oy + J02 * oz
    Ly = J10 * ox + J11 * oy + J12 * oz
    Lz = J20 * ox + J21 * oy + J22 * oz
    return (J00 * ax + J01 * ay + J02 * az + oy * Lz - oz * Ly,
            J10 * ax + J11 * ay + J12 * az + oz * Lx - ox * Lz,
            J20 * ax + J21 * ay + J22 * az + ox * Ly - oy * Lx)


@kernel_helper
def _quad_form4(p: Any, P: int, e0: Any, e1: Any, e2: Any, e3: Any) -> tuple[Any, Any, Any, Any]:
    """P e for the symmetric 4 x 4 P at p[P:P + 16] (row-major)."""
    return (p[P] * e0 + p[P + 1] * e1 + p[P + 2] * e2 + p[P + 3] * e3,
            p[P + 4] * e0 + p[P + 5] * e1 + p[P + 6] * e2 + p[P + 7] * e3,
            p[P + 8] * e0 + p[P + 9] * e1 + p[P + 10] * e2 + p[P + 11] * e3,
            p[P + 12] * e0 + p[P + 13] * e1 + p[P + 14] * e2 + p[P + 15] * e3)


def flat_dynamic_control(p: Any, o: int, q: Any, xc: Any, X: Any, Y: Any, Z: Any, PSI: Any, r: Any,
                         t: Any) -> tuple[Any, Any, Any, Any, Any]:
    """((w1, w2, w3, w4) commanded, V, g, singular, (dT, dT_dot)): the module docstring's law.

    xc = (T, T_dot) the controller's states (N, N/s), dxc = (T_dot, T'') their derivatives;
    p[o:o + 56] as :func:`flat_dynamic_params` lays them out. Where |T| < thrust_min or
    R22 < tilt_cos_min: u = 0, T'' = 0 and ``singular`` set (the engine ends the run there)."""
    m, grav = p[o], p[o + 1]
    K0, K1, K2, K3 = p[o + 11], p[o + 12], p[o + 13], p[o + 14]
    kp, kd = p[o + 31], p[o + 32]
    S = o + 33
    R = quat_to_rot(q[6], q[7], q[8], q[9])
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = R
    ox, oy, oz = q[10], q[11], q[12]
    T, Td = xc[0], xc[1]
    b3d0, b3d1, b3d2 = oy * R00 - ox * R01, oy * R10 - ox * R11, oy * R20 - ox * R21
    ex0, ex1 = q[0] - X[0], q[3] - X[1]
    ex2, ex3 = T * R02 / m - X[2], (Td * R02 + T * b3d0) / m - X[3]
    ey0, ey1 = q[1] - Y[0], q[4] - Y[1]
    ey2, ey3 = T * R12 / m - Y[2], (Td * R12 + T * b3d1) / m - Y[3]
    ez0, ez1 = q[2] - Z[0], q[5] - Z[1]
    ez2, ez3 = T * R22 / m - grav - Z[2], (Td * R22 + T * b3d2) / m - Z[3]
    vx = X[4] + K0 * ex0 + K1 * ex1 + K2 * ex2 + K3 * ex3
    vy = Y[4] + K0 * ey0 + K1 * ey1 + K2 * ey2 + K3 * ey3
    vz = Z[4] + K0 * ez0 + K1 * ez1 + K2 * ez2 + K3 * ez3
    n0 = R01 * R01 + R11 * R11
    singular = (fabs(T) < p[o + 37]) | (R22 < p[o + 38])
    n = where(singular, 1.0, n0)
    psid = (R20 * ox + R22 * oz) / n
    sdes, cdes = sincos(PSI[0])  # the desired heading (cos psi_d, sin psi_d)
    ep0 = atan2(-R01 * cdes - R11 * sdes, R11 * cdes - R01 * sdes)  # e_psi: one atan2, see the docstring
    ep1 = psid - PSI[1]
    wpsi = PSI[2] - kp * ep0 - kd * ep1
    Tdd, ax, ay, az = flat_inputs(m, R, ox, oy, oz, where(singular, 1.0, T), Td, n, where(singular, 1.0, R22),
                                  vx, vy, vz, wpsi)
    Mx, My, Mz = body_moment(p, o + 2, ox, oy, oz, ax, ay, az)
    w = mix(p, o + 39, T, Mx, My, Mz)
    u = (where(singular, 0.0, w[0]), where(singular, 0.0, w[1]), where(singular, 0.0, w[2]), where(singular, 0.0, w[3]))
    px = _quad_form4(p, o + 15, ex0, ex1, ex2, ex3)
    py = _quad_form4(p, o + 15, ey0, ey1, ey2, ey3)
    pz = _quad_form4(p, o + 15, ez0, ez1, ez2, ez3)
    pp0 = p[S] * ep0 + p[S + 1] * ep1
    pp1 = p[S + 2] * ep0 + p[S + 3] * ep1
    V = (ex0 * px[0] + ex1 * px[1] + ex2 * px[2] + ex3 * px[3] + ey0 * py[0] + ey1 * py[1] + ey2 * py[2] + ey3 * py[3]
         + ez0 * pz[0] + ez1 * pz[1] + ez2 * pz[2] + ez3 * pz[3] + ep0 * pp0 + ep1 * pp1)
    g = -2.0 * (X[1] * px[0] + X[2] * px[1] + X[3] * px[2] + X[4] * px[3]
                + Y[1] * py[0] + Y[2] * py[1] + Y[3] * py[2] + Y[4] * py[3]
                + Z[1] * pz[0] + Z[2] * pz[1] + Z[3] * pz[2] + Z[4] * pz[3] + PSI[1] * pp0 + PSI[2] * pp1)
    return u, V, g, singular, (Td, where(singular, 0.0, Tdd))


# ----------------------------------------------------------------------------------- flat maps


def nominal_rotor_speeds(plant: QuadrotorConfig, X: Any, Y: Any, Z: Any, PSI: Any) -> tuple[tuple[Any, ...], Any]:
    """The rotor speeds (rad/s) that fly the reference exactly on the controller's model, and the tilt.

    X, Y, Z: derivatives 0..4 (each a float or an array over samples of r), PSI: 0..2. The state
    on the reference (the ZXY yaw chart, i.e. Lee's R_c: the same as
    :func:`eatrun.model.plants.quadrotor.flat_to_state`) and the inputs of
    :func:`flat_inputs` with v = the reference's snap and w_psi = psi_d''. Returns
    ((w1, w2, w3, w4), tilt) with tilt = the angle between b_3 and e_3 (rad), arrays of the
    samples' shape; NaN where the flat map is singular (|a_d + g e_3| = 0 or b_3 horizontal)."""
    X, Y, Z, PSI = ([np.asarray(v, dtype=float) for v in D] for D in (X, Y, Z, PSI))
    m = plant.mass
    with np.errstate(divide="ignore", invalid="ignore"):
        A0, A1, A2 = X[2], Y[2], Z[2] + plant.g
        nA = np.sqrt(A0 * A0 + A1 * A1 + A2 * A2)
        T = m * nA
        b3 = (A0 / nA, A1 / nA, A2 / nA)
        Td = m * (b3[0] * X[3] + b3[1] * Y[3] + b3[2] * Z[3])
        sp, cp = np.sin(PSI[0]), np.cos(PSI[0])
        C = (-b3[2] * sp, b3[2] * cp, b3[0] * sp - b3[1] * cp)  # b_3 x b_1d
        nC = np.sqrt(C[0] * C[0] + C[1] * C[1] + C[2] * C[2])
        b2 = (C[0] / nC, C[1] / nC, C[2] / nC)
        b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])
        R = (b1[0], b2[0], b3[0], b1[1], b2[1], b3[1], b1[2], b2[2], b3[2])
        b3d = ((m * X[3] - Td * b3[0]) / T, (m * Y[3] - Td * b3[1]) / T, (m * Z[3] - Td * b3[2]) / T)
        oy = b1[0] * b3d[0] + b1[1] * b3d[1] + b1[2] * b3d[2]
        ox = -(b2[0] * b3d[0] + b2[1] * b3d[1] + b2[2] * b3d[2])
        n = b2[0] * b2[0] + b2[1] * b2[1]
        oz = (n * PSI[1] - b1[2] * ox) / b3[2]
        _, ax, ay, az = flat_inputs(m, R, ox, oy, oz, T, Td, n, b3[2], X[4], Y[4], Z[4], PSI[2])
        J = inertia_matrix(plant).ravel()
        Mx, My, Mz = body_moment(J, 0, ox, oy, oz, ax, ay, az)
        w = mix(mixer_params(plant), 0, T, Mx, My, Mz)
        bad = ~(nA > 0) | ~(b3[2] > 0) | ~(nC > 0)
        w = tuple(np.where(bad, np.nan, wi) for wi in w)
        tilt = np.arctan2(np.sqrt(b3[0] * b3[0] + b3[1] * b3[1]), b3[2])
    return w, tilt


def state_to_flat(plant: QuadrotorConfig, q: Any, xc: Any) -> tuple[tuple[Any, ...], ...]:
    """The flat outputs of a state: ((x, x', x'', x'''), (y, ...), (z, ...), (psi, psi')).

    Position and velocity from q, acceleration T b_3 / m - g e_3 and jerk (T' b_3 + T b_3') / m
    from the controller's states xc = (T, T') and the attitude and body rates (the controller's
    model), psi = atan2(-R01, R11) and psi' = (R20 Omega_x + R22 Omega_z) / (R01^2 + R11^2).
    Elements are floats or arrays over samples (the xp primitives)."""
    m, grav = plant.mass, plant.g
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = quat_to_rot(q[6], q[7], q[8], q[9])
    ox, oy, oz = q[10], q[11], q[12]
    T, Td = xc[0], xc[1]
    b3d = (oy * R00 - ox * R01, oy * R10 - ox * R11, oy * R20 - ox * R21)
    Xf = (q[0], q[3], T * R02 / m, (Td * R02 + T * b3d[0]) / m)
    Yf = (q[1], q[4], T * R12 / m, (Td * R12 + T * b3d[1]) / m)
    Zf = (q[2], q[5], T * R22 / m - grav, (Td * R22 + T * b3d[2]) / m)
    PSIf = (atan2(-R01, R11), (R20 * ox + R22 * oz) / (R01 * R01 + R11 * R11))
    return Xf, Yf, Zf, PSIf


def nominal_thrust(plant: QuadrotorConfig, X: Any, Y: Any, Z: Any) -> tuple[float, float]:
    """(T, T') on the reference, N and N/s: T = m |a_d + g e_3|, T' = m b_3 . j_d."""
    A = (float(X[2]), float(Y[2]), float(Z[2]) + plant.g)
    nA = math.sqrt(A[0] * A[0] + A[1] * A[1] + A[2] * A[2])
    Td = plant.mass * (A[0] * float(X[3]) + A[1] * float(Y[3]) + A[2] * float(Z[3])) / nA if nA > 0 else 0.0
    return plant.mass * nA, Td


@dataclass(frozen=True)
class FlatDynamicController:
    """Exact linearisation by dynamic extension (:func:`flat_dynamic_control`); ``plant`` is its model.

    It has two states of its own, ``state_names`` = (T, T_dot): the loop integrates them with
    the plant's (their derivatives are the kernel's fifth return)."""

    name: ClassVar[str] = "flat_dynamic"
    Config: ClassVar[type] = FlatDynamicConfig
    config: FlatDynamicConfig
    plant: QuadrotorConfig
    """The controller's model of the quadrotor (nominal parameters)."""
    e_rt_gain: float | None = None
    """Unused (the Section 1 forms are the integrator's); the registry passes it to every controller."""
    state_names: ClassVar[tuple[str, ...]] = ("T", "T_dot")
    n_states: ClassVar[int] = 2
    kernel: ClassVar[Any] = staticmethod(flat_dynamic_control)
    params: tuple[float, ...] = field(init=False, repr=False, compare=False)
    """The parameters of :func:`flat_dynamic_control`."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", flat_dynamic_params(self.config, self.plant))

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any = None,
                 xc: tuple[Any, ...] | None = None) -> ControlOutput:
        """``ref`` = (X, Y, Z, PSI) at r, xc = (T, T_dot). The states' derivatives
        (T_dot, T'') are the output's ``dxc``."""
        if xc is None:
            raise ValueError("flat_dynamic needs its states xc = (T, T_dot)")
        u, V, g, singular, dxc = flat_dynamic_control(self.params, 0, q, xc, ref[0], ref[1], ref[2], ref[3], r, t)
        return ControlOutput(u=u, V=V, g=g, singular=singular, dxc=dxc)

    def initial_state(self, q0: tuple[float, ...], ref: Any) -> tuple[float, float]:
        """(T0, T_dot0): the nominal thrust and its rate on the reference at r0 (N, N/s), from
        ``ref`` = (X, Y, Z, PSI) alone (q0 is not read: a position offset changes neither)."""
        return nominal_thrust(self.plant, ref[0], ref[1], ref[2])

    def singular_reason(self, q: tuple[float, ...], ref: Any = None, xc: tuple[float, ...] | None = None) -> str | None:
        """Why the decoupling matrix (det = T^2 R22 / (m^3 n)) is singular at (q, xc), or None
        (without xc only the tilt is checked: the thrust T is the controller's state)."""
        if xc is not None and abs(xc[0]) < self.config.thrust_min:
            return f"singular decoupling matrix: thrust state T = {xc[0]:.3g} N below {self.config.thrust_min:g} N"
        R22 = quat_to_rot(q[6], q[7], q[8], q[9])[8]
        if R22 < self.config.tilt_cos_min:
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, R22))))
            return (f"singular decoupling matrix: thrust axis at {tilt:.1f} deg from vertical "
                    f"(cos = {R22:.3g} below {self.config.tilt_cos_min:g})")
        return None
