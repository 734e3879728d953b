"""The compiled engine's state history for transport delays (eatrun.engine.compiled.history):
the rule of eatrun.model.system.StateHistory (y0 before the start, else the dense output of the
last step starting at or before t), exact on polynomial steps, and a ring that reports a read it
no longer holds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eatrun.engine import compiled as C
from eatrun.engine.compiled import history as Hm

pytestmark = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")


def _ring(n: int, cap: int, t0: float, y0: np.ndarray) -> np.ndarray:
    H = np.zeros(Hm.size(n, cap))
    H[Hm.HH_CAP] = cap
    Hm.history_reset(H, t0, y0)
    return H


def _read(H: np.ndarray, t: float) -> np.ndarray:
    o = Hm.history_at(H, t)
    n = int(H[Hm.HH_N])
    return H[o:o + n].copy()


def _quartic_step(c: np.ndarray, ts: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(y(ts), Q) of the step [ts, ts + h] of the polynomial sum_k c[i, k] t^k per state i:
    y(ts + x h) - y(ts) = h x (Q0 + x (Q1 + x (Q2 + x Q3))) with Q_j = d_(j+1) h^j, d the Taylor
    coefficients at ts."""
    n = c.shape[0]
    y = np.array([np.polyval(c[i, ::-1], ts) for i in range(n)])
    Q = np.zeros((n, 4))
    for i in range(n):
        p = np.polynomial.Polynomial(c[i])
        for j in range(4):
            Q[i, j] = p.deriv(j + 1)(ts) / math.factorial(j + 1) * h ** j
    return y, Q


def test_before_the_start_and_without_steps_the_history_is_the_initial_state() -> None:
    y0 = np.array([1.0, -2.0, 3.5])
    H = _ring(3, 64, 0.5, y0)
    for t in (-1.0, 0.5, 0.7):  # after the start but no step yet: y0 (constant pre-history)
        assert np.array_equal(_read(H, t), y0)
    y, Q = _quartic_step(np.ones((3, 5)), 0.5, 0.1)
    Hm.history_push(H, 0.5, 0.1, y, Q)
    assert np.array_equal(_read(H, 0.5), y0)  # t <= t0


def test_a_read_is_exact_on_polynomial_steps_to_rounding() -> None:
    rng = np.random.default_rng(3)
    c = rng.normal(size=(2, 5))  # two states, quartic in t: the dense output's degree
    starts = np.cumsum(np.r_[0.0, rng.uniform(0.001, 0.01, 40)])
    H = _ring(2, 64, 0.0, np.array([np.polyval(c[i, ::-1], 0.0) for i in range(2)]))
    for a, b in zip(starts[:-1], starts[1:]):
        y, Q = _quartic_step(c, a, b - a)
        Hm.history_push(H, a, b - a, y, Q)
    for t in rng.uniform(1e-6, starts[-1], 200):
        exact = np.array([np.polyval(c[i, ::-1], t) for i in range(2)])
        assert np.allclose(_read(H, t), exact, rtol=1e-12, atol=1e-12)
    assert H[Hm.HH_FAIL] == 0.0


def test_the_step_read_is_the_last_one_starting_at_or_before_t() -> None:
    H = _ring(1, 64, 0.0, np.array([-1.0]))
    for k in range(5):  # step k reads 10 k + (t - t_k) / h: the value names the step
        Hm.history_push(H, 0.125 * k, 0.125, np.array([10.0 * k]), np.array([[1.0 / 0.125, 0.0, 0.0, 0.0]]))
    assert _read(H, 0.3125)[0] == 20.5  # inside step 2
    assert _read(H, 0.375)[0] == 30.0  # at step 3's start: step 3 (bisect_right - 1)
    assert _read(H, 0.6875)[0] == 41.5  # past the last step: its dense output goes on


def test_a_read_older_than_the_ring_is_reported() -> None:
    H = _ring(1, 64, 0.0, np.array([0.0]))
    for k in range(100):
        Hm.history_push(H, 0.01 * k, 0.01, np.array([float(k)]), np.zeros((1, 4)))
    assert _read(H, 0.505)[0] == 50.0 and H[Hm.HH_FAIL] == 0.0  # step 50 is still held (36..99)
    assert H[Hm.HH_FAIL] == 0.0
    _read(H, 0.105)  # step 10 was overwritten
    assert H[Hm.HH_FAIL] == 1.0


def test_capacity_covers_the_longest_delay_at_the_smallest_mean_step() -> None:
    assert Hm.capacity(0.0) == 0
    assert Hm.capacity(0.02) == math.ceil(0.02 / Hm.MIN_MEAN_STEP) + Hm.MIN_CAP
    assert Hm.capacity(1e-6) == Hm.MIN_CAP + 1
    assert Hm.capacity(1e3) == Hm.MAX_CAP
