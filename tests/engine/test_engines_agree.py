"""Every shipped scenario under each method on both engines: the compiled kernel (generated from
the components' one definition) against the scipy engine (LSODA on the Python right-hand side).

Positions agree to 1e-5 m at every output sample, so the error integrals to 1e-5 m times the
duration and the extremes to 1e-5 m; event times to one output sample. Runs are cut to 4 s (the first
seconds hold the transients where the methods differ)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from eatrun.analysis.metrics import compute_metrics
from eatrun.engine import compiled as C
from eatrun.scenario.build import build_loop, initial_state, run
from eatrun.scenario.load import load_scenario

pytestmark = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.yaml"))
DURATION = 4.0
QUAD_DURATION = 2.0
"""s: a quadrotor scenario's transient is over by then (its scipy run costs 0.3-1.5 s per second)."""
POS_TOL = 1e-5
"""m."""


CASES = [(p, m) for p in SCENARIOS for m in ("tt", "ndeat", "sdeat")
         if not p.stem.startswith("quadrotor_") or p.stem == "quadrotor_delayed" or m == "ndeat"]
"""Every shipped scenario under TT, NDEAT and SDEAT; the quadrotor's but the delayed case under NDEAT
only (the method is a code in F: the three share one compiled module, which the delayed case runs
under all three; a quadrotor scipy run costs 0.5-3 s)."""


@pytest.mark.parametrize("path, method", CASES, ids=[f"{p.stem}-{m}" for p, m in CASES])
def test_compiled_engine_equals_scipy_engine(path: Path, method: str) -> None:
    s = load_scenario(path, [f"tracking.method={method}",
                             "perturbations.saturation.require_feasible=false"]).scenario
    sim = s.simulation
    duration = min(sim.duration, DURATION if s.plant.type != "quadrotor" else QUAD_DURATION)
    s = s.model_copy(update={"simulation": sim.model_copy(update={"duration": duration})})
    _assert_engines_agree(s)


DELAY_CASES = [
    ("pvtol_delayed", ("perturbations.delay={u2: 0.02}",), 4.0),
    ("pvtol_ahead", ("tracking.method=tt", "perturbations.delay={u2: 0.005, T_d: 0.01}",
                     "perturbations.actuator_lag={u2: 0.02}"), 4.0),
    ("unicycle_circle", ("perturbations.delay={u1: 0.05, u2: 0.05}",), 4.0),
    ("quadrotor_delayed", ("perturbations.delay={rotor_speed: 0.004}",), 1.0),
]
"""Transport delays on the compiled engine (its DP5 integrator's state history) against the scipy
engine's (eatrun.model.system.StateHistory): one signal, two signals with two delays plus a lag,
both inputs of a unicycle, the four rotors of the quadrotor."""


@pytest.mark.parametrize("stem, overrides, duration", DELAY_CASES, ids=[c[0] + "-delay" for c in DELAY_CASES])
def test_compiled_engine_equals_scipy_engine_with_a_delay(stem: str, overrides: tuple[str, ...],
                                                          duration: float) -> None:
    path = SCENARIOS[0].parent / f"{stem}.yaml"
    s = load_scenario(path, [*overrides, "perturbations.saturation.require_feasible=false",
                             f"simulation.duration={duration}"]).scenario
    Ys, ref = _assert_engines_agree(s)
    if stem == "pvtol_delayed":  # the delay matters: without it the run is far from both
        undelayed = run(load_scenario(path, [f"simulation.duration={duration}"]).scenario)
        assert np.max(np.abs(undelayed.y[0] - ref.y[0])) > 1000 * POS_TOL


def test_the_compiled_engine_holds_r_where_the_rate_law_traps_it_at_a_corner() -> None:
    """NDEAT at 1.5 m/s on the corner rectangle: sigma > 0 just before the corner at r = 2, < 0
    just after; both engines hold r there (the Filippov solution: tests/engine/test_simulate.py)."""
    s = load_scenario(SCENARIOS[0].parent / "pvtol_corner.yaml",
                      ["tracking.method=ndeat", "path.speed=1.5", "simulation.duration=3"]).scenario
    Ys, ref = _assert_engines_agree(s)
    held = ref.t > 2.05
    assert "r held at a path discontinuity" in ref.message
    assert np.allclose(Ys[-1][held], 2.0, atol=1e-6)
    loop = build_loop(s)
    spec = C.kernel_spec(loop, s.simulation.divergence_bound)
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, initial_state(s, loop), spec.F, 0.0, 1e-3, 3000, 1, 0.05, M, Yout, C.SCHEME_DP5)
    assert M[C.M_N_HOLDS] == 1 and M[C.M_SIG_MIN] == 0.0  # held once; sigma = 0 at the held samples


def test_a_delay_read_the_history_no_longer_holds_ends_the_run() -> None:
    s = load_scenario(SCENARIOS[0].parent / "pvtol_delayed.yaml", ["perturbations.delay={u2: 0.02}"]).scenario
    sim = s.simulation
    spec = C.kernel_spec(build_loop(s), sim.divergence_bound, sim.rtol, sim.atol)
    assert spec is not None and spec.F[C.F_HMAX] == 0.02
    F = spec.F.copy()
    F[C.F_HCAP] = 1  # one step: the steps of the last 20 ms are more
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, initial_state(s, build_loop(s)), F, 0.0, 1e-3, 7500, 1, 0.05, M, Yout, C.SCHEME_DP5)
    assert M[C.M_STATUS] == 1 and M[C.M_REASON] == C.REASON_HISTORY
    assert 0.0 < M[C.M_T_EVENT] < 0.1
    with pytest.raises(ValueError, match="dp5 scheme only"):
        C.run_one(spec, initial_state(s, build_loop(s)), F, 0.0, 1e-3, 10, 1, 0.05, M, Yout, C.SCHEME_RK4)


def _assert_engines_agree(s: object) -> tuple[np.ndarray, object]:
    sim = s.simulation
    duration = sim.duration
    ref = run(s)
    m_ref = compute_metrics(ref, s.metrics)
    loop = build_loop(s)
    spec = C.kernel_spec(loop, sim.divergence_bound, sim.rtol, sim.atol, sim.max_step, sim.max_steps, duration,
                         s.initial.r0)
    assert spec is not None, "every other shipped scenario has a kernel"
    y0 = initial_state(s, loop)
    dt = sim.output_dt
    n_steps = int(round(duration / dt))
    F = C.with_metrics(spec.F, s.metrics)
    Ys = np.zeros((spec.n_y, n_steps + 1))
    n = C.run_one_samples(spec, y0, F, 0.0, dt, n_steps, 1, Ys, C.SCHEME_DP5)
    assert n == ref.y.shape[1] == n_steps + 1 or ref.status != "completed"
    pos = [loop.plant.state_names.index(p) for p in loop.plant.position_names]
    k = min(n, ref.y.shape[1])
    assert np.max(np.abs(Ys[pos, :k] - ref.y[pos, :k])) < POS_TOL
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, y0, F, 0.0, dt, n_steps, 1, s.metrics.tolerance, M, Yout, C.SCHEME_DP5)
    got = C.view_metrics(M, F)
    assert (M[C.M_STATUS] == 0) == (m_ref["status"] == "completed")
    tol = POS_TOL * duration
    assert M[C.M_IAE] == pytest.approx(m_ref["iae"], abs=tol)
    assert M[C.M_ISE] == pytest.approx(m_ref["ise"], rel=POS_TOL, abs=tol)
    assert M[C.M_MAX_ERR] == pytest.approx(m_ref["max_error"], abs=POS_TOL)
    for key in ("path_iae", "schedule_iae"):
        assert got[key] == pytest.approx(m_ref[key], abs=tol), key
    for key in ("path_max_error", "schedule_max_error", "max_abs_r_minus_t"):
        assert got[key] == pytest.approx(m_ref[key], abs=POS_TOL), key
    conv = m_ref["convergence_time"]
    assert (conv is None and math.isnan(M[C.M_CONV])) or abs(M[C.M_CONV] - conv) <= dt * (1 + 1e-9)
    return Ys, ref
