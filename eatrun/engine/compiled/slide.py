"""The DP5 integrator's hold of r at a velocity jump of the path, and its (re)start.

A rate law can trap r where the reference velocity jumps (the corner path: sigma > 0 just before
r, < 0 just after). The Filippov solution then slides with sigma = 0; the scipy engine holds r
(:func:`eatrun.engine.simulate._run_stepped`) and so does the DP5 loop of
:mod:`eatrun.engine.compiled.integrate` with these functions, restarting the integration at each
hold and release as a new scipy solver would (:func:`_restart`, :func:`_first_step`).
"""

from __future__ import annotations

import math

import numpy as np

from eatrun.engine.compiled.generate import S_SIGMA
from eatrun.engine.compiled.jit import njit

STALL_STEP, MAX_HOLDS, RELEASE_MARGIN, SIGMA_PROBE = 1e-9, 1000, 1e-3, 1e-6
"""The scipy engine's rule for r trapped at a velocity jump of the path
(:func:`eatrun.engine.simulate._run_stepped`, whose constants these are): a step shorter than
STALL_STEP x max(1, |t|), or a step that cannot be made, where sigma is > 0 at r - SIGMA_PROBE and
< 0 at r + SIGMA_PROBE, holds r (at most MAX_HOLDS times per run); a held r moves again once
sigma at r + SIGMA_PROBE exceeds RELEASE_MARGIN (or sigma at r - SIGMA_PROBE falls below minus it)."""
DP5_STALL_STEP = 1e-6
"""DP5 at a trap does not collapse below STALL_STEP as LSODA does: it chatters with steps of about
5e-8 s (quadrotor_corner, NDEAT, 1.5 m/s: 31,060 accepted and 68,940 rejected steps in 1.6 ms, to
the step budget). So an accepted step below DP5_STALL_STEP x max(1, |t|) (normal steps here are
1e-4-1e-2 s) triggers the trap test; it holds r only where sigma changes sign across r."""


@njit(cache=True, error_model="numpy")
def _sigma_around(ev: object, t: float, y: np.ndarray, yt: np.ndarray, F: np.ndarray, dy: np.ndarray,
                  s: np.ndarray, H: np.ndarray, ir: int, n: int) -> tuple[float, float]:
    """sigma with r moved to r - SIGMA_PROBE and to r + SIGMA_PROBE (NaN where undefined)."""
    for i in range(n):
        yt[i] = y[i]
    yt[ir] = y[ir] - SIGMA_PROBE
    ev(t, yt, F, dy, s, H)
    lo = s[S_SIGMA]
    yt[ir] = y[ir] + SIGMA_PROBE
    ev(t, yt, F, dy, s, H)
    return lo, s[S_SIGMA]


@njit(cache=True, error_model="numpy")
def _trapped(ev: object, t: float, y: np.ndarray, yt: np.ndarray, F: np.ndarray, dy: np.ndarray,
             s: np.ndarray, H: np.ndarray, ir: int, n: int) -> bool:
    lo, hi = _sigma_around(ev, t, y, yt, F, dy, s, H, ir, n)
    return lo > 0.0 > hi


@njit(cache=True, error_model="numpy")
def _released(ev: object, t: float, y: np.ndarray, yt: np.ndarray, F: np.ndarray, dy: np.ndarray,
              s: np.ndarray, H: np.ndarray, ir: int, n: int) -> bool:
    lo, hi = _sigma_around(ev, t, y, yt, F, dy, s, H, ir, n)
    return not (math.isfinite(lo) and math.isfinite(hi)) or hi > RELEASE_MARGIN or lo < -RELEASE_MARGIN


@njit(cache=True, error_model="numpy")
def _first_step(ev: object, t: float, t_end: float, y: np.ndarray, yt: np.ndarray, ynew: np.ndarray,
                dy: np.ndarray, K: np.ndarray, s: np.ndarray, F: np.ndarray, H: np.ndarray, rtol: float,
                atol: float, hmax: float, held: bool, ir: int) -> float:
    """The first step from (t, y) with f(t, y) in K[0] (Hairer, Norsett & Wanner II.4, as
    scipy's select_initial_step; one evaluation; r' = 0 with ``held``)."""
    n = y.shape[0]
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        yt[i] = y[i] / sc
        ynew[i] = K[0, i] / sc
    d0, d1 = _rms(yt, n), _rms(ynew, n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_end - t)
    for i in range(n):
        yt[i] = y[i] + h0 * K[0, i]
    ev(t + h0, yt, F, dy, s, H)
    if held:
        dy[ir] = 0.0
    for i in range(n):
        ynew[i] = (dy[i] - K[0, i]) / (atol + abs(y[i]) * rtol)
    d2 = _rms(ynew, n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, t_end - t, hmax)


@njit(cache=True, error_model="numpy")
def _restart(ev: object, t: float, t_end: float, y: np.ndarray, yt: np.ndarray, ynew: np.ndarray,
             dy: np.ndarray, K: np.ndarray, s: np.ndarray, F: np.ndarray, H: np.ndarray, rtol: float,
             atol: float, hmax: float, held: bool, ir: int) -> tuple[int, float]:
    """Start the integration again at (t, y) (r held or not), as the scipy engine starts a new
    solver: K[0] = f(t, y); returns the evaluations made and the first step (s)."""
    n = y.shape[0]
    ev(t, y, F, dy, s, H)
    if held:
        dy[ir] = 0.0
    for i in range(n):
        K[0, i] = dy[i]
    return 2, _first_step(ev, t, t_end, y, yt, ynew, dy, K, s, F, H, rtol, atol, hmax, held, ir)


@njit(cache=True, error_model="numpy")
def _rms(v: np.ndarray, n: int) -> float:
    s = 0.0
    for i in range(n):
        s += v[i] * v[i]
    return math.sqrt(s / n)
