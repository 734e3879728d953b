"""The compiled kernels (eatrun.engine.compiled) against the reference Python models."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from helpers import INTEGRATOR, PVTOL, QUADROTOR, QUADROTOR_SINE, UNICYCLE, scenario, simulate

from eatrun.analysis.metrics import compute_metrics
from eatrun.engine import compiled as C
from eatrun.engine.compiled.sincos import _sincos
from eatrun.engine.simulate import SimulationResult
from eatrun.scenario.build import build_loop, initial_state

pytestmark = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")

COVERED = [
    (PVTOL, ("tracking.method=tt",)),
    (PVTOL, ("tracking.method=ndeat", "perturbations.delta=0.2")),
    (PVTOL, ("tracking.method=sdeat", "perturbations.saturation.anti_windup=true")),
    (PVTOL, ("tracking.method=sdeat", "path.type=circle", "initial.mode=hover", "initial.error.x=1.5")),
    (PVTOL, ("tracking.method=ndeat", "path.type=line", "path.velocity=[1.0, 0.5]",
             "perturbations.delta={T_d: 0.1}")),
    (PVTOL, ("path.type=sine", "path.axis=y", "path.offset=[0.5, -0.2]", "path.amplitude=1")),  # (feasible)
    (INTEGRATOR, ("tracking.method=ndeat", "perturbations.delta=0.2")),
    (INTEGRATOR, ("tracking.method=sdeat", "path.type=sine")),
    (INTEGRATOR, ("tracking.form=section1", "tracking.method=sdeat")),
    (INTEGRATOR, ("tracking.form=section1", "tracking.method=ndeat")),
    (UNICYCLE, ("tracking.method=ndeat",)),
    (UNICYCLE.replace("{type: circle, radius: 2.0, speed: 1.0}", "{type: lemniscate, size: 2.0, period: 20.0}"),
     ("tracking.method=sdeat",)),
    (PVTOL, ("tracking.method=ndeat", "perturbations.actuator_lag={u2: 0.05, T_d: 0.02}")),
    (PVTOL, ("tracking.method=sdeat", "perturbations.wind={force: [0.5, -0.2], gust_amplitude: [0.3, 0.1], "
             "random_std: [0.2, 0.2]}", "seed=3")),
    (PVTOL, ("tracking.method=ndeat", "perturbations.sensor_noise={std: {x: 0.01, theta: 0.002}}", "seed=4")),
    (PVTOL, ("tracking.method=ndeat", "perturbations.parameter_mismatch={m: 0.1}")),
    (PVTOL, ("path.type=arc", "path.radius=3", "path.speed=0.5", "path.sweep=3")),
    (PVTOL, ("path.type=waypoints", "path.points=[[0, 0], [1, 0.5], [2, 0]]", "path.speed=0.5")),
    (QUADROTOR_SINE, ("tracking.method=ndeat",)),
    (QUADROTOR, ("tracking.method=ndeat",)),
    (QUADROTOR_SINE, ("tracking.method=sdeat", "perturbations.wind={velocity: [1.0, -0.5, 0.2], gust_amplitude: "
                      "[0.3, 0.2, 0.1], dryden: {wind_speed_6m: 4.0}}", "seed=5")),
    (QUADROTOR_SINE, ("tracking.method=tt", "perturbations.actuator_lag={w1_cmd: 0.02, w3_cmd: 0.01}",
                      "perturbations.sensor_noise={std: {x: 0.01, qx: 0.001, wz: 0.01}}", "seed=6",
                      "perturbations.delta={rotor_speed: -0.05}")),  # controller states before the lag states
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
        got = C.rhs(spec, t, y, spec.F, G)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-10)
    assert G[0] == math.inf


def test_uncovered_loops_have_no_kernel() -> None:
    for overrides in (("tracking.method=pf",),):
        _, _, spec = _loop(PVTOL, *overrides)
        assert spec is None, overrides


def test_guard_freezes_and_records_the_time() -> None:
    s, loop, spec = _loop(PVTOL)
    G = np.array([math.inf])
    y = initial_state(s, loop)
    y[0] = np.nan
    assert np.all(C.rhs(spec, 2.5, y, spec.F, G) == 0.0)
    assert G[0] == 2.5


@pytest.mark.parametrize("scheme", ["rk4", "dp5"])
@pytest.mark.parametrize("method", ["tt", "ndeat", "sdeat"])
@pytest.mark.parametrize("case", ["x=-1.5 y=0", "x=1.5 y=-0.1", "x=0 y=0.7"])
def test_batch_schemes_agree_with_lsoda_on_table1_to_1e5_m(method: str, case: str, scheme: str) -> None:
    ex, ey = (c.split("=")[1] for c in case.split())
    over = (f"tracking.method={method}", f"initial.error.x={ex}", f"initial.error.y={ey}")
    ref = simulate(PVTOL, *over)
    s, loop, spec = _loop(PVTOL, *over)
    y0 = initial_state(s, loop)
    Ys = np.zeros((spec.n_y, ref.t.size))
    n = C.run_one_samples(spec, y0, spec.F, 0.0, 1e-3, ref.t.size - 1, 1, Ys, C.SCHEMES[scheme])
    assert n == ref.t.size
    assert np.max(np.abs(Ys[[0, 2]] - ref.y[[0, 2]])) < 1e-5


def test_dp5_constants_are_scipys() -> None:
    from scipy.integrate._ivp.rk import RK45

    assert np.allclose(C.DP_C, RK45.C, rtol=1e-15, atol=0)
    assert np.allclose(C.DP_A, RK45.A, rtol=1e-15, atol=0)
    assert np.allclose(C.DP_B, RK45.B, rtol=1e-15, atol=0)
    assert np.allclose(C.DP_E, RK45.E, rtol=1e-15, atol=1e-18)
    assert np.allclose(C.DP_P, RK45.P, rtol=1e-14, atol=0)


def test_sincos_is_within_2_ulp_of_libm() -> None:
    """The DP5 loop's sin and cos (fdlibm's reduction and kernels, no library call) against
    libm's, over small angles, path phases up to 1e5 rad, the multiples of pi/2 where one of
    them vanishes, and the libm fallback beyond SINCOS_MAX_ARG and for non-finite x."""
    from numba import njit

    @njit
    def both(xs: np.ndarray, S: np.ndarray, Cc: np.ndarray) -> None:
        for i in range(xs.size):
            S[i], Cc[i] = _sincos(xs[i])

    rng = np.random.default_rng(3)
    k = np.arange(-3000, 3001) * (np.pi / 2)
    xs = np.concatenate([rng.uniform(-1.0, 1.0, 20000), rng.uniform(-100.0, 100.0, 20000),
                         rng.uniform(-1e5, 1e5, 20000), rng.uniform(-1e-8, 1e-8, 1000), k,
                         np.nextafter(k, np.inf), np.nextafter(k, -np.inf),
                         [0.0, -0.0, 5e-324, np.pi / 4, np.nextafter(np.pi / 4, 1.0), 0.9999e6, 1e6, -3e7, 1e300]])
    S, Cc = np.empty_like(xs), np.empty_like(xs)
    both(xs, S, Cc)
    for got, ref in ((S, np.sin(xs)), (Cc, np.cos(xs))):
        ulps = np.abs(got - ref) / np.spacing(np.abs(ref))
        assert ulps.max() <= 2.0
    special = np.array([np.nan, np.inf, -np.inf])
    S3, C3 = np.empty(3), np.empty(3)
    both(special, S3, C3)
    assert np.isnan(S3).all() and np.isnan(C3).all()


def test_dp5_takes_the_steps_of_scipys_rk45() -> None:
    """The same algorithm as scipy's RK45 (stages, error norm, step control, first step, dense
    output): on a smooth loop (no saturation) the samples agree to rounding and the number of
    right-hand-side calls is RK45's plus one per sample."""
    from scipy.integrate import solve_ivp

    s, loop, spec = _loop(PVTOL, "tracking.method=ndeat", "simulation.duration=3")
    y0 = initial_state(s, loop)
    G = np.array([math.inf])
    t = np.round(np.arange(3001) * 1e-3, 12)
    sol = solve_ivp(lambda tt, y: C.rhs(spec, tt, y, spec.F, G), (0.0, 3.0), y0, method="RK45",
                    rtol=s.simulation.rtol, atol=s.simulation.atol, t_eval=t)
    Ys = np.zeros((spec.n_y, t.size))
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, y0, spec.F, 0.0, 1e-3, 3000, 1, 0.05, M, Yout, C.SCHEME_DP5)
    assert C.run_one_samples(spec, y0, spec.F, 0.0, 1e-3, 3000, 1, Ys, C.SCHEME_DP5) == t.size
    # same steps (the call counts match exactly); the states differ only by the order of the sums
    # (numpy's dot there, written-out stages here), accumulated over about 600 steps
    assert M[C.M_NFEV] == sol.nfev + t.size - 1
    assert np.max(np.abs(Ys - sol.y)) < 1e-9  # scipy evaluates f(t0) once; here it is sample 0 as well
    assert np.array_equal(Yout, Ys[:, -1])


def test_dp5_follows_its_tolerance() -> None:
    """Looser tolerances take fewer steps and err more, against a DOP853 run at 1e-12."""
    from scipy.integrate import solve_ivp

    s, loop, spec0 = _loop(PVTOL, "tracking.method=sdeat", "simulation.duration=4")
    y0 = initial_state(s, loop)
    G = np.array([math.inf])
    t = np.round(np.arange(4001) * 1e-3, 12)
    ref = solve_ivp(lambda tt, y: C.rhs(spec0, tt, y, spec0.F, G), (0.0, 4.0), y0, method="DOP853",
                    rtol=1e-12, atol=1e-14, t_eval=t).y
    out = []
    for rtol in (1e-5, 1e-7, 1e-9):
        spec = C.kernel_spec(loop, 1e6, rtol=rtol, atol=rtol * 1e-2)
        Ys, M, Yout = np.zeros((spec.n_y, t.size)), np.zeros(C.N_M), np.zeros(spec.n_y)
        C.run_one_samples(spec, y0, spec.F, 0.0, 1e-3, 4000, 1, Ys, C.SCHEME_DP5)
        C.run_one(spec, y0, spec.F, 0.0, 1e-3, 4000, 1, 0.05, M, Yout, C.SCHEME_DP5)
        out.append((M[C.M_N_STEPS], float(np.max(np.abs(Ys[[0, 2]] - ref[[0, 2]])))))
    steps, errs = zip(*out)
    assert steps[0] < steps[1] < steps[2]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-7


def test_dp5_max_steps_and_divergence_end_the_run_with_a_reason() -> None:
    s, loop, spec = _loop(PVTOL, "tracking.method=ndeat")
    y0 = initial_state(s, loop)
    few = C.kernel_spec(loop, 1e6, max_steps=50)
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(few, y0, few.F, 0.0, 1e-3, 7500, 1, 0.05, M, Yout, C.SCHEME_DP5)
    assert M[C.M_STATUS] == 1 and M[C.M_REASON] == C.REASON_MAX_STEPS
    assert M[C.M_N_STEPS] + M[C.M_N_REJECTED] == 50 and 0 < M[C.M_T_EVENT] < 7.5
    # the samples before the stop are in the metrics, and the stop is at the last step reached
    assert M[C.M_T_END] <= M[C.M_T_EVENT] + 1e-12


@pytest.mark.parametrize("scheme", ["rk4", "dp5"])
@pytest.mark.parametrize("text, overrides", COVERED[:4] + COVERED[6:])
def test_batch_metrics_equal_compute_metrics_on_the_same_samples(text: str, overrides: tuple[str, ...],
                                                                  scheme: str) -> None:
    """run_one's on-the-fly metrics are compute_metrics of the scheme's samples."""
    s, loop, spec = _loop(text, *overrides, "simulation.duration=4")
    y0 = initial_state(s, loop)
    n_steps = 4000
    Ys = np.zeros((spec.n_y, n_steps + 1))
    n = C.run_one_samples(spec, y0, spec.F, 0.0, 1e-3, n_steps, 1, Ys, C.SCHEMES[scheme])
    t = np.round(np.arange(n) * 1e-3, 12)
    res = SimulationResult(loop=loop, t=t, y=Ys[:, :n], signals=loop.signals(t, Ys[:, :n]), status="completed",
                           message="", t_event=None, duration=4.0, nfev=0, n_steps=0, wall_time=0.0)
    m = compute_metrics(res, s.metrics.tolerance)
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, y0, spec.F, 0.0, 1e-3, n_steps, 1, s.metrics.tolerance, M, Yout, C.SCHEMES[scheme])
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
    if "max_T_d" in m:
        assert M[C.M_MAX_TD] == pytest.approx(m["max_T_d"], rel=1e-12)


@pytest.mark.parametrize("scheme", ["rk4", "dp5"])
def test_batch_failure_has_status_and_time(scheme: str) -> None:
    over = ("tracking.method=tt", "simulation.divergence_bound=30")
    ref = simulate(PVTOL, *over)
    s, loop, spec = _loop(PVTOL, *over)
    M, Yout = np.zeros((2, C.N_M)), np.zeros((2, spec.n_y))
    y0 = initial_state(s, loop)
    C.run_batch(spec, np.stack([y0, y0]), np.stack([spec.F, spec.F]), 0.0, 1e-3, 7500, 1,
                np.array([0.05, 0.05]), M, Yout, C.SCHEMES[scheme])
    assert np.all(M[:, C.M_STATUS] == 1) and np.all(M[:, C.M_REASON] == C.REASON_BOUND)
    assert M[0, C.M_T_EVENT] == pytest.approx(ref.t_event, abs=2e-3)
    assert math.isnan(M[0, C.M_CONV])


def test_compiled_rhs_in_lsoda_gives_the_python_result() -> None:
    a = simulate(PVTOL, "tracking.method=sdeat", "simulation.rhs=python")
    b = simulate(PVTOL, "tracking.method=sdeat", "simulation.rhs=compiled")
    assert np.max(np.abs(a.y[[0, 2]] - b.y[[0, 2]])) < 1e-6



VIEWS = COVERED + [
    (PVTOL, ("initial.mode=hover", "initial.error.y=0.3", "metrics.path_search=0.4", "metrics.window=[0.5, 2.5]")),
    (PVTOL, ("path.type=circle", "initial.mode=hover", "initial.error.x=0.8", "metrics.path_search=0.3",
             "metrics.hold_time=0.2")),
    (PVTOL, ("path.type=sine", "path.axis=y", "initial.mode=hover", "metrics.path_search=0.2", "path.amplitude=1")),
    (PVTOL, ("tracking.method=tt", "path={type: line, velocity: [1.0, 0.5], length: 2.0}", "initial.error.x=0.01",
             "initial.error.y=0.0", "metrics.window=[3.5, 4]")),
    (PVTOL, ("path.type=line", "path.velocity=[0.8, -0.3]", "initial.mode=hover", "metrics.path_search=0.1")),
    (INTEGRATOR, ("tracking.method=tt", "metrics.window=[1, 1.0005]")),
    (INTEGRATOR, ("path.type=circle", "metrics.path_search=0.5")),
    (INTEGRATOR, ("path.type=sine", "path.axis=y")),
    (QUADROTOR_SINE, ("initial.mode=hover", "metrics.path_search=0.4", "metrics.window=[0.5, 2.5]")),
    (QUADROTOR, ("tracking.method=tt", "path={type: line, velocity: [1.0, 0.5], length: 2.0}", "initial.error.x=0.01",
                 "initial.error.z=0.0", "metrics.window=[3.5, 4]")),
]


@pytest.mark.parametrize("scheme", ["rk4", "dp5"])
@pytest.mark.parametrize("text, overrides", VIEWS)
def test_batch_path_and_schedule_metrics_equal_compute_metrics(text: str, overrides: tuple[str, ...],
                                                               scheme: str) -> None:
    """The kernel's closed-form path error (line, sine, circle; whole curve or a narrow
    metrics.path_search window), schedule error, time_to_complete, settled and window
    statistics are compute_metrics (the grid-and-Newton reference) of the same samples."""
    s, loop, spec = _loop(text, *overrides, "simulation.duration=4")
    F = C.with_metrics(spec.F, s.metrics)
    y0 = initial_state(s, loop)
    n_steps = 4000
    Ys = np.zeros((spec.n_y, n_steps + 1))
    n = C.run_one_samples(spec, y0, F, 0.0, 1e-3, n_steps, 1, Ys, C.SCHEMES[scheme])
    t = np.round(np.arange(n) * 1e-3, 12)
    res = SimulationResult(loop=loop, t=t, y=Ys[:, :n], signals=loop.signals(t, Ys[:, :n]), status="completed",
                           message="", t_event=None, duration=4.0, nfev=0, n_steps=0, wall_time=0.0)
    m = compute_metrics(res, s.metrics)
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, y0, F, 0.0, 1e-3, n_steps, 1, s.metrics.tolerance, M, Yout, C.SCHEMES[scheme])
    got = C.view_metrics(M, F)
    keys = [k for k in m if k.startswith(("path_", "schedule_", "window_")) or k in
            ("max_abs_r_minus_t", "time_to_complete", "settled")]
    assert set(keys) == set(got), set(keys) ^ set(got)
    for k in keys:
        if m[k] is None:
            assert math.isnan(got[k]), k
        elif isinstance(m[k], bool):
            assert got[k] is m[k], k
        else:
            assert got[k] == pytest.approx(m[k], rel=1e-9, abs=1e-9), k
    if "length" in str(overrides):
        assert m["time_to_complete"] == pytest.approx(round(2.0 / math.hypot(1.0, 0.5), 3), abs=1e-12)


def test_prefetch_compiles_in_the_background_only_when_the_cache_lacks_the_integrators(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from eatrun.engine.compiled import rows

    started: list[list[str]] = []

    class Job:
        waited = False

        def __init__(self, cmd: list[str], **_: object) -> None:
            started.append(cmd)

        def wait(self) -> int:
            Job.waited = True
            return 0

    monkeypatch.setattr(rows.subprocess, "Popen", Job)
    monkeypatch.setattr(rows, "_PREFETCH", {})
    monkeypatch.setattr(rows, "_cached", lambda scheme: True)
    assert rows.prefetch(C.SCHEME_DP5) is False
    assert started == []  # cached: nothing to do
    monkeypatch.setattr(rows, "_cached", lambda scheme: False)
    assert rows.prefetch(C.SCHEME_DP5) is True
    assert rows.prefetch(C.SCHEME_DP5) is True  # one process per scheme; the sweep still waits for it
    assert len(started) == 1 and started[0][-1].endswith(f"rows_kernel({C.SCHEME_DP5})")
    rows.rows_kernel.__wrapped__(C.SCHEME_DP5)  # waits for the background compile, then loads it
    assert Job.waited and rows._PREFETCH == {}


def test_the_cache_check_sees_the_compiled_integrators() -> None:
    from eatrun.engine.compiled import rows

    C.rows_kernel(C.SCHEME_DP5)
    assert rows._cached(C.SCHEME_DP5)


def test_stale_integrators_are_dropped_under_numba_cache_dir(tmp_path: Path) -> None:
    """With NUMBA_CACHE_DIR set, the sources stamp and the stale machine code are looked for in
    numba's folder there, not beside the sources (where numba would not look)."""
    import subprocess
    import sys

    code = ("from eatrun.engine.compiled import rows\n"
            "folder = rows._cache_folder()\n"
            "folder.mkdir(parents=True, exist_ok=True)\n"
            "(folder / 'integrate._integrate_dp5-1.py311.nbi').write_bytes(b'stale')\n"
            "(folder / 'rows.sources.sha256').write_text('an older text')\n"
            "rows._fresh_cache()\n"
            "print(str(folder), (folder / 'integrate._integrate_dp5-1.py311.nbi').exists(),\n"
            "      len((folder / 'rows.sources.sha256').read_text()))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**env, "NUMBA_CACHE_DIR": str(tmp_path)}).stdout.split()
    assert out[0].startswith(str(tmp_path)) and out[1:] == ["False", "64"]
