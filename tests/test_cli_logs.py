"""The log commands: ``eatrun export``, ``eatrun inspect`` and ``eatrun simulate --rerun``."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from click.testing import Result
from mcap.writer import Writer
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.io.mcap.reader import iter_mcap_json, mcap_eatrun_metadata, read_mcap_columns

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "pvtol_delayed.yaml"
SETS = ["--set", "simulation.duration=1", "--set", "tracking.method=ndeat"]


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One PVTOL run folder with both logs (1 s, NDEAT, with saturation events)."""
    out = tmp_path_factory.mktemp("base") / "run"
    res = runner.invoke(app, ["simulate", str(SCENARIO), "--out", str(out), *SETS])
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture
def run_dir(base: Path, tmp_path: Path) -> Path:
    """A private copy of the base run folder."""
    return Path(shutil.copytree(base, tmp_path / "run"))


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _messages(path: Path) -> list[tuple[str, int, object]]:
    return list(iter_mcap_json(path))


def _error(res: Result) -> str:
    """The message of a command that must have failed with exit code 2 (invalid input)."""
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    return res.stderr.strip()


# --------------------------------------------------------------------------------------------
# inspect


def test_inspect_prints_channels_counts_time_range_and_metadata(base: Path) -> None:
    res = runner.invoke(app, ["inspect", str(base / "log.mcap")])
    assert res.exit_code == 0, res.output
    out = res.stdout
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  /")}
    assert set(rows) == {"/state", "/reference", "/input", "/error", "/tracking", "/events", "/metrics", "/tf",
                         "/scene", "/scene/path", "/limits"}
    for topic in ("/state", "/reference", "/input", "/error", "/tracking"):
        assert rows[topic][2:] == ["json", "1001"], rows[topic]
    assert rows["/state"][1] == "eatrun.State" and rows["/metrics"][1:] == ["eatrun.Metrics", "json", "1"]
    # Foxglove's channels: /tf and /scene at 50 Hz (samples 0, 20, ..., 1000), the path once, the limits twice
    assert rows["/tf"][1:] == ["foxglove.FrameTransforms", "json", "51"]
    assert rows["/scene"][1:] == ["foxglove.SceneUpdate", "json", "51"]
    assert rows["/scene/path"][1:] == ["foxglove.SceneUpdate", "json", "1"]
    assert rows["/limits"][1:] == ["eatrun.Limits", "json", "2"]
    n_events = int(rows["/events"][3])
    assert f"messages: {5 * 1001 + n_events + 1 + 51 + 51 + 1 + 2} in " in out and " chunks" in out
    assert "time range: 0 s .. 1 s (0 .. 1000000000 ns, log time)" in out
    assert "scenario.resolved.yaml  application/yaml" in out
    assert "  eatrun:" in out and "    method          ndeat" in out and "    origin          simulate" in out
    # a run folder stands for its log.mcap
    again = runner.invoke(app, ["inspect", str(base)])
    assert again.exit_code == 0 and again.stdout == out


def test_inspect_scenario_prints_exactly_the_resolved_scenario(base: Path) -> None:
    res = runner.invoke(app, ["inspect", str(base / "log.mcap"), "--scenario"])
    assert res.exit_code == 0, res.output
    assert res.stdout == (base / "scenario.resolved.yaml").read_text()


def test_inspect_bad_inputs_exit_2_naming_the_file(base: Path, tmp_path: Path) -> None:
    missing = tmp_path / "missing.mcap"
    assert _error(runner.invoke(app, ["inspect", str(missing)])) == \
        f"error: {missing}: cannot open: No such file or directory"
    csv = base / "timeseries.csv"
    msg = _error(runner.invoke(app, ["inspect", str(csv)]))
    assert msg.startswith(f"error: {csv}: not an MCAP file")
    cut = tmp_path / "cut.mcap"
    data = (base / "log.mcap").read_bytes()
    for n in (len(data) - 1, len(data) // 2, 12):
        cut.write_bytes(data[:n])
        for extra in ([], ["--scenario"]):
            msg = _error(runner.invoke(app, ["inspect", str(cut), *extra]))
            assert msg.startswith(f"error: {cut}: truncated MCAP file"), msg
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert _error(runner.invoke(app, ["inspect", str(empty)])).startswith(f"error: {empty}: not an MCAP file")
    foreign = tmp_path / "foreign.mcap"  # a valid MCAP that eatrun did not write
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    assert runner.invoke(app, ["inspect", str(foreign)]).exit_code == 0
    msg = _error(runner.invoke(app, ["inspect", str(foreign), "--scenario"]))
    assert msg == f"error: {foreign}: no attachment named scenario.resolved.yaml"


# --------------------------------------------------------------------------------------------
# export


def test_export_to_csv_rebuilds_the_same_bytes(run_dir: Path) -> None:
    original = (run_dir / "timeseries.csv").read_bytes()
    (run_dir / "timeseries.csv").unlink()
    res = runner.invoke(app, ["export", str(run_dir), "--to", "csv"])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip() == f"{run_dir / 'timeseries.csv'} written"
    assert (run_dir / "timeseries.csv").read_bytes() == original


def test_export_to_mcap_rebuilds_the_same_messages(run_dir: Path) -> None:
    before = _messages(run_dir / "log.mcap")
    (run_dir / "log.mcap").unlink()
    res = runner.invoke(app, ["export", str(run_dir), "--to", "mcap"])
    assert res.exit_code == 0, res.output
    assert _messages(run_dir / "log.mcap") == before
    assert mcap_eatrun_metadata(run_dir / "log.mcap")["origin"] == "export"
    res = runner.invoke(app, ["inspect", str(run_dir / "log.mcap"), "--scenario"])
    assert res.stdout == (run_dir / "scenario.resolved.yaml").read_text()


@pytest.mark.parametrize("to,target", [("csv", "timeseries.csv"), ("mcap", "log.mcap")])
def test_export_refuses_an_existing_target_without_force(run_dir: Path, to: str, target: str) -> None:
    before = _listing(run_dir)
    msg = _error(runner.invoke(app, ["export", str(run_dir), "--to", to]))
    assert msg == f"error: {run_dir / target}: exists; pass --force to replace it"
    assert _listing(run_dir) == before
    res = runner.invoke(app, ["export", str(run_dir), "--to", to, "--force"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in run_dir.iterdir()) == sorted(before)  # no temporary file left
    if to == "csv":
        assert (run_dir / target).read_bytes() == before[target]


def test_export_bad_inputs_exit_2_and_write_nothing(run_dir: Path, tmp_path: Path) -> None:
    missing = tmp_path / "nope"
    assert _error(runner.invoke(app, ["export", str(missing), "--to", "csv"])) == \
        f"error: {missing}: no such run folder"
    file = run_dir / "metrics.json"
    assert _error(runner.invoke(app, ["export", str(file), "--to", "mcap"])).startswith(f"error: {file}: not a folder")
    res = runner.invoke(app, ["export", str(run_dir), "--to", "xml"])
    assert res.exit_code == 2 and "--to" in res.output
    # the source is missing
    (run_dir / "log.mcap").rename(tmp_path / "kept.mcap")
    (run_dir / "timeseries.csv").unlink()
    before = _listing(run_dir)
    msg = _error(runner.invoke(app, ["export", str(run_dir), "--to", "csv"]))
    assert msg == f"error: {run_dir / 'log.mcap'}: no such file; cannot build timeseries.csv without it"
    msg = _error(runner.invoke(app, ["export", str(run_dir), "--to", "mcap"]))
    assert msg == f"error: {run_dir}: no timeseries.csv; cannot build log.mcap without it"
    # the source is not an MCAP file
    (run_dir / "log.mcap").write_bytes(b"id,value\n1,2\n")
    msg = _error(runner.invoke(app, ["export", str(run_dir), "--to", "csv"]))
    assert msg.startswith(f"error: {run_dir / 'log.mcap'}: not an MCAP file")
    (run_dir / "log.mcap").unlink()
    assert _listing(run_dir) == before


# --------------------------------------------------------------------------------------------
# simulate --rerun


def _manifest(folder: Path) -> dict[str, object]:
    return json.loads((folder / "manifest.json").read_text())


def test_rerun_of_a_log_gives_a_byte_identical_csv_and_records_its_source(base: Path, tmp_path: Path) -> None:
    log = base / "log.mcap"
    out = tmp_path / "again"
    res = runner.invoke(app, ["simulate", str(log), "--rerun", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "timeseries.csv").read_bytes() == (base / "timeseries.csv").read_bytes()
    assert json.loads((out / "metrics.json").read_text()) == json.loads((base / "metrics.json").read_text())
    assert (out / "scenario.resolved.yaml").read_text() == (base / "scenario.resolved.yaml").read_text()
    m = _manifest(out)
    rerun_of = m["rerun_of"]
    assert isinstance(rerun_of, dict)
    resolved = (base / "scenario.resolved.yaml").read_text()
    assert rerun_of["path"] == str(log) and rerun_of["kind"] == "log.mcap"
    assert rerun_of["scenario_sha256"] == hashlib.sha256(resolved.encode()).hexdigest()
    assert rerun_of["original"]["scenario_file"] == str(SCENARIO)
    assert rerun_of["original"]["overrides"] == ["simulation.duration=1", "tracking.method=ndeat"]
    assert m["scenario_file"] == f"{log}#scenario.resolved.yaml" and m["overrides"] == []
    meta = mcap_eatrun_metadata(out / "log.mcap")
    assert meta["origin"] == "rerun" and json.loads(meta["rerun_of"]) == rerun_of
    # the same values in the new log
    assert all((a == b).all() for a, b in zip(read_mcap_columns(out / "log.mcap").values(),
                                              read_mcap_columns(log).values()))


def test_rerun_of_a_run_folder_uses_its_resolved_scenario(base: Path, tmp_path: Path) -> None:
    out = tmp_path / "again"
    res = runner.invoke(app, ["simulate", str(base), "--rerun", "--out", str(out), "--no-mcap"])
    assert res.exit_code == 0, res.output
    assert (out / "timeseries.csv").read_bytes() == (base / "timeseries.csv").read_bytes()
    assert not (out / "log.mcap").exists()
    rerun_of = _manifest(out)["rerun_of"]
    assert isinstance(rerun_of, dict)
    assert rerun_of["path"] == str(base) and rerun_of["kind"] == "run folder"
    assert rerun_of["original"]["scenario_sha256"] == _manifest(base)["scenario_sha256"]
    assert rerun_of["original"]["command"] == _manifest(base)["command"]
    # a rerun of the rerun remembers the chain
    out2 = tmp_path / "again2"
    assert runner.invoke(app, ["simulate", str(out), "--rerun", "--out", str(out2), "--no-mcap"]).exit_code == 0
    chain = _manifest(out2)["rerun_of"]
    assert isinstance(chain, dict) and chain["original"]["rerun_of"] == rerun_of
    assert (out2 / "timeseries.csv").read_bytes() == (base / "timeseries.csv").read_bytes()


def test_rerun_of_a_folder_without_its_yaml_uses_the_log(run_dir: Path, tmp_path: Path) -> None:
    (run_dir / "scenario.resolved.yaml").unlink()
    out = tmp_path / "again"
    res = runner.invoke(app, ["simulate", str(run_dir), "--rerun", "--out", str(out), "--no-mcap"])
    assert res.exit_code == 0, res.output
    rerun_of = _manifest(out)["rerun_of"]
    assert isinstance(rerun_of, dict)
    assert rerun_of["kind"] == "log.mcap" and rerun_of["path"] == str(run_dir / "log.mcap")
    assert (out / "timeseries.csv").read_bytes() == (run_dir / "timeseries.csv").read_bytes()


def test_rerun_applies_set_overrides(base: Path, tmp_path: Path) -> None:
    out = tmp_path / "changed"
    res = runner.invoke(app, ["simulate", str(base / "log.mcap"), "--rerun", "--out", str(out), "--no-mcap",
                              "--set", "simulation.duration=0.5", "--set", "tracking.method=sdeat"])
    assert res.exit_code == 0, res.output
    assert len((out / "timeseries.csv").read_text().splitlines()) == 1 + 501
    m = _manifest(out)
    assert m["overrides"] == ["simulation.duration=0.5", "tracking.method=sdeat"]
    assert "method: sdeat" in (out / "scenario.resolved.yaml").read_text()
    # a bad override names itself, and nothing is written
    bad = tmp_path / "bad"
    msg = _error(runner.invoke(app, ["simulate", str(base / "log.mcap"), "--rerun", "--out", str(bad),
                                     "--set", "tracking.k_sigma=0"]))
    assert msg.startswith("error: <--set>: tracking.k_sigma: 0 is out of range")
    assert not bad.exists()


def test_rerun_bad_inputs_exit_2_and_write_nothing(base: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    missing = tmp_path / "missing.mcap"
    assert _error(runner.invoke(app, ["simulate", str(missing), "--rerun", "--out", str(out)])) == \
        f"error: {missing}: no such file or folder"
    msg = _error(runner.invoke(app, ["simulate", str(SCENARIO), "--rerun", "--out", str(out)]))
    assert msg.startswith(f"error: {SCENARIO}: --rerun takes a log.mcap or a run folder")
    csv_as_log = tmp_path / "fake.mcap"
    csv_as_log.write_bytes((base / "timeseries.csv").read_bytes())
    msg = _error(runner.invoke(app, ["simulate", str(csv_as_log), "--rerun", "--out", str(out)]))
    assert msg.startswith(f"error: {csv_as_log}: not an MCAP file")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes((base / "log.mcap").read_bytes()[:-40])
    msg = _error(runner.invoke(app, ["simulate", str(cut), "--rerun", "--out", str(out)]))
    assert msg.startswith(f"error: {cut}: truncated MCAP file")
    empty = tmp_path / "empty_run"
    empty.mkdir()
    msg = _error(runner.invoke(app, ["simulate", str(empty), "--rerun", "--out", str(out)]))
    assert msg == f"error: {empty}: neither scenario.resolved.yaml nor log.mcap in this folder; nothing to rerun"
    # an MCAP log without --rerun is not a scenario
    msg = _error(runner.invoke(app, ["simulate", str(base / "log.mcap"), "--out", str(out)]))
    assert msg.startswith(f"error: {base / 'log.mcap'}: this is an MCAP log, not a scenario")
    assert "add --rerun" in msg
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mcap", "empty_run", "fake.mcap"]
    # an existing output folder is not replaced without --force
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    msg = _error(runner.invoke(app, ["simulate", str(base / "log.mcap"), "--rerun", "--out", str(out)]))
    assert "exists" in msg and (out / "keep.txt").read_text() == "mine"
