"""The closed loop's right-hand side in compiled form: sin/cos, the covered paths, plants,
controllers, rate laws and static perturbations, and the LSODA right-hand side ``rhs``.
"""

from __future__ import annotations

import math

import numpy as np

from eatrun.engine.compiled.jit import njit
from eatrun.engine.compiled.sincos import _sincos
from eatrun.engine.compiled.spec import (
    F_AW,
    F_BOUND,
    F_CTRL,
    F_GAIN,
    F_HI,
    F_LO,
    F_METHOD,
    F_PATH,
    F_PLANT,
    I_METHOD,
    I_NACT,
    I_NAW,
    I_NQ,
    I_PATH,
    I_PLANT,
    MAX_ACT,
    METHOD_NDEAT,
    METHOD_TT,
    PATH_CIRCLE,
    PATH_LINE,
    PATH_SINE,
    PLANT_PVTOL,
)


@njit(cache=True, error_model="numpy", inline="always")
def _angles(I: np.ndarray, F: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The loop's two angles: the path's (sine: w r; circle: phi_0 + w r; line: 0) and
    theta (PVTOL; else 0). :func:`_eval` takes their sines and cosines."""
    r = y[I[I_NQ]]
    kind = I[I_PATH]
    if kind == PATH_SINE:
        ang = F[F_PATH + 1] * r
    elif kind == PATH_CIRCLE:
        ang = F[F_PATH + 4] + F[F_PATH + 3] * r
    else:
        ang = 0.0
    return ang, (y[4] if I[I_PLANT] == PLANT_PVTOL else 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _flat(I: np.ndarray, F: np.ndarray, r: float, X: np.ndarray, Y: np.ndarray, s: float, c: float) -> None:
    """Path derivatives 0..4 into X, Y (see eatrun.model.paths); s, c: sine and cosine of the path's
    angle (:func:`_angles`)."""
    kind = I[I_PATH]
    if kind == PATH_SINE:
        A, w, x0, y0, axis = F[F_PATH], F[F_PATH + 1], F[F_PATH + 2], F[F_PATH + 3], F[F_PATH + 4]
        m0, m1, m2, m3, m4 = A * s, A * w * c, -A * w * w * s, -A * w * w * w * c, A * w * w * w * w * s
        if axis == 0.0:
            X[0], X[1], X[2], X[3], X[4] = m0 + x0, m1, m2, m3, m4
            Y[0], Y[1], Y[2], Y[3], Y[4] = y0, 0.0, 0.0, 0.0, 0.0
        else:
            Y[0], Y[1], Y[2], Y[3], Y[4] = m0 + y0, m1, m2, m3, m4
            X[0], X[1], X[2], X[3], X[4] = x0, 0.0, 0.0, 0.0, 0.0
    elif kind == PATH_CIRCLE:
        cx, cy, R, w = F[F_PATH], F[F_PATH + 1], F[F_PATH + 2], F[F_PATH + 3]
        w2 = w * w
        X[0], X[1], X[2], X[3], X[4] = cx + R * c, -R * w * s, -R * w2 * c, R * w2 * w * s, R * w2 * w2 * c
        Y[0], Y[1], Y[2], Y[3], Y[4] = cy + R * s, R * w * c, -R * w2 * s, -R * w2 * w * c, R * w2 * w2 * s
    else:
        X[0], X[1], X[2], X[3], X[4] = F[F_PATH] + F[F_PATH + 2] * r, F[F_PATH + 2], 0.0, 0.0, 0.0
        Y[0], Y[1], Y[2], Y[3], Y[4] = F[F_PATH + 1] + F[F_PATH + 3] * r, F[F_PATH + 3], 0.0, 0.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _eval(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, X: np.ndarray, Y: np.ndarray,
          u: np.ndarray, a_pre: np.ndarray, a: np.ndarray, dy: np.ndarray, s_p: float, c_p: float,
          s_th: float, c_th: float) -> tuple[float, float, float, bool]:
    """One evaluation of the loop: fills u, a_pre, a, dy; returns (V, g, sigma, singular).
    s_p, c_p, s_th, c_th: sines and cosines of :func:`_angles` (called through
    :func:`_eval_libm` or :func:`_eval_fast`)."""
    nq = I[I_NQ]
    r = y[nq]
    _flat(I, F, r, X, Y, s_p, c_p)
    singular = False
    if I[I_PLANT] == PLANT_PVTOL:
        c0 = F_CTRL
        m, grav, k_t, k_s, wn2 = F[c0], F[c0 + 1], F[c0 + 2], F[c0 + 3], F[c0 + 4]
        K0, K1, K2, K3 = F[c0 + 5], F[c0 + 6], F[c0 + 7], F[c0 + 8]
        thrust_min = F[c0 + 25]
        x, xd, yy, yd, th, w, T, T_d = y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]
        s, c = s_th, c_th
        Tdot = -k_t * (T - T_d)
        sT, cT = s * T, c * T
        ex0, ex1, ex2, ex3 = x - X[0], xd - X[1], -sT / m - X[2], -(cT * w + s * Tdot) / m - X[3]
        ey0, ey1 = yy - Y[0], yd - Y[1]
        ey2, ey3 = -grav + cT / m - Y[2], (-sT * w + c * Tdot) / m - Y[3]
        vx = X[4] + K0 * ex0 + K1 * ex1 + K2 * ex2 + K3 * ex3
        vy = Y[4] + K0 * ey0 + K1 * ey1 + K2 * ey2 + K3 * ey3
        if abs(T) >= thrust_min:
            w2 = w * w
            wx = vx - (sT * w2 - 2.0 * c * w * Tdot + k_t * s * Tdot + wn2 * s * cT) / m
            wy = vy - (-cT * w2 + wn2 * s * sT - 2.0 * s * w * Tdot - k_t * c * Tdot) / m
            u[0] = m * (-s * wx + c * wy) / k_t
            u[1] = -m * (c * wx + s * wy) / (k_s * T * T)
        else:
            u[0], u[1] = 0.0, 0.0
            singular = True
        o = c0 + 9  # P, row-major
        px0 = F[o] * ex0 + F[o + 1] * ex1 + F[o + 2] * ex2 + F[o + 3] * ex3
        px1 = F[o + 4] * ex0 + F[o + 5] * ex1 + F[o + 6] * ex2 + F[o + 7] * ex3
        px2 = F[o + 8] * ex0 + F[o + 9] * ex1 + F[o + 10] * ex2 + F[o + 11] * ex3
        px3 = F[o + 12] * ex0 + F[o + 13] * ex1 + F[o + 14] * ex2 + F[o + 15] * ex3
        py0 = F[o] * ey0 + F[o + 1] * ey1 + F[o + 2] * ey2 + F[o + 3] * ey3
        py1 = F[o + 4] * ey0 + F[o + 5] * ey1 + F[o + 6] * ey2 + F[o + 7] * ey3
        py2 = F[o + 8] * ey0 + F[o + 9] * ey1 + F[o + 10] * ey2 + F[o + 11] * ey3
        py3 = F[o + 12] * ey0 + F[o + 13] * ey1 + F[o + 14] * ey2 + F[o + 15] * ey3
        V = ex0 * px0 + ex1 * px1 + ex2 * px2 + ex3 * px3 + ey0 * py0 + ey1 * py1 + ey2 * py2 + ey3 * py3
        g = -2.0 * (X[1] * px0 + X[2] * px1 + X[3] * px2 + X[4] * px3
                    + Y[1] * py0 + Y[2] * py1 + Y[3] * py2 + Y[4] * py3)
        a_pre[0], a_pre[1], a_pre[2] = u[0], T_d, u[1]
    else:
        e = y[0] - X[0]
        u[0] = X[1] - F[F_CTRL] * e
        V = 0.5 * e * e
        g = -e * X[1]
        a_pre[0] = u[0]
    method = I[I_METHOD]
    if method == METHOD_TT:
        sigma = 1.0
    elif method == METHOD_NDEAT:
        sigma = 1.0 - F[F_METHOD] * g
    else:
        sigma = 1.0 - F[F_METHOD] * (g + F[F_METHOD + 1] * (r - t))
    n_act = I[I_NACT]
    for i in range(n_act):
        a_pre[i] = a_pre[i] * F[F_GAIN + i]
        a[i] = a_pre[i]
    for k in range(I[I_NAW]):
        sig, inp = int(F[F_AW + 4 * k]), int(F[F_AW + 4 * k + 1])
        lo, hi = F[F_AW + 4 * k + 2], F[F_AW + 4 * k + 3]
        sv, uv = a_pre[sig], a_pre[inp]
        if (sv >= hi and uv > 0.0) or (sv <= lo and uv < 0.0):
            a[inp] = 0.0
    for i in range(n_act):
        lo, hi = F[F_LO + i], F[F_HI + i]
        if a[i] < lo:
            a[i] = lo
        elif a[i] > hi:
            a[i] = hi
    if I[I_PLANT] == PLANT_PVTOL:
        m, grav, wn2, k_s, k_t = F[F_PLANT], F[F_PLANT + 1], F[F_PLANT + 2], F[F_PLANT + 3], F[F_PLANT + 4]
        T = y[6]
        s, c = s_th, c_th  # of theta = y[4], as above
        dy[0] = y[1]
        dy[1] = -s * T / m
        dy[2] = y[3]
        dy[3] = -grav + c * T / m
        dy[4] = y[5]
        dy[5] = -wn2 * s + k_s * T * a[2]
        dy[6] = -k_t * (T - a[1])
        dy[7] = a[0]
    else:
        dy[0] = a[0]
    dy[nq] = sigma
    return V, g, sigma, singular



@njit(cache=True, error_model="numpy", inline="always")
def _eval_libm(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, X: np.ndarray, Y: np.ndarray,
               u: np.ndarray, a_pre: np.ndarray, a: np.ndarray, dy: np.ndarray) -> tuple[float, float, float, bool]:
    """:func:`_eval` with libm's sin and cos (the LSODA right-hand side and RK4, which matches
    the C loop of benchmarks/bench_sweep.py to the bit)."""
    ang, th = _angles(I, F, y)
    s_p, c_p, s_th, c_th = 0.0, 1.0, 0.0, 1.0  # a line path, the integrator: no library call
    if I[I_PATH] != PATH_LINE:
        s_p, c_p = math.sin(ang), math.cos(ang)
    if I[I_PLANT] == PLANT_PVTOL:
        s_th, c_th = math.sin(th), math.cos(th)
    return _eval(t, y, I, F, X, Y, u, a_pre, a, dy, s_p, c_p, s_th, c_th)


@njit(cache=True, error_model="numpy", inline="always")
def _eval_fast(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, X: np.ndarray, Y: np.ndarray,
               u: np.ndarray, a_pre: np.ndarray, a: np.ndarray, dy: np.ndarray) -> tuple[float, float, float, bool]:
    """:func:`_eval` with :func:`_sincos` (the DP5 loop)."""
    ang, th = _angles(I, F, y)
    s_p, c_p = _sincos(ang)
    s_th, c_th = _sincos(th)
    return _eval(t, y, I, F, X, Y, u, a_pre, a, dy, s_p, c_p, s_th, c_th)


@njit(cache=True, error_model="numpy")
def rhs(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, G: np.ndarray) -> np.ndarray:
    """dy/dt for ``odeint(rhs, y0, t, args=(I, F, G), tfirst=True)``.

    Guard: a non-finite state or one beyond the divergence bound, or a non-finite dy/dt,
    returns dy/dt = 0 and lowers ``G[0]`` to the time it happened (see eatrun.engine.simulate).
    """
    n = y.shape[0]
    dy = np.zeros(n)
    bound = F[F_BOUND]
    for i in range(n):
        if not abs(y[i]) <= bound:
            if t < G[0]:
                G[0] = t
            return dy
    X, Y = np.empty(5), np.empty(5)
    u, a_pre, a = np.empty(2), np.empty(MAX_ACT), np.empty(MAX_ACT)
    _eval_libm(t, y, I, F, X, Y, u, a_pre, a, dy)
    for i in range(n):
        if not math.isfinite(dy[i]):
            if t < G[0]:
                G[0] = t
            dy[:] = 0.0
            break
    return dy
