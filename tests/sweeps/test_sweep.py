"""eatrun sweep: option parsing, seeded draws, the compiled and scipy paths, resume, errors, Dask."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import INTEGRATOR, PVTOL, scenario
from typer.testing import CliRunner

from eatrun import sweeps as S
from eatrun.analysis.metrics import compute_metrics
from eatrun.cli import app
from eatrun.engine import compiled as C
from eatrun.errors import ScenarioError
from eatrun.scenario.build import build_loop, initial_state, run
from eatrun.scenario.load import with_overrides
from eatrun.sweeps import execute as S_execute
from eatrun.sweeps import executor as S_executor

runner = CliRunner()
needs_numba = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _sweep(*args: str) -> tuple[int, str, str]:
    res = runner.invoke(app, ["sweep", *args])
    return res.exit_code, res.stdout, res.stderr


# --------------------------------------------------------------------------- parsing


def test_grid_linspace_is_inclusive_and_clean() -> None:
    a = S.parse_grid("perturbations.delta=-0.3:0.3:13")
    assert a.key == "perturbations.delta" and len(a.values) == 13
    assert a.values[0] == -0.3 and a.values[-1] == 0.3 and a.values[6] == 0.0
    assert a.values[8] == 0.1  # not 0.09999999999999998
    assert a.texts[8] == "0.1"
    assert S.parse_grid("simulation.duration=2:2:1").values == (2.0,)


def test_grid_lists_read_yaml_scalars() -> None:
    assert S.parse_grid("initial.error.x=-2,-1,1,2").values == (-2, -1, 1, 2)
    assert S.parse_grid("path.type=sine, circle").values == ("sine", "circle")
    assert S.parse_grid("perturbations.saturation.anti_windup=true,false").values == (True, False)
    lim = S.parse_grid("perturbations.saturation.limits={T_d: [0, 16]},{T_d: [0, 20]}")
    assert lim.values == ({"T_d": [0, 16]}, {"T_d": [0, 20]})


@pytest.mark.parametrize("text, needle", [
    ("perturbations.delta", "expected KEY=VALUES"),
    ("perturbations.delta=1:2:0", "below 1"),
    ("perturbations.delta=1:2:x", "not a whole number"),
    ("perturbations.delta=a:2:3", "not a number"),
    ("perturbations.delta=1,,2", "empty value"),
    ("perturbations.delta=1,1", "twice"),
    ("bad key=1,2", "invalid key"),
])
def test_bad_grid_options(text: str, needle: str) -> None:
    with pytest.raises(ScenarioError) as e:
        S.parse_grid(text)
    assert e.value.file == "<--grid>" and needle in str(e.value)


@pytest.mark.parametrize("text, needle", [
    ("initial.error.x=gauss(0,1)", "unknown distribution"),
    ("initial.error.x=uniform(2,-2)", "reversed"),
    ("initial.error.x=normal(0,0)", "not > 0"),
    ("initial.error.x=uniform(1)", "two numbers"),
])
def test_bad_draw_options(text: str, needle: str) -> None:
    with pytest.raises(ScenarioError) as e:
        S.parse_draw(text)
    assert e.value.file == "<--draw>" and e.value.key == "initial.error.x" and needle in str(e.value)


def test_draws_are_reproducible_per_seed() -> None:
    draws = [S.parse_draw("initial.error.x=uniform(-2,2)"), S.parse_draw("initial.error.y=normal(0,0.5)"),
             S.parse_draw("path.type=choice(sine,circle)")]
    a = S.draw_values(draws, 200, 7)
    b = S.draw_values(draws, 200, 7)
    c = S.draw_values(draws, 200, 8)
    assert a == b and a != c
    x = np.array([v for v, _ in a["initial.error.x"]])
    assert x.min() >= -2 and x.max() < 2 and abs(x.mean()) < 0.3
    assert {v for v, _ in a["path.type"]} == {"sine", "circle"}
    # each --draw has its own stream: adding one does not change the others
    assert S.draw_values(draws[:1], 200, 7)["initial.error.x"] == a["initial.error.x"]
    # the first k of n draws are the k draws
    assert S.draw_values(draws, 50, 7)["initial.error.y"] == a["initial.error.y"][:50]


def test_points_order_and_spec_errors() -> None:
    spec = S.make_spec(["tt", "ndeat"], ["perturbations.delta=0,0.1", "initial.error.x=-1,1"])
    pts = S.points(spec)
    assert [[v for _, v, _ in p] for p in pts] == [[0, -1], [0, 1], [0.1, -1], [0.1, 1]]
    assert spec.n_runs == 8
    with pytest.raises(ScenarioError, match="--monte-carlo"):
        S.make_spec(["tt"], [], ["initial.error.x=uniform(0,1)"])
    with pytest.raises(ScenarioError, match="swept twice"):
        S.make_spec(["tt"], ["initial.error.x=1,2"], ["initial.error.x=uniform(0,1)"], 3)


def test_validation_equals_the_loader() -> None:
    """validate_runs' fast path gives the scenario load_scenario_text gives."""
    base = scenario(PVTOL, "simulation.duration=2")
    spec = S.make_spec(["sdeat"], ["perturbations.delta=-0.2,0.3"], ["initial.error.y=normal(0,0.5)"], 2, 3)
    for r in S.validate_runs(base, spec):
        assert r.scenario == with_overrides(base, r.overrides).scenario


LEAF_CHANGES = [
    [(("initial", "error", "x"), 1.25)],
    [(("initial", "error", "y"), -0.4), (("initial", "r0"), 0.5)],
    [(("tracking", "k_sigma"), 0.002)],
    [(("simulation", "duration"), 3)],
    [(("metrics", "tolerance"), 0.1), (("simulation", "rtol"), 1e-7)],
]


@pytest.mark.parametrize("name", sorted(p.stem for p in (Path(__file__).parents[2] / "scenarios").glob("*.yaml")))
def test_leaf_template_variants_equal_full_resolution(name: str) -> None:
    """LeafTemplate.variant (the sweep's fast validation) gives the Scenario the loader gives."""
    from eatrun.scenario.load import LeafTemplate, load_scenario

    base = load_scenario(Path(__file__).parents[2] / "scenarios" / f"{name}.yaml")
    tpl = LeafTemplate(base.scenario)
    for changes in LEAF_CHANGES:
        got = tpl.variant(changes)
        items = [".".join(k) + "=" + repr(v) for k, v in changes]
        try:
            want = with_overrides(base, items).scenario
        except ScenarioError:
            assert got is None, items
            continue
        if got is None:  # only where the template cannot vouch: a key that is no numeric leaf here
            assert not all(tpl._leaf_ok(k, v) for k, v in changes), items
            continue
        assert got == want, items


@pytest.mark.parametrize("changes", [
    [(("simulation", "output_dt"), 10.0)],          # longer than the run (a model validator)
    [(("tracking", "k_sigma"), -1.0)],              # a field constraint
    [(("initial", "error", "theta"), 0.3)],         # a cross-section check (PVTOL has no theta error)
    [(("path", "omega"), 1e300)],                   # the path cannot be evaluated
    [(("tracking", "method"), 3.0)],                # not a numeric leaf
    [(("initial", "error", "x"), True)],            # a boolean is no number here
    [(("initial", "error", "q"), 1.0)],             # no such key
])
def test_leaf_template_refuses_what_it_cannot_vouch_for(changes: list) -> None:
    from eatrun.scenario.load import LeafTemplate

    base = scenario(PVTOL)
    assert LeafTemplate(base.scenario).variant(changes) is None
    with pytest.raises(ScenarioError):
        with_overrides(base, [".".join(k) + "=" + repr(v) for k, v in changes])


# --------------------------------------------------------------------------- sweeps


@needs_numba
def test_grid_sweep_writes_rows_and_matches_both_engines(tmp_path: Path) -> None:
    f = _write(tmp_path, PVTOL + "simulation: {duration: 2.5}\n")
    out = tmp_path / "sw"
    code, _, stderr = _sweep(str(f), "--methods", "tt,ndeat", "--grid", "perturbations.delta=-0.2:0.2:3",
                             "--grid", "initial.error.x=-1.5,1", "--out", str(out))
    assert code == 0, stderr
    assert "sweep: 12/12 runs" in stderr and "runs/s" in stderr
    for name in ("sweep.parquet", "sweep.csv", "summary.md", "manifest.json", "figures/vs_perturbations.delta.png",
                 "figures/vs_perturbations.delta.svg", "figures/vs_initial.error.x.svg"):
        assert (out / name).is_file(), name
    assert not (out / ".partial").exists()
    df = pd.read_parquet(out / "sweep.parquet")
    csv = pd.read_csv(out / "sweep.csv")
    assert len(df) == len(csv) == 12 and list(df["run"]) == list(range(12))
    assert list(df.columns[:8]) == ["run", "method", "perturbations.delta", "initial.error.x", "engine", "status",
                                    "message", "t_event"]
    for col in ("iae", "convergence_time", "saturation_time", "saturation_time_by_signal.T_d", "peak_inputs.u1",
                "peak_inputs.u2", "min_y", "max_T_d", "min_T_d", "nfev", "n_steps"):
        assert col in df.columns, col
    assert set(df["engine"]) == {"compiled"} and set(df["status"]) == {"completed"}
    assert np.allclose(csv["iae"], df["iae"], rtol=1e-15)
    assert list(df["method"][:2]) == ["tt", "ndeat"] and df["perturbations.delta"][0] == -0.2
    man = json.loads((out / "manifest.json").read_text())
    assert man["n_runs"] == 12 and man["engine"].startswith("compiled") and man["scenario_sha256"]
    assert "## Against `perturbations.delta`" in (out / "summary.md").read_text()

    # row 9 (delta 0.2, e_x = -1.5, ndeat): the batch engine alone gives the same numbers
    row = df.iloc[9]
    assert (row["perturbations.delta"], row["initial.error.x"], row["method"]) == (0.2, -1.5, "ndeat")
    loaded = with_overrides(scenario(PVTOL + "simulation: {duration: 2.5}\n"),
                            ["perturbations.delta=0.2", "initial.error.x=-1.5", "tracking.method=ndeat"])
    s = loaded.scenario
    loop = build_loop(s)
    spec = C.kernel_spec(loop, s.simulation.divergence_bound)
    M, Yout = np.zeros(C.N_M), np.zeros(spec.n_y)
    C.run_one(spec, initial_state(s, loop), spec.F, 0.0, 1e-3, 2500, 1, s.metrics.tolerance, M, Yout,
              C.SCHEME_DP5)
    assert row["iae"] == M[C.M_IAE] and row["max_T_d"] == M[C.M_MAX_TD]
    assert row["convergence_time"] == round(M[C.M_CONV], 12)
    assert row["saturation_time"] == M[C.M_CLIP_ANY] * 1e-3
    # ... and the default scipy engine (LSODA) agrees to within one output sample in time
    ref = compute_metrics(run(s), s.metrics.tolerance)
    assert abs(row["convergence_time"] - ref["convergence_time"]) <= 2e-3 + 1e-12
    for key in ("iae", "ise", "max_error", "V_initial"):
        assert row[key] == pytest.approx(ref[key], rel=1e-4), key
    assert row["final_error"] == pytest.approx(ref["final_error"], abs=1e-5)
    assert row["min_y"] == pytest.approx(ref["min_y"], abs=1e-5)
    assert row["peak_inputs.u1"] == pytest.approx(ref["peak_inputs"]["u1"], rel=1e-4)
    assert abs(row["saturation_time"] - ref["saturation_time"]) <= 5e-3


@needs_numba
def test_scheme_option_rk4_and_dp5_agree_and_are_recorded(tmp_path: Path) -> None:
    f = _write(tmp_path, PVTOL + "simulation: {duration: 2.5}\n")
    dfs = {}
    for scheme in ("dp5", "rk4"):
        out = tmp_path / scheme
        code, _, stderr = _sweep(str(f), "--methods", "ndeat,sdeat", "--grid", "initial.error.x=-1.5,1",
                                 "--scheme", scheme, "--out", str(out))
        assert code == 0, stderr
        man = json.loads((out / "manifest.json").read_text())
        assert man["scheme"] == scheme and ("Dormand-Prince" in man["scheme_text"]) == (scheme == "dp5")
        assert ("Dormand-Prince" in (out / "summary.md").read_text()) == (scheme == "dp5")
        dfs[scheme] = pd.read_parquet(out / "sweep.parquet")
    a, b = dfs["dp5"], dfs["rk4"]
    assert list(a["status"]) == list(b["status"]) == ["completed"] * 4
    assert np.allclose(a["convergence_time"], b["convergence_time"], rtol=0, atol=1e-3 + 1e-12, equal_nan=True)
    assert np.allclose(a["iae"], b["iae"], rtol=1e-5)
    assert np.all(a["nfev"] < b["nfev"])  # dp5: about 2 calls per sample, rk4: 4
    code, _, stderr = _sweep(str(f), "--methods", "tt", "--grid", "initial.error.x=1", "--scheme", "rk5",
                             "--out", str(tmp_path / "bad"))
    assert code == 2 and "<--scheme>" in stderr and "did you mean 'rk4'" in stderr
    assert not (tmp_path / "bad").exists()


@needs_numba
def test_figures_drawn_in_a_separate_process_are_the_same_files(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    loaded = scenario(PVTOL, "simulation.duration=1")
    spec = S.make_spec(["tt", "ndeat"], [], ["initial.error.x=uniform(-1,1)"], 6, 2)
    S.run_sweep(loaded, spec, tmp_path / "here", formats=("png",))
    monkeypatch.setattr(S_execute, "PAINTER_RUNS", 1)
    S.run_sweep(loaded, spec, tmp_path / "there", formats=("png",), figure_process=True)
    here = sorted(p.relative_to(tmp_path / "here") for p in (tmp_path / "here").rglob("*"))
    there = sorted(p.relative_to(tmp_path / "there") for p in (tmp_path / "there").rglob("*"))
    assert here == there and Path("figures/distributions.png") in here
    assert pd.read_parquet(tmp_path / "here" / "sweep.parquet").drop(columns=[]).equals(
        pd.read_parquet(tmp_path / "there" / "sweep.parquet"))
    # there the CSV is written from the parquet while the painter draws: the same text
    assert (tmp_path / "here" / "sweep.csv").read_bytes() == (tmp_path / "there" / "sweep.csv").read_bytes()


@needs_numba
def test_painter_started_for_a_small_sweep_that_waits_for_the_first_compile(tmp_path: Path,
                                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Below PAINTER_RUNS the figures are drawn here, unless the sweep will wait for the batch
    integrators' first compile (matplotlib's import then overlaps the wait)."""
    import eatrun.report.sweep as R

    started: list[int] = []

    class Counted(R.Painter):
        def __init__(self) -> None:
            started.append(1)
            super().__init__()

    monkeypatch.setattr(R, "Painter", Counted)
    loaded = scenario(PVTOL, "simulation.duration=1")
    spec = S.make_spec(["tt"], [], ["initial.error.x=uniform(-1,1)"], 3, 2)
    monkeypatch.setattr(S_execute, "_prefetch_integrators", lambda scheme: False)  # in numba's cache
    S.run_sweep(loaded, spec, tmp_path / "warm", formats=("png",), figure_process=True)
    assert started == []
    monkeypatch.setattr(S_execute, "_prefetch_integrators", lambda scheme: True)  # compiling in the background
    S.run_sweep(loaded, spec, tmp_path / "first", formats=("png",), figure_process=True)
    assert started == [1] and (tmp_path / "first" / "figures" / "distributions.png").is_file()
    S.run_sweep(loaded, spec, tmp_path / "api", formats=("png",))  # figure_process off: never
    assert started == [1]


def test_csv_text_is_pandas_to_csv_byte_for_byte() -> None:
    from eatrun.report.sweep import csv_text

    df = pd.DataFrame({
        "run": np.array([0, 1, 2, 3], dtype=np.int64),
        "method": ["tt", "ndeat", "sdeat", "tt"],
        "path.type": ["sine", "a,b", 'say "x"', "line\nbreak"],
        "x": [0.1, -0.0, 1e-05, math.nan],
        "big": [1e16, 123456789.123, -2.5e-300, 3.0],
        "flag": [True, False, True, False],
        "mixed": [None, "1", 2.5, math.nan],
        "nfev": np.array([16064, 0, 7, 1], dtype=np.int64),
    })
    assert csv_text(df) == df.to_csv(index=False, lineterminator="\n")


def test_ecdf_points_thin_to_evenly_spaced_order_statistics() -> None:
    from eatrun.report.sweep import ecdf_points

    rng = np.random.default_rng(1)
    vals = rng.normal(size=10_000)
    v, y = ecdf_points(vals, 12_000, most=2000)
    assert v.size == 2000 and v[0] == vals.min() and v[-1] == vals.max()
    assert y[-1] == pytest.approx(10_000 / 12_000) and np.all(np.diff(v) >= 0)
    # every drawn point lies on the exact ECDF, at most ceil(9999 / 1999) = 6 runs apart
    exact = np.searchsorted(np.sort(vals), v, side="right") / 12_000
    assert np.allclose(y, exact) and np.max(np.diff(y)) <= 6 / 12_000 + 1e-12
    v2, y2 = ecdf_points(vals[:50], 50)
    assert v2.size == 50 and y2[-1] == 1.0


@needs_numba
def test_monte_carlo_sweep_and_divergence_rows(tmp_path: Path) -> None:
    f = _write(tmp_path, PVTOL)
    out = tmp_path / "mc"
    code, _, stderr = _sweep(str(f), "--methods", "tt", "--monte-carlo", "6", "--seed", "3",
                             "--draw", "initial.error.x=uniform(-2,-1.5)",
                             "--draw", "simulation.divergence_bound=choice(30, 1e6)", "--out", str(out))
    assert code == 0, stderr
    df = pd.read_parquet(out / "sweep.parquet")
    assert len(df) == 6 and (out / "figures" / "distributions.svg").is_file()
    bad = df[df["simulation.divergence_bound"] == 30]
    assert len(bad) and set(bad["status"]) == {"diverged"}
    assert bad["t_event"].notna().all() and bad["convergence_time"].isna().all()
    assert bad["message"].str.contains("divergence bound 30").all()
    assert set(df.loc[df["simulation.divergence_bound"] == 1e6, "status"]) == {"completed"}
    man = json.loads((out / "manifest.json").read_text())
    assert man["seed"] == 3 and man["draws"][0]["spec"] == "uniform(-2,-1.5)"
    # the same seed, the same values
    again = tmp_path / "mc2"
    assert _sweep(str(f), "--methods", "tt", "--monte-carlo", "6", "--seed", "3", "--draw",
                  "initial.error.x=uniform(-2,-1.5)", "--draw", "simulation.divergence_bound=choice(30, 1e6)",
                  "--out", str(again))[0] == 0
    pd.testing.assert_frame_equal(df, pd.read_parquet(again / "sweep.parquet"))


def test_kept_and_revalidated_runs_give_the_same_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep above KEEP_VALIDATED validates its runs again while it builds them; the rows are
    the same as when the validated runs are kept (grid and draws, two methods, a failing run)."""
    f = _write(tmp_path, PVTOL)
    args = [str(f), "--methods", "tt,ndeat", "--monte-carlo", "4", "--seed", "5",
            "--draw", "initial.error.x=uniform(-2,2)", "--draw", "simulation.divergence_bound=choice(30, 1e6)"]
    passes = []
    real = S_execute.iter_runs

    def counted(*a, **k):  # type: ignore[no-untyped-def]
        passes.append(1)
        return real(*a, **k)

    monkeypatch.setattr(S_execute, "iter_runs", counted)
    assert _sweep(*args, "--out", str(tmp_path / "kept"))[0] == 0
    assert len(passes) == 1
    monkeypatch.setattr(S_execute, "KEEP_VALIDATED", 0)
    assert _sweep(*args, "--out", str(tmp_path / "again"))[0] == 0
    assert len(passes) == 3
    kept, again = (pd.read_parquet(tmp_path / d / "sweep.parquet") for d in ("kept", "again"))
    assert len(kept) == 8 and set(kept["status"]) == {"completed", "diverged"}
    pd.testing.assert_frame_equal(kept, again)
    assert (tmp_path / "kept" / "sweep.csv").read_bytes() == (tmp_path / "again" / "sweep.csv").read_bytes()


def test_invalid_late_run_writes_nothing_though_blocks_ran(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Runs are validated while the first blocks integrate: a run found invalid after blocks were
    submitted still leaves nothing written (their rows were held), and an existing folder that
    --force would replace is left as it was."""
    submitted: list[int] = []
    real = S_executor.Executor.submit

    def counted(self, task):  # type: ignore[no-untyped-def]
        submitted.append(len(task.indices))
        return real(self, task)

    monkeypatch.setattr(S_executor.Executor, "submit", counted)
    loaded = scenario(PVTOL, "simulation.duration=1")
    values = ",".join(f"{0.05 * k:g}" for k in range(12)) + ",-2"  # the last delta is below -1
    spec = S.make_spec(["tt"], [f"perturbations.delta={values}"])
    out = tmp_path / "late"
    with pytest.raises(ScenarioError) as exc:
        S.run_sweep(loaded, spec, out, block=2, formats=("png",))
    assert exc.value.file == "<--grid>" and exc.value.key == "perturbations.delta" and "run 12" in exc.value.message
    assert sum(submitted) >= 2 and not out.exists()
    out.mkdir()
    (out / "keep.txt").write_text("old results")
    with pytest.raises(ScenarioError):
        S.run_sweep(loaded, spec, out, block=2, formats=("png",), force=True)
    assert [f.name for f in out.iterdir()] == ["keep.txt"]


def test_uncovered_loop_falls_back_to_scipy(tmp_path: Path) -> None:
    text = INTEGRATOR + "perturbations: {delay: {u: 0.05}}\nsimulation: {duration: 2}\n"  # a delay: DP5 only
    f = _write(tmp_path, text)
    out = tmp_path / "fb"
    code, _, stderr = _sweep(str(f), "--methods", "ndeat,sdeat", "--grid", "initial.error.x=-1,1", "--jobs", "2",
                             "--scheme", "rk4", "--out", str(out))
    assert code == 0, stderr
    df = pd.read_parquet(out / "sweep.parquet")
    assert len(df) == 4 and set(df["engine"]) == {"scipy"}
    assert "used the scipy engine" in (out / "summary.md").read_text()
    assert "under --scheme rk4 also a transport delay" in (out / "summary.md").read_text()
    ref = compute_metrics(run(with_overrides(scenario(text), ["initial.error.x=1", "tracking.method=sdeat"]).scenario),
                          0.05)
    assert df.iloc[3]["iae"] == ref["iae"]
    assert "saturation_time" in df.columns and json.loads((out / "manifest.json").read_text())["engine"].startswith(
        "scipy")


@needs_numba
def test_a_delay_sweep_runs_compiled_on_dp5(tmp_path: Path) -> None:
    text = INTEGRATOR + "perturbations: {delay: {u: 0.05}}\nsimulation: {duration: 2}\n"
    f = _write(tmp_path, text)
    out = tmp_path / "dl"
    code, _, stderr = _sweep(str(f), "--methods", "sdeat", "--grid", "initial.error.x=-1,1", "--out", str(out))
    assert code == 0, stderr
    df = pd.read_parquet(out / "sweep.parquet")
    assert set(df["engine"]) == {"compiled"}
    ref = compute_metrics(run(with_overrides(scenario(text), ["initial.error.x=1", "tracking.method=sdeat"]).scenario),
                          0.05)
    assert df.iloc[1]["iae"] == pytest.approx(ref["iae"], abs=1e-5 * 2)


@needs_numba
def test_interrupt_then_resume_skips_saved_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    f = _write(tmp_path, INTEGRATOR + "simulation: {duration: 3}\n")
    out = tmp_path / "r"
    args = [str(f), "--methods", "tt,ndeat,sdeat", "--grid", "initial.error.x=-1.5,-0.5,0.5,1.5", "--block", "4",
            "--out", str(out)]
    calls = []
    real = S.run_task

    def flaky(task):  # type: ignore[no-untyped-def]
        calls.append(len(task.indices))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(S_executor, "run_task", flaky)
    code, _, stderr = _sweep(*args)
    assert code == 130 and "--resume" in stderr
    # the blocks run in a worker thread, so blocks after the interrupted one may have finished
    # (and been saved) before the interruption reached the main thread; the interrupted one not
    saved, _ = S.read_partial(out / ".partial")
    n_saved = len(saved)
    assert 4 <= n_saved <= 8 and n_saved % 4 == 0 and not (out / "sweep.parquet").exists()
    assert _sweep(*args)[0] == 2  # exists: neither --resume nor --force
    monkeypatch.setattr(S_executor, "run_task", real)
    code, stdout, stderr = _sweep(*args, "--resume")
    assert code == 0, stderr
    assert f"{n_saved} resumed" in stdout
    df = pd.read_parquet(out / "sweep.parquet")
    assert list(df["run"]) == list(range(12))
    man = json.loads((out / "manifest.json").read_text())
    assert man["resumed_rows"] == n_saved
    fresh = tmp_path / "fresh"
    assert _sweep(*args[:-1], str(fresh))[0] == 0
    pd.testing.assert_frame_equal(df, pd.read_parquet(fresh / "sweep.parquet"))
    # resuming the complete sweep: nothing to do, exit 0, nothing touched
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    code, stdout, stderr = _sweep(*args, "--resume")
    assert code == 0 and "this sweep is complete (12 runs); nothing to do" in stdout, stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    # a different sweep cannot resume this folder
    other = [a if a != "tt,ndeat,sdeat" else "tt,ndeat" for a in args]
    code, _, stderr = _sweep(*other, "--resume")
    assert code == 2 and "holds a different, complete sweep (differs in: methods)" in stderr


@needs_numba
def test_resume_via_progress_callback_interrupt(tmp_path: Path) -> None:
    loaded = scenario(INTEGRATOR, "simulation.duration=2")
    spec = S.make_spec(["tt", "ndeat"], ["initial.error.x=-1,-0.5,0.5,1"])
    out = tmp_path / "cb"

    def stop(p: S.SweepProgress) -> None:
        if p.done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        S.run_sweep(loaded, spec, out, block=2, progress=stop, formats=("png",))
    # the interrupted block's rows are saved, and so are those of blocks the kernel thread
    # finished meanwhile (all of them, if every block finished while the runs were validated)
    n_saved = len(S.read_partial(out / ".partial")[0])
    assert 2 <= n_saved <= 8 and n_saved % 2 == 0 and not (out / "sweep.parquet").exists()
    other = S.make_spec(["tt"], ["initial.error.x=-1,-0.5,0.5,1"])
    with pytest.raises(Exception, match="different sweep"):
        S.run_sweep(loaded, other, out, resume=True, formats=("png",))
    seen: list[S.SweepProgress] = []
    res = S.run_sweep(loaded, spec, out, resume=True, block=2, progress=seen.append, formats=("png",))
    assert res.resumed == n_saved and seen[0].skipped == n_saved and seen[-1].final and seen[-1].done == 8
    assert len(pd.read_parquet(out / "sweep.parquet")) == 8


@pytest.mark.parametrize("opts, option, key", [
    (["--grid", "initial.error.z=1,2"], "<--grid>", "initial.error.z"),
    (["--grid", "perturbations.delta=-2,0"], "<--grid>", "perturbations.delta"),
    (["--grid", "perturbations.delta=1:2:x"], "<--grid>", "perturbations.delta"),
    (["--monte-carlo", "40", "--draw", "perturbations.delta=normal(0,2)"], "<--draw>", "perturbations.delta"),
    (["--monte-carlo", "3", "--draw", "initial.error.x=gauss(0,1)"], "<--draw>", "initial.error.x"),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path: Path, opts: list[str], option: str, key: str) -> None:
    f = _write(tmp_path, PVTOL)
    out = tmp_path / "nothing"
    code, _, stderr = _sweep(str(f), "--methods", "tt", *opts, "--out", str(out))
    assert code == 2
    assert stderr.startswith(f"error: {option}") and f"{key}:" in stderr, stderr
    assert not out.exists()


@needs_numba
def test_dask_cluster_gives_the_local_rows(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    loaded = scenario(PVTOL, "simulation.duration=2")
    spec = S.make_spec(["ndeat", "sdeat"], [], ["initial.error.x=uniform(-2,2)", "initial.error.y=normal(0,0.3)"],
                       5, 11)
    local = S.run_sweep(loaded, spec, tmp_path / "local", block=4, formats=("png",))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl:
        remote = S.run_sweep(loaded, spec, tmp_path / "dask", block=4, scheduler=cl.scheduler_address,
                             formats=("png",))
    a = pd.read_parquet(local.folder / "sweep.parquet")
    b = pd.read_parquet(remote.folder / "sweep.parquet")
    assert len(a) == 10
    pd.testing.assert_frame_equal(a, b)
    assert json.loads((remote.folder / "manifest.json").read_text())["scheduler"] == cl.scheduler_address


@needs_numba
@pytest.mark.parametrize("allowed_failures", [3, 0], ids=["rescheduled", "resubmitted"])
def test_dask_worker_killed_mid_sweep_costs_nothing(tmp_path: Path, allowed_failures: int) -> None:
    """A worker process killed (SIGKILL) while it holds tasks: the sweep completes, rows as local.
    With allowed-failures 3 (Dask's default) the scheduler reruns the lost tasks; with 0 it gives
    up on them at once (KilledWorker) and the sweep submits them again."""
    import os
    import signal

    distributed = pytest.importorskip("distributed")
    dask = pytest.importorskip("dask")
    # blocks that take longer to integrate than their runs to validate (blocks are still in flight
    # when the last run is validated)
    loaded = scenario(PVTOL, "simulation.duration=6")
    spec = S.make_spec(["ndeat", "sdeat"], [], ["initial.error.x=uniform(-2,2)"], 40, 5)
    local = S.run_sweep(loaded, spec, tmp_path / "local", block=8, formats=("png",))
    killed: list[tuple[str, int]] = []
    with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                     silence_logs=50) as cl, distributed.Client(cl) as client:
        pids = client.run(os.getpid)

        def kill_one(p: S.SweepProgress) -> None:  # the first report comes once every run is validated,
            if killed:                                 # with blocks in flight since validation began
                return
            busy = {w: len(keys) for w, keys in client.processing().items() if keys}
            if busy:
                w = max(busy, key=lambda k: busy[k])
                os.kill(pids[w], signal.SIGKILL)
                killed.append((w, busy[w]))

        remote = S.run_sweep(loaded, spec, tmp_path / "dask", block=8, scheduler=cl.scheduler_address,
                             formats=("png",), progress=kill_one)
    assert killed and killed[0][1] >= 1, killed  # a worker died holding at least one task
    a = pd.read_parquet(local.folder / "sweep.parquet")
    b = pd.read_parquet(remote.folder / "sweep.parquet")
    assert len(b) == 80
    pd.testing.assert_frame_equal(a, b)
    assert (local.folder / "sweep.csv").read_bytes() == (remote.folder / "sweep.csv").read_bytes()


def test_rk4_grid() -> None:
    assert S.rk4_grid(7.5, 1e-3) == (1e-3, 7500, 1)
    dt, n, k = S.rk4_grid(2.0, 0.01)
    assert (k, n) == (10, 2000) and math.isclose(dt, 1e-3)
    dt, n, k = S.rk4_grid(1.0, 0.0025)
    assert k == 3 and n == 1200 and dt <= 1e-3


def test_keep_logs_writes_run_folders(tmp_path: Path) -> None:
    f = _write(tmp_path, INTEGRATOR + "simulation: {duration: 1}\noutputs: {mcap: false}\n")
    out = tmp_path / "kl"
    code, _, stderr = _sweep(str(f), "--methods", "ndeat", "--grid", "initial.error.x=-1,1", "--keep-logs",
                             "--jobs", "1", "--out", str(out))
    assert code == 0, stderr
    df = pd.read_parquet(out / "sweep.parquet")
    assert set(df["engine"]) == {"scipy"}
    for i in range(2):
        m = json.loads((out / "runs" / f"{i:06d}-ndeat" / "metrics.json").read_text())
        assert (out / "runs" / f"{i:06d}-ndeat" / "timeseries.csv").is_file()
        assert df.iloc[i]["iae"] == m["iae"]
