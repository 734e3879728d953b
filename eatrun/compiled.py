"""Compiled (numba) kernels of the closed loop: the engine behind sweeps and ``engine: compiled``.

The reference implementation of every model is the namespace-generic Python code in
:mod:`eatrun.models`, :mod:`eatrun.paths`, :mod:`eatrun.tracking` and
:mod:`eatrun.perturbations`. This module is a second, independent implementation of the same
equations for the combinations that sweeps run thousands of times, compiled with numba and
cached on disk (``cache=True``: the first use compiles for a few seconds, later processes load
the machine code). Tests hold it against the reference to 1e-12 (right-hand side) and 1e-5 m
(whole Table 1 runs).

Covered: plants ``integrator`` (controller ``proportional``) and ``pvtol`` (``flat_linear``);
paths ``sine``, ``circle``, ``line``; methods ``tt``, ``ndeat``, ``sdeat`` in the Lyapunov form;
perturbations ``delta`` and ``saturation`` (with anti-windup). :func:`kernel_spec` returns None
for anything else, and callers fall back to the Python right-hand side (single runs) or to the
scipy engine run by run (sweeps, :mod:`eatrun.sweep`).

A loop is described by two arrays: ``I`` (int64 codes and counts) and ``F`` (float64
parameters at the fixed offsets below), so one compiled function serves every scenario and
the parameters of a sweep can differ run by run (``F`` per run).

Batch engine (:func:`run_batch`, numba threads over runs, metrics folded in on the fly at the
output samples): ``SCHEME_DP5`` is the Dormand-Prince 5(4) pair with scipy RK45's step control
at ``F[F_RTOL]`` / ``F[F_ATOL]``, the samples taken from its dense output (for a 7.5 s Table 1
PVTOL run: ~8,600 right-hand-side calls for the steps plus one per sample, 1.9 ms);
``SCHEME_RK4`` is classical RK4 at a fixed step (4 calls per step, ~3.5 ms). Speed notes for
whoever changes this file: the right-hand side is inlined (``inline="always"``) at one call
site per loop (two in DP5: stages, samples), because every inlined copy adds seconds of compile
time (eight copies took the first compile to 160 s); the loops are compiled without reference
counting (``_nrt=False``); the DP5 loop takes sin and cos from the inlined :func:`_sincos`
(14 % faster than two libm calls per angle, which make every live register be saved; it adds
about 10 s to the first compile); a single evaluation site for stages and samples compiles as
fast as before but runs 9 % slower; a hand-unrolled interpolation and cheaper bookkeeping gave
nothing; ``fastmath`` flags beyond contraction and reciprocal division gave nothing more, and
those that assume finite values would break the NaN checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

try:  # numba is a declared dependency; without it the Python engine still works.
    import numba
    from numba import njit, prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def njit(*args: Any, **kwargs: Any) -> Any:  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    prange = range  # type: ignore[assignment]

WARM = False
"""True once :func:`warm_up` has loaded the kernels in this process (``simulation.rhs: auto``)."""

# I: codes and counts
I_PLANT, I_PATH, I_METHOD, I_NQ, I_NACT, I_NAW, I_NIN = 0, 1, 2, 3, 4, 5, 6
N_I = 7
PLANT_INTEGRATOR, PLANT_PVTOL = 0, 1
PATH_SINE, PATH_CIRCLE, PATH_LINE = 0, 1, 2
METHOD_TT, METHOD_NDEAT, METHOD_SDEAT = 0, 1, 2

# F: parameter offsets
F_PATH = 0          # 8 slots
F_CTRL = 8          # 26 slots: m, g, k_t, k_s, omega_n^2, K0..K3, P (16, row-major), thrust_min
                    # (the controller's model of the plant) | integrator: k_p
F_PLANT = 34        # 5 slots: m, g, omega_n^2, k_s, k_t (the true plant)
F_METHOD = 39       # k_sigma, a_rt
F_GAIN = 41         # 4 slots: 1 + delta per actuator signal
F_LO = 45           # 4 slots: lower limit per actuator signal (-inf: none)
F_HI = 49           # 4 slots: upper limit per actuator signal (+inf: none)
F_AW = 53           # 2 pairs x 4: (signal index, input index, lo, hi)
F_BOUND = 61        # divergence bound on |y|
F_RTOL, F_ATOL = 62, 63   # DP5: relative and absolute tolerance
F_HMAX = 64         # DP5: largest step, s (inf: none)
F_MAXSTEPS = 65     # DP5: accepted + rejected steps after which the run ends (reason REASON_MAX_STEPS)
F_HOLD = 66         # metrics.hold_time, s (settled)
F_WIN0, F_WIN1 = 67, 68   # metrics.window [t0, t1], s (NaN: none)
F_SEARCH = 69       # metrics.path_search, units of r (NaN: F_PATH_W)
F_PATH_W = 70       # the path's default closest-point half-width (eatrun.metrics.default_path_search)
F_PATH_END = 71     # the path's end (duration), units of r (inf: none)
F_END_X, F_END_Y = 72, 73  # its end point, m
N_F = 74
MAX_ACT = 4


@dataclass(frozen=True)
class KernelSpec:
    """A loop as kernel arrays, plus what is needed to name the kernel's outputs."""

    I: np.ndarray
    F: np.ndarray
    n_y: int
    actuator_names: tuple[str, ...]
    clipped_signals: tuple[int, ...]
    """Actuator indices whose clipping is counted (limited signals and anti-windup inputs)."""


def kernel_spec(loop: Any, divergence_bound: float, rtol: float = 1e-8, atol: float = 1e-10,
                max_step: float | None = None, max_steps: int = 100_000) -> KernelSpec | None:
    """The kernel arrays of ``loop`` (a :class:`eatrun.system.ClosedLoop`), or None if the
    loop uses a model, path, method or perturbation the kernels do not cover.

    ``divergence_bound`` (on every state), and for the DP5 scheme ``rtol``, ``atol``,
    ``max_step`` (s, None: none) and ``max_steps`` are as in ``simulation:``."""
    from .models.integrator import IntegratorPlant, ProportionalController
    from .models.pvtol import FlatLinearController, PVTOLPlant
    from .paths import CirclePath, LinePath, SinePath
    from .perturbations import InputScale, Saturation
    from .tracking import NDEAT, SDEAT, TT

    if not getattr(loop, "plain", True):  # actuator lag, delay, sensor noise or wind
        return None
    I = np.zeros(N_I, dtype=np.int64)
    F = np.zeros(N_F, dtype=np.float64)
    plant, ctrl, path, rate = loop.plant, loop.controller, loop.path, loop.rate
    if type(plant) is PVTOLPlant and type(ctrl) is FlatLinearController:
        I[I_PLANT] = PLANT_PVTOL
        m, g, k_t, k_s, wn2, K, P, thrust_min = ctrl._constants
        F[F_CTRL:F_CTRL + 9] = (m, g, k_t, k_s, wn2, *K)
        F[F_CTRL + 9:F_CTRL + 25] = np.asarray(P, dtype=float).ravel()
        F[F_CTRL + 25] = thrust_min
        F[F_PLANT:F_PLANT + 5] = plant._constants
    elif type(plant) is IntegratorPlant and type(ctrl) is ProportionalController and ctrl.e_rt_gain is None:
        I[I_PLANT] = PLANT_INTEGRATOR
        F[F_CTRL] = ctrl.config.k_p
    else:
        return None
    c = path.config
    if type(path) is SinePath:
        I[I_PATH] = PATH_SINE
        F[F_PATH:F_PATH + 5] = (c.amplitude, c.omega, c.offset[0], c.offset[1], 0.0 if c.axis == "x" else 1.0)
    elif type(path) is CirclePath:
        I[I_PATH] = PATH_CIRCLE
        w = (c.speed / c.radius) * (1.0 if c.direction == "ccw" else -1.0)
        F[F_PATH:F_PATH + 5] = (c.center[0], c.center[1], c.radius, w, c.start_angle)
    elif type(path) is LinePath:
        I[I_PATH] = PATH_LINE
        F[F_PATH:F_PATH + 4] = (c.start[0], c.start[1], c.velocity[0], c.velocity[1])
    else:
        return None
    if type(rate) is TT:
        I[I_METHOD] = METHOD_TT
    elif type(rate) is NDEAT:
        I[I_METHOD] = METHOD_NDEAT
    elif type(rate) is SDEAT:
        I[I_METHOD] = METHOD_SDEAT
    else:
        return None
    F[F_METHOD:F_METHOD + 2] = (rate.k_sigma, rate.a_rt)
    n_act = len(plant.actuator_names)
    if n_act > MAX_ACT:
        return None
    I[I_NQ] = len(plant.state_names)
    I[I_NACT] = n_act
    I[I_NIN] = len(plant.input_names)
    F[F_GAIN:F_GAIN + MAX_ACT] = 1.0
    F[F_LO:F_LO + MAX_ACT] = -math.inf
    F[F_HI:F_HI + MAX_ACT] = math.inf
    clipped: list[int] = []
    for w in loop.pre:
        if type(w) is not InputScale:
            return None
        F[F_GAIN:F_GAIN + n_act] *= np.asarray(w.gains, dtype=float)
    for w in loop.sat:
        if type(w) is not Saturation or len(w.anti_windup) > 2:
            return None
        for i, lo, hi in w.limits:
            F[F_LO + i], F[F_HI + i] = lo, hi
            clipped.append(i)
        for k, (sig, inp, lo, hi) in enumerate(w.anti_windup):
            F[F_AW + 4 * k:F_AW + 4 * k + 4] = (sig, inp, lo, hi)
            clipped.append(inp)
        I[I_NAW] = len(w.anti_windup)
    if len(loop.sat) > 1:
        return None
    from .metrics import DEFAULT_HOLD_TIME, default_path_search, path_end

    F[F_HOLD] = DEFAULT_HOLD_TIME
    F[F_WIN0] = F[F_WIN1] = F[F_SEARCH] = math.nan
    F[F_PATH_W] = default_path_search(path)
    end = path_end(path, 2)
    F[F_PATH_END], F[F_END_X], F[F_END_Y] = (math.inf, 0.0, 0.0) if end is None else (end[0], *end[1])
    F[F_BOUND] = divergence_bound
    F[F_RTOL], F[F_ATOL] = rtol, atol
    F[F_HMAX] = math.inf if max_step is None else max_step
    F[F_MAXSTEPS] = max_steps
    return KernelSpec(I=I, F=F, n_y=len(plant.state_names) + 1, actuator_names=tuple(plant.actuator_names),
                      clipped_signals=tuple(dict.fromkeys(clipped)))


def with_metrics(F: np.ndarray, metrics: Any) -> np.ndarray:
    """A copy of the kernel parameters ``F`` with a scenario's ``metrics`` options (hold_time,
    window, path_search) in their slots (:func:`kernel_spec` puts the defaults there)."""
    F = np.array(F, dtype=np.float64)
    F[F_HOLD] = metrics.hold_time
    F[F_WIN0], F[F_WIN1] = metrics.window if metrics.window is not None else (math.nan, math.nan)
    F[F_SEARCH] = math.nan if metrics.path_search is None else metrics.path_search
    return F


# sin and cos in one inlined call, for the DP5 loop: fdlibm's argument reduction (x - n pi/2,
# pi/2 in three parts; exact products for |n| < 2^20) and its kernels __kernel_sin/__kernel_cos
# on [-pi/4, pi/4] (Sun Microsystems, 1993; the coefficients are fdlibm's).
_INV_PIO2 = 6.36619772367581382433e-01
_PIO4 = 0.7853981633974483
_PIO2_1, _PIO2_2, _PIO2_2T = 1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624879595063154e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
SINCOS_MAX_ARG = 1.0e6
"""Beyond this |x| (and for non-finite x), :func:`_sincos` calls libm's sin and cos."""


@njit(cache=True, error_model="numpy", inline="always")
def _sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x), each within 2 ulp of libm's (tested), without a library call.

    Why: in the DP5 loop two libm calls per angle (theta, and the path's angle) cost 14 % of a
    run more than this, mostly through the registers every call must save. Arguments within
    pi/4 (theta, most of the time) skip the reduction; beyond :data:`SINCOS_MAX_ARG` and for
    non-finite x it calls libm."""
    ax = abs(x)
    fn = 0.0  # then y = x exactly
    if ax > _PIO4 and ax < SINCOS_MAX_ARG:
        fn = math.floor(x * _INV_PIO2 + 0.5)
    y = ((x - fn * _PIO2_1) - fn * _PIO2_2) - fn * _PIO2_2T
    z = y * y
    sn = y + z * y * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    r = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + z * r)
    q = int(fn) & 3
    if q & 1:
        sn, cs = cs, -sn
    if q & 2:
        sn, cs = -sn, -cs
    if not ax < SINCOS_MAX_ARG:  # also NaN
        sn, cs = math.sin(x), math.cos(x)
    return sn, cs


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
    """Path derivatives 0..4 into X, Y (see eatrun.paths); s, c: sine and cosine of the path's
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
    returns dy/dt = 0 and lowers ``G[0]`` to the time it happened (see eatrun.simulate).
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


# Columns of the batch engine's metrics array (one row per run).
M_STATUS, M_T_EVENT, M_T_END, M_IAE, M_ISE, M_MAX_ERR, M_FINAL_ERR, M_CONV = 0, 1, 2, 3, 4, 5, 6, 7
M_V0, M_VF, M_T1PCT, M_FINAL_R, M_FINAL_RMT, M_SIG_MIN, M_SIG_MAX, M_CLIP_ANY = 8, 9, 10, 11, 12, 13, 14, 15
M_CLIP = 16          # MAX_ACT columns: clipped-sample count per actuator signal
M_PEAK_U = 20        # 2 columns: max |u| per demanded input
M_MIN_Y, M_MAX_TD, M_MIN_TD, M_N_SAMPLES, M_REASON = 22, 23, 24, 25, 26
M_NFEV = 27          # right-hand-side evaluations
M_N_STEPS = 28       # steps taken (DP5: accepted; RK4: fixed steps)
M_N_REJECTED = 29    # DP5: rejected steps
M_LAST_ABOVE = 30    # internal: index of the last sample with error >= tolerance (-1: none)
M_PATH_IAE, M_PATH_ISE, M_PATH_MAX, M_PATH_FINAL = 31, 32, 33, 34     # path error (eatrun.metrics)
M_SCHED_IAE, M_SCHED_ISE, M_SCHED_MAX, M_SCHED_FINAL = 35, 36, 37, 38  # schedule error
M_MAX_RMT, M_T_COMPLETE, M_T_START, M_R0, M_SETTLED = 39, 40, 41, 42, 43
M_WIN_N, M_WIN_T0, M_WIN_TL = 44, 45, 46   # samples in metrics.window, first and last time
M_WIN_ISE_E, M_WIN_MAX_E, M_WIN_ISE_P, M_WIN_MAX_P, M_WIN_ISE_S, M_WIN_MAX_S = 47, 48, 49, 50, 51, 52
N_M = 53
REASON_NONFINITE, REASON_BOUND, REASON_SINGULAR, REASON_STEP_SMALL, REASON_MAX_STEPS = 1, 2, 3, 4, 5

SCHEME_RK4, SCHEME_DP5 = 0, 1
"""Schemes of the batch engine: fixed-step classical RK4 (:func:`_integrate`), or the
Dormand-Prince 5(4) pair with error control and dense output (:func:`_integrate_dp5`)."""
SCHEMES = {"rk4": SCHEME_RK4, "dp5": SCHEME_DP5}

# Dormand-Prince 5(4) (Dormand & Prince 1980), as scipy.integrate.RK45 (tests compare them):
# stage times, Butcher matrix, 5th-order weights, error weights (b - b_hat, incl. the FSAL
# stage) and Shampine's 4th-order dense output (y(t + x h) = y + h K^T P [x, x^2, x^3, x^4]).
DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
DP_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
DP_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])
DP_SAFETY, DP_MIN_FACTOR, DP_MAX_FACTOR = 0.9, 0.2, 10.0

DP5_FASTMATH = {"contract", "arcp"}
"""LLVM fast-math flags of the DP5 loop (and the right-hand side inlined into it): fused
multiply-adds, and x / y as x * (1 / y) (a divisor such as m is inverted once). Each result
is within an ulp or two of the strict one, 9 % faster here; no flag that assumes finite
values, so the NaN and bound checks stand. The RK4 loop and the LSODA right-hand side stay
strict, with libm's sin and cos (RK4 matches the C loop of benchmarks/bench_sweep.py to the bit)."""


@njit(cache=True, error_model="numpy", inline="always")
def _bad(y: np.ndarray, bound: float) -> int:
    """0, or why the state is bad (non-finite first). One comparison per state on the good
    path (``not |v| <= bound`` is also true for NaN)."""
    for i in range(y.shape[0]):
        if not abs(y[i]) <= bound:
            for j in range(y.shape[0]):
                if not math.isfinite(y[j]):
                    return REASON_NONFINITE
            return REASON_BOUND
    return 0


@njit(cache=True, error_model="numpy")
def run_one(y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int,
            sample_every: int, tol: float, M: np.ndarray, Yout: np.ndarray, scheme: int) -> None:
    """Integrate from y0 with ``scheme`` and fold the samples into the metrics M (columns M_*,
    definitions as eatrun.metrics); final state into Yout.

    The samples are at t0 + k dt sample_every, k = 0 .. n_steps / sample_every (the output
    grid of :func:`eatrun.simulate.simulate`). :data:`SCHEME_RK4` steps by dt;
    :data:`SCHEME_DP5` chooses its own steps (tolerances F[F_RTOL], F[F_ATOL], largest step
    F[F_HMAX]) and evaluates the samples on its dense output.

    A state that is non-finite, beyond F[F_BOUND], or where the controller is singular ends
    the run: status 1 and the time of that sample (RK4: of that step); metrics cover the
    samples before it.

    This allocates the scratch arrays and hands them to :func:`_integrate` or
    :func:`_integrate_dp5`, which do the work without reference counting (see there).
    """
    n = y0.shape[0]
    Ys = np.empty((n, 1))
    keep = n_steps < 0  # False, as a run-time value: a literal False would compile _run a second time
    _run(y0, I, F, t0, dt, n_steps, sample_every, tol, M, Yout, scheme, Ys, keep)


@njit(cache=True, error_model="numpy")
def _run(y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int, sample_every: int,
         tol: float, M: np.ndarray, Yout: np.ndarray, scheme: int, Ys: np.ndarray, keep: bool) -> None:
    n = y0.shape[0]
    y = y0.copy()
    yt, dy, acc = np.empty(n), np.empty(n), np.empty(n)
    X, Y, u = np.empty(5), np.empty(5), np.empty(2)
    a_pre, a = np.empty(MAX_ACT), np.empty(MAX_ACT)
    if scheme == SCHEME_DP5:
        K, Q, ynew = np.empty((7, n)), np.empty((n, 4)), np.empty(n)
        _integrate_dp5(y, ynew, yt, dy, K, Q, X, Y, u, a_pre, a, I, F, t0, dt * sample_every,
                       n_steps // sample_every, tol, M, Ys, keep, DP_P)
    else:
        _integrate(y, yt, dy, acc, X, Y, u, a_pre, a, I, F, t0, dt, n_steps, sample_every, tol, M, Ys, keep)
    for i in range(n):
        Yout[i] = y[i]


@njit(cache=True, error_model="numpy", inline="always")
def _sample(t: float, y: np.ndarray, X: np.ndarray, Y: np.ndarray, u: np.ndarray, a_pre: np.ndarray,
            a: np.ndarray, V: float, sigma: float, tol: float, pvtol: bool, nq: int, n_act: int, n_in: int,
            M: np.ndarray, I: np.ndarray, F: np.ndarray) -> None:
    """Fold the sample at time t (state y, with X, Y, u, a_pre, a, V, sigma of its evaluation)
    into the running metrics M (definitions as :func:`eatrun.metrics.compute_metrics`: IAE and
    ISE by the trapezoid rule over the samples, convergence time = first sample of the final
    stretch below ``tol``, clipping counted per sample)."""
    if pvtol:
        e = math.sqrt((y[0] - X[0]) ** 2 + (y[2] - Y[0]) ** 2)
    else:
        e = abs(y[0] - X[0])
    k = int(M[M_N_SAMPLES])
    _fold_views(t, y, I, F, tol, e, k, pvtol, M)  # before the previous sample's values are replaced
    if k == 0:
        M[M_V0] = V
        M[M_MAX_ERR] = e
    else:
        h = t - M[M_T_END]
        e_prev = M[M_FINAL_ERR]
        M[M_IAE] += 0.5 * (e_prev + e) * h
        M[M_ISE] += 0.5 * (e_prev * e_prev + e * e) * h
        if e > M[M_MAX_ERR]:
            M[M_MAX_ERR] = e
    if not e < tol:
        M[M_LAST_ABOVE] = k
    elif M[M_LAST_ABOVE] == k - 1:
        M[M_CONV] = t  # first sample of the final stretch below tolerance
    V0 = M[M_V0]
    if V0 > 0.0 and V < 0.01 * V0 and math.isnan(M[M_T1PCT]):
        M[M_T1PCT] = t
    M[M_SIG_MIN] = min(M[M_SIG_MIN], sigma)
    M[M_SIG_MAX] = max(M[M_SIG_MAX], sigma)
    any_clip = False
    for i in range(n_act):
        if a_pre[i] != a[i]:
            M[M_CLIP + i] += 1.0
            any_clip = True
    if any_clip:
        M[M_CLIP_ANY] += 1.0
    for i in range(n_in):
        M[M_PEAK_U + i] = max(M[M_PEAK_U + i], abs(u[i]))
    if pvtol:
        M[M_MIN_Y] = min(M[M_MIN_Y], y[2])
        M[M_MAX_TD] = max(M[M_MAX_TD], y[7])
        M[M_MIN_TD] = min(M[M_MIN_TD], y[7])
    M[M_VF] = V
    M[M_FINAL_ERR] = e
    M[M_FINAL_R] = y[nq]
    M[M_FINAL_RMT] = y[nq] - t
    M[M_T_END] = t
    M[M_N_SAMPLES] = k + 1


@njit(cache=True, error_model="numpy", inline="always")
def _sinusoid_dist(u: float, v: float, A: float, w: float, ph: float, r: float, W: float) -> float:
    """min over s in [r - W, r + W] of sqrt((u - A sin(w s + ph))^2 + v^2), exactly.

    The interior minima are where sin(w s + ph) = clip(u / A, -1, 1) (the roots, or the nearer
    turning point beyond the segment); the value there is the global one. When no such point
    is in the window (a window shorter than a period), the minimum is at a window end."""
    if A == 0.0:
        return math.sqrt(u * u + v * v)
    c = min(max(u / A, -1.0), 1.0)
    m = u - A * c
    best = math.sqrt(m * m + v * v)
    if 2.0 * W * abs(w) >= 2.0 * math.pi:
        return best
    th_a, th_b = w * (r - W) + ph, w * (r + W) + ph
    lo, hi = min(th_a, th_b), max(th_a, th_b)
    b1 = math.asin(c)
    for b in (b1, math.pi - b1):
        if b + 2.0 * math.pi * math.ceil((lo - b) / (2.0 * math.pi)) <= hi:
            return best
    d1 = u - A * math.sin(lo)
    d2 = u - A * math.sin(hi)
    return math.sqrt(min(d1 * d1, d2 * d2) + v * v)


@njit(cache=True, error_model="numpy", inline="always")
def _path_dist(I: np.ndarray, F: np.ndarray, px: float, py: float, r: float, W: float, planar: bool) -> float:
    """Distance from (px, py) (planar; else px against the path's x) to the path over
    s in [r - W, r + W], in closed form (eatrun.metrics.closest_point is the reference)."""
    kind = I[I_PATH]
    if kind == PATH_LINE:
        x0, y0, vx, vy = F[F_PATH], F[F_PATH + 1], F[F_PATH + 2], F[F_PATH + 3]
        if not planar:
            vy = 0.0
        v2 = vx * vx + vy * vy
        s = r
        if v2 > 0.0:
            s = ((px - x0) * vx + ((py - y0) * vy if planar else 0.0)) / v2
            s = min(max(s, r - W), r + W)
        dx = x0 + vx * s - px
        dy = (y0 + vy * s - py) if planar else 0.0
        return math.sqrt(dx * dx + dy * dy)
    if kind == PATH_SINE:
        A, w, x0, y0 = F[F_PATH], F[F_PATH + 1], F[F_PATH + 2], F[F_PATH + 3]
        if F[F_PATH + 4] == 0.0:
            return _sinusoid_dist(px - x0, (py - y0) if planar else 0.0, A, w, 0.0, r, W)
        if not planar:  # the path's x is the constant x0
            return abs(px - x0)
        return _sinusoid_dist(py - y0, px - x0, A, w, 0.0, r, W)
    cx, cy, R, w, phi0 = F[F_PATH], F[F_PATH + 1], F[F_PATH + 2], F[F_PATH + 3], F[F_PATH + 4]
    if not planar:  # x = cx + R cos(phi) = cx + R sin(phi + pi/2)
        return _sinusoid_dist(px - cx, 0.0, R, w, phi0 + 0.5 * math.pi, r, W)
    dx, dy = px - cx, py - cy
    rho = math.sqrt(dx * dx + dy * dy)
    best = abs(rho - R)
    if 2.0 * W * abs(w) >= 2.0 * math.pi:
        return best
    th_a, th_b = phi0 + w * (r - W), phi0 + w * (r + W)
    lo, hi = min(th_a, th_b), max(th_a, th_b)
    psi = math.atan2(dy, dx)
    if psi + 2.0 * math.pi * math.ceil((lo - psi) / (2.0 * math.pi)) <= hi:
        return best
    ax, ay = dx - R * math.cos(lo), dy - R * math.sin(lo)
    bx, by = dx - R * math.cos(hi), dy - R * math.sin(hi)
    return math.sqrt(min(ax * ax + ay * ay, bx * bx + by * by))


@njit(cache=True, error_model="numpy", _nrt=False)
def _fold_views(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, tol: float, e: float, k: int,
                planar: bool, M: np.ndarray) -> None:
    """Fold sample k's path error, schedule error, |r - t|, mission end and metrics.window
    statistics into M (definitions as eatrun.metrics; called by :func:`_sample` before it
    replaces the previous sample's error and time, which the trapezoids here read).

    A called function, not inlined: :func:`_sample` is inlined at three sites, and this code
    compiled once keeps the first compile short."""
    nq = I[I_NQ]
    r = y[nq]
    px = y[0]
    py = y[2] if planar else 0.0
    W = F[F_SEARCH] if not math.isnan(F[F_SEARCH]) else F[F_PATH_W]
    dp = _path_dist(I, F, px, py, r, W, planar)
    if k == 0:
        M[M_R0] = r
        M[M_T_START] = t
    rs = M[M_R0] + (t - M[M_T_START])
    kind = I[I_PATH]
    if kind == PATH_SINE:
        sn, _ = _sincos(F[F_PATH + 1] * rs)
        mv = F[F_PATH] * sn
        xs, ys = (F[F_PATH + 2] + mv, F[F_PATH + 3]) if F[F_PATH + 4] == 0.0 else (F[F_PATH + 2], F[F_PATH + 3] + mv)
    elif kind == PATH_CIRCLE:
        sn, cs = _sincos(F[F_PATH + 4] + F[F_PATH + 3] * rs)
        xs, ys = F[F_PATH] + F[F_PATH + 2] * cs, F[F_PATH + 1] + F[F_PATH + 2] * sn
    else:
        xs, ys = F[F_PATH] + F[F_PATH + 2] * rs, F[F_PATH + 1] + F[F_PATH + 3] * rs
    ex, ey = px - xs, (py - ys) if planar else 0.0
    ds = math.sqrt(ex * ex + ey * ey)
    rmt = abs(r - t)
    if k == 0:
        M[M_PATH_MAX], M[M_SCHED_MAX], M[M_MAX_RMT] = dp, ds, rmt
    else:
        h = t - M[M_T_END]
        p0, s0 = M[M_PATH_FINAL], M[M_SCHED_FINAL]
        M[M_PATH_IAE] += 0.5 * (p0 + dp) * h
        M[M_PATH_ISE] += 0.5 * (p0 * p0 + dp * dp) * h
        M[M_SCHED_IAE] += 0.5 * (s0 + ds) * h
        M[M_SCHED_ISE] += 0.5 * (s0 * s0 + ds * ds) * h
        M[M_PATH_MAX] = max(M[M_PATH_MAX], dp)
        M[M_SCHED_MAX] = max(M[M_SCHED_MAX], ds)
        M[M_MAX_RMT] = max(M[M_MAX_RMT], rmt)
    end = F[F_PATH_END]
    if math.isnan(M[M_T_COMPLETE]) and r >= end - 1e-9 * max(1.0, abs(end)):
        fx = px - F[F_END_X]
        fy = (py - F[F_END_Y]) if planar else 0.0
        if fx * fx + fy * fy <= tol * tol:
            M[M_T_COMPLETE] = t
    w0, w1 = F[F_WIN0], F[F_WIN1]
    if not math.isnan(w0):
        eps = 1e-9 * max(1.0, abs(w1))
        if t >= w0 - eps and t <= w1 + eps:
            if M[M_WIN_N] > 0.0:
                h = t - M[M_T_END]
                e0, p0, s0 = M[M_FINAL_ERR], M[M_PATH_FINAL], M[M_SCHED_FINAL]
                M[M_WIN_ISE_E] += 0.5 * (e0 * e0 + e * e) * h
                M[M_WIN_ISE_P] += 0.5 * (p0 * p0 + dp * dp) * h
                M[M_WIN_ISE_S] += 0.5 * (s0 * s0 + ds * ds) * h
                M[M_WIN_MAX_E] = max(M[M_WIN_MAX_E], e)
                M[M_WIN_MAX_P] = max(M[M_WIN_MAX_P], dp)
                M[M_WIN_MAX_S] = max(M[M_WIN_MAX_S], ds)
            else:
                M[M_WIN_T0] = t
                M[M_WIN_MAX_E], M[M_WIN_MAX_P], M[M_WIN_MAX_S] = e, dp, ds
            M[M_WIN_N] += 1.0
            M[M_WIN_TL] = t
    M[M_PATH_FINAL] = dp
    M[M_SCHED_FINAL] = ds


def view_metrics(m: np.ndarray, F: np.ndarray) -> dict[str, Any]:
    """The path, schedule, completion, settling and window metrics of one run from its row
    of the batch engine's metrics array ``m`` and its parameters ``F`` (names as
    :func:`eatrun.metrics.compute_metrics`; null values as NaN)."""
    n = int(m[M_N_SAMPLES])
    span = float(m[M_T_END] - m[M_T_START])

    def rms(ise: float, last: float, samples: int, span: float) -> float:
        if samples == 0:
            return math.nan
        if samples == 1:
            return abs(float(last))
        return math.sqrt(float(ise) / span) if span > 0 else math.nan

    def fin(x: float) -> float:
        x = float(x)
        return x if math.isfinite(x) else math.nan

    row: dict[str, Any] = {"settled": bool(m[M_SETTLED] == 1.0)}
    for prefix, iae, ise, mx, last in (("path", M_PATH_IAE, M_PATH_ISE, M_PATH_MAX, M_PATH_FINAL),
                                       ("schedule", M_SCHED_IAE, M_SCHED_ISE, M_SCHED_MAX, M_SCHED_FINAL)):
        row[f"{prefix}_iae"] = fin(m[iae]) if n else math.nan
        row[f"{prefix}_rms"] = rms(m[ise], m[last], n, span)
        row[f"{prefix}_max_error"] = fin(m[mx]) if n else math.nan
        row[f"{prefix}_final_error"] = fin(m[last]) if n else math.nan
    row["max_abs_r_minus_t"] = fin(m[M_MAX_RMT]) if n else math.nan
    row["time_to_complete"] = round(float(m[M_T_COMPLETE]), 12) if math.isfinite(m[M_T_COMPLETE]) else math.nan
    if not math.isnan(F[F_WIN0]):
        nw = int(m[M_WIN_N])
        wspan = float(m[M_WIN_TL] - m[M_WIN_T0])
        # a one-sample window's rms is that sample's value, its max error
        for prefix, ise, mx in (("", M_WIN_ISE_E, M_WIN_MAX_E), ("path_", M_WIN_ISE_P, M_WIN_MAX_P),
                                ("schedule_", M_WIN_ISE_S, M_WIN_MAX_S)):
            row[f"{prefix}window_rms"] = rms(m[ise], m[mx], nw, wspan)
            row[f"{prefix}window_max_error"] = fin(m[mx]) if nw else math.nan
    return row


@njit(cache=True, error_model="numpy", _nrt=False)
def _integrate(y: np.ndarray, yt: np.ndarray, dy: np.ndarray, acc: np.ndarray, X: np.ndarray,
               Y: np.ndarray, u: np.ndarray, a_pre: np.ndarray, a: np.ndarray, I: np.ndarray, F: np.ndarray,
               t0: float, dt: float, n_steps: int, sample_every: int, tol: float, M: np.ndarray,
               Ys: np.ndarray, keep: bool) -> None:
    """The fixed-step RK4 loop on caller-owned arrays (y is advanced in place): metrics into
    M, and with ``keep`` every ``sample_every``-th state into the columns of Ys as well (the
    number written is M[M_N_SAMPLES]).

    Each step starts with one evaluation at (t, y); it gives the sample's metrics, the
    failure checks and k1. The stages accumulate k1 + 2 k2 + 2 k3 + k4 in that order, so the
    result is the same to the bit as the textbook form (and as the C loop of
    ``benchmarks/bench_sweep.py``).

    Speed: compiled without numba's reference counting (``_nrt=False``: this function
    allocates nothing, and every array it touches is owned by the caller for the whole call).
    With reference counting, each inlined call of :func:`_eval` increments and decrements
    the count of each of its ten array arguments (atomic operations, and in
    :func:`run_batch` on counts shared by every thread), which cost four times the right-hand
    side itself.
    """
    n = y.shape[0]
    nq = I[I_NQ]
    n_act, n_in = I[I_NACT], I[I_NIN]
    pvtol = I[I_PLANT] == PLANT_PVTOL
    bound = F[F_BOUND]
    _init_metrics(M, pvtol)
    h2 = 0.5 * dt
    status, t_event, reason = 0, np.nan, 0
    nfev = 0
    for step in range(n_steps + 1):
        t = t0 + step * dt
        reason = _bad(y, bound)
        if reason != 0:
            status, t_event = 1, t
            break
        for i in range(n):
            yt[i] = y[i]
        # one call site of the (inlined) right-hand side for the four stages: the function stays
        # small, so numba compiles it in seconds
        for stage in range(4):
            ts = t if stage == 0 else (t + dt if stage == 3 else t + h2)
            V, _, sigma, singular = _eval_libm(ts, yt, I, F, X, Y, u, a_pre, a, dy)
            nfev += 1
            if stage == 0:
                if singular:
                    reason = REASON_SINGULAR
                    status, t_event = 1, t
                    break
                if step % sample_every == 0:
                    if keep:
                        k = int(M[M_N_SAMPLES])
                        for i in range(n):
                            Ys[i, k] = y[i]
                    _sample(t, y, X, Y, u, a_pre, a, V, sigma, tol, pvtol, nq, n_act, n_in, M, I, F)
                if step == n_steps:
                    break
            _rk4_stage(stage, dt, y, yt, dy, acc)
        if status != 0 or step == n_steps:
            break
        M[M_N_STEPS] += 1.0
    _finish(M, status, t_event, reason, nfev, F[F_HOLD])


@njit(cache=True, error_model="numpy", _nrt=False)
def _eval_call(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, X: np.ndarray, Y: np.ndarray,
               u: np.ndarray, a_pre: np.ndarray, a: np.ndarray, dy: np.ndarray) -> tuple[float, float, float, bool]:
    """:func:`_eval` as a called (not inlined) function without reference counting, for the DP5
    loop's two one-off evaluations (the first sample, the first-step probe): its stages and its
    samples each inline one copy, and every further inlined copy costs seconds of first compile."""
    return _eval_fast(t, y, I, F, X, Y, u, a_pre, a, dy)


@njit(cache=True, error_model="numpy", inline="always")
def _finish(M: np.ndarray, status: int, t_event: float, reason: int, nfev: int, hold: float) -> None:
    """The end of a run in M: status, event time, reason, calls; no convergence time for a
    failed run or one whose last sample is still above the tolerance; settled when the final
    stretch below the tolerance lasts at least ``hold`` s (metrics.hold_time)."""
    if status != 0 or M[M_LAST_ABOVE] == M[M_N_SAMPLES] - 1:
        M[M_CONV] = np.nan
    t_end = M[M_T_END]
    M[M_SETTLED] = 1.0 if (not math.isnan(M[M_CONV]) and t_end - M[M_CONV] >= hold - 1e-9 * max(1.0, abs(t_end))) \
        else 0.0
    M[M_STATUS] = status
    M[M_T_EVENT] = t_event
    M[M_REASON] = reason
    M[M_NFEV] = nfev


@njit(cache=True, error_model="numpy", inline="always")
def _init_metrics(M: np.ndarray, pvtol: bool) -> None:
    for j in range(N_M):
        M[j] = 0.0
    M[M_CONV] = np.nan
    M[M_T1PCT] = np.nan
    M[M_SIG_MIN] = np.inf
    M[M_SIG_MAX] = -np.inf
    M[M_MIN_Y] = np.inf if pvtol else np.nan
    M[M_MAX_TD] = -np.inf if pvtol else np.nan
    M[M_MIN_TD] = np.inf if pvtol else np.nan
    M[M_LAST_ABOVE] = -1.0
    M[M_T_COMPLETE] = np.nan


@njit(cache=True, error_model="numpy", inline="always")
def _rms(v: np.ndarray, n: int) -> float:
    s = 0.0
    for i in range(n):
        s += v[i] * v[i]
    return math.sqrt(s / n)


@njit(cache=True, error_model="numpy", _nrt=False, fastmath=DP5_FASTMATH)
def _integrate_dp5(y: np.ndarray, ynew: np.ndarray, yt: np.ndarray, dy: np.ndarray, K: np.ndarray, Q: np.ndarray,
                   X: np.ndarray, Y: np.ndarray, u: np.ndarray, a_pre: np.ndarray, a: np.ndarray, I: np.ndarray,
                   F: np.ndarray, t0: float, out_dt: float, n_out: int, tol: float, M: np.ndarray,
                   Ys: np.ndarray, keep: bool, P: np.ndarray) -> None:
    """Dormand-Prince 5(4) with error control on caller-owned arrays (y is advanced in place);
    samples at t0 + k out_dt, k = 0..n_out, from the dense output, each evaluated once for
    the metrics (and kept in Ys with ``keep``).

    Step control as scipy's RK45 (the same algorithm, so the same steps up to rounding):
    error norm rms(h K^T E / (atol + rtol max(|y|, |y_new|))), accept below 1, new step
    h min(10, 0.9 err^-1/5) (not growing right after a rejection), rejection h max(0.2, 0.9
    err^-1/5); first step from Hairer, Norsett & Wanner II.4 (as scipy's select_initial_step).
    A step below 10 ulp of t ends the run (REASON_STEP_SMALL), as do F[F_MAXSTEPS] steps
    (REASON_MAX_STEPS). A non-finite error estimate counts as a rejection, so a step that
    overflows is retried shorter rather than accepted.

    The samples' evaluations do not enter the integration: they give the metrics, and the
    failure checks (non-finite, beyond the bound, singular) at the resolution of the output
    grid, as :func:`eatrun.simulate.simulate` samples them.
    """
    n = y.shape[0]
    nq = I[I_NQ]
    n_act, n_in = I[I_NACT], I[I_NIN]
    pvtol = I[I_PLANT] == PLANT_PVTOL
    bound = F[F_BOUND]
    rtol, atol, hmax = F[F_RTOL], F[F_ATOL], F[F_HMAX]
    max_steps = F[F_MAXSTEPS]
    _init_metrics(M, pvtol)
    status, t_event, reason = 0, np.nan, 0
    nfev, n_acc, n_rej = 0, 0, 0
    t_end = t0 + n_out * out_dt
    t = t0
    # sample 0 and f(t0, y0)
    reason = _bad(y, bound)
    if reason == 0:
        V, _, sigma, singular = _eval_call(t, y, I, F, X, Y, u, a_pre, a, dy)
        nfev += 1
        if singular:
            reason = REASON_SINGULAR
        else:
            if keep:
                for i in range(n):
                    Ys[i, 0] = y[i]
            _sample(t, y, X, Y, u, a_pre, a, V, sigma, tol, pvtol, nq, n_act, n_in, M, I, F)
    if reason != 0:
        status, t_event = 1, t
    k_next = 1
    if status == 0 and n_out > 0:
        for i in range(n):
            K[0, i] = dy[i]
        # initial step (Hairer, Norsett & Wanner II.4)
        for i in range(n):
            sc = atol + abs(y[i]) * rtol
            yt[i] = y[i] / sc
            ynew[i] = K[0, i] / sc
        d0, d1 = _rms(yt, n), _rms(ynew, n)
        h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        h0 = min(h0, t_end - t0)
        for i in range(n):
            yt[i] = y[i] + h0 * K[0, i]
        _eval_call(t0 + h0, yt, I, F, X, Y, u, a_pre, a, dy)
        nfev += 1
        for i in range(n):
            ynew[i] = (dy[i] - K[0, i]) / (atol + abs(y[i]) * rtol)
        d2 = _rms(ynew, n) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** 0.2
        h_abs = min(100.0 * h0, h1, t_end - t0, hmax)
        while status == 0:
            min_step = 10.0 * (np.nextafter(t, np.inf) - t)
            if h_abs > hmax:
                h_abs = hmax
            elif h_abs < min_step:
                h_abs = min_step
            rejected = False
            accepted = False
            while not accepted:
                if h_abs < min_step:
                    reason = REASON_STEP_SMALL
                    break
                if n_acc + n_rej >= max_steps:
                    reason = REASON_MAX_STEPS
                    break
                t_new = t + h_abs
                if t_new > t_end:
                    t_new = t_end
                h = t_new - t
                h_abs = abs(h)
                # stages 2-7 through one call site of the inlined right-hand side (one copy keeps
                # numba's compile short); the coefficients are written out as compile-time constants
                for s in range(1, 7):
                    if s == 1:
                        for i in range(n):
                            yt[i] = y[i] + h * (0.2 * K[0, i])
                        ts = t + 0.2 * h
                    elif s == 2:
                        for i in range(n):
                            yt[i] = y[i] + h * (3 / 40 * K[0, i] + 9 / 40 * K[1, i])
                        ts = t + 0.3 * h
                    elif s == 3:
                        for i in range(n):
                            yt[i] = y[i] + h * (44 / 45 * K[0, i] - 56 / 15 * K[1, i] + 32 / 9 * K[2, i])
                        ts = t + 0.8 * h
                    elif s == 4:
                        for i in range(n):
                            yt[i] = y[i] + h * (19372 / 6561 * K[0, i] - 25360 / 2187 * K[1, i]
                                                + 64448 / 6561 * K[2, i] - 212 / 729 * K[3, i])
                        ts = t + 8 / 9 * h
                    elif s == 5:
                        for i in range(n):
                            yt[i] = y[i] + h * (9017 / 3168 * K[0, i] - 355 / 33 * K[1, i] + 46732 / 5247 * K[2, i]
                                                + 49 / 176 * K[3, i] - 5103 / 18656 * K[4, i])
                        ts = t + h
                    else:  # the 5th-order solution; its derivative is the FSAL stage
                        for i in range(n):
                            yt[i] = y[i] + h * (35 / 384 * K[0, i] + 500 / 1113 * K[2, i] + 125 / 192 * K[3, i]
                                                - 2187 / 6784 * K[4, i] + 11 / 84 * K[5, i])
                            ynew[i] = yt[i]
                        ts = t + h
                    _eval_fast(ts, yt, I, F, X, Y, u, a_pre, a, dy)
                    for i in range(n):
                        K[s, i] = dy[i]
                nfev += 6
                err = 0.0
                for i in range(n):
                    e_i = (-71 / 57600 * K[0, i] + 71 / 16695 * K[2, i] - 71 / 1920 * K[3, i]
                           + 17253 / 339200 * K[4, i] - 22 / 525 * K[5, i] + 1 / 40 * dy[i])
                    r = e_i * h / (atol + max(abs(y[i]), abs(ynew[i])) * rtol)
                    err += r * r
                err = math.sqrt(err / n)
                if err < 1.0:
                    if err == 0.0:
                        factor = DP_MAX_FACTOR
                    else:
                        factor = min(DP_MAX_FACTOR, DP_SAFETY * err ** -0.2)
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs *= factor
                    accepted = True
                    n_acc += 1
                else:
                    if math.isfinite(err):
                        h_abs *= max(DP_MIN_FACTOR, DP_SAFETY * err ** -0.2)
                    else:
                        h_abs *= DP_MIN_FACTOR
                    rejected = True
                    n_rej += 1
            if not accepted:
                status, t_event = 1, t
                break
            # samples in (t, t_new] from the dense output y + h Q [x, x^2, x^3, x^4], Q = K^T P
            have_q = False
            while k_next <= n_out:
                tk = t0 + k_next * out_dt
                if k_next == n_out:  # the last sample is the end of the last step
                    if t_new < t_end:
                        break
                    tk = t_end
                    for i in range(n):
                        yt[i] = ynew[i]
                else:
                    if tk > t_new:
                        break
                    if not have_q:
                        for i in range(n):
                            q0 = q1 = q2 = q3 = 0.0
                            for j in range(7):
                                kj = K[j, i]
                                q0 += kj * P[j, 0]
                                q1 += kj * P[j, 1]
                                q2 += kj * P[j, 2]
                                q3 += kj * P[j, 3]
                            Q[i, 0], Q[i, 1], Q[i, 2], Q[i, 3] = q0, q1, q2, q3
                        have_q = True
                    x = (tk - t) / h
                    for i in range(n):
                        yt[i] = y[i] + h * x * (Q[i, 0] + x * (Q[i, 1] + x * (Q[i, 2] + x * Q[i, 3])))
                reason = _bad(yt, bound)
                if reason != 0:
                    status, t_event = 1, tk
                    break
                V, _, sigma, singular = _eval_fast(tk, yt, I, F, X, Y, u, a_pre, a, dy)
                nfev += 1
                if singular:
                    reason = REASON_SINGULAR
                    status, t_event = 1, tk
                    break
                if keep:
                    for i in range(n):
                        Ys[i, k_next] = yt[i]
                _sample(tk, yt, X, Y, u, a_pre, a, V, sigma, tol, pvtol, nq, n_act, n_in, M, I, F)
                k_next += 1
            if status != 0:
                break
            t = t_new
            for i in range(n):
                y[i] = ynew[i]
                K[0, i] = K[6, i]
            if t >= t_end:
                break
    _finish(M, status, t_event, reason, nfev, F[F_HOLD])
    M[M_N_STEPS] = n_acc
    M[M_N_REJECTED] = n_rej


@njit(cache=True, error_model="numpy", inline="always")
def _rk4_stage(stage: int, dt: float, y: np.ndarray, yt: np.ndarray, dy: np.ndarray, acc: np.ndarray) -> None:
    """After stage ``stage`` (0-3) of a classical RK4 step with dy = k_(stage+1): accumulate
    k1 + 2 k2 + 2 k3 + k4 in ``acc`` and set ``yt`` to the next stage's state, or (stage 3)
    advance ``y`` by dt / 6 acc."""
    n = y.shape[0]
    if stage == 0:
        h = 0.5 * dt
        for i in range(n):
            acc[i] = dy[i]
            yt[i] = y[i] + h * dy[i]
    elif stage == 1:
        h = 0.5 * dt
        for i in range(n):
            acc[i] = acc[i] + 2.0 * dy[i]
            yt[i] = y[i] + h * dy[i]
    elif stage == 2:
        for i in range(n):
            acc[i] = acc[i] + 2.0 * dy[i]
            yt[i] = y[i] + dt * dy[i]
    else:
        for i in range(n):
            y[i] = y[i] + dt / 6.0 * (acc[i] + dy[i])


@njit(cache=True, parallel=True, nogil=True, error_model="numpy")
def run_batch(Y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int,
              sample_every: int, tol: np.ndarray, M: np.ndarray, Yout: np.ndarray, scheme: int) -> None:
    """:func:`run_one` for every row of Y0 / F / tol, in parallel threads over runs.

    Releases the GIL (``nogil``): :mod:`eatrun.sweep` calls it from a worker thread while its
    main thread builds the next block and saves the rows of the last one. Call it from one
    thread at a time (numba's default threading layer is not re-entrant)."""
    for k in prange(Y0.shape[0]):
        run_one(Y0[k], I, F[k], t0, dt, n_steps, sample_every, tol[k], M[k], Yout[k], scheme)


@njit(cache=True, error_model="numpy")
def run_one_samples(y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int,
                    sample_every: int, Ys: np.ndarray, scheme: int) -> int:
    """:func:`run_one` keeping every sample's state in Ys (n_y, n_samples); returns the number
    of samples written (fewer if the run failed)."""
    M, Yout = np.empty(N_M), np.empty(y0.shape[0])
    keep = n_steps >= 0  # True, as a run-time value (see run_one): one compiled _run serves both
    _run(y0, I, F, t0, dt, n_steps, sample_every, math.inf, M, Yout, scheme, Ys, keep)
    return int(M[M_N_SAMPLES])


def warm_up() -> bool:
    """Load (or compile, the first time on a machine) every kernel in this process.

    Returns True when the kernels are available. Takes about 1 s with a warm on-disk cache.
    """
    global WARM
    if not HAVE_NUMBA:
        return False
    from .build import build_loop, initial_state
    from .scenario import load_scenario_text

    for text in ("name: w\nplant: {type: pvtol}\n", "name: w\nplant: {type: integrator}\n"):
        s = load_scenario_text(text, "<warm-up>", []).scenario
        loop = build_loop(s)
        spec = kernel_spec(loop, 1e6)
        if spec is None:
            continue
        y0 = initial_state(s, loop)
        rhs(0.0, y0, spec.I, spec.F, np.array([math.inf]))
        M, Yout = np.zeros((1, N_M)), np.zeros((1, spec.n_y))
        for scheme in SCHEMES.values():
            run_batch(y0[None, :], spec.I, spec.F[None, :], 0.0, 1e-3, 2, 1, np.array([0.05]), M, Yout, scheme)
            run_one_samples(y0, spec.I, spec.F, 0.0, 1e-3, 2, 1, np.zeros((spec.n_y, 3)), scheme)
    WARM = True
    return True
