"""Registered perturbations (perturbations.custom): the example plugin's dead zone, sensor bias
and step disturbance against closed forms on the integrator, through simulate, compare and sweep
(on the scipy engine), and their validation (the plugin's Config, names against the plant)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import eatrun
from eatrun.cli import app
from eatrun.errors import ScenarioError
from eatrun.model import plugins as P
from eatrun.model.perturbations import PERTURBATIONS, RegisteredPerturbation
from eatrun.scenario.build import build_loop
from eatrun.scenario.load import load_scenario, load_scenario_text
from eatrun.util.strict import Strict

ROOT = Path(__file__).resolve().parents[2]
PERTS = ROOT / "examples" / "plugins" / "eatrun_perturbations.py"
DOUBLE = ROOT / "examples" / "plugins" / "eatrun_double_integrator.py"
DI_YAML = ROOT / "examples" / "plugins" / "double_integrator.yaml"
INTEGRATOR = ROOT / "scenarios" / "integrator_fig3.yaml"
TT = {"tracking.method": "tt", "tracking.form": "lyapunov"}
K_P, E0 = 0.5, -1.5  # integrator_fig3: u = u_des - K_p e, u_des = 1 m/s, e(0) = -1.5 m
runner = CliRunner()


def _integrator(custom: dict, **more: object) -> eatrun.Run:
    return eatrun.simulate(INTEGRATOR, {**TT, "perturbations.custom": custom, **more}, plugins=[PERTS])


def test_dead_zone_against_its_closed_form(registries):
    """x' = DZ(u) = u - w while u > w: e' = -K_p e - w, e(t) = (e0 + w/K_p) exp(-K_p t) - w/K_p."""
    w = 0.2
    run = _integrator({"dead_zone": {"width": {"u": w}}})
    c = run.columns
    assert run.status == "completed" and c["u"].min() > w  # the closed form's region throughout
    np.testing.assert_array_equal(c["u_applied"], c["u"] - np.clip(c["u"], -w, w))
    exact = (E0 + w / K_P) * np.exp(-K_P * c["t"]) - w / K_P
    assert np.abs(c["e_x"] - exact).max() < 1e-7
    loop = build_loop(run.scenario)
    assert not loop.plain and [type(p).__name__ for p in loop.custom_actuator] == ["DeadZone"]
    assert loop.custom_actuator[0].params == (w,)


def test_sensor_bias_against_its_closed_form(registries):
    """The controller sees x + b: e' = -K_p (e + b), e(t) = (e0 + b) exp(-K_p t) - b."""
    b = 0.1
    c = _integrator({"sensor_bias": {"bias": {"x": b}}}).columns
    exact = (E0 + b) * np.exp(-K_P * c["t"]) - b
    assert np.abs(c["e_x"] - exact).max() < 1e-7
    np.testing.assert_array_equal(c["x_measured"], c["x"] + b)
    np.testing.assert_array_equal(c["u"], 1.0 - K_P * (c["x_measured"] - c["x_des"]))


def test_step_disturbance_against_its_closed_form(registries):
    """x' = u + d from t0 on: e = e0 exp(-K_p t) before, then
    e(t0) exp(-K_p (t - t0)) + (d / K_p) (1 - exp(-K_p (t - t0)))."""
    d, t0 = 0.3, 2.0
    c = _integrator({"disturbance": {"rate": {"x": d}, "start": t0}}).columns
    t = c["t"]
    e_t0 = E0 * np.exp(-K_P * t0)
    s = np.maximum(t - t0, 0.0)
    exact = np.where(t < t0, E0 * np.exp(-K_P * t), e_t0 * np.exp(-K_P * s) + d / K_P * (1 - np.exp(-K_P * s)))
    assert np.abs(c["e_x"] - exact).max() < 1e-6
    np.testing.assert_array_equal(c["x_dot_disturbance"], np.where(t >= t0, d, 0.0))


class GainConfig(Strict):
    type: Literal["gain"] = "gain"
    k: float = 2.0


def gain_kernel(p: Any, o: int, t: Any, q: Any, a: Any) -> tuple[Any, ...]:
    return tuple(p[o] * v for v in a)


@dataclass(frozen=True)
class Gain(RegisteredPerturbation):
    """A test plugin's actuator perturbation: every signal times k."""

    kind: ClassVar[str] = "actuator"
    Config: ClassVar[type] = GainConfig
    kernel: ClassVar[Any] = staticmethod(gain_kernel)

    def make_params(self) -> list[float]:
        return [self.config.k]


def test_order_is_the_order_written(registries):
    """Two actuator perturbations compose in the order of perturbations.custom: a dead zone
    of 0.2 then a scale 2 (a test plugin) differs from the scale then the dead zone."""
    P.load_plugin(PERTS)
    P.register_perturbation("gain", Gain)
    text = "name: o\nplant: {type: integrator}\nsimulation: {duration: 1.0}\nperturbations:\n  custom:\n"
    first = eatrun.simulate(load_scenario_text(text + "    dead_zone: {width: {u: 0.2}}\n    gain: {}\n", "o.yaml"))
    second = eatrun.simulate(load_scenario_text(text + "    gain: {}\n    dead_zone: {width: {u: 0.2}}\n", "o.yaml"))
    u1, u2 = first.columns["u"], second.columns["u"]
    np.testing.assert_array_equal(first.columns["u_applied"], 2.0 * (u1 - np.clip(u1, -0.2, 0.2)))
    np.testing.assert_array_equal(second.columns["u_applied"], 2.0 * u2 - np.clip(2.0 * u2, -0.2, 0.2))
    assert list(first.scenario.perturbations.custom) == ["dead_zone", "gain"]
    api = eatrun.simulate(INTEGRATOR, {"simulation.duration": 1.0, "perturbations.custom": {
        "gain": {}, "dead_zone": {"width": {"u": 0.2}}}})  # a mapping override keeps its order
    assert list(api.scenario.perturbations.custom) == ["gain", "dead_zone"]
    np.testing.assert_array_equal(api.columns["u_applied"], 2.0 * api.columns["u"]
                                  - np.clip(2.0 * api.columns["u"], -0.2, 0.2))


def test_cli_simulate_compare_sweep_through_the_plugins(registries, tmp_path):
    """The double integrator (a plugin plant) with a dead zone (a plugin perturbation): simulate
    and sweep over the dead zone's width (the CLI), compare (the API, which the CLI's compare
    calls), all on the scipy engine."""
    pl = ["--plugin", str(DOUBLE), "--plugin", str(PERTS)]
    dz = ["--set", "perturbations.custom.dead_zone.width={ax: 0.3, ay: 0.3}",
          "--set", "perturbations.saturation.enabled=false", "--set", "simulation.duration=5"]
    res = runner.invoke(app, [*pl, "simulate", str(DI_YAML), *dz, "--out", str(tmp_path / "run")])
    assert res.exit_code == 0, res.output
    ts = pd.read_csv(tmp_path / "run" / "timeseries.csv")
    for a in ("ax", "ay"):
        np.testing.assert_allclose(ts[f"{a}_applied"], ts[a] - np.clip(ts[a], -0.3, 0.3), rtol=0, atol=1e-15)
    assert (ts["ax"].abs() < 0.3).any() and (ts["ax_applied"] == 0).any()  # the band is crossed
    from eatrun.report.tables import write_report

    write_report(tmp_path / "run", figures=False)  # (eatrun report without drawing)
    assert "registered perturbations (in order): dead_zone {width: {ax: 0.3, ay: 0.3}}" in \
        (tmp_path / "run" / "report.md").read_text()
    cmp = eatrun.compare(DI_YAML, ["tt", "ndeat"], dz[1::2]).set_index("method")  # (the CLI's: test_api)
    one = eatrun.simulate(DI_YAML, ["tracking.method=ndeat", *dz[1::2]])
    assert cmp.loc["ndeat", "iae"] == one.metrics["iae"] and cmp.loc["ndeat", "iae"] < cmp.loc["tt", "iae"]
    res = runner.invoke(app, [*pl, "sweep", str(DI_YAML), *dz, "--methods", "ndeat", "--jobs", "1",
                              "--grid", "perturbations.custom.dead_zone.width.ax=0:0.4:3", "--out", str(tmp_path / "sw")])
    assert res.exit_code == 0, res.output
    rows = pd.read_parquet(tmp_path / "sw" / "sweep.parquet")
    assert list(rows["perturbations.custom.dead_zone.width.ax"]) == [0.0, 0.2, 0.4]
    assert set(rows["engine"]) == {"scipy"} and set(rows["status"]) == {"completed"}
    assert "3 runs used the scipy engine" in (tmp_path / "sw" / "summary.md").read_text()
    ndeat = rows[rows["method"] == "ndeat"].set_index("perturbations.custom.dead_zone.width.ax")
    assert ndeat.loc[0.0, "iae"] < ndeat.loc[0.2, "iae"] < ndeat.loc[0.4, "iae"]  # a wider band tracks worse
    assert ndeat.loc[0.2, "iae"] == eatrun.simulate(DI_YAML, ["tracking.method=ndeat", *dz[1::2],
                                                     "perturbations.custom.dead_zone.width.ax=0.2"]).metrics["iae"]


def test_a_covered_loop_with_a_plugin_perturbation_falls_back_to_scipy(registries, tmp_path):
    """The integrator is covered by the compiled kernels; with a dead zone its runs use the scipy
    engine (kernel_spec sees ClosedLoop.plain False), and match the single runs."""
    from eatrun.engine import compiled as C

    P.load_plugin(PERTS)
    base = load_scenario(INTEGRATOR, ["tracking.method=tt", "tracking.form=lyapunov"])
    with_dz = load_scenario(INTEGRATOR, ["tracking.method=tt", "tracking.form=lyapunov",
                                         "perturbations.custom.dead_zone.width.u=0.2"])
    if C.HAVE_NUMBA:
        assert C.kernel_spec(build_loop(base.scenario), 1e6) is not None
    assert C.kernel_spec(build_loop(with_dz.scenario), 1e6) is None
    rows = eatrun.sweep(with_dz, grid={"perturbations.custom.dead_zone.width.u": [0.1, 0.2]}, methods=["tt", "ndeat"])
    assert set(rows["engine"]) == {"scipy"}
    tt = rows[rows["method"] == "tt"].set_index("perturbations.custom.dead_zone.width.u")
    assert tt.loc[0.2, "iae"] == _integrator({"dead_zone": {"width": {"u": 0.2}}}).metrics["iae"]


def test_rerun_and_logs_of_a_run_with_plugin_perturbations(registries, tmp_path):
    P.load_plugin(PERTS)
    custom = {"sensor_bias": {"bias": {"x": 0.1}}, "disturbance": {"rate": {"x": 0.3}, "start": 2.0}}
    folder = _integrator(custom).save(tmp_path / "a")
    res = runner.invoke(app, ["--plugin", str(PERTS), "simulate", str(folder / "log.mcap"), "--rerun",
                              "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "b" / "timeseries.csv").read_bytes() == (folder / "timeseries.csv").read_bytes()
    from eatrun.io.mcap.reader import inspect_mcap, read_mcap_columns

    cols = read_mcap_columns(folder / "log.mcap")
    np.testing.assert_array_equal(cols["x_dot_disturbance"], np.where(cols["t"] >= 2.0, 0.3, 0.0))
    channels = {c["topic"]: c for c in inspect_mcap(folder / "log.mcap")["channels"]}
    assert "/perturbation" in channels


@pytest.mark.parametrize("custom,key,message,allowed", [
    ("{rate_limit: {rate: 1}}", "perturbations.custom.rate_limit", "unknown perturbation type 'rate_limit'",
     "one of: dead_zone, sensor_bias, disturbance (a plugin's type needs its plugin loaded"),
    ("{dead_zon: {width: {u: 1}}}", "perturbations.custom.dead_zon",
     "unknown perturbation type 'dead_zon' (did you mean 'dead_zone'?)", "one of: dead_zone"),
    ("{dead_zone: {widht: {u: 0.1}}}", "perturbations.custom.dead_zone.widht",
     "unknown key (did you mean 'width'?)", "keys here: type, width"),
    ("{dead_zone: {width: {u: -0.1}}}", "perturbations.custom.dead_zone.width", "width of 'u' must be >= 0", None),
    ("{dead_zone: {width: {T_d: 0.1}}}", "perturbations.custom.dead_zone.width.T_d",
     "plant 'integrator' has no actuator signal 'T_d'", "one of: u"),
    ("{sensor_bias: {bias: {y: 0.1}}}", "perturbations.custom.sensor_bias.bias.y",
     "plant 'integrator' has no state 'y'", "one of: x"),
    ("{disturbance: {rate: {x: '1'}}}", "perturbations.custom.disturbance.rate.x", "'1' is not a number",
     "a number"),
    ("{disturbance: {type: dead_zone, rate: {x: 1}}}", "perturbations.custom.disturbance.type",
     "the type of this entry is its key 'disturbance', not 'dead_zone'", "'disturbance', or omit type"),
    ("[dead_zone]", "perturbations.custom", "must be a mapping", None),
])
def test_bad_plugin_perturbations_are_located_errors(registries, custom, key, message, allowed):
    P.load_plugin(PERTS)
    text = f"name: b\nplant: {{type: integrator}}\nperturbations:\n  custom: {custom}\n"
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(text, "b.yaml")
    found = getattr(info.value, "errors", [info.value])  # every error of the file
    e = next(x for x in found if x.key == key)
    assert (e.file, e.line) == ("b.yaml", 4)
    assert message in e.message
    if allowed is not None:
        assert e.allowed is not None and e.allowed.startswith(allowed)


def test_without_the_plugin_the_type_is_unknown_with_the_hint(registries, tmp_path):
    f = tmp_path / "dz.yaml"
    f.write_text("name: dz\nplant: {type: integrator}\nperturbations:\n  custom:\n    dead_zone: {width: {u: 0.2}}\n")
    res = runner.invoke(app, ["simulate", str(f), "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and not (tmp_path / "x").exists()
    assert f"{f}:5:16: perturbations.custom.dead_zone: unknown perturbation type 'dead_zone'" in res.output
    assert "none is registered" in res.output and "--plugin" in res.output


def test_registration_is_checked(registries):
    class NoType(Strict):
        k: float = 1.0

    @dataclass(frozen=True)
    class Bad(RegisteredPerturbation):
        kind: ClassVar[str] = "actuator"
        Config: ClassVar[type] = NoType
        kernel: ClassVar[Any] = staticmethod(gain_kernel)

    with pytest.raises(ValueError, match=r"type: Literal\['bad'\]"):
        P.register_perturbation("bad", Bad)
    with pytest.raises(ValueError, match="kind 'valve'; allowed: actuator, measurement, force"):
        P.register_perturbation("gain", type("G", (Gain,), {"kind": "valve"}))
    with pytest.raises(ValueError, match="subclass of eatrun.model.perturbations.RegisteredPerturbation"):
        P.register_perturbation("gain", GainConfig)  # type: ignore[arg-type]
    P.register_perturbation("gain", Gain)
    with pytest.raises(ValueError, match="registered twice"):
        P.register_perturbation("gain", Gain)
    assert "gain" in PERTURBATIONS


def test_schema_and_list_show_the_registered_types(registries):
    import jsonschema

    from eatrun.scenario.jsonschema import scenario_json_schema

    assert scenario_json_schema()["$defs"]["PerturbationsConfig"]["properties"]["custom"]["properties"] == {}
    P.load_plugin(PERTS)
    schema = scenario_json_schema()
    custom = schema["$defs"]["PerturbationsConfig"]["properties"]["custom"]
    assert set(custom["properties"]) == {"dead_zone", "sensor_bias", "disturbance"}
    good = {"name": "a", "plant": {"type": "integrator"},
            "perturbations": {"custom": {"dead_zone": {"width": {"u": 0.1}}}}}
    jsonschema.validate(good, schema)
    bad = json.loads(json.dumps(good))
    bad["perturbations"]["custom"]["dead_zone"]["widht"] = 1
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)
    res = runner.invoke(app, ["--plugin", str(PERTS), "list"])
    assert "custom.dead_zone" in res.output and "actuator: actuator dead zone" in res.output
