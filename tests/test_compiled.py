"""The compiled kernels (eatrun.compiled) against the reference Python models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import INTEGRATOR, PVTOL, scenario, simulate

from eatrun import compiled as C
from eatrun.build import build_loop, initial_state
from eatrun.metrics import compute_metrics
from eatrun.simulate import SimulationResult

pytestmark = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")

COVERED = [
    (PVTOL, ("tracking.method=tt",)),
    (PVTOL, ("tracking.method=ndeat", "perturbations.delta=0.2")),
    (PVTOL, ("tracking.method=sdeat", "perturbations.saturation.anti_windup=true")),
    (PVTOL, ("tracking.method=sdeat", "path.type=circle", "initial.mode=hover", "initial.error.x=1.5")),
    (PVTOL, ("tracking.method=ndeat", "path.type=line", "path.velocity=[1.0, 0.5]",
             "perturbations.delta={T_d: 0.1}")),
    (PVTOL, ("path.type=sine", "path.axis=y", "path.offset=[0.5, -0.2]")),
    (INTEGRATOR, ("tracking.method=ndeat", "perturbations.delta=0.2")),
    (INTEGRATOR, ("tracking.method=sdeat", "path.type=sine")),
]


def _loop(text: str, *overrides: str):  # type: ignore[no-untyped-def]
    s = scenario(text, *overrides).scenario
    loop = build_loop(s)
    return s, loop, C.kernel_spec(loop, s.simulation.divergence_bound)


@pytest.mark.parametrize("text, overrides", COVERED)
def test_compiled_rhs_equals_the_python_rhs(text: str, overrides: tuple[str, ...]) -> None:
    s, loop, spec = _loop(text, *overrides)
    assert spec is not None
    rng = np.random.default_rng(5)
    y0 = initial_state(s, loop)
    G = np.array([math.inf])
    for _ in range(20):
        y = y0 + rng.normal(scale=0.5, size=y0.shape)
        t = float(rng.uniform(0, 5))
        ref = np.array(loop.rhs(t, y))
        got = C.rhs(t, y, spec.I, spec.F, G)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-10)
    assert G[0] == math.inf


def test_uncovered_loops_have_no_kernel() -> None:
    _, _, spec = _loop(INTEGRATOR, "tracking.form=section1", "tracking.method=sdeat")
    assert spec is None


def test_guard_freezes_and_records_the_time() -> None:
    s, loop, spec = _loop(PVTOL)
    G = np.array([math.inf])
    y = initial_state(s, loop)
    y[0] = np.nan
    assert np.all(C.rhs(2.5, y, spec.I, spec.F, G) == 0.0)
    assert G[0] == 2.5


@pytest.mark.parametrize("method", ["tt", "ndeat", "sdeat"])
@pytest.mark.parametrize("case", ["x=-1.5 y=0", "x=1.5 y=-0.1", "x=0 y=0.7"])
def test_rk4_agrees_with_lsoda_on_table1_to_1e5_m(method: str, case: str) -> None:
    ex, ey = (c.split("=")[1] for c in case.split())
    over = (f"tracking.method={method}", f"initial.error.x={ex}", f"initial.error.y={ey}")
    ref = simulate(PVTOL, *over)
    s, loop, spec = _loop(PVTOL, *over)
    y0 = initial_state(s, loop)
    Ys = np.zeros((spec.n_y, ref.t.size))
    n = C.run_one_samples(y0, spec.I, spec.F, 0.0, 1e-3, ref.t.size - 1, 1, Ys)
    assert n == ref.t.size
    assert np.max(np.abs(Ys[[0, 2]] - ref.y[[0, 2]])) < 1e-5


@pytest.mark.parametrize("text, overrides", COVERED[:4] + COVERED[6:])
def test_batch_metrics_equal_compute_metrics_on_the_same_samples(text: str, overrides: tuple[str, ...]) -> None:
    """run_one's on-the-fly metrics are compute_metrics of the RK4 samples."""
    s, loop, spec = _loop(text, *overrides, "simulation.duration=4")
    y0 = initial_state(s, loop)
    n_steps = 4000
    Ys = np.zeros((spec.n_y, n_steps + 1))
    n = C.run_one_samples(y0, spec.I, spec.F, 0.0, 1e-3, n_steps, 1, Ys)
    t = np.round(np.arange(n) * 1e-3, 12)
    res = SimulationResult(loop=loop, t=t, y=Ys[:, :n], signals=loop.signals(t, Ys[:, :n]), status="completed",
                           message="", t_event=None, duration=4.0, nfev=0, n_steps=0, wall_time=0.0)
    m = compute_metrics(res, s.metrics.tolerance)
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(y0, spec.I, spec.F, 0.0, 1e-3, n_steps, 1, s.metrics.tolerance, M, Yout)
    assert M[C.M_STATUS] == 0
    assert np.array_equal(Yout, Ys[:, n - 1])
    for key, col in [("iae", C.M_IAE), ("ise", C.M_ISE), ("max_error", C.M_MAX_ERR), ("final_error", C.M_FINAL_ERR),
                     ("V_initial", C.M_V0), ("V_final", C.M_VF), ("final_r", C.M_FINAL_R),
                     ("final_r_minus_t", C.M_FINAL_RMT), ("sigma_min", C.M_SIG_MIN), ("sigma_max", C.M_SIG_MAX)]:
        assert M[col] == pytest.approx(m[key], rel=1e-9, abs=1e-12), key
    for key, col in [("convergence_time", C.M_CONV), ("time_to_1pct_V", C.M_T1PCT)]:
        assert (m[key] is None and math.isnan(M[col])) or M[col] == pytest.approx(m[key], abs=1e-12), key
    assert M[C.M_CLIP_ANY] * 1e-3 == pytest.approx(m["saturation_time"], abs=1e-12)
    for name, secs in m["saturation_time_by_signal"].items():
        assert M[C.M_CLIP + loop.plant.actuator_names.index(name)] * 1e-3 == pytest.approx(secs, abs=1e-12)
    for i, name in enumerate(loop.plant.input_names):
        assert M[C.M_PEAK_U + i] == pytest.approx(m["peak_inputs"][name], rel=1e-12)
    if "min_y" in m:
        assert M[C.M_MIN_Y] == pytest.approx(m["min_y"], rel=1e-12)
        assert M[C.M_MAX_TD] == pytest.approx(m["max_T_d"], rel=1e-12)


def test_batch_failure_has_status_and_time() -> None:
    over = ("tracking.method=tt", "simulation.divergence_bound=30")
    ref = simulate(PVTOL, *over)
    s, loop, spec = _loop(PVTOL, *over)
    M, Yout = np.zeros((2, C.N_M)), np.zeros((2, spec.n_y))
    y0 = initial_state(s, loop)
    C.run_batch(np.stack([y0, y0]), spec.I, np.stack([spec.F, spec.F]), 0.0, 1e-3, 7500, 1,
                np.array([0.05, 0.05]), M, Yout)
    assert np.all(M[:, C.M_STATUS] == 1) and np.all(M[:, C.M_REASON] == C.REASON_BOUND)
    assert M[0, C.M_T_EVENT] == pytest.approx(ref.t_event, abs=2e-3)
    assert math.isnan(M[0, C.M_CONV])


def test_compiled_rhs_in_lsoda_gives_the_python_result() -> None:
    a = simulate(PVTOL, "tracking.method=sdeat", "simulation.rhs=python")
    b = simulate(PVTOL, "tracking.method=sdeat", "simulation.rhs=compiled")
    assert np.max(np.abs(a.y[[0, 2]] - b.y[[0, 2]])) < 1e-6

