"""The path-following baseline (tracking.method: pf): r is the local minimiser of V or the distance."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import PVTOL, scenario, simulate
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.scenario.build import build_loop, run
from eatrun.scenario.load import load_scenario
from eatrun.util.xp import ARRAY

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _measure(res, r_values: np.ndarray, k: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The PF measure D(q(t_k), r') for r' in r_values."""
    loop = res.loop
    n = len(r_values)
    q = tuple(np.full(n, v) for v in res.y[: loop.n_states, k])
    return np.asarray(loop.rate.distance(loop, q, r_values, np.full(n, res.t[k]), ARRAY)[0])


@pytest.mark.parametrize("metric", ["lyapunov", "distance"])
def test_pf_keeps_r_at_the_local_minimiser_on_a_circle(metric: str) -> None:
    res = simulate(PVTOL, "tracking.method=pf", f"tracking.pf_metric={metric}", "path.type=circle",
                   "path.radius=2.0", "initial.error.x=-0.3", "simulation.duration=4")
    assert res.status == "completed", res.message
    for k in range(0, res.t.size, 250):
        r = res.y[-1, k]
        D = _measure(res, r + np.array([-0.02, -0.005, 0.0, 0.005, 0.02]), k)
        assert D[2] <= D.min() + 1e-9 * (1 + abs(D[2]))  # r is the minimiser within +-0.02
    assert np.max(np.abs(np.diff(res.y[-1]))) < 0.01  # r continuous in time


def test_pf_tracks_a_sine_path_with_a_small_initial_error() -> None:
    res = simulate(PVTOL, "tracking.method=pf", "initial.error.x=-0.1", "simulation.duration=5")
    assert res.status == "completed"
    e = np.hypot(res.y[0] - res.signals.ref[0][0], res.y[2] - res.signals.ref[1][0])
    assert e[-1] < 1e-3
    g = np.asarray(res.signals.g)  # G = dV/dr, held at 0: r is within |g| / (d2V/dr2) of the minimiser
    for k in range(500, res.t.size, 500):
        h = 1e-3
        D = _measure(res, res.y[-1, k] + np.array([-h, 0.0, h]), k)
        curvature = (D[0] - 2 * D[1] + D[2]) / h**2
        assert curvature > 0
        assert abs(g[k]) / curvature < 1e-6  # s of reference


@pytest.mark.parametrize("metric", ["lyapunov", "distance"])
def test_pf_is_undefined_on_the_equidistant_path(metric: str) -> None:
    loaded = load_scenario(ROOT / "scenarios" / "pvtol_equidistant.yaml",
                           ["tracking.method=pf", f"tracking.pf_metric={metric}"])
    res = run(loaded.scenario)
    assert res.status == "projection_undefined"
    assert res.t_event == 0.0
    assert "no strict minimum" in res.message or "not unique" in res.message


def test_pf_status_and_exit_code_through_the_cli(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "pf"
    r = CliRunner().invoke(app, ["simulate", str(ROOT / "scenarios" / "pvtol_equidistant.yaml"), "--set",
                                 "tracking.method=pf", "--out", str(out), "--no-mcap"])
    assert r.exit_code == 3, r.output
    metrics = __import__("json").loads((out / "metrics.json").read_text())
    assert metrics["status"] == "projection_undefined" and metrics["t_event"] == 0.0


def test_pf_reports_a_jump_when_another_basin_is_as_close() -> None:
    """A straight line folded back on itself (the sine path seen by position only): with the
    window spanning both passes, the robot at a point the path crosses twice has two minimisers."""
    s = scenario("name: t\nplant: {type: integrator}\n", "tracking.method=pf", "tracking.pf_metric=distance",
                 "tracking.pf_window=3.5", "path.type=sine", "path.amplitude=1.0", "path.omega=0.6283185307179586")
    loop = build_loop(s.scenario)
    # x_des = sin(0.2 pi r): x = 0.5 at r = 5/6 and r = 25/6; the robot at x = 0.5, r at 5/6
    why = loop.rate.check(loop, 0.0, np.array([0.5, 5.0 / 6.0]))
    assert why is not None and "not unique or jumps" in why
    assert loop.rate.check(loop, 0.0, np.array([0.5, 5.0 / 6.0])) is not None
    narrow = build_loop(scenario("name: t\nplant: {type: integrator}\n", "tracking.method=pf",
                                 "tracking.pf_metric=distance", "tracking.pf_window=1.0", "path.type=sine",
                                 "path.amplitude=1.0", "path.omega=0.6283185307179586").scenario)
    assert narrow.rate.check(narrow, 0.0, np.array([0.5, 5.0 / 6.0])) is None


def test_pf_unicycle_distance_follows_the_closest_point() -> None:
    loaded = load_scenario(ROOT / "scenarios" / "unicycle_circle.yaml", ["tracking.method=pf",
                                                                         "tracking.pf_metric=distance"])
    res = run(loaded.scenario)
    assert res.status == "completed", res.message
    for k in range(0, res.t.size, 2000):
        r = res.y[-1, k]
        grid = r + np.linspace(-0.5, 0.5, 101)
        D = _measure(res, grid, k)
        assert D[50] <= D.min() + 1e-9
