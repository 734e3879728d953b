"""The state history a transport delay reads, inside the compiled DP5 integrator.

:class:`eatrun.model.system.StateHistory` is the scipy engine's: the dense output of every
accepted step, read at t - tau, with the initial state before the run's start. This is the same
rule on a flat array ``H`` the integrator owns (no allocation in the loop): a ring of the last
``cap`` accepted steps, each stored as its start time, its length h, its initial state and the
coefficients Q of its dense output y(t_s + x h) = y_s + h x (Q0 + x (Q1 + x (Q2 + x Q3))) (the
DP5 integrator's own, as scipy's ``RkDenseOutput``).

Layout of H: a header (``HH_*``), the initial state y0 (n values), a scratch state (n values:
where :func:`history_at` writes y(t)), then ``cap`` entries of ``2 + 5 n`` values
(t_s, h, y_s[n], Q[n x 4] row by row). A loop without a delay gets ``cap = 0``.

A step is at most the shortest delay (``F_HMAX``), so every stage of a step reads only
accepted steps. The ring keeps ``cap`` steps (:func:`capacity`: sized for an average step of
:data:`MIN_MEAN_STEP` over the longest delay); a read older than the ring sets ``HH_FAIL``
and the integrator ends the run with ``REASON_HISTORY`` at that time.
"""

from __future__ import annotations

import math

import numpy as np

from eatrun.engine.compiled.jit import njit

HH_CAP, HH_COUNT, HH_T0, HH_FAIL, HH_N = range(5)
"""Header of H: ring capacity (steps; 0: no delay), steps pushed so far, the run's start time,
1 once a read needed a step the ring no longer holds (else 0), n_y."""
N_HH = 5

MIN_MEAN_STEP = 1e-4
"""s: the ring holds the steps of the longest delay at this average step (DP5 at the default
tolerances takes 1-5 ms steps on the shipped loops)."""
MIN_CAP, MAX_CAP = 64, 65_536
"""Steps the ring holds beyond the longest delay's at MIN_MEAN_STEP, and at most."""


def capacity(max_tau: float) -> int:
    """Ring capacity (steps) for a longest delay of ``max_tau`` s (0: no delay)."""
    if not max_tau > 0.0:
        return 0
    return int(min(MAX_CAP, math.ceil(max_tau / MIN_MEAN_STEP) + MIN_CAP))


@njit(cache=True, error_model="numpy")
def size(n: int, cap: int) -> int:
    """Length of H for n_y = n states and ``cap`` entries."""
    return N_HH + 2 * n + cap * (2 + 5 * n)


@njit(cache=True, error_model="numpy", inline="always")
def dense_value(y_s: float, h: float, x: float, q0: float, q1: float, q2: float, q3: float) -> float:
    """A DP5 step's dense output at t_s + x h: y_s + h x (q0 + x (q1 + x (q2 + x q3))), one
    state (the integrator's samples and this history both read it)."""
    return y_s + h * x * (q0 + x * (q1 + x * (q2 + x * q3)))


@njit(cache=True, error_model="numpy")
def history_reset(H: np.ndarray, t0: float, y0: np.ndarray) -> None:
    """Empty the ring; the pre-history is y0 (constant before t0)."""
    n = y0.shape[0]
    H[HH_COUNT] = 0.0
    H[HH_T0] = t0
    H[HH_FAIL] = 0.0
    H[HH_N] = n
    for i in range(n):
        H[N_HH + i] = y0[i]


@njit(cache=True, error_model="numpy")
def history_push(H: np.ndarray, t: float, h: float, y: np.ndarray, Q: np.ndarray) -> None:
    """Append the accepted step [t, t + h] from state y with dense-output coefficients Q (n x 4)."""
    cap = int(H[HH_CAP])
    if cap == 0:
        return
    n = y.shape[0]
    cnt = int(H[HH_COUNT])
    e = N_HH + 2 * n + (cnt % cap) * (2 + 5 * n)
    H[e] = t
    H[e + 1] = h
    for i in range(n):
        H[e + 2 + i] = y[i]
    q = e + 2 + n
    for i in range(n):
        for j in range(4):
            H[q + 4 * i + j] = Q[i, j]
    H[HH_COUNT] = cnt + 1


@njit(cache=True, error_model="numpy", inline="always")
def history_at(H: np.ndarray, t: float) -> int:
    """Write y(t) into H's scratch state and return where it starts: y0 for t <= t0 or before
    the first step; else the dense output of the last step that starts at or before t (the
    first step for an earlier t), as :class:`eatrun.model.system.StateHistory`."""
    n = int(H[HH_N])
    o_y0, o_s = N_HH, N_HH + n
    cnt = int(H[HH_COUNT])
    if t <= H[HH_T0] or cnt == 0:
        for i in range(n):
            H[o_s + i] = H[o_y0 + i]
        return o_s
    cap = int(H[HH_CAP])
    stride = 2 + 5 * n
    first = N_HH + 2 * n
    lo = cnt - cap if cnt > cap else 0  # oldest step still in the ring (logical index)
    # last logical index j in [lo, cnt) whose step starts at or before t (bisection)
    a, b = lo, cnt  # invariant: start(a) <= t (or a == lo), start(b) > t (or b == cnt)
    if H[first + (lo % cap) * stride] > t:
        if lo > 0:
            H[HH_FAIL] = 1.0  # the step t lies in has left the ring
        b = lo + 1
    while b - a > 1:
        m = (a + b) // 2
        if H[first + (m % cap) * stride] <= t:
            a = m
        else:
            b = m
    e = first + (a % cap) * stride
    ts, h = H[e], H[e + 1]
    x = (t - ts) / h
    q = e + 2 + n
    for i in range(n):
        k = q + 4 * i
        H[o_s + i] = dense_value(H[e + 2 + i], h, x, H[k], H[k + 1], H[k + 2], H[k + 3])
    return o_s


__all__ = ["HH_CAP", "HH_COUNT", "HH_FAIL", "HH_N", "HH_T0", "N_HH", "MIN_MEAN_STEP", "capacity", "size",
           "dense_value", "history_reset", "history_push", "history_at"]
