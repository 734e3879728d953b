"""Provenance of plugins (eatrun.model.provenance): every run folder's manifest.json and log.mcap
record the plugins loaded (module, file and SHA-256, or entry point with its distribution and
version) and which one provided each component; --rerun without a plugin the run used is exit 2
naming it."""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

import eatrun
from eatrun.cli import app
from eatrun.io.mcap.reader import mcap_eatrun_metadata
from eatrun.model import plugins as P
from eatrun.model import provenance as R
from eatrun.model.provenance import MissingPluginError

ROOT = Path(__file__).resolve().parents[2]
PLUGIN_DIR = ROOT / "examples" / "plugins"
DOUBLE = PLUGIN_DIR / "eatrun_double_integrator.py"
PERTS = PLUGIN_DIR / "eatrun_perturbations.py"
DI_YAML = PLUGIN_DIR / "double_integrator.yaml"
runner = CliRunner()
SHORT = ["simulation.duration=1"]


@pytest.fixture
def forget(registries):
    """``forget()``: this process as a new one, with only the built-in components and no plugin."""
    from eatrun.model.paths import PATHS
    from eatrun.model.perturbations import PERTURBATIONS
    from eatrun.model.plants import PLANTS
    from eatrun.model.tracking import METHODS

    saved = [(reg, dict(reg._entries)) for reg in (PLANTS, PATHS, METHODS, PERTURBATIONS)]
    controllers = {n: dict(PLANTS.get(n).controllers) for n in PLANTS}

    def forget() -> None:
        for reg, entries in saved:
            reg._entries.clear()
            reg._entries.update(entries)
        for n, c in controllers.items():
            PLANTS.get(n).controllers.clear()
            PLANTS.get(n).controllers.update(c)
        P._LOADED.clear()
        R._RECORDS.clear()
        R._PROVIDERS.clear()

    return forget


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _recorded(folder: Path) -> tuple[dict, dict]:
    manifest = json.loads((folder / "manifest.json").read_text())["plugins"]
    return manifest, json.loads(mcap_eatrun_metadata(folder / "log.mcap")["plugins"])


def test_a_run_folder_records_its_plugins_and_their_components(registries, tmp_path):
    pl = ["--plugin", str(DOUBLE), "--plugin", str(PERTS)]
    res = runner.invoke(app, [*pl, "simulate", str(DI_YAML), "--out", str(tmp_path / "run"), "--set", SHORT[0],
                              "--set", "perturbations.custom.dead_zone.width.ax=0.1"])
    assert res.exit_code == 0, res.output
    manifest, log = _recorded(tmp_path / "run")
    assert manifest == log
    assert manifest["loaded"] == [
        {"id": str(DOUBLE), "source": "file", "module": "eatrun_double_integrator", "path": str(DOUBLE),
         "sha256": _sha(DOUBLE)},
        {"id": str(PERTS), "source": "file", "module": "eatrun_perturbations", "path": str(PERTS),
         "sha256": _sha(PERTS)}]
    assert manifest["components"] == [
        {"component": "plant.type", "type": "double_integrator", "plugin": str(DOUBLE)},
        {"component": "controller.type", "type": "lqr", "plant": "double_integrator", "plugin": str(DOUBLE)},
        {"component": "perturbations.custom", "type": "dead_zone", "plugin": str(PERTS)}]


def test_a_run_without_plugins_records_none(forget, tmp_path):
    forget()
    folder = eatrun.simulate(ROOT / "scenarios" / "integrator_fig3.yaml", SHORT).save(tmp_path / "r")
    assert _recorded(folder) == ({"loaded": [], "components": []},) * 2


def test_built_in_components_of_a_plugin_run_are_not_listed(registries, tmp_path):
    """The perturbations plugin on the built-in integrator: only perturbations.custom is the plugin's."""
    folder = eatrun.simulate(ROOT / "scenarios" / "integrator_fig3.yaml",
                             [*SHORT, "perturbations.custom.sensor_bias.bias.x=0.1"], plugins=[PERTS]).save(tmp_path / "r")
    manifest, _ = _recorded(folder)
    assert manifest["components"] == [{"component": "perturbations.custom", "type": "sensor_bias", "plugin": str(PERTS)}]


def test_rerun_without_the_plugin_is_exit_2_naming_it(forget, tmp_path):
    res = runner.invoke(app, ["--plugin", str(DOUBLE), "--plugin", str(PERTS), "simulate", str(DI_YAML), "--set",
                              SHORT[0], "--set", "perturbations.custom.dead_zone.width.ax=0.1", "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    forget()  # a new process: nothing loaded
    for source in (tmp_path / "a", tmp_path / "a" / "log.mcap"):
        res = runner.invoke(app, ["simulate", str(source), "--rerun", "--out", str(tmp_path / "b")])
        assert res.exit_code == 2 and not (tmp_path / "b").exists()
        err = res.stderr.strip()
        assert err.count("\n") == 0 and err.startswith(f"error: {source}: the run used plant.type 'double_integrator', "
                                                       "controller.type 'lqr' from plugin eatrun_double_integrator "
                                                       f"(file {DOUBLE}, sha256 {_sha(DOUBLE)[:12]}...)")
        assert f"perturbations.custom 'dead_zone' from plugin eatrun_perturbations (file {PERTS}" in err
        assert f"load them: eatrun --plugin {DOUBLE} --plugin {PERTS} simulate ... --rerun" in err
        with pytest.raises(MissingPluginError, match="not loaded in this process"):
            eatrun.read_run(source)
    res = runner.invoke(app, ["--plugin", str(DOUBLE), "simulate", str(tmp_path / "a"), "--rerun", "--out",
                              str(tmp_path / "b")])
    assert res.exit_code == 2 and "from plugin eatrun_perturbations" in res.stderr
    assert "eatrun_double_integrator" not in res.stderr  # loaded now: only the missing one is named
    res = runner.invoke(app, ["--plugin", str(PERTS), "simulate", str(tmp_path / "a"),
                              "--rerun", "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "b" / "timeseries.csv").read_bytes() == (tmp_path / "a" / "timeseries.csv").read_bytes()


def test_rerun_with_a_changed_plugin_file_says_so(forget, tmp_path):
    copy = tmp_path / "eatrun_perturbations.py"
    shutil.copy(PERTS, copy)
    scen = ROOT / "scenarios" / "integrator_fig3.yaml"
    sets = ["--set", SHORT[0], "--set", "perturbations.custom.dead_zone.width.u=0.1"]
    res = runner.invoke(app, ["--plugin", str(copy), "simulate", str(scen), *sets, "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    before = _sha(copy)
    forget()
    copy.write_text(copy.read_text() + "\n# edited after the run\n")
    res = runner.invoke(app, ["--plugin", str(copy), "simulate", str(tmp_path / "a"), "--rerun",
                              "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    assert (f"rerun: perturbations.custom 'dead_zone' from {copy}, whose SHA-256 is now {_sha(copy)[:12]}..., "
            f"not the run's {before[:12]}...") in res.stderr
    rerun_of = json.loads((tmp_path / "b" / "manifest.json").read_text())["rerun_of"]
    assert rerun_of["plugins_changed"] == [{"component": "perturbations.custom", "type": "dead_zone",
                                            "plugin": str(copy), "recorded_sha256": before, "sha256": _sha(copy)}]


def test_an_entry_point_records_its_distribution_and_version(registries, tmp_path, monkeypatch):
    """An installed distribution (a .dist-info folder on sys.path, as pip leaves it) declaring the
    examples' entry point."""
    site = tmp_path / "site"
    info = site / "eatrun_plugin_examples-0.3.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: eatrun-plugin-examples\nVersion: 0.3.1\n")
    (info / "entry_points.txt").write_text("[eatrun.plugins]\nperturbations = eatrun_perturbations:register\n")
    (info / "top_level.txt").write_text("eatrun_perturbations\n")
    shutil.copy(PERTS, site / "eatrun_perturbations.py")
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    P._ENTRY_POINTS_LOADED[0] = False
    assert P.load_entry_points() == ["perturbations"]
    run = eatrun.simulate(ROOT / "scenarios" / "integrator_fig3.yaml", [*SHORT, "perturbations.custom.dead_zone.width.u=0.1"])
    folder = run.save(tmp_path / "r")
    manifest, log = _recorded(folder)
    assert manifest == log
    ep = next(r for r in manifest["loaded"] if r["source"] == "entry_point")
    assert ep == {"id": "entry_point:perturbations", "source": "entry_point", "entry_point": "perturbations",
                  "value": "eatrun_perturbations:register", "module": "eatrun_perturbations",
                  "distribution": "eatrun-plugin-examples", "version": "0.3.1",
                  "path": str((site / "eatrun_perturbations.py").resolve()),
                  "sha256": _sha(site / "eatrun_perturbations.py")}
    assert manifest["components"] == [{"component": "perturbations.custom", "type": "dead_zone",
                                       "plugin": "entry_point:perturbations"}]


def test_a_module_plugin_and_a_direct_registration(registries, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    P.load_plugin("eatrun_double_integrator")
    from test_custom_perturbations import Gain  # a class registered by the test itself, as a notebook would

    P.register_perturbation("gain", Gain)
    run = eatrun.simulate(DI_YAML, [*SHORT, "perturbations.custom.gain.k=1.5"])
    manifest, _ = _recorded(run.save(tmp_path / "r"))
    records = {r["id"]: r for r in manifest["loaded"]}
    assert records["eatrun_double_integrator"] == {"id": "eatrun_double_integrator", "source": "module",
                                                   "module": "eatrun_double_integrator", "path": str(DOUBLE),
                                                   "sha256": _sha(DOUBLE)}
    direct = records["module:test_custom_perturbations"]
    assert direct["source"] == "direct" and direct["path"] == str(Path(__file__).with_name("test_custom_perturbations.py"))
    assert {c["type"]: c["plugin"] for c in manifest["components"]} == {
        "double_integrator": "eatrun_double_integrator", "lqr": "eatrun_double_integrator",
        "gain": "module:test_custom_perturbations"}


def test_export_and_sweep_keep_the_record(forget, tmp_path, monkeypatch):
    P.load_plugin(DOUBLE)
    folder = eatrun.simulate(DI_YAML, SHORT).save(tmp_path / "r")
    recorded = _recorded(folder)[0]
    (folder / "log.mcap").unlink()
    forget()  # the exporting process loads the plugin by its module name: its record is not the run's
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))
    res = runner.invoke(app, ["--plugin", "eatrun_double_integrator", "export", str(folder), "--to", "mcap"])
    assert res.exit_code == 0, res.output
    assert [r["source"] for r in R.loaded_records()] == ["module"]
    assert json.loads(mcap_eatrun_metadata(folder / "log.mcap")["plugins"]) == recorded
    assert recorded["loaded"][0]["source"] == "file"
    eatrun.sweep(DI_YAML, grid={"initial.error.x": [-1.0, 1.0]}, overrides=SHORT, out=tmp_path / "sw")
    sweep = json.loads((tmp_path / "sw" / "manifest.json").read_text())["plugins"]
    assert [c["type"] for c in sweep["components"]] == ["double_integrator", "lqr"]
