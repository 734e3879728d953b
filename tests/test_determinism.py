"""The same command twice gives byte-identical data files (issue 8, determinism): for simulate,
``timeseries.csv``, ``metrics.json`` and ``scenario.resolved.yaml``; for compare, the same for each
run plus ``comparison.csv`` and ``comparison.md``. Figures, manifests (times) and MCAP logs
(which embed the manifest) are excepted."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from eatrun.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
RUN_FILES = ("timeseries.csv", "metrics.json", "scenario.resolved.yaml")


def _twice(tmp_path: Path, args: list[str]) -> tuple[Path, Path]:
    folders = []
    for name in ("a", "b"):
        out = tmp_path / name
        res = runner.invoke(app, [*args, "--out", str(out)])
        assert res.exit_code == 0, res.output
        folders.append(out)
    return folders[0], folders[1]


def test_simulate_twice_gives_identical_csv_and_metrics(tmp_path: Path) -> None:
    a, b = _twice(tmp_path, ["simulate", str(ROOT / "scenarios" / "pvtol_delayed.yaml"), "--no-mcap",
                             "--set", "tracking.method=sdeat", "--set", "simulation.duration=2"])
    for name in RUN_FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_compare_twice_gives_identical_tables_and_runs(tmp_path: Path) -> None:
    a, b = _twice(tmp_path, ["compare", str(ROOT / "scenarios" / "integrator_fig3.yaml"), "--no-mcap",
                             "--set", "simulation.duration=3", "--set", "tracking.form=lyapunov"])
    for name in ("comparison.csv", "comparison.md"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for method in ("tt", "ndeat", "sdeat"):
        for name in RUN_FILES:
            assert (a / method / name).read_bytes() == (b / method / name).read_bytes(), (method, name)


def test_a_seeded_monte_carlo_sweep_twice_gives_identical_rows(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from eatrun.cli import app

    root = Path(__file__).resolve().parents[1]
    args = ["sweep", str(root / "scenarios" / "pvtol_delayed.yaml"), "--methods", "tt,ndeat", "--monte-carlo", "6",
            "--seed", "11", "--draw", "initial.error.x=uniform(-2,2)", "--draw", "initial.error.y=normal(0,0.3)",
            "--set", "simulation.duration=1.5"]
    a = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "a")])
    b = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "b")])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    assert (tmp_path / "a" / "sweep.csv").read_bytes() == (tmp_path / "b" / "sweep.csv").read_bytes()
