"""The Python API (eatrun.api): the same numbers and files as the CLI, errors as the CLI's."""

from __future__ import annotations

import json
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import eatrun
from eatrun.api import _override_texts
from eatrun.cli import app

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios" / "pvtol_delayed.yaml"
runner = CliRunner()


@pytest.fixture(scope="module")
def ndeat() -> eatrun.Run:
    return eatrun.simulate(eatrun.load_scenario(SCEN, overrides={"tracking.method": "ndeat"}))


def test_import_eatrun_is_light() -> None:
    code = "import sys, eatrun; print(sorted(m for m in ('numpy', 'pandas', 'pydantic', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert set(eatrun.__all__) <= set(dir(eatrun))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        eatrun.nope  # noqa: B018


@pytest.mark.parametrize("value, text", [
    ("ndeat", "k=ndeat"), (0.001, "k=0.001"), (1e-12, "k=1.0e-12"), (True, "k=true"), (None, "k=null"),
    (3, "k=3"), ([0.5, 0], "k=[0.5, 0]"), ({"T_d": [0, 20]}, "k={T_d: [0, 20]}"),
    ({"u2": 1, "T_d": 2}, "k={u2: 1, T_d: 2}"),  # in the order given, not sorted
])
def test_override_values_become_the_cli_texts(value: object, text: str) -> None:
    assert _override_texts({"k": value}) == [text]


def test_a_mapping_override_is_the_same_scenario_as_set() -> None:
    a = eatrun.load_scenario(SCEN, overrides={"perturbations.saturation.limits": {"T_d": [0, 20], "u2": [-1, 1]},
                                              "tracking.k_sigma": 0.002})
    b = eatrun.load_scenario(SCEN, overrides=["perturbations.saturation.limits={T_d: [0, 20], u2: [-1, 1]}",
                                              "tracking.k_sigma=0.002"])
    assert a.scenario == b.scenario and a.scenario.tracking.k_sigma == 0.002
    assert eatrun.load_scenario(a, {"tracking.method": "tt"}).scenario.tracking.method == "tt"


def test_simulate_writes_nothing_and_save_is_the_cli_run_folder(ndeat: eatrun.Run, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert list(tmp_path.iterdir()) == [] and ndeat.status == "completed"
    assert ndeat.scenario is not None and ndeat.scenario.tracking.method == "ndeat"
    ts = ndeat.timeseries
    assert isinstance(ts, pd.DataFrame) and list(ts.columns) == list(ndeat.columns) and len(ts) == 7501
    folder = ndeat.save(tmp_path / "api")
    res = runner.invoke(app, ["simulate", str(SCEN), "--set", "tracking.method=ndeat", "--out", str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    for name in ("timeseries.csv", "metrics.json", "scenario.resolved.yaml"):
        assert (folder / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert json.loads((folder / "manifest.json").read_text())["api"] == "eatrun.api.Run.save"
    assert "api" not in json.loads((tmp_path / "cli" / "manifest.json").read_text())
    with pytest.raises(eatrun.OutputError, match="exists"):
        ndeat.save(tmp_path / "api")


VOLATILE = {"started_utc", "wall_time_s", "simulation_wall_time_s"}


def _manifest(folder: Path) -> dict:
    def clean(o: object) -> object:
        return {k: clean(v) for k, v in o.items() if k not in VOLATILE} if isinstance(o, dict) else o
    return clean(json.loads((folder / "manifest.json").read_text()))  # type: ignore[return-value]


@pytest.mark.parametrize("how", ["save", "simulate_out"])
def test_the_cli_run_folder_is_the_api_run_folder_byte_for_byte(tmp_path: Path, how: str) -> None:
    """With the CLI's record ({}), every file of the folder the API writes is the CLI's, log.mcap
    included (the manifest up to its times), also with every metrics option set (which the API
    once ignored) and a waypoint file read."""
    wp = tmp_path / "wp.csv"
    wp.write_text("x,y\n0,0\n2.5,1\n4.5,0\n6,1.5\n")
    sets = ["tracking.method=sdeat", "simulation.duration=2", "metrics.hold_time=0.25", "metrics.window=[0.5, 1.5]",
            "metrics.path_search=0.4", "metrics.tolerance=0.08", f"path={{type: waypoints, file: '{wp}', speed: 1.4}}"]
    cli = tmp_path / "cli"
    res = runner.invoke(app, ["simulate", str(ROOT / "scenarios" / "pvtol_waypoints.yaml"), "--out", str(cli),
                              *[a for s in sets for a in ("--set", s)]])
    assert res.exit_code == 0, res.output
    sc = eatrun.load_scenario(ROOT / "scenarios" / "pvtol_waypoints.yaml", overrides=sets)
    if how == "save":
        folder = eatrun.simulate(sc).save(tmp_path / "api", record={})
    else:
        folder = eatrun.simulate(sc, out=tmp_path / "api", record={}).folder
    names = sorted(str(p.relative_to(cli)) for p in cli.rglob("*") if p.is_file())
    assert names == sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    assert "inputs/path.file/wp.csv" in names
    for name in names:
        if name != "manifest.json":
            assert (folder / name).read_bytes() == (cli / name).read_bytes(), name
    assert _manifest(folder) == _manifest(cli)
    m = json.loads((folder / "metrics.json").read_text())
    assert "window_rms" in m and m == eatrun.read_run(cli).metrics


def test_read_run_from_a_folder_and_from_the_log_alone(ndeat: eatrun.Run, tmp_path: Path) -> None:
    folder = ndeat.save(tmp_path / "r")
    for source in (folder, folder / "log.mcap"):
        back = eatrun.read_run(source)
        assert back.metrics == ndeat.metrics
        assert back.columns.keys() == ndeat.columns.keys()
        assert all(np.array_equal(back.columns[k], ndeat.columns[k], equal_nan=True) for k in ndeat.columns)
        assert back.scenario == ndeat.scenario
        with pytest.raises(eatrun.EatrunError, match="read back"):
            back.save(tmp_path / "again")
    with pytest.raises(eatrun.OutputError, match="neither a run folder nor a log.mcap"):
        eatrun.read_run(tmp_path / "missing")


def test_compare_rows_follow_the_methods_and_match_single_runs(ndeat: eatrun.Run) -> None:
    sc = eatrun.load_scenario(SCEN)
    table = eatrun.compare(sc, methods=["sdeat", "tt", "ndeat"])
    assert list(table["method"]) == ["sdeat", "tt", "ndeat"]
    row = table.set_index("method").loc["ndeat"]
    assert row["iae"] == ndeat.metrics["iae"] and row["convergence_time"] == ndeat.metrics["convergence_time"]
    assert table.attrs["runs"]["ndeat"].metrics == ndeat.metrics
    with pytest.raises(eatrun.ScenarioError, match="did you mean 'ndeat'"):
        eatrun.compare(sc, methods=["tt", "ndeta"])


def test_sweep_rows_are_the_cli_sweep_rows(tmp_path: Path) -> None:
    rows = eatrun.sweep(SCEN, grid={"perturbations.delta": [-0.2, 0.0, 0.2]}, methods=["tt", "ndeat"],
                        overrides={"simulation.duration": 2.0})
    res = runner.invoke(app, ["sweep", str(SCEN), "--methods", "tt,ndeat", "--grid", "perturbations.delta=-0.2,0,0.2",
                              "--set", "simulation.duration=2", "--out", str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    cli = pd.read_parquet(tmp_path / "cli" / "sweep.parquet")
    assert list(rows["method"]) == ["tt", "ndeat"] * 3
    pd.testing.assert_frame_equal(rows, cli)
    kept = eatrun.sweep(SCEN, grid={"perturbations.delta": "-0.2,0.2"}, overrides={"simulation.duration": 2.0},
                        out=tmp_path / "kept")
    assert (tmp_path / "kept" / "summary.md").exists() and len(kept) == 2
    with pytest.raises(eatrun.ScenarioError) as err:
        eatrun.sweep(SCEN, grid={"perturbations.delta": [-2]})
    assert err.value.file == "<--grid>" and err.value.key == "perturbations.delta"


def test_bad_overrides_are_scenario_errors_with_the_key() -> None:
    with pytest.raises(eatrun.ScenarioError) as err:
        eatrun.load_scenario(SCEN, overrides={"tracking.k_sigma": -1.0})
    assert err.value.file == "<--set>" and err.value.key == "tracking.k_sigma" and "> 0" in str(err.value)
    with pytest.raises(TypeError, match="not one string"):
        eatrun.load_scenario(SCEN, overrides="tracking.k_sigma=1")  # type: ignore[arg-type]
    with pytest.raises(eatrun.ScenarioError) as err:
        eatrun.load_scenario("nowhere.yaml")
    assert "not found" in str(err.value)


def test_the_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    ns = runpy.run_path(str(ROOT / "examples" / "api_tour.py"), run_name="example")
    out = ns["main"](tmp_path)
    assert out["run"].status == "completed" and (out["folder"] / "metrics.json").exists()
    assert list(out["table"]["method"]) == ["tt", "ndeat", "sdeat"] and len(out["rows"]) == 6


def test_the_cli_compare_folder_is_the_api_compare_folder(tmp_path: Path) -> None:
    scen = ROOT / "scenarios" / "integrator_fig3.yaml"
    res = runner.invoke(app, ["compare", str(scen), "--methods", "tt,sdeat", "--jobs", "1", "--out", str(tmp_path / "cli"),
                              "--set", "simulation.duration=3"])
    assert res.exit_code == 0, res.output
    table = eatrun.compare(scen, ["tt", "sdeat"], ["simulation.duration=3"], out=tmp_path / "api", jobs=1, record={})
    assert table.attrs["folder"] == tmp_path / "api" and list(table["method"]) == ["tt", "sdeat"]
    cli, api = tmp_path / "cli", tmp_path / "api"
    names = sorted(str(p.relative_to(cli)) for p in cli.rglob("*") if p.is_file())
    assert names == sorted(str(p.relative_to(api)) for p in api.rglob("*") if p.is_file())
    for name in names:
        if name.endswith("manifest.json"):
            assert _manifest(api / Path(name).parent) == _manifest(cli / Path(name).parent)
        elif not name.startswith("figures/"):
            assert (api / name).read_bytes() == (cli / name).read_bytes(), name
    memory = eatrun.compare(scen, ["tt", "sdeat"], ["simulation.duration=3"])  # no folder: the same table
    pd.testing.assert_frame_equal(memory, table)


def test_rerun_through_the_api_is_the_cli_rerun(ndeat: eatrun.Run, tmp_path: Path) -> None:
    first = ndeat.save(tmp_path / "first", record={})
    again = eatrun.simulate(eatrun.load_scenario(first / "log.mcap", rerun=True), out=tmp_path / "api", record={})
    res = runner.invoke(app, ["simulate", str(first / "log.mcap"), "--rerun", "--out", str(tmp_path / "cli")])
    assert res.exit_code == 0, res.output
    assert again.loaded is not None and again.loaded.provenance["rerun_of"]["kind"] == "log.mcap"
    for name in ("timeseries.csv", "metrics.json", "scenario.resolved.yaml", "log.mcap"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert (tmp_path / "api" / "timeseries.csv").read_bytes() == (first / "timeseries.csv").read_bytes()
    assert _manifest(tmp_path / "api") == _manifest(tmp_path / "cli")
    with pytest.raises(eatrun.ScenarioError, match="this is an MCAP log, not a scenario"):
        eatrun.load_scenario(first / "log.mcap")
