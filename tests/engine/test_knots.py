"""The DP5 steps end on the knots of the loop's sampled profiles (sensor noise, random wind:
linear between samples), where the slope of the right-hand side jumps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import PVTOL, scenario

from eatrun.engine import compiled as C
from eatrun.engine.compiled.generate import F_KNOT_T0, N_HEAD
from eatrun.engine.compiled.integrate import _next_knot
from eatrun.scenario.build import build_loop, initial_state

pytestmark = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")


def _grids(*grids: tuple[float, float]) -> np.ndarray:
    F = np.zeros(N_HEAD)
    for j, (t0, dt) in enumerate(grids):
        F[F_KNOT_T0 + 2 * j], F[F_KNOT_T0 + 2 * j + 1] = t0, dt
    return F


@pytest.mark.parametrize("grids, t, knot", [
    ((), 0.3, math.inf),
    (((0.0, 0.01),), 0.0, 0.01),
    (((0.0, 0.01),), 0.015, 0.02),
    (((0.0, 0.01),), 0.02, 0.03),  # on a knot: the next one
    (((0.0, 0.01),), 0.03 - 1e-18, 0.04),  # on a knot up to rounding (0.03 is not a binary number)
    (((0.5, 0.25),), 0.1, 0.5),  # before the grid: its first sample
    (((0.0, 0.01), (0.0, 0.003)), 0.0085, 0.009),  # the nearer of two grids
    (((0.0, 0.01), (0.0, 0.003)), 0.0095, 0.01),
])
def test_next_knot(grids: tuple[tuple[float, float], ...], t: float, knot: float) -> None:
    got = _next_knot.py_func(t, _grids(*grids))
    assert got > t and (got == knot if math.isinf(knot) else abs(got - knot) < 1e-15)


def test_the_spec_names_the_profile_grids() -> None:
    s = scenario(PVTOL, "perturbations.sensor_noise={std: {x: 0.01}, sample_time: 0.002}",
                 "perturbations.wind={random_std: [0.2, 0.2], sample_time: 0.01}", "seed=3").scenario
    F = C.kernel_spec(build_loop(s), 1e6, duration=7.5).F
    assert list(F[F_KNOT_T0:F_KNOT_T0 + 4]) == [0.0, 0.002, 0.0, 0.01]
    # a grid whose knots alone would take over half of max_steps is left out (free steps there)
    F = C.kernel_spec(build_loop(s), 1e6, duration=7.5, max_steps=6000).F
    assert list(F[F_KNOT_T0:F_KNOT_T0 + 4]) == [0.0, 0.01, 0.0, 0.0]
    assert not C.kernel_spec(build_loop(scenario(PVTOL).scenario), 1e6).F[F_KNOT_T0:F_KNOT_T0 + 4].any()


def test_a_noisy_loop_steps_onto_its_knots_and_keeps_its_accuracy() -> None:
    """Sensor noise on a 1 ms grid: the steps end on the knots, so few are rejected, where steps
    free to straddle a kink are rejected and shrunk onto it several times each (more rejected
    than accepted, 6.7x the evaluations); the samples are closer to a DOP853 run at rtol 1e-12
    (5.5e-8 m) than the free steps' (2.6e-7 m)."""
    from scipy.integrate import solve_ivp

    s = scenario(PVTOL, "tracking.method=ndeat", "simulation.duration=1",
                 "perturbations.sensor_noise={std: {x: 0.01, theta: 0.002}}", "seed=4").scenario
    loop = build_loop(s)
    spec = C.kernel_spec(loop, 1e6, duration=1.0)
    y0 = initial_state(s, loop)
    t = np.round(np.arange(1001) * 1e-3, 12)
    G = np.array([math.inf])
    ref = solve_ivp(lambda tt, y: C.rhs(spec, tt, y, spec.F, G), (0.0, 1.0), y0, method="DOP853", rtol=1e-12,
                    atol=1e-14, t_eval=t).y
    Ys, M, Yout = np.zeros((spec.n_y, t.size)), np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one_samples(spec, y0, spec.F, 0.0, 1e-3, 1000, 1, Ys, C.SCHEME_DP5)
    C.run_one(spec, y0, spec.F, 0.0, 1e-3, 1000, 1, 0.05, M, Yout, C.SCHEME_DP5)
    assert M[C.M_STATUS] == 0
    err = float(np.max(np.abs(Ys[[0, 2]] - ref[[0, 2]])))
    free = spec.F.copy()
    free[F_KNOT_T0:F_KNOT_T0 + 4] = 0.0  # the same run, its steps free to straddle the knots
    M_free, Ys_free = np.zeros(C.N_M), np.zeros_like(Ys)
    C.run_one(spec, y0, free, 0.0, 1e-3, 1000, 1, 0.05, M_free, Yout, C.SCHEME_DP5)
    C.run_one_samples(spec, y0, free, 0.0, 1e-3, 1000, 1, Ys_free, C.SCHEME_DP5)
    err_free = float(np.max(np.abs(Ys_free[[0, 2]] - ref[[0, 2]])))
    assert err < 1e-7 and err < 0.5 * err_free  # measured: 5.5e-8 against 2.6e-7 m
    assert M[C.M_N_STEPS] >= 1000 and M[C.M_N_REJECTED] < 0.1 * M[C.M_N_STEPS]
    assert M_free[C.M_N_REJECTED] > M_free[C.M_N_STEPS] and M_free[C.M_NFEV] > 2 * M[C.M_NFEV]
