"""The path error, schedule error, mission end, settling and window metrics of the batch
engine, folded in at each output sample (definitions as :mod:`eatrun.analysis.metrics`,
which is the reference: its closest point is a grid search with Newton refinement, this one
the closed forms of the covered paths).

Line: the clamped projection. Sine: the distance to the segment it flies back and forth when
the search window holds a period (the default, half a period each way), else the roots or
turning points inside the window, else its ends. Circle: |rho - R| when the window holds a
lap (the default) or the closest angle lies in it, else its ends. No transcendental call on
the default windows; the schedule position costs one sine and cosine per sample.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from eatrun.engine.compiled.columns import (
    M_FINAL_ERR,
    M_MAX_RMT,
    M_N_SAMPLES,
    M_PATH_FINAL,
    M_PATH_IAE,
    M_PATH_ISE,
    M_PATH_MAX,
    M_R0,
    M_SCHED_FINAL,
    M_SCHED_IAE,
    M_SCHED_ISE,
    M_SCHED_MAX,
    M_SETTLED,
    M_T_COMPLETE,
    M_T_END,
    M_T_START,
    M_WIN_ISE_E,
    M_WIN_ISE_P,
    M_WIN_ISE_S,
    M_WIN_MAX_E,
    M_WIN_MAX_P,
    M_WIN_MAX_S,
    M_WIN_N,
    M_WIN_T0,
    M_WIN_TL,
)
from eatrun.engine.compiled.jit import njit
from eatrun.engine.compiled.loop import _sincos
from eatrun.engine.compiled.spec import (
    F_END_X,
    F_END_Y,
    F_PATH,
    F_PATH_END,
    F_PATH_W,
    F_SEARCH,
    F_WIN0,
    F_WIN1,
    I_NQ,
    I_PATH,
    PATH_LINE,
    PATH_CIRCLE,
    PATH_SINE,
)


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
    s in [r - W, r + W], in closed form (eatrun.analysis.metrics.closest_point is the reference)."""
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
    statistics into M (definitions as eatrun.analysis.metrics; called by :func:`_sample` before it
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
    :func:`eatrun.analysis.metrics.compute_metrics`; null values as NaN)."""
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
