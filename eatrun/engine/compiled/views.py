"""The path error, schedule error, mission end, settling and window metrics of the batch
engine, folded in at each output sample (definitions as :mod:`eatrun.analysis.metrics`,
which is the reference). The distance to the path comes from the loop's ``vw``: the path's
closed-form ``distance_kernel`` (line, sine, circle, arc, corner: see
:mod:`eatrun.model.paths.analytic`) or a grid search with Newton refinement
(:mod:`eatrun.engine.compiled.generate`).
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
from eatrun.engine.compiled.generate import (
    F_END_X,
    F_END_Y,
    F_END_Z,
    F_PATH_END,
    F_PATH_W,
    F_SEARCH,
    F_WIN0,
    F_WIN1,
    I_PX,
    I_PY,
    I_PZ,
    I_R,
)
from eatrun.engine.compiled.jit import njit


@njit(cache=True, error_model="numpy", _nrt=False, fastmath=False)  # strict, as _sample (see there)
def _fold_views(t: float, y: np.ndarray, I: np.ndarray, F: np.ndarray, tol: float, e: float, k: int,
                M: np.ndarray, vw: object) -> None:
    """Fold sample k's path error, schedule error, |r - t|, mission end and metrics.window
    statistics into M (definitions as eatrun.analysis.metrics; called by :func:`_sample` before it
    replaces the previous sample's error and time, which the trapezoids here read).

    The loop's ``vw`` gives the distance to the path over the search window and the schedule
    reference p_des(r0 + t - t_start). A called function, not inlined (the first compile stays short)."""
    r = y[I[I_R]]
    planar = I[I_PY] >= 0
    spatial = I[I_PZ] >= 0
    px = y[I[I_PX]]
    py = y[I[I_PY]] if planar else 0.0
    pz = y[I[I_PZ]] if spatial else 0.0
    W = F[F_SEARCH] if not math.isnan(F[F_SEARCH]) else F[F_PATH_W]
    if k == 0:
        M[M_R0] = r
        M[M_T_START] = t
    rs = M[M_R0] + (t - M[M_T_START])
    dp, xs, ys, zs = vw(F, px, py, pz, r, W, rs)
    ex, ey, ez = px - xs, (py - ys) if planar else 0.0, (pz - zs) if spatial else 0.0
    ds = math.sqrt(ex * ex + ey * ey + ez * ez)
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
        fz = (pz - F[F_END_Z]) if spatial else 0.0
        if fx * fx + fy * fy + fz * fz <= tol * tol:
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
