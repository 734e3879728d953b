"""Fault injection (issue 8): signals during simulate, compare and reproduce, unwritable and full
output locations, missing inputs, existing outputs, and numerical faults.

Signals go to ``eatrun`` subprocesses (``python -c 'from eatrun.cli import main; main()'``, the
console entry point) once they are working: a temporary folder of theirs exists (and, for
compare and reproduce, a first run or experiment inside it has finished). Then: exit code 130
after SIGINT and 143 after SIGTERM, no traceback, no temporary name left, no process left in
the process group, and every file under a final name complete. An interrupted ``compare`` leaves
no OUT at all (its runs are assembled inside OUT's temporary folder); an interrupted
``reproduce`` keeps the experiments that finished, each complete.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Self

import pytest
import yaml
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.sweeps import read_partial

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
runner = CliRunner()
ENTRY = "from eatrun.cli import main; main()"
SLOW_WRITE = """
import os, time, eatrun.io.output as o
_fdopen = os.fdopen
class Slow:
    def __init__(self, f): self.f = f
    def __enter__(self): return self
    def __exit__(self, *a): return self.f.__exit__(*a)
    def write(self, data):
        half = len(data) // 2
        self.f.write(data[:half]); self.f.flush()
        open(os.environ["EATRUN_TEST_MARK"], "w").close()
        time.sleep(30)
        self.f.write(data[half:])
o.os = type("os", (), {**{k: getattr(os, k) for k in dir(os) if not k.startswith("__")},
                        "fdopen": staticmethod(lambda *a, **k: Slow(_fdopen(*a, **k)))})
"""
"""Prelude for the subprocess: every atomic write stops halfway (after touching a marker file)."""
TEMP_MARKS = (".part", ".tmp", ".old-")


def _start(args: list[str], cwd: Path, prelude: str = "", env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", prelude + "\n" + ENTRY, *args], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            env={**os.environ, **(env or {})})


def _wait_for(cond: Callable[[], bool], proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"finished (exit {proc.returncode}) before the signal: {out[-300:]} {err[-600:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("the process never started working")
        time.sleep(0.02)


def _temps(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.name.startswith(".") and any(m in p.name for m in TEMP_MARKS)]


def _assert_complete(root: Path) -> int:
    """Every file under ``root`` is complete for its format; returns how many were checked."""
    n = 0
    for p in sorted(root.rglob("*")):
        if not p.is_file():
            continue
        n += 1
        data = p.read_bytes()
        if p.suffix == ".json":
            json.loads(data)
        elif p.suffix == ".yaml":
            yaml.safe_load(data)
        elif p.suffix == ".csv":
            lines = data.decode().split("\n")
            assert lines[-1] == "", f"{p}: no final newline"
            width = len(lines[0].split(","))
            assert all(len(line.split(",")) == width for line in lines[1:-1]), f"{p}: ragged rows"
        elif p.suffix == ".png":
            assert data.endswith(b"IEND\xaeB`\x82"), f"{p}: truncated PNG"
        elif p.suffix == ".svg":
            assert data.rstrip().endswith(b"</svg>"), f"{p}: truncated SVG"
        elif p.suffix == ".mcap":
            assert data.endswith(b"\x89MCAP0\r\n"), f"{p}: truncated MCAP"
        elif p.suffix == ".md":
            assert data.endswith(b"\n"), f"{p}: truncated markdown"
    return n


def _finish(proc: subprocess.Popen[str], sig: int, cwd: Path) -> str:
    """Wait for the signalled process; check its exit code, output, temporaries and process group.

    A process that does not end (or leaves one holding its output pipes) fails the test with the
    processes of its group still alive and what it printed, then they are killed: an interrupted
    reproduce hung so twice (sessions 8 and 10) and neither hang could be reproduced alone."""
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired as exc:
        main = proc.poll()  # None: the command itself had not exited
        left = _group(proc.pid)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        said = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else exc.stderr
        pytest.fail(f"the output pipes stayed open 120 s after the signal; the command "
                    f"{'was still running' if main is None else f'had exited with {main}'}; alive in its "
                    f"process group: {left}; stderr: {(said or '')[-600:]!r}")
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], (proc.returncode, out, err)
    assert ("interrupted" if sig == signal.SIGINT else "terminated (SIGTERM)") in err
    assert "Traceback" not in out + err, err
    assert _temps(cwd) == [], _temps(cwd)
    left = _group(proc.pid)
    t0 = time.monotonic()
    while left and time.monotonic() - t0 < 5.0:  # workers may take a moment to be reaped
        time.sleep(0.05)
        left = _group(proc.pid)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"worker processes outlived the interrupted command: {left}")
    return err


def _group(pgid: int) -> list[str]:
    """The processes of process group ``pgid`` still alive: ``pid state command`` each."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
            cmd = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:80]
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            found.append(f"{stat.parent.name} {fields[0]} {cmd}")
    return found


def _tree(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


# ----------------------------------------------------------------------------------- signals


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_during_simulate_leaves_no_run_folder(tmp_path: Path, sig: int) -> None:
    proc = _start(["simulate", str(SCEN / "pvtol_delayed.yaml"), "--out", "run", "--set", "simulation.duration=60"],
                  tmp_path)
    _wait_for(lambda: bool(list(tmp_path.glob(".run.*.tmp"))), proc)
    time.sleep(0.3)  # well inside the simulation (about 2 s of wall time)
    proc.send_signal(sig)
    _finish(proc, sig, tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_halfway_through_a_file_leaves_nothing_truncated(tmp_path: Path, sig: int) -> None:
    mark = tmp_path.parent / f"{tmp_path.name}.mark"
    proc = _start(["simulate", str(SCEN / "pvtol_ahead.yaml"), "--out", "run", "--set", "simulation.duration=0.2"],
                  tmp_path, SLOW_WRITE, {"EATRUN_TEST_MARK": str(mark)})
    _wait_for(mark.exists, proc)  # timeseries.csv is half written under its temporary name
    proc.send_signal(sig)
    _finish(proc, sig, tmp_path)
    assert list(tmp_path.iterdir()) == []
    mark.unlink()


@pytest.mark.parametrize("target,sig", [("pid", signal.SIGINT), ("pid", signal.SIGTERM), ("group", signal.SIGINT)],
                         ids=["SIGINT", "SIGTERM", "SIGINT-to-group"])
def test_signal_during_compare_leaves_no_out_and_no_workers(tmp_path: Path, target: str, sig: int) -> None:
    proc = _start(["compare", str(SCEN / "pvtol_delayed.yaml"), "--out", "cmp", "--no-mcap", "--jobs", "2",
                   "--set", "simulation.duration=6"], tmp_path)
    _wait_for(lambda: bool(list(tmp_path.glob(".cmp.*.tmp/*/metrics.json"))), proc)  # a first run is done
    if target == "group":  # Ctrl-C in a terminal: every process of the group gets SIGINT
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _finish(proc, sig, tmp_path)
    assert list(tmp_path.iterdir()) == []  # documented: an interrupted compare leaves no OUT


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_during_reproduce_keeps_finished_experiments_complete(tmp_path: Path, sig: int) -> None:
    proc = _start(["reproduce", "--only", "fig3", "--out", "rep"], tmp_path)
    first = tmp_path / "rep" / "runs" / "fig3_section1"
    _wait_for(first.exists, proc)
    proc.send_signal(sig)
    _finish(proc, sig, tmp_path)
    assert sorted(p.name for p in first.iterdir()) == ["compare.json", "comparison.csv", "comparison.md", "figures",
                                                      "ndeat", "report.md", "sdeat", "tt"]
    assert _assert_complete(tmp_path / "rep") > 10
    assert not (tmp_path / "rep" / "REPORT.md").exists() and not (tmp_path / "rep" / "verdicts.json").exists()
    second = tmp_path / "rep" / "runs" / "fig3_lyapunov"
    assert not second.exists() or (second / "report.md").exists()


# ----------------------------------------------------------------- output locations and inputs


@pytest.mark.parametrize("command", [
    ["simulate", str(SCEN / "integrator_fig3.yaml"), "--no-mcap"],
    ["compare", str(SCEN / "integrator_fig3.yaml"), "--no-mcap", "--jobs", "1"],
    ["reproduce", "--only", "fig3"],
    ["schema"],
], ids=["simulate", "compare", "reproduce", "schema"])
def test_unwritable_output_location_is_a_clear_error(tmp_path: Path, command: list[str]) -> None:
    # tests run as root, where a read-only folder is still writable: a path under a regular file is not
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder\n")
    res = runner.invoke(app, [*command, "--out", str(blocker / "out")])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {blocker / 'out'}: cannot "), res.stderr
    assert "Not a directory" in lines[0] or "File exists" in lines[0]
    assert "Traceback" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"] and blocker.read_text() == "not a folder\n"


class _FullDisk(io.RawIOBase):
    """A file that takes 100 bytes and then fails as a full disk does."""

    def __init__(self, f: Any) -> None:
        self.f, self.n = f, 0

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.f.close()

    def write(self, data: Any) -> int:
        self.n += len(data)
        if self.n > 100:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return int(self.f.write(data))


def test_full_disk_is_a_clear_error_and_keeps_the_old_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "run"
    args = ["simulate", str(SCEN / "integrator_fig3.yaml"), "--out", str(out), "--set", "simulation.duration=1"]
    assert runner.invoke(app, args).exit_code == 0
    before = _tree(out)
    from eatrun.io import output

    real = os.fdopen
    monkeypatch.setattr(output.os, "fdopen", lambda *a, **k: _FullDisk(real(*a, **k)))
    for extra in ([], ["--force"]):
        target = out if extra else tmp_path / "other"
        res = runner.invoke(app, [*args[:3], str(target), *args[4:], *extra])
        assert res.exit_code == 2, res.output
        assert "No space left on device" in res.stderr and "Traceback" not in res.output
        assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "other").exists()
    assert _tree(out) == before  # --force did not destroy the old run
    assert _temps(tmp_path) == []


def test_missing_scenario_and_existing_output_are_clear_errors_and_lose_nothing(tmp_path: Path) -> None:
    for command in ("simulate", "compare"):
        res = runner.invoke(app, [command, str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "x")])
        assert res.exit_code == 2 and res.stderr.startswith(f"error: {tmp_path / 'nope.yaml'}: file not found")
    out = tmp_path / "run"
    assert runner.invoke(app, ["simulate", str(SCEN / "integrator_fig3.yaml"), "--out", str(out),
                               "--set", "simulation.duration=1"]).exit_code == 0
    before = _tree(out)
    for command in ("simulate", "compare"):
        res = runner.invoke(app, [command, str(SCEN / "integrator_fig3.yaml"), "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert res.stderr.startswith(f"error: {out}: output folder exists; choose another --out or pass --force")
    assert _tree(out) == before and _temps(tmp_path) == []


# ------------------------------------------------------------------------------ numerical faults


def _nan_beyond_half_a_second(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the sine path's reference NaN for r > 0.5 (a fault no scenario value produces)."""
    from eatrun.model import paths

    real = paths.SinePath.flat

    def flat(self: Any, r: Any, order: int, xp: Any) -> Any:
        X, Y = real(self, r, order, xp)
        if xp.is_array:
            import numpy as np

            bad = np.asarray(r) > 0.5
            return tuple(np.where(bad, np.nan, v) for v in X), Y
        return (tuple(float("nan") for _ in X) if r > 0.5 else X), Y

    monkeypatch.setattr(paths.SinePath, "flat", flat)


@pytest.mark.parametrize("sets,status,words", [
    (["tracking.method=tt", "simulation.divergence_bound=30"], "diverged", "beyond the divergence bound 30"),
    (["tracking.method=tt", "initial.error.x=0", "initial.error.y=40", "perturbations.saturation.enabled=false",
      "simulation.duration=5", "controller.thrust_min=1.0"], "diverged", "singular linearising map"),
    (["simulation.solver=RK45", "simulation.rtol=1e-14", "simulation.atol=1e-300", "simulation.duration=0.5"],
     "solver_failed", "Required step size is less than spacing between numbers"),
    (["simulation.duration=2", "NAN"], "diverged", "non-finite"),
], ids=["diverges", "thrust_below_thrust_min", "solver_step_limit", "nan_reference"])
def test_numerical_faults_end_with_status_and_time_and_exit_3(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                              sets: list[str], status: str, words: str) -> None:
    if "NAN" in sets:
        _nan_beyond_half_a_second(monkeypatch)
        sets = [s for s in sets if s != "NAN"]
    out = tmp_path / "run"
    args = ["simulate", str(SCEN / "pvtol_delayed.yaml"), "--out", str(out), *(a for s in sets for a in ("--set", s))]
    res = runner.invoke(app, args)
    assert res.exit_code == 3, res.output
    assert f": {status} (" in res.stdout and "Traceback" not in res.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == status and words in metrics["message"]
    assert metrics["t_event"] is not None and 0 <= metrics["t_event"] < 7.5
    assert metrics["t_end"] <= metrics["t_event"] + 1e-9
    assert _assert_complete(out) == 5 and _temps(tmp_path) == []


def test_files_and_folders_get_the_umask_permissions(tmp_path: Path) -> None:
    """Temporary files are private while written; the renamed results are ordinary files."""
    old = os.umask(0o022)
    try:
        out = tmp_path / "new" / "run"
        res = runner.invoke(app, ["simulate", str(SCEN / "integrator_fig3.yaml"), "--out", str(out),
                                  "--set", "simulation.duration=0.5"])
        assert res.exit_code == 0, res.output
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o755 and (tmp_path / "new").stat().st_mode & 0o777 == 0o755
    assert {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()} == dict.fromkeys(
        ["log.mcap", "manifest.json", "metrics.json", "scenario.resolved.yaml", "timeseries.csv"], 0o644)


def test_a_failed_run_removes_the_parent_folders_it_made(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from eatrun.io import output

    real = os.fdopen
    monkeypatch.setattr(output.os, "fdopen", lambda *a, **k: _FullDisk(real(*a, **k)))
    res = runner.invoke(app, ["simulate", str(SCEN / "integrator_fig3.yaml"), "--out", str(tmp_path / "a" / "b" / "run"),
                              "--set", "simulation.duration=0.5"])
    assert res.exit_code == 2 and "No space left on device" in res.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_during_sweep_keeps_the_finished_rows_and_resume_completes(tmp_path: Path, sig: int) -> None:
    # PF is not in the compiled kernels: the runs go to the scipy engine, block by block
    args = ["sweep", str(SCEN / "integrator_fig3.yaml"), "--methods", "pf", "--monte-carlo", "60", "--seed", "3",
            "--draw", "initial.error.x=uniform(-2,2)", "--out", "sw", "--jobs", "2", "--set", "tracking.form=lyapunov"]
    proc = _start(args, tmp_path)
    partial = tmp_path / "sw" / ".partial"
    _wait_for(lambda: partial.exists() and any(partial.glob("rows-*.parquet")), proc, timeout=120)
    if sig == signal.SIGINT:  # as Ctrl-C in a terminal: to the whole process group (the pool's workers too)
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], (proc.returncode, err[-500:])
    assert "Traceback" not in out + err
    assert err.count("interrupted") + err.count("terminated") == 1, err  # one line, not two
    assert "resource_tracker" not in err and "leaked" not in err, err
    saved = len(read_partial(partial)[0])
    assert 0 < saved < 60
    assert not (tmp_path / "sw" / "sweep.csv").exists()
    done = subprocess.run([sys.executable, "-c", ENTRY, *args, "--resume"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-800:]
    lines = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 60
    assert [ln.split(",")[0] for ln in lines[1:]] == [str(i) for i in range(60)]
