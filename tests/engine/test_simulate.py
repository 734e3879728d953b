"""Closed-loop PVTOL runs: Lyapunov invariants, solver-tolerance independence, determinism, failures."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import PVTOL, simulate

from eatrun.analysis.metrics import clipped_mask
from eatrun.model.plants.pvtol import state_to_flat
from eatrun.util.xp import ARRAY


def _unclipped_interior(res) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Samples away (5 samples) from any clipping."""
    any_clip = np.zeros(res.t.shape, bool)
    for m in clipped_mask(res).values():
        any_clip |= m
    near = np.convolve(any_clip.astype(float), np.ones(21), mode="same") > 0
    ok = ~near
    ok[:10] = ok[-10:] = False
    return ok


@pytest.mark.parametrize("method", ["tt", "ndeat", "sdeat"])
def test_lyapunov_derivative_identity_and_sign_away_from_saturation(method: str) -> None:
    """dV/dt = -|e_z|^2 + e_sigma g exactly (Q = I), so dV/dt <= 0 (TT, NDEAT) and dV2/dt <= 0 (SDEAT)."""
    # a moderate initial error keeps the inputs inside their limits for most of the run
    res = simulate(PVTOL, f"tracking.method={method}", "initial.error.x=-0.4", "initial.error.y=0.1",
                   "simulation.duration=2", "simulation.output_dt=0.0001", "simulation.rtol=1e-10",
                   "simulation.atol=1e-12")
    sig = res.signals
    V = np.asarray(sig.V)
    dt = res.t[1] - res.t[0]
    dV = np.gradient(V, dt, edge_order=2)
    zx, zy = state_to_flat(sig.q, res.loop.controller.plant, ARRAY)
    X, Y = sig.ref
    e2 = sum((zx[i] - X[i]) ** 2 + (zy[i] - Y[i]) ** 2 for i in range(4))
    e_sigma = np.asarray(sig.sigma) - 1.0
    g = np.asarray(sig.g)
    predicted = -e2 + e_sigma * g
    ok = _unclipped_interior(res)
    assert ok.sum() > 0.8 * len(ok)
    scale = np.maximum(np.abs(predicted), 1e-3)
    assert np.max(np.abs(dV - predicted)[ok] / scale[ok]) < 1e-3
    r_minus_t = res.y[-1] - res.t
    a_rt = 400.0 if method == "sdeat" else 0.0
    dV2 = predicted + e_sigma * a_rt * r_minus_t
    assert np.all(dV2[ok] <= 1e-12)


@pytest.mark.parametrize("case", [("-1.5", "0.0"), ("1.5", "-0.1"), ("0.0", "0.7")])
@pytest.mark.parametrize("method", ["tt", "ndeat", "sdeat"])
def test_positions_do_not_change_when_tolerances_tighten_100x(method: str, case: tuple[str, str]) -> None:
    ex, ey = case
    base = (f"tracking.method={method}", f"initial.error.x={ex}", f"initial.error.y={ey}",
            "simulation.output_dt=0.01")
    a = simulate(PVTOL, *base)
    b = simulate(PVTOL, *base, "simulation.rtol=1e-10", "simulation.atol=1e-12")
    assert a.status == b.status == "completed"
    for i in (0, 2):  # x, y
        assert np.max(np.abs(a.y[i] - b.y[i])) < 1e-6


def test_tt_keeps_r_equal_to_t() -> None:
    res = simulate(PVTOL, "tracking.method=tt", "simulation.duration=2")
    assert np.max(np.abs(res.y[-1] - res.t)) < 1e-12
    assert np.all(np.asarray(res.signals.sigma) == 1.0)


def test_same_scenario_twice_gives_identical_samples() -> None:
    a = simulate(PVTOL, "tracking.method=sdeat", "simulation.duration=1")
    b = simulate(PVTOL, "tracking.method=sdeat", "simulation.duration=1")
    assert np.array_equal(a.y, b.y)


def test_output_grid_and_initial_state_reference_mode() -> None:
    res = simulate(PVTOL, "simulation.duration=0.5", "simulation.output_dt=0.002")
    assert len(res.t) == 251 and res.t[-1] == 0.5
    # reference mode: on the reference's full state, offset by (-1.5, 0): V(0) = P_11 (1.5^2)
    assert res.signals.V[0] == pytest.approx(436.3905 * 2.25, rel=1e-5)


def test_hover_mode_starts_at_rest_with_hover_thrust() -> None:
    res = simulate(PVTOL, "initial.mode=hover", "simulation.duration=0.1")
    q0 = res.y[:8, 0]
    assert q0[1] == q0[3] == q0[4] == q0[5] == 0.0
    assert q0[6] == q0[7] == pytest.approx(2.15 * 4.98)


def test_singular_map_ends_the_run_with_status_and_time() -> None:
    # a huge upward initial error: the controller cuts the thrust command and T falls below
    # 1 N (declared the edge of the valid region with controller.thrust_min) near t = 1 s.
    res = simulate(PVTOL, "tracking.method=tt", "initial.error.x=0", "initial.error.y=40",
                   "perturbations.saturation.enabled=false", "simulation.duration=5", "controller.thrust_min=1.0")
    assert res.status == "diverged"
    assert res.t_event is not None and 0 < res.t_event < 5
    assert "singular linearising map" in res.message
    assert res.t[-1] <= res.t_event + 1e-9
    T_at_event = res.y[6, -1]
    assert T_at_event >= 1.0 - 1e-3  # the run stops where T crosses the limit, not after


def test_runaway_state_stops_at_the_divergence_bound() -> None:
    res = simulate(PVTOL, "tracking.method=tt", "simulation.divergence_bound=30")  # TT winds T_d past 30 N
    assert res.status == "diverged"
    assert "divergence bound" in res.message
    assert res.t_event is not None and 0 < res.t_event < 7.5
    assert abs(res.y[7, -1]) <= 30 + 1e-6


@pytest.mark.parametrize("method", ["tt", "sdeat"])
def test_odeint_engine_agrees_with_the_stepped_engine(method: str) -> None:
    """LSODA through odeint (the default) and stepped from Python integrate the same loop."""
    fast = simulate(PVTOL, f"tracking.method={method}", "simulation.duration=3")
    stepped = simulate(PVTOL, f"tracking.method={method}", "simulation.duration=3",
                       "simulation.solver=LSODA_stepped")
    assert fast.status == stepped.status == "completed"
    assert np.array_equal(fast.t, stepped.t)
    assert np.max(np.abs(fast.y[[0, 2]] - stepped.y[[0, 2]])) < 1e-6


@pytest.mark.parametrize("case", [
    ("tracking.method=tt", "simulation.divergence_bound=30"),
    ("tracking.method=tt", "initial.error.x=0", "initial.error.y=40", "perturbations.saturation.enabled=false",
     "simulation.duration=5", "controller.thrust_min=1.0"),
])
def test_failure_time_is_the_same_under_both_engines(case: tuple[str, ...]) -> None:
    """The odeint engine hands over to the stepped engine at the first bad sample."""
    fast = simulate(PVTOL, *case)
    stepped = simulate(PVTOL, *case, "simulation.solver=LSODA_stepped")
    assert fast.status == stepped.status == "diverged"
    assert fast.t_event == pytest.approx(stepped.t_event, abs=1e-5)
    assert fast.t[-1] <= fast.t_event + 1e-9
    assert np.all(np.diff(fast.t) > 0)
    assert fast.y.shape[1] == fast.t.shape[0]


def test_r_slides_at_a_corner_where_the_rate_law_traps_it() -> None:
    """On a path with a velocity jump, NDEAT's sigma is > 0 just before the corner and < 0 just
    after: r is held there (Filippov sliding, sigma = 0) instead of the solver failing."""
    from eatrun.scenario.build import run
    from eatrun.scenario.load import load_scenario

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    res = run(load_scenario(root / "scenarios" / "pvtol_corner.yaml",
                            ["tracking.method=ndeat", "path.speed=1.5", "simulation.duration=3"]).scenario)
    assert res.status == "completed", res.message
    assert "r held at a path discontinuity" in res.message
    held = res.t > 2.05
    assert np.allclose(res.y[-1][held], 2.0, atol=1e-6)
    assert np.all(np.asarray(res.signals.sigma)[held] == 0.0)


def test_the_step_limit_ends_the_run_with_its_status_and_time() -> None:
    res = simulate(PVTOL, "simulation.solver=LSODA_stepped", "simulation.max_steps=50")
    assert res.status == "solver_failed"
    assert "step limit (50 steps" in res.message
    assert res.t_event is not None and 0 < res.t_event < 7.5
