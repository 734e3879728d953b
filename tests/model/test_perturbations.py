"""Dynamic perturbations: actuator lag, transport delay, parameter mismatch, wind, sensor noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import INTEGRATOR, PVTOL, scenario, simulate
from scipy.linalg import expm
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.engine import compiled
from eatrun.model.perturbations import ou_profile, white_profile
from eatrun.scenario.build import build_loop, initial_state
from eatrun.util.xp import SCALAR

# the integrator of Section 1 under TT on the line x_des = r (u_des = 1 m/s), K_p = 0.5 1/s
KP, E0 = 0.5, -1.5


def test_actuator_lag_matches_the_closed_form_second_order_loop() -> None:
    tau = 0.2
    res = simulate(INTEGRATOR, "tracking.method=tt", f"perturbations.actuator_lag={{u: {tau}}}",
                   "simulation.duration=4")
    # e = x - t, v = w - 1: [e, v]' = [[0, 1], [-K_p / tau, -1 / tau]] [e, v], v(0) = -K_p e(0)
    A = np.array([[0.0, 1.0], [-KP / tau, -1.0 / tau]])
    for k in (500, 1500, 4000):
        e = (expm(A * res.t[k]) @ np.array([E0, -KP * E0]))[0]
        assert res.y[0, k] - res.t[k] == pytest.approx(e, abs=1e-7)
    assert res.y.shape[0] == 3  # x, the lag state, r


def test_transport_delay_matches_the_method_of_steps() -> None:
    tau = 0.5
    res = simulate(INTEGRATOR, "tracking.method=tt", f"perturbations.delay={{u: {tau}}}", "simulation.duration=1.0")
    # before tau the delayed input is the constant pre-history: e' = -K_p e0
    # on [tau, 2 tau]: e'(t) = -K_p e(t - tau) = -K_p e0 (1 - K_p (t - tau))
    def e(t: float) -> float:
        if t <= tau:
            return E0 * (1 - KP * t)
        s = t - tau
        return E0 * (1 - KP * tau) - KP * E0 * (s - KP * s * s / 2)
    for k in (250, 500, 750, 1000):
        assert res.y[0, k] - res.t[k] == pytest.approx(e(res.t[k]), abs=1e-7)


def test_tiny_lag_and_delay_leave_the_pvtol_run_unchanged() -> None:
    base = simulate(PVTOL, "tracking.method=ndeat", "simulation.duration=2")
    lag = simulate(PVTOL, "tracking.method=ndeat", "simulation.duration=2", "perturbations.actuator_lag={u2: 1e-5}")
    assert np.max(np.abs(lag.y[[0, 2]] - base.y[[0, 2]])) < 1e-4
    delayed = simulate(PVTOL, "tracking.method=ndeat", "simulation.duration=1", "perturbations.delay={u2: 5e-5}")
    assert delayed.status == "completed", delayed.message
    assert np.max(np.abs(delayed.y[[0, 2]] - base.y[[0, 2], :1001])) < 1e-4


def test_parameter_mismatch_changes_the_true_plant_only() -> None:
    s = scenario(PVTOL, "perturbations.parameter_mismatch={m: 0.1, k_t: -0.2}").scenario
    loop = build_loop(s)
    assert loop.plant.config.m == pytest.approx(2.15 * 1.1)
    assert loop.plant.config.k_t == pytest.approx(4.0 * 0.8)
    assert loop.controller.plant.m == 2.15 and loop.controller.plant.k_t == 4.0
    if compiled.HAVE_NUMBA:  # the kernels carry the true plant and the controller's model apart
        spec = compiled.kernel_spec(loop, 1e6)
        y = initial_state(s, loop)
        assert np.allclose(compiled.rhs(spec, 0.1, y, spec.F, np.array([math.inf])), loop.rhs(0.1, y),
                           rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("mode", ["hover", "reference"])
def test_parameter_mismatch_initial_state_uses_the_true_plant(mode: str) -> None:
    """The initial thrust is the true m g (README: the initial state is built with the true plant)."""
    s = scenario(PVTOL, "perturbations.parameter_mismatch={m: 0.1, g: -0.05}", f"initial.mode={mode}",
                 "path={type: line, start: [0, 0], velocity: [1, 0]}").scenario
    y = initial_state(s, build_loop(s))
    true_mg = 2.15 * 1.1 * 4.98 * 0.95
    assert y[6] == pytest.approx(true_mg, rel=1e-14) and y[7] == pytest.approx(true_mg, rel=1e-14)


def test_wind_adds_the_force_over_the_true_mass() -> None:
    s0 = scenario(PVTOL, "perturbations.parameter_mismatch={m: 0.1}").scenario
    s1 = scenario(PVTOL, "perturbations.parameter_mismatch={m: 0.1}",
                  "perturbations.wind={force: [0.4, -0.2], gust_amplitude: [0.1, 0.0], gust_period: 2.0}").scenario
    l0, l1 = build_loop(s0), build_loop(s1)
    y = initial_state(s0, l0)
    t = 0.3
    d = np.array(l1.rhs(t, y)) - np.array(l0.rhs(t, y))
    m = 2.15 * 1.1
    assert d[1] == pytest.approx((0.4 + 0.1 * math.sin(2 * math.pi * t / 2.0)) / m, rel=1e-12)
    assert d[3] == pytest.approx(-0.2 / m, rel=1e-12)
    assert np.count_nonzero(d) == 2
    if compiled.HAVE_NUMBA:  # the compiled engine adds the same force (its one definition is wind_force_value)
        spec = compiled.kernel_spec(l1, 1e6)
        got = compiled.rhs(spec, t, y, spec.F, np.array([math.inf]))
        assert np.allclose(got, l1.rhs(t, y), rtol=1e-12, atol=1e-12)


def test_random_profiles_have_their_statistics_and_are_seeded() -> None:
    ou = ou_profile(7, 2, 2000.0, 0.01, [0.3], 0.5)
    v = ou.values[:, 0]
    assert np.std(v) == pytest.approx(0.3, rel=0.05)
    lag = int(0.5 / 0.01)
    rho = np.corrcoef(v[:-lag], v[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.03)
    w = white_profile(7, 1, 100.0, 0.001, [0.01, 0.02]).values
    assert np.std(w, axis=0) == pytest.approx([0.01, 0.02], rel=0.05)
    assert np.array_equal(white_profile(7, 1, 1.0, 0.001, [1.0]).values, white_profile(7, 1, 1.0, 0.001, [1.0]).values)
    assert not np.array_equal(white_profile(7, 1, 1.0, 0.001, [1.0]).values,
                              white_profile(8, 1, 1.0, 0.001, [1.0]).values)


def test_sensor_noise_reaches_the_controller_not_the_plant_and_is_reproducible() -> None:
    over = ("tracking.method=ndeat", "simulation.duration=0.3", "perturbations.sensor_noise={std: {x: 0.01}}")
    a = simulate(PVTOL, *over, "seed=4")
    b = simulate(PVTOL, *over, "seed=4")
    c = simulate(PVTOL, *over, "seed=5")
    assert np.array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)
    loop = a.loop
    q = tuple(a.y[:8, 0])
    qm = loop.noise.measure(q, 0.0, SCALAR)
    assert qm[0] != q[0] and qm[1:] == list(q[1:])


@pytest.mark.parametrize("override, fragments", [
    ("perturbations.actuator_lag={u3: 0.1}", ["perturbations.actuator_lag.u3: plant 'pvtol' has no actuator signal 'u3'",
                                              "allowed: one of: u1, T_d, u2"]),
    ("perturbations.delay={u2: -0.1}", ["perturbations.delay", "delay of 'u2' must be > 0 s"]),
    ("perturbations.parameter_mismatch={mass: 0.1}", ["perturbations.parameter_mismatch.mass: plant 'pvtol' has no "
                                                      "parameter 'mass'", "allowed: one of: m, g, omega_n, k_s, k_t"]),
    ("perturbations.parameter_mismatch={m: -1.0}", ["perturbations.parameter_mismatch", "must be > -1"]),
    ("perturbations.sensor_noise={std: {z: 0.1}}", ["perturbations.sensor_noise.std.z: plant 'pvtol' has no state 'z'"]),
    ("perturbations.wind={random_std: [-1.0, 0.0]}", ["perturbations.wind.random_std", "must be >= 0"]),
])
def test_bad_perturbations_exit_2(tmp_path, override: str, fragments: list[str]) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "s.yaml"
    f.write_text(PVTOL)
    r = CliRunner().invoke(app, ["simulate", str(f), "--set", override, "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    for fragment in fragments:
        assert fragment in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "out").exists()


def test_wind_on_a_plant_without_a_force_input_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "s.yaml"
    f.write_text("name: t\nplant: {type: unicycle}\npath: {type: circle}\n")
    r = CliRunner().invoke(app, ["validate", str(f), "--set", "perturbations.wind={force: [1.0, 0.0]}"])
    assert r.exit_code == 2, r.output
    assert "takes no external force" in r.output
