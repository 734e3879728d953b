"""An independent MCAP reader: the TypeScript library ``@mcap/core`` (npm) under Node.

``tests/js/check_mcap.js`` reads eatrun's logs with ``McapIndexedReader`` (summary, chunk and
message indexes, CRCs checked, chunks decompressed with ``fzstd``) and ``McapStreamReader``,
parses every JSON message and prints what it found; this test compares that with the run
folder's ``timeseries.csv``, ``metrics.json`` and ``scenario.resolved.yaml``. The Foxglove
channels (``/tf``, ``/scene``, ``/scene/path``) are checked by the script against the JSON
Schemas Foxglove publishes in ``@foxglove/schemas`` (their names, that the log's schema is the
published one, and every message's fields: all required ones there, none the schema lacks).

The npm packages are installed once into a cache folder outside the repository
(``$EATRUN_MCAP_CHECK_CACHE``, else ``$XDG_CACHE_HOME/eatrun-mcap-check`` or
``~/.cache/eatrun-mcap-check``) and reused; with a warm cache the test takes a few seconds.
It is skipped, with the reason, when ``node`` or ``npm`` is missing or the install fails
(for example offline).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from eatrun import __version__
from eatrun.cli import app
from eatrun.io.mcap import foxglove as fx
from eatrun.io.mcap.reader import iter_mcap_json
from eatrun.io.mcap.schemas import PERTURBATION_TOPIC, SAMPLE_TOPICS
from eatrun.io.output import read_csv

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = Path(__file__).parents[1] / "js" / "check_mcap.js"
PACKAGES = ("@mcap/core@2.2.2", "fzstd@0.1.1", "@foxglove/schemas@2.1.0")
"""Pinned, so a cached install is reused only for exactly these versions."""
INSTALL_TIMEOUT_S = 300
runner = CliRunner()


def _cache_root() -> Path:
    if os.environ.get("EATRUN_MCAP_CHECK_CACHE"):
        return Path(os.environ["EATRUN_MCAP_CHECK_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "eatrun-mcap-check"


def _install(npm: str) -> Path:
    """The ``node_modules`` folder holding PACKAGES, installed now if not cached; skips on failure."""
    key = "_".join(p.lstrip("@").replace("/", "-").replace("@", "-") for p in PACKAGES)
    home = _cache_root() / key
    modules = home / "node_modules"
    if (home / "complete").is_file():
        return modules
    home.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=home.parent))
    try:
        (tmp / "package.json").write_text(json.dumps({"name": "eatrun-mcap-check", "private": True}))
        try:
            proc = subprocess.run(
                [npm, "install", "--prefix", str(tmp), "--no-audit", "--no-fund", "--no-package-lock",
                 "--ignore-scripts", "--loglevel=error", "--fetch-retries=1", "--fetch-timeout=60000", *PACKAGES],
                check=False, capture_output=True, text=True, timeout=INSTALL_TIMEOUT_S, cwd=tmp)
        except subprocess.TimeoutExpired:
            pytest.skip(f"npm install {' '.join(PACKAGES)} did not finish in {INSTALL_TIMEOUT_S} s (offline?)")
        if proc.returncode != 0:
            lines = (proc.stderr or proc.stdout).strip().splitlines()
            why = [ln for ln in lines if " code " in ln or "errno" in ln.lower()][:2] or lines[:2]
            pytest.skip(f"npm install {' '.join(PACKAGES)} failed (offline?): {' | '.join(why)}")
        (tmp / "complete").write_text(" ".join(PACKAGES) + "\n")
        try:
            os.replace(tmp, home)  # atomic: a half-done install never looks complete
        except OSError:  # another process installed it meanwhile
            if not (home / "complete").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return modules


@pytest.fixture(scope="module")
def node_reader() -> tuple[str, dict[str, str]]:
    """(node executable, environment with NODE_PATH pointing at the cached packages)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node and npm are needed for the @mcap/core check; "
                    f"missing: {', '.join(n for n, p in (('node', node), ('npm', npm)) if p is None)}")
    modules = _install(npm)
    env = dict(os.environ, NODE_PATH=str(modules))
    return node, env


def _read_with_node(node_reader: tuple[str, dict[str, str]], *logs: Path) -> list[dict[str, Any]]:
    node, env = node_reader
    proc = subprocess.run([node, str(SCRIPT), *map(str, logs)], check=False, capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 0, f"@mcap/core rejected the log:\n{proc.stderr}"
    out = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [o["file"] for o in out] == [str(p) for p in logs]
    return out


def _same_column(got: list[Any], want: np.ndarray) -> bool:
    """Exactly equal, bit for bit (the node side gives null where the CSV has nan or inf)."""
    g = np.array([math.nan if v is None else v for v in got], dtype=float)
    w = np.where(np.isfinite(want), want, math.nan)
    return g.shape == w.shape and bool(np.array_equal(g.view(np.uint64), w.view(np.uint64))
                                       or np.array_equal(g, w, equal_nan=True)
                                       and np.array_equal(np.signbit(g), np.signbit(w)))


def _check_against_folder(got: dict[str, Any], folder: Path) -> None:
    csv = read_csv(folder / "timeseries.csv")
    metrics = json.loads((folder / "metrics.json").read_text())
    n = len(csv["t"])
    assert got["profile"] == "" and got["library"] == f"eatrun {__version__}"
    ch = got["channels"]
    scenario = yaml.safe_load((folder / "scenario.resolved.yaml").read_text())
    limits = bool(scenario["perturbations"]["saturation"]["enabled"])
    perturbed = any(c.startswith("F_wind_") or c.endswith(("_lag", "_delayed", "_measured")) for c in csv)
    sample_topics = (*SAMPLE_TOPICS, PERTURBATION_TOPIC) if perturbed else SAMPLE_TOPICS
    assert set(ch) == {*sample_topics, "/events", "/metrics", "/tf", "/scene", "/scene/path"} | (
        {"/limits"} if limits else set())
    assert all(c["messageEncoding"] == "json" and c["schemaEncoding"] == "jsonschema" for c in ch.values())
    assert {c["schema"] for c in ch.values()} == {"eatrun.State", "eatrun.Reference", "eatrun.Input", "eatrun.Error",
                                                  "eatrun.Tracking", "eatrun.Event", "eatrun.Metrics",
                                                  "foxglove.FrameTransforms", "foxglove.SceneUpdate"} | (
        {"eatrun.Limits"} if limits else set()) | ({"eatrun.Perturbation"} if perturbed else set())
    # Foxglove's channels, checked by the script against the schemas @foxglove/schemas publishes
    scenes = len(fx.scene_samples(n, scenario["simulation"]["output_dt"]))
    want = {"/tf": ("foxglove.FrameTransforms", scenes), "/scene": ("foxglove.SceneUpdate", scenes),
            "/scene/path": ("foxglove.SceneUpdate", 1)}
    assert {tp: (f["schema"], f["messages"]) for tp, f in got["foxglove"].items()} == want
    assert all(f["publishedSchema"] and f["errors"] == [] for f in got["foxglove"].values()), got["foxglove"]
    assert {tp: ch[tp]["count"] for tp in want} == {tp: c for tp, (_, c) in want.items()}
    assert all(ch[tp]["count"] == n for tp in sample_topics)
    assert ch["/metrics"]["count"] == 1
    ours = [d for _, _, d in iter_mcap_json(folder / "log.mcap", ["/events"])]  # the Python reader
    assert ch["/events"]["count"] == len(ours) >= 1
    st = got["statistics"]
    total = sum(c["count"] for c in ch.values())
    assert st["messageCount"] == got["streamedMessages"] == total
    assert st["chunkCount"] == got["chunkCount"] >= 1
    assert (st["channelCount"], st["schemaCount"], st["metadataCount"]) == (10 + limits + perturbed,
                                                                            9 + limits + perturbed, 1)
    assert st["messageStartTime"] == "0"
    # every CSV column, from its channel, equal to the CSV bit for bit
    meta = got["metadata"]["eatrun"]
    assert json.loads(meta["columns"]) == list(csv)
    where = json.loads(meta["column_topics"])
    for name, values in csv.items():
        assert _same_column(got["columns"][where[name]][name], values), name
    for tp in sample_topics:
        assert _same_column(got["columns"][tp]["t"], csv["t"]), tp
        assert got["logTimes"][tp] == ["0", str(round(csv["t"][-1] * 1e9))]
    assert _same_column(got["columns"]["/tracking"]["r_minus_t"], csv["r"] - csv["t"])
    assert got["events"] == [dict(d, logTime=got["events"][i]["logTime"]) for i, d in enumerate(ours)]
    assert got["events"][-1]["event"] == "end" and got["events"][-1]["status"] == metrics["status"]
    assert got["metrics"] == metrics
    assert got["attachments"]["scenario.resolved.yaml"] == (folder / "scenario.resolved.yaml").read_text()


def test_the_typescript_reader_reads_the_logs_and_they_match_the_csv(
        node_reader: tuple[str, dict[str, str]], tmp_path: Path) -> None:
    pvtol, diverged = tmp_path / "pvtol", tmp_path / "diverged"
    res = runner.invoke(app, ["simulate", str(ROOT / "scenarios" / "pvtol_delayed.yaml"), "--out", str(pvtol),
                              "--set", "simulation.duration=1", "--set", "tracking.method=ndeat"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["simulate", str(ROOT / "scenarios" / "integrator_fig3.yaml"), "--out", str(diverged),
                              "--set", "simulation.divergence_bound=2.0", "--set", "tracking.method=tt"])
    assert res.exit_code == 3, res.output
    perturbed = tmp_path / "perturbed"  # with a /perturbation channel
    res = runner.invoke(app, ["simulate", str(ROOT / "scenarios" / "pvtol_delayed.yaml"), "--out", str(perturbed),
                              "--set", "simulation.duration=1", "--set", "perturbations.actuator_lag={u2: 0.05}",
                              "--set", "perturbations.wind={force: [0.5, 0.0], gust_amplitude: [0.2, 0.1]}"])
    assert res.exit_code == 0, res.output
    exported = tmp_path / "exported"  # the log rebuilt from the CSV by `eatrun export --to mcap`
    shutil.copytree(pvtol, exported)
    res = runner.invoke(app, ["export", str(exported), "--to", "mcap", "--force"])
    assert res.exit_code == 0, res.output
    folders = [pvtol, diverged, perturbed, exported]
    for got, folder in zip(_read_with_node(node_reader, *(f / "log.mcap" for f in folders)), folders):
        _check_against_folder(got, folder)
    assert json.loads((diverged / "metrics.json").read_text())["status"] == "diverged"


def test_the_typescript_reader_rejects_a_truncated_log(node_reader: tuple[str, dict[str, str]],
                                                       tmp_path: Path) -> None:
    """The checker can fail: a log cut short is an error for it too (so a pass means something)."""
    folder = tmp_path / "run"
    res = runner.invoke(app, ["simulate", str(ROOT / "scenarios" / "integrator_fig3.yaml"), "--out", str(folder),
                              "--set", "simulation.duration=1"])
    assert res.exit_code == 0, res.output
    data = (folder / "log.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 100])
    node, env = node_reader
    proc = subprocess.run([node, str(SCRIPT), str(cut)], check=False, capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 1 and proc.stderr.strip()


def test_the_typescript_check_finds_a_message_that_is_not_foxglove_s(node_reader: tuple[str, dict[str, str]],
                                                                     tmp_path: Path) -> None:
    """The Foxglove check can fail: a missing required field, an invented field, a wrong type and
    a schema that is not the published one are each reported (so a pass means something)."""
    from mcap.writer import Writer

    good = {"timestamp": {"sec": 1, "nsec": 0}, "parent_frame_id": "world", "child_frame_id": "vehicle",
            "translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    no_rotation = {k: v for k, v in good.items() if k != "rotation"}
    invented = dict(good, scale=2.0)
    wrong_type = dict(good, timestamp={"sec": 1.5, "nsec": 0})
    path = tmp_path / "bad.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(fx.FRAME_TRANSFORMS, "jsonschema", fx.foxglove_schema_text(fx.FRAME_TRANSFORMS))
        cid = w.register_channel("/tf", "json", sid)
        edited = fx.foxglove_schema(fx.SCENE_UPDATE)
        edited["properties"]["entities"]["items"]["properties"]["colour"] = {"type": "string"}
        sid2 = w.register_schema(fx.SCENE_UPDATE, "jsonschema", json.dumps(edited).encode())
        w.register_channel("/scene", "json", sid2)
        for i, msg in enumerate((good, no_rotation, invented, wrong_type)):
            msg = {"transforms": [msg]}
            w.add_message(cid, log_time=i, publish_time=i, data=json.dumps(msg).encode())
        w.finish()
    (got,) = _read_with_node(node_reader, path)
    tf = got["foxglove"]["/tf"]
    assert tf["schema"] == "foxglove.FrameTransforms" and tf["publishedSchema"] is True and tf["messages"] == 4
    assert [e["logTime"] for e in tf["errors"]] == ["1", "2", "3"]
    why = [e["errors"] for e in tf["errors"]]
    assert why[0] == ["/tf.transforms[0]: required field rotation missing"]
    assert why[1] == ["/tf.transforms[0]: field scale is not in foxglove.FrameTransform"]
    assert why[2] == ["/tf.transforms[0].timestamp.sec: number where the schema has integer"]
    assert got["foxglove"]["/scene"]["publishedSchema"] is False


def test_the_typescript_reader_checks_the_log_of_a_plant_in_3d(node_reader: tuple[str, dict[str, str]],
                                                                 registries: None, tmp_path: Path) -> None:
    """A plugin plant that supplies its own 3D pose (tests/io/plugin_hover3d.py): /tf, /scene and
    /scene/path still have exactly the fields of Foxglove's published schemas."""
    f = tmp_path / "h.yaml"
    f.write_text("name: h\nplant: {type: hover3d}\n")
    res = runner.invoke(app, ["--plugin", str(Path(__file__).with_name("plugin_hover3d.py")), "simulate", str(f),
                              "--out", str(tmp_path / "run")])
    assert res.exit_code == 0, res.output
    (got,) = _read_with_node(node_reader, tmp_path / "run" / "log.mcap")
    _check_against_folder(got, tmp_path / "run")
