"""Files a scenario reads (a waypoint CSV): resolved, read once, hashed, copied, embedded, replayed."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.util.inputs import scenario_sha256
from eatrun.io.mcap import inspect_mcap, mcap_attachment, mcap_eatrun_metadata
from eatrun.scenario.load import load_scenario, with_overrides

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]
MISSION = "x,y\n0,0\n2.5,1\n4.5,0\n6,1.5\n4.5,3\n2,2.5\n"
SCENARIO = """name: wp
plant: {type: pvtol}
path: {type: waypoints, file: FILE, speed: 1.4}
tracking: {method: ndeat}
initial: {mode: hover, error: {x: -0.5, y: -0.3}}
simulation: {duration: 2}
"""


@pytest.fixture
def mission(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A scenario in tmp/scen/ naming its CSV relatively (wp.csv, next to it); cwd is tmp/work."""
    scen = tmp_path / "scen"
    scen.mkdir()
    (scen / "wp.csv").write_text(MISSION)
    (scen / "wp.yaml").write_text(SCENARIO.replace("FILE", "wp.csv"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return scen / "wp.yaml"


def _simulate(*args: str) -> tuple[int, str, str]:
    res = runner.invoke(app, ["simulate", *args])
    return res.exit_code, res.stdout, res.stderr


def test_relative_file_names_resolve_from_the_scenario_file_and_set_from_cwd(mission: Path) -> None:
    loaded = load_scenario(mission)
    assert loaded.scenario.path.file == str(mission.parent / "wp.csv")  # not work/wp.csv
    assert loaded.inputs["path.file"].data == MISSION.encode()
    (Path.cwd() / "other.csv").write_text("0,0\n3,0\n")
    over = load_scenario(mission, ["path.file=other.csv"])  # --set: from the current directory
    assert over.scenario.path.file == str(Path.cwd() / "other.csv")
    assert over.inputs["path.file"].data == b"0,0\n3,0\n"
    code, _, err = _simulate(str(mission), "--set", "path.file=wp.csv", "--out", "x")
    assert code == 2 and f"waypoint file '{Path.cwd() / 'wp.csv'}' not found" in err and "current directory" in err
    assert not Path("x").exists()


def test_the_scenario_hash_covers_the_files_it_reads(mission: Path) -> None:
    text = mission.read_text()
    a = load_scenario(mission)
    assert a.sha256() == scenario_sha256(text, {"path.file": hashlib.sha256(MISSION.encode()).hexdigest()})
    assert a.sha256() != hashlib.sha256(text.encode()).hexdigest()
    (mission.parent / "wp.csv").write_text(MISSION.replace("4.5,0\n", "4.5,0.1\n"))
    b = load_scenario(mission)
    assert b.sha256() != a.sha256() and b.text == a.text
    # a reload of a loaded scenario uses the bytes it read, not the file as it is now
    again = with_overrides(a, ["tracking.method=sdeat"])
    assert again.inputs["path.file"].data == MISSION.encode() and again.scenario.path == a.scenario.path
    # a scenario that reads no file: the hash of its text, as before
    plain = load_scenario(ROOT / "scenarios" / "pvtol_delayed.yaml")
    assert plain.sha256() == hashlib.sha256(plain.text.encode()).hexdigest() and plain.inputs == {}


def test_the_run_embeds_every_file_and_a_rerun_is_byte_identical_however_the_file_changed(mission: Path) -> None:
    code, _, err = _simulate(str(mission), "--out", "r1")
    assert code == 0, err
    r1 = Path("r1")
    assert (r1 / "inputs" / "path.file" / "wp.csv").read_bytes() == MISSION.encode()
    man = json.loads((r1 / "manifest.json").read_text())
    sha = hashlib.sha256(MISSION.encode()).hexdigest()
    assert man["inputs"] == [{"key": "path.file", "path": str(mission.parent / "wp.csv"), "sha256": sha,
                              "bytes": len(MISSION), "copy": "inputs/path.file/wp.csv"}]
    assert man["scenario_sha256"] == scenario_sha256(mission.read_text(), {"path.file": sha})
    assert mcap_attachment(r1 / "log.mcap", "inputs/path.file/wp.csv") == MISSION.encode()
    assert json.loads(mcap_eatrun_metadata(r1 / "log.mcap")["inputs"]) == man["inputs"]
    assert "inputs/path.file/wp.csv" in [a["name"] for a in inspect_mcap(r1 / "log.mcap")["attachments"]]

    csv = mission.parent / "wp.csv"
    csv.write_text(MISSION.replace("4.5,0\n", "4.5,0.2\n"))  # one row edited
    code, out, err = _simulate(str(r1 / "log.mcap"), "--rerun", "--out", "r2")
    assert code == 0, err
    assert "rerun: path.file from the embedded copy r1/log.mcap#inputs/path.file/wp.csv" in err
    assert f"not from {csv}" in err
    assert (Path("r2") / "timeseries.csv").read_bytes() == (r1 / "timeseries.csv").read_bytes()
    assert (Path("r2") / "inputs" / "path.file" / "wp.csv").read_bytes() == MISSION.encode()
    rerun_of = json.loads((Path("r2") / "manifest.json").read_text())["rerun_of"]
    assert rerun_of["embedded_inputs"] == [{"key": "path.file", "path": str(csv), "sha256": sha,
                                            "from": "r1/log.mcap#inputs/path.file/wp.csv"}]
    # the edited file itself gives another run
    code, _, err = _simulate(str(mission), "--out", "edited")
    assert code == 0 and Path("edited/timeseries.csv").read_bytes() != (r1 / "timeseries.csv").read_bytes()

    csv.unlink()  # moved away: a log and a run folder still replay, byte for byte
    for source, name in ((r1 / "log.mcap", "r3"), (r1, "r4")):
        code, _, err = _simulate(str(source), "--rerun", "--out", name)
        assert code == 0, err
        assert (Path(name) / "timeseries.csv").read_bytes() == (r1 / "timeseries.csv").read_bytes(), name
    assert "from the embedded copy r1/inputs/path.file/wp.csv" in err
    # export rebuilds the log from the folder's copy, attachment included
    shutil.copytree(r1, "r5")
    (Path("r5") / "log.mcap").unlink()
    res = runner.invoke(app, ["export", "r5", "--to", "mcap"])
    assert res.exit_code == 0, res.output
    assert mcap_attachment(Path("r5") / "log.mcap", "inputs/path.file/wp.csv") == MISSION.encode()
    # a copy changed by hand is refused, not replayed
    (r1 / "inputs" / "path.file" / "wp.csv").write_text(MISSION.replace("6,1.5", "6,1.6"))
    code, _, err = _simulate(str(r1), "--rerun", "--out", "r6")
    assert code == 2 and "was changed" in err and not Path("r6").exists()


@pytest.mark.parametrize("cmd", ["compare", "sweep"])
def test_compare_and_sweep_reuse_the_bytes_the_scenario_read(mission: Path, cmd: str) -> None:
    """Their runs load the scenario again, in other processes: from the bytes read first (the
    file is gone by then)."""
    from eatrun.commands.compare import compare
    from eatrun.sweeps import make_spec, run_sweep

    loaded = load_scenario(mission, ["simulation.duration=0.5"])
    (mission.parent / "wp.csv").unlink()
    if cmd == "compare":
        out = compare(loaded, ["tt", "pf"], Path("c"), jobs=2, formats=("png",)).folder
        for m in ("tt", "pf"):
            assert (out / m / "inputs" / "path.file" / "wp.csv").read_bytes() == MISSION.encode()
            assert json.loads((out / m / "manifest.json").read_text())["scenario_sha256"] == loaded.sha256()
    else:
        res = run_sweep(loaded, make_spec(["tt", "pf"], ["initial.error.x=-0.5,0.5"]), Path("c"), jobs=2,
                        formats=("png",))
        # TT compiles (the waypoint path is in F); PF runs on scipy in worker processes, from the bytes
        assert sum(res.status_counts.values()) == 4 and res.engines == {"compiled": 2, "scipy": 2}
        man = json.loads((res.folder / "manifest.json").read_text())
        assert man["scenario_sha256"] == loaded.sha256() and man["inputs"][0]["key"] == "path.file"
        assert (res.folder / "inputs" / "path.file" / "wp.csv").read_bytes() == MISSION.encode()


def test_an_input_file_that_is_a_folder_or_unreadable_is_exit_2(mission: Path) -> None:
    os.mkdir("adir")
    code, _, err = _simulate(str(mission), "--set", "path.file=adir", "--out", "y")
    assert code == 2 and "is a folder" in err and "path.file" in err
