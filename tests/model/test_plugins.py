"""Plugins (eatrun.model.plugins): the example double integrator + LQR of examples/plugins, loaded
from a file, a module name or an entry point, through the CLI, the API and worker processes."""

from __future__ import annotations

import importlib.metadata
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import eatrun
from eatrun.cli import app
from eatrun.errors import ScenarioError
from eatrun.model import plugins as P
from eatrun.model.paths import PATHS
from eatrun.model.plants import PLANTS
from eatrun.model.tracking import METHODS
from eatrun.scenario.build import build_loop
from eatrun.scenario.load import load_scenario, load_scenario_text
from eatrun.util.xp import ARRAY, SCALAR

ROOT = Path(__file__).resolve().parents[2]
PLUGIN_DIR = ROOT / "examples" / "plugins"
PLUGIN = PLUGIN_DIR / "eatrun_double_integrator.py"
YAML = PLUGIN_DIR / "double_integrator.yaml"
runner = CliRunner()


def _loop(registries_: None, *overrides: str):
    P.load_plugin(PLUGIN)
    return build_loop(load_scenario(YAML, list(overrides)).scenario)


def _central_g(ctrl, q, r, h=1e-4):
    """g = dV/dr by the fourth-order central difference, the reference of the tests."""
    def V(rr):
        X, Y = ctrl.path.flat(rr, ctrl.path_order, SCALAR)
        return ctrl.evaluate(q, rr, 0.0, (X, Y), SCALAR).V
    return (-V(r + 2 * h) + 8 * V(r + h) - 8 * V(r - h) + V(r - 2 * h)) / (12 * h)


@pytest.mark.parametrize("controller,path,derivation", [
    ("lqr", "circle", "analytic"),
    ("lqr_auto", "circle", "complex_step"),
    ("lqr_auto", "sine", "complex_step"),
    ("lqr_auto", "lemniscate", "complex_step"),
    ("lqr_auto", "waypoints", "central"),  # piecewise: not complex-safe, found by the probe
])
def test_g_equals_central_difference(registries, controller, path, derivation):
    extra = ["path={type: waypoints, points: [[0, 0], [2, 1], [3, 3], [1, 4]], speed: 1.0}"] \
        if path == "waypoints" else [f"path.type={path}"]
    loop = _loop(registries, f"controller.type={controller}", *extra)
    ctrl = loop.controller
    assert ctrl.g_derivation == derivation
    rng = np.random.default_rng(18)
    worst = 0.0
    for _ in range(40):
        q = tuple(float(v) for v in rng.normal(0.0, 1.5, 4))
        r = float(rng.uniform(0.2, 4.0))
        ref = loop.path.flat(r, 2, SCALAR)
        g = ctrl.evaluate(q, r, 0.0, ref, SCALAR).g
        assert isinstance(g, float)
        ref_g = _central_g(ctrl, q, r)
        worst = max(worst, abs(g - ref_g) / max(abs(ref_g), 1e-3))
    assert worst < 1e-6


def test_derived_g_on_arrays_matches_analytic(registries):
    """Over output samples (arrays), the complex step and the central difference give the analytic g."""
    P.load_plugin(PLUGIN)
    s = load_scenario(YAML, ["controller.type=lqr"]).scenario
    analytic = build_loop(s)
    auto = build_loop(load_scenario(YAML, ["controller.type=lqr_auto"]).scenario)
    central_cls = type("LQRCentral", (sys.modules[type(auto.controller).__module__].LQRAutoController,),
                       {"g_method": "central"})
    central = central_cls(auto.controller.config, auto.controller.plant).bind(auto.path, 2, 4)
    assert central.g_derivation == "central"
    rng = np.random.default_rng(5)
    q = tuple(rng.normal(0.0, 1.0, 50) for _ in range(4))
    r = rng.uniform(0.0, 6.0, 50)
    ref = analytic.path.flat(r, 2, ARRAY)
    g = analytic.controller.evaluate(q, r, 0.0, ref, ARRAY).g
    for ctrl in (auto.controller, central):
        other = ctrl.evaluate(q, r, 0.0, ref, ARRAY).g
        np.testing.assert_allclose(other, g, rtol=1e-6, atol=1e-9)


def test_lqr_gains_solve_the_riccati_equation(registries):
    loop = _loop(registries)
    k_p, k_v, p11, p12, p22 = loop.controller.params
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    Pm = np.array([[p11, p12], [p12, p22]])
    residual = A.T @ Pm + Pm @ A - Pm @ B @ B.T @ Pm + np.eye(2)  # Q = I, R = 1
    assert np.abs(residual).max() < 1e-12
    # Q = I, R = 1: k_p = 1, k_v = sqrt(3) (closed form of the double integrator's LQR)
    assert k_p == pytest.approx(1.0, rel=1e-12) and k_v == pytest.approx(np.sqrt(3.0), rel=1e-12)


@pytest.mark.parametrize("controller", ["lqr", "lqr_auto"])
def test_ndeat_V_and_sdeat_V2_never_increase(registries, controller):
    """Without saturation dV/dt = -e^T (Q + K^T R K) e - k_sigma g^2 <= 0 under NDEAT, and
    dV2/dt <= 0 under SDEAT (V2 = V + a_rt (r - t)^2 / 2)."""
    P.load_plugin(PLUGIN)
    base = [f"controller.type={controller}", "perturbations.saturation.enabled=false"]
    runs = {m: eatrun.simulate(YAML, base + [f"tracking.method={m}"]) for m in ("tt", "ndeat", "sdeat")}
    for run in runs.values():
        assert run.status == "completed"
    V = runs["ndeat"].columns["V"]
    assert V[0] > 1.0 and np.all(np.diff(V) <= 1e-9 * V[0])
    c = runs["sdeat"].columns
    V2 = c["V"] + 0.5 * runs["sdeat"].scenario.tracking.a_rt * (c["r"] - c["t"]) ** 2
    assert np.all(np.diff(V2) <= 1e-9 * V2[0])
    assert runs["ndeat"].metrics["iae"] < runs["tt"].metrics["iae"]


def test_analytic_and_derived_g_give_the_same_runs(registries):
    P.load_plugin(PLUGIN)
    for m in ("tt", "ndeat", "sdeat"):
        a = eatrun.simulate(YAML, [f"tracking.method={m}", "controller.type=lqr"])
        b = eatrun.simulate(YAML, [f"tracking.method={m}", "controller.type=lqr_auto"])
        np.testing.assert_allclose(b.columns["x"], a.columns["x"], rtol=0, atol=1e-7)
        np.testing.assert_allclose(b.columns["r"], a.columns["r"], rtol=0, atol=1e-7)


def test_unregistered_type_is_an_error_with_the_plugin_hint(registries):
    with pytest.raises(ScenarioError) as info:
        load_scenario(YAML)
    e = info.value
    assert (e.line, e.col, e.key) == (5, 9, "plant.type")
    assert "unknown plant type 'double_integrator'" in e.message
    assert "integrator, pvtol, unicycle" in e.allowed and "--plugin" in e.allowed
    res = runner.invoke(app, ["simulate", str(YAML), "--out", "unused"])
    assert res.exit_code == 2
    assert f"{YAML}:5:9: plant.type: unknown plant type" in res.output and "--plugin" in res.output
    text = "name: x\nplant: {type: pvtol}\ncontroller: {type: lqr}\n"
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(text, "f.yaml")
    assert (info.value.line, info.value.key) == (3, "controller.type") and "--plugin" in info.value.allowed


def test_plugin_load_errors_exit_2(registries, tmp_path):
    res = runner.invoke(app, ["--plugin", str(tmp_path / "missing.py"), "list"])
    assert res.exit_code == 2 and "missing.py: no such file" in res.output
    bad = tmp_path / "bad.py"
    bad.write_text("def register():\n    raise RuntimeError('boom')\n")
    res = runner.invoke(app, ["--plugin", str(bad), "list"])
    assert res.exit_code == 2 and "bad.py: RuntimeError: boom" in res.output
    res = runner.invoke(app, ["--plugin", "no_such_module_eatrun", "list"])
    assert res.exit_code == 2 and "cannot import it" in res.output


def test_cli_simulate_compare_sweep(registries, tmp_path):
    pl = ["--plugin", str(PLUGIN)]
    res = runner.invoke(app, [*pl, "simulate", str(YAML), "--out", str(tmp_path / "run"), "--no-mcap"])
    assert res.exit_code == 0, res.output
    header = (tmp_path / "run" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["t", "r", "sigma", "V", "x", "vx", "y", "vy"] and "ax_applied" in header
    res = runner.invoke(app, [*pl, "compare", str(YAML), "--out", str(tmp_path / "cmp"), "--jobs", "2",
                              "--no-mcap", "--format", "svg"])
    assert res.exit_code == 0, res.output
    assert {p.name for p in (tmp_path / "cmp").iterdir()} >= {"tt", "ndeat", "sdeat", "comparison.csv"}
    assert (tmp_path / "cmp" / "figures" / "xy_sigma.png").exists()
    res = runner.invoke(app, [*pl, "sweep", str(YAML), "--grid", "initial.error.x=-1,1", "--methods", "tt,ndeat",
                              "--jobs", "2", "--out", str(tmp_path / "sw")])
    assert res.exit_code == 0, res.output
    summary = (tmp_path / "sw" / "summary.md").read_text()
    assert "4 runs used the scipy engine" in summary


def test_api_plugins(registries, tmp_path):
    run = eatrun.simulate(YAML, {"tracking.method": "ndeat"}, plugins=[str(PLUGIN)])
    assert run.status == "completed" and run.scenario.plant.type == "double_integrator"
    table = eatrun.compare(YAML, methods=["tt", "sdeat"], plugins=[PLUGIN])
    assert list(table["method"]) == ["tt", "sdeat"]
    rows = eatrun.sweep(YAML, grid={"initial.error.y": [0.0, 0.5]}, plugins=[PLUGIN])
    assert len(rows) == 2 and set(rows["status"]) == {"completed"} and set(rows["engine"]) == {"scipy"}
    assert P.loaded_plugins() == [str(PLUGIN.resolve())]


def _has_plant(name: str) -> bool:
    from eatrun.model.plants import PLANTS as plants

    return name in plants


def test_plugins_reach_spawned_workers(registries):
    """A spawned worker starts without the plugin; the initializer (compare) and the task's plugin
    list (sweeps' ScipyChunk) load it there."""
    P.load_plugin(PLUGIN)
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn) as pool:
        assert pool.submit(_has_plant, "double_integrator").result() is False
    with ProcessPoolExecutor(1, mp_context=spawn, initializer=P.load_plugins, initargs=(P.loaded_plugins(),)) as pool:
        assert pool.submit(_has_plant, "double_integrator").result() is True
    from eatrun.sweeps.tasks import ScipyChunk, run_task

    loaded = load_scenario(YAML)
    chunk = ScipyChunk([(0, loaded.text, loaded.source, [])], [None], plugins=P.loaded_plugins())
    with ProcessPoolExecutor(1, mp_context=spawn) as pool:
        out = pool.submit(run_task, chunk).result()
    assert out.engine == "scipy" and out.metrics[0]["status"] == "completed"


def test_entry_point_loading(registries, monkeypatch):
    """The entry point that examples/plugins/pyproject.toml declares, as an installed
    distribution would expose it (importlib.metadata monkeypatched: nothing is installed)."""
    import tomllib

    project = tomllib.loads((PLUGIN_DIR / "pyproject.toml").read_text())["project"]
    declared = project["entry-points"][P.ENTRY_POINT_GROUP]
    assert declared == {"double_integrator": "eatrun_double_integrator:register",
                        "perturbations": "eatrun_perturbations:register"}
    assert project["name"] and "eatrun" in project["dependencies"]
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    ep = importlib.metadata.EntryPoint(name="double_integrator", value=declared["double_integrator"],
                                       group=P.ENTRY_POINT_GROUP)
    calls = []

    def fake(group=None, **kw):
        calls.append(group)
        return [ep] if group == P.ENTRY_POINT_GROUP else []

    monkeypatch.setattr(importlib.metadata, "entry_points", fake)
    P._ENTRY_POINTS_LOADED[0] = False
    assert "double_integrator" not in PLANTS
    assert P.load_entry_points() == ["double_integrator"]
    assert "double_integrator" in PLANTS and set(PLANTS.get("double_integrator").controllers) == {"lqr", "lqr_auto"}
    assert P.load_entry_points() == [] and calls == [P.ENTRY_POINT_GROUP]  # once per process
    run = eatrun.simulate(YAML)
    assert run.status == "completed"


def test_module_name_plugin_and_schema(registries, monkeypatch):
    from eatrun.scenario.jsonschema import scenario_json_schema

    before = scenario_json_schema()
    assert "DoubleIntegratorConfig" not in before["$defs"]
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    assert P.load_plugin("eatrun_double_integrator") == "eatrun_double_integrator"
    assert P.load_plugin("eatrun_double_integrator") == "eatrun_double_integrator"  # twice: nothing more
    schema = scenario_json_schema()
    consts = {s["$ref"].rsplit("/", 1)[1] for s in schema["properties"]["plant"]["anyOf"]}
    assert "DoubleIntegratorConfig" in consts
    ctrl = {schema["$defs"][s["$ref"].rsplit("/", 1)[1]]["properties"]["type"]["const"]
            for s in schema["properties"]["controller"]["anyOf"]}
    assert {"lqr", "lqr_auto", "flat_linear"} <= ctrl
    q = schema["$defs"]["LQRConfig"]["properties"]["q_position"]
    assert q["exclusiveMinimum"] == 0 and "1/m^2" in q["description"]


@pytest.mark.parametrize("override,key,message,allowed", [
    ("controller.q_position=-1", "controller.q_position", "-1 is out of range", "a number > 0"),
    ("controller.q_pos=1", "controller.q_pos", "unknown key (did you mean 'q_position'?)",
     "keys here: type, q_position, q_velocity, r_input"),
    ("perturbations.saturation.limits={T_d: [0, 1]}", "perturbations.saturation.limits.T_d",
     "unknown actuator signal 'T_d' for plant 'double_integrator'", "one of: ax, ay"),
])
def test_plugin_sections_map_errors_like_built_ins(registries, override, key, message, allowed):
    P.load_plugin(PLUGIN)
    with pytest.raises(ScenarioError) as info:
        load_scenario(YAML, [override])
    e = info.value
    assert (e.file, e.key, e.allowed) == ("<--set>", key, allowed)
    assert e.message == f"{message} (from --set '{override}')"


def test_figures_of_a_plugin_plant(registries, tmp_path):
    """A planar plugin plant gets xy_sigma (titled with its type) and inputs (found by the
    ``*_applied`` columns: ax, ay)."""
    from eatrun.io.rundata import load_run_data
    from eatrun.report.inputs import _input_names
    from eatrun.report.plots import figure_names, figures_for

    P.load_plugin(PLUGIN)
    for m in ("tt", "ndeat"):
        eatrun.simulate(YAML, {"tracking.method": m}).save(tmp_path / m, mcap=False)
    runs = {m: load_run_data(tmp_path / m) for m in ("tt", "ndeat")}
    assert figure_names(runs) == ["xy_sigma", "inputs", "tradeoff"]
    assert _input_names(runs) == ["ax", "ay"]
    figs = figures_for(runs)
    assert figs["xy_sigma"]._suptitle.get_text().startswith("double_integrator: ")
    assert [a.get_ylabel() for a in figs["inputs"].axes][:2] == ["ax [m/s^2]", "ay [m/s^2]"]
