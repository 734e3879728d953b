"""Sweep axes: exact grid values, list components as numeric keys, list values sorted as numbers,
--metric, log axes, heat maps, and methods a swept key does not affect run once."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import PVTOL, scenario
from typer.testing import CliRunner

from eatrun import sweeps as S
from eatrun.analysis.metrics import compute_metrics
from eatrun.cli import app
from eatrun.engine import compiled as C
from eatrun.errors import ScenarioError
from eatrun.report.sweep_figures import log_spaced
from eatrun.report.sweep_stats import sweep_stats
from eatrun.scenario.build import run
from eatrun.scenario.load import with_overrides
from eatrun.sweeps.axes import Copies, inert_keys, split_component

runner = CliRunner()
needs_numba = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")
WIND = (PVTOL, "simulation.duration=1", "perturbations.wind={force: [0.2, -0.1]}")


@pytest.mark.parametrize("text, values", [
    ("-0.1:0.2:4", (-0.1, 0.0, 0.1, 0.2)),               # linspace gives 2.8e-17 for the second
    ("0:1:4", (0.0, 1 / 3, 2 / 3, 1.0)),
    ("-0.3:0.3:7", (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)),
    ("1e-3:3e-3:3", (0.001, 0.002, 0.003)),
    ("2:2:1", (2.0,)),
])
def test_grid_values_are_the_exact_decimals_rounded_once(text: str, values: tuple[float, ...]) -> None:
    assert S.parse_grid(f"x={text}").values == values
    assert np.linspace(-0.1, 0.2, 4)[1] != 0.0  # what a float step would have given


@needs_numba
def test_a_list_component_is_a_numeric_key_and_the_rest_of_the_list_is_kept(tmp_path: Path) -> None:
    loaded = scenario(*WIND)
    spec = S.make_spec(["ndeat"], ["perturbations.wind.force[0]=-1:0:3"])
    runs = S.validate_runs(loaded, spec)
    assert [r.scenario.perturbations.wind.force for r in runs] == [(-1.0, -0.1), (-0.5, -0.1), (0.0, -0.1)]
    assert runs[0].overrides[0] == "perturbations.wind.force=[-1.0, -0.1]"
    out = S.run_sweep(loaded, spec, tmp_path / "c", formats=("png",)).folder
    df = pd.read_parquet(out / "sweep.parquet")
    assert df["perturbations.wind.force[0]"].dtype == np.float64
    assert list(df["perturbations.wind.force[0]"]) == [-1.0, -0.5, 0.0]
    # the same runs as a grid of whole lists give the same metrics
    whole = S.run_sweep(loaded, S.make_spec(["ndeat"], ["perturbations.wind.force=[-1.0, -0.1],[-0.5, -0.1],"
                                                         "[0.0, -0.1]"]), tmp_path / "w", formats=("png",)).folder
    dw = pd.read_parquet(whole / "sweep.parquet")
    assert list(df["iae"]) == list(dw["iae"]) and list(df["path_rms"]) == list(dw["path_rms"])
    # two components of one list combine into one override
    both = S.validate_runs(loaded, S.make_spec(["tt"], ["perturbations.wind.force[0]=1,2",
                                                        "perturbations.wind.force[1]=3"]))
    assert [r.scenario.perturbations.wind.force for r in both] == [(1.0, 3.0), (2.0, 3.0)]


@pytest.mark.parametrize("base, grid, needle", [
    ((PVTOL,), "perturbations.wind.force[0]=1,2", "the base scenario has no list at perturbations.wind.force"),
    (WIND, "perturbations.wind.force[2]=1,2", "index 2 is past the end of perturbations.wind.force (2 items)"),
])
def test_bad_components_exit_2_before_anything_runs(tmp_path: Path, base: tuple[str, ...], grid: str,
                                                    needle: str) -> None:
    with pytest.raises(ScenarioError) as info:
        S.run_sweep(scenario(*base), S.make_spec(["tt"], [grid]), tmp_path / "x", formats=("png",))
    assert info.value.file == "<--grid>" and needle in info.value.message and not (tmp_path / "x").exists()
    with pytest.raises(ScenarioError, match="swept twice"):
        S.make_spec(["tt"], ["perturbations.wind.force=[1, 2]", "perturbations.wind.force[0]=1,2"])
    assert split_component("a.b[3]") == ("a.b", 3) and split_component("a.b") == ("a.b", None)


@needs_numba
def test_list_values_sort_as_numbers_and_draw_against_the_varying_component(tmp_path: Path) -> None:
    loaded = scenario(PVTOL, "simulation.duration=1", "perturbations.saturation.require_feasible=false")
    spec = S.make_spec(["ndeat"], ["perturbations.saturation.limits.T_d=[0, 14],[0, 16],[0, 9.5]"])
    out = S.run_sweep(loaded, spec, tmp_path / "l", formats=("png",)).folder
    st = sweep_stats(out / "sweep.parquet", spec)
    ax = st.axes[0]
    assert ax.values == ["[0, 9.5]", "[0, 14]", "[0, 16]"]  # as text it was [0, 14] < [0, 16] < [0, 9.5]
    assert ax.positions == [9.5, 14.0, 16.0] and ax.label == "perturbations.saturation.limits.T_d[1]"
    rows = (out / "summary.md").read_text().split("## Against")[1].splitlines()
    assert [r.split(" | ")[0] for r in rows if r.startswith("| [")] == ["| [0, 9.5]", "| [0, 14]", "| [0, 16]"]


@pytest.mark.parametrize("xs, log", [
    ([1e-4, 1e-3, 1e-2], True), ([1, 2, 4, 8, 16], True), ([0.1, 0.2, 0.3], False), ([1, 10, 11], False),
    ([-1, 1, 10], False), ([1, 3], False),
])
def test_log_axes_only_for_log_spaced_values(xs: list[float], log: bool) -> None:
    assert log_spaced(xs) is log


@needs_numba
def test_metric_option_chooses_the_summary_and_figures(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(PVTOL + "simulation: {duration: 1}\n")
    out = tmp_path / "m"
    res = runner.invoke(app, ["sweep", str(f), "--methods", "tt,ndeat", "--grid", "tracking.k_sigma=1e-4,1e-3,1e-2",
                              "--grid", "initial.error.x=-1,1", "--metric", "path_rms", "--metric", "max_T_d",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    text = (out / "summary.md").read_text()
    assert "| median path_rms | p95 path_rms | median max_T_d | p95 max_T_d |" in text
    assert "tt path_rms | ndeat path_rms | tt max_T_d | ndeat max_T_d" in text
    df = pd.read_parquet(out / "sweep.parquet")
    nd = df[df["method"] == "ndeat"]
    assert f"| ndeat | 6 | 6 |" in text and f"{np.median(nd['path_rms']):.4g}" in text
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == ["heat_tracking.k_sigma_initial.error.x.png", "tradeoff.png", "vs_initial.error.x.png",
                    "vs_tracking.k_sigma.png"]
    assert json.loads((out / "manifest.json").read_text())["metrics_shown"] == ["path_rms", "max_T_d"]
    bad = runner.invoke(app, ["sweep", str(f), "--methods", "tt", "--grid", "initial.error.x=1", "--metric", "rmse",
                              "--out", str(tmp_path / "bad")])
    assert bad.exit_code == 2 and "error: <--metric>: unknown metric 'rmse'" in bad.stderr
    assert not (tmp_path / "bad").exists()


def test_which_rate_keys_each_method_reads() -> None:
    keys = ["tracking.k_sigma", "tracking.a_rt", "tracking.k_pf", "tracking.pf_window", "initial.error.x"]
    assert inert_keys("tt", keys) == {"tracking.k_sigma", "tracking.a_rt", "tracking.k_pf", "tracking.pf_window"}
    assert inert_keys("ndeat", keys) == {"tracking.a_rt", "tracking.k_pf", "tracking.pf_window"}
    assert inert_keys("sdeat", keys) == {"tracking.k_pf", "tracking.pf_window"}
    assert inert_keys("pf", keys) == {"tracking.k_sigma", "tracking.a_rt"}
    # the rate laws' own parameters agree: an inert key leaves them unchanged
    from eatrun.model.tracking import NDEAT, SDEAT, TT

    assert TT(k_sigma=1, a_rt=2).params == TT(k_sigma=3, a_rt=4).params
    assert NDEAT(k_sigma=1, a_rt=2).params == NDEAT(k_sigma=1, a_rt=4).params != NDEAT(k_sigma=3).params
    assert SDEAT(k_sigma=1, a_rt=2).params != SDEAT(k_sigma=1, a_rt=4).params


def test_copies_map_every_run_to_one_simulated_run() -> None:
    spec = S.make_spec(["tt", "ndeat", "sdeat"], ["tracking.a_rt=1,2,3", "initial.error.x=-1,1"],
                       ["tracking.k_sigma=uniform(0.1,1)"], 4)
    inert = [inert_keys(m, spec.keys) for m in spec.methods]
    cp = Copies(spec, inert)
    seen: dict[int, int] = {}
    for run in range(spec.n_runs):
        c = cp.canonical(run)
        assert cp.canonical(c) == c
        if c == run:
            for other in cp.copies_of(run):
                assert other not in seen and cp.canonical(other) == run
                seen[other] = run
    assert set(seen) == {r for r in range(spec.n_runs) if cp.canonical(r) != r}
    simulated = [r for r in range(spec.n_runs) if cp.canonical(r) == r]
    # tt: one run per initial.error.x (a_rt and the drawn k_sigma do not matter); ndeat: one per
    # (x, draw); sdeat: every run
    by = {m: sum(1 for r in simulated if r % 3 == i) for i, m in enumerate(spec.methods)}
    assert by == {"tt": 2, "ndeat": 8, "sdeat": 24}


@needs_numba
def test_a_method_a_key_does_not_affect_runs_once_and_its_copies_are_marked(tmp_path: Path) -> None:
    loaded = scenario(PVTOL, "simulation.duration=1")
    spec = S.make_spec(["tt", "ndeat", "sdeat"], ["tracking.a_rt=100,400", "initial.error.x=-1,1"])
    out = S.run_sweep(loaded, spec, tmp_path / "i", formats=("png",)).folder
    df = pd.read_parquet(out / "sweep.parquet")
    assert len(df) == 12 and list(df.columns[:6]) == ["run", "method", "tracking.a_rt", "initial.error.x", "same_as",
                                                      "engine"]
    copies = df[df["same_as"] != df["run"]]
    assert sorted(copies["run"]) == [6, 7, 9, 10]  # tt and ndeat at a_rt = 400
    assert set(copies["method"]) == {"tt", "ndeat"}
    for _, row in copies.iterrows():
        src = df[df["run"] == row["same_as"]].iloc[0]
        assert (src["method"], src["tracking.a_rt"], src["initial.error.x"]) == (row["method"], 100,
                                                                                 row["initial.error.x"])
        assert src["iae"] == row["iae"]
        # the copy is what a run of its own would give (the key has no effect)
        s = with_overrides(loaded, [f"tracking.a_rt={row['tracking.a_rt']}", f"initial.error.x={row['initial.error.x']}",
                                    f"tracking.method={row['method']}"]).scenario
        ref = compute_metrics(run(s), s.metrics)
        assert row["iae"] == pytest.approx(ref["iae"], rel=1e-4)
    assert "`tracking.a_rt` has no effect under tt" in (out / "summary.md").read_text()
    man = json.loads((out / "manifest.json").read_text())
    assert man["inert_keys"] == {"tt": ["tracking.a_rt"], "ndeat": ["tracking.a_rt"]}
