"""A sweep's trade-off figure: each method's runs a cloud of path error against schedule error,
drawn from the rows of sweep.parquet, with a bounded, deterministic sample."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from helpers import PVTOL, scenario

from eatrun import sweeps as S
from eatrun.engine import compiled as C
from eatrun.report.style import method_styles
from eatrun.report.sweep_stats import sweep_stats
from eatrun.report.sweep_tradeoff import (CLOUD_POINTS, FAILED, NOT_SETTLED, SETTLED, CloudSampler, caption,
                                          fig_tradeoff_cloud, run_hash, tradeoff_clouds)

needs_numba = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")

KIND = {"settled": SETTLED, "not_settled": NOT_SETTLED, "failed": FAILED}


def _plotted(fig: object) -> dict[tuple[str, str, str], np.ndarray]:
    """(method, kind, x metric) -> the (x, y) offsets of that scatter collection of the figure."""
    out = {}
    for ax in fig.axes:  # type: ignore[attr-defined]
        for coll in ax.collections:
            gid = coll.get_gid() or ""
            if gid.startswith("tradeoff:"):
                _, method, kind, key = gid.split(":")
                out[(method, kind, key)] = np.asarray(coll.get_offsets(), dtype=float)
    return out


@needs_numba
def test_sweep_draws_every_methods_runs_as_points_equal_to_the_rows(tmp_path: Path) -> None:
    loaded = scenario(PVTOL, "simulation.duration=2")
    # divergence_bound 30 makes some TT runs diverge: those are drawn as X, not as completed runs
    spec = S.make_spec(["tt", "ndeat", "sdeat"], [], ["initial.error.x=uniform(-2,-1.5)",
                                                      "simulation.divergence_bound=choice(30, 1e6)"], 8, 3)
    out = S.run_sweep(loaded, spec, tmp_path / "mc", formats=("png", "svg")).folder
    for name in ("tradeoff.png", "tradeoff.svg"):
        assert (out / "figures" / name).is_file(), name
    assert "figures/tradeoff.png" in (out / "summary.md").read_text()
    df = pd.read_parquet(out / "sweep.parquet")
    st = sweep_stats(out / "sweep.parquet", spec)
    assert st.tradeoff is not None and list(st.tradeoff) == st.methods == ["tt", "ndeat", "sdeat"]
    fig = fig_tradeoff_cloud(st.tradeoff, method_styles(st.methods), ["ndeat", "sdeat", "tt"])
    plotted = _plotted(fig)
    failed = 0
    for method, rows in df.groupby("method", sort=False):
        c = st.tradeoff[method]
        assert list(c.run) == list(rows["run"]) and not c.sampled and c.runs == c.candidates == 8
        for kind, code in KIND.items():
            want = (rows["status"] != "completed") if code == FAILED else \
                (rows["status"] == "completed") & (rows["settled"] == (code == SETTLED))
            sel = rows[want]
            for key in ("schedule_iae", "max_abs_r_minus_t"):
                if sel.empty:
                    assert (method, kind, key) not in plotted
                    continue
                xy = plotted[(method, kind, key)]
                assert np.array_equal(xy[:, 0], sel[key].to_numpy()) and np.array_equal(xy[:, 1], sel["path_iae"])
        failed += int((rows["status"] != "completed").sum())
    assert failed > 0 and set(df.loc[df["status"] != "completed", "method"]) == {"tt"}
    assert f"{failed} runs did not complete" in fig._suptitle.get_text()  # type: ignore[attr-defined]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend[:3] == ["NDEAT (8 runs)", "SDEAT (8 runs)", "TT (8 runs)"] and "did not complete" in legend
    assert "every run" in caption(st.tradeoff)


@needs_numba
def test_rows_repeating_another_run_are_not_drawn_again(tmp_path: Path) -> None:
    loaded = scenario(PVTOL, "simulation.duration=1")
    spec = S.make_spec(["ndeat", "sdeat"], ["tracking.a_rt=1,2,4"])  # a_rt: no effect under NDEAT
    out = S.run_sweep(loaded, spec, tmp_path / "g", formats=("png",)).folder
    assert (out / "figures" / "tradeoff.png").is_file()
    st = sweep_stats(out / "sweep.parquet", spec)
    assert st.tradeoff is not None
    nd, sd = st.tradeoff["ndeat"], st.tradeoff["sdeat"]
    assert (nd.runs, nd.copies, nd.run.size) == (3, 2, 1) and (sd.runs, sd.copies, sd.run.size) == (3, 0, 3)
    assert "2 rows repeat another run (same_as)" in caption(st.tradeoff)


def _table(n: int, methods: int = 2, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    run = np.arange(n, dtype=np.int64)
    return {"run": run, "mcode": run % methods, "completed": rng.random(n) > 0.1, "settled": rng.random(n) > 0.3,
            "path_iae": rng.random(n), "schedule_iae": rng.random(n) + 1, "lag": rng.random(n)}


def _clouds(t: dict[str, np.ndarray], most: int, copied: np.ndarray | None = None) -> dict:
    clouds = tradeoff_clouds(t["run"], t["mcode"], ["tt", "ndeat"], t["completed"], t["settled"], t["path_iae"],
                             t["schedule_iae"], t["lag"], copied, most)
    assert clouds is not None
    return clouds


def test_the_sample_is_bounded_deterministic_and_the_rows_values() -> None:
    t = _table(1_000_000)
    clouds = _clouds(t, CLOUD_POINTS)
    for k, c in enumerate(clouds.values()):
        assert c.runs == c.candidates == 500_000 and c.run.size == CLOUD_POINTS and c.sampled
        assert np.all(np.diff(c.run) > 0) and np.all(t["mcode"][c.run] == k)
        # the drawn values are the rows' (run i is row i here), the kinds their status and settling
        assert np.array_equal(c.path_iae, t["path_iae"][c.run]) and np.array_equal(c.max_abs_r_minus_t, t["lag"][c.run])
        assert np.array_equal(c.schedule_iae, t["schedule_iae"][c.run])
        want = np.where(~t["completed"][c.run], FAILED, np.where(t["settled"][c.run], SETTLED, NOT_SETTLED))
        assert np.array_equal(c.kind, want)
        # the runs of smallest hash among the method's runs, exactly
        mine = t["run"][t["mcode"] == k]
        assert np.array_equal(c.run, np.sort(mine[np.argsort(run_hash(mine))[:CLOUD_POINTS]]))
        # uniform over the runs: about as many from each half, and from each residue of a 5-value grid axis
        assert abs(int((c.run < 500_000).sum()) - CLOUD_POINTS // 2) < 100
        assert np.all(np.abs(np.bincount((c.run // 2) % 5, minlength=5) - CLOUD_POINTS / 5) < 60)
    # the same columns (a second read) give the same sample, and so do the same rows in another order
    again = _clouds(t, CLOUD_POINTS)
    assert all(np.array_equal(again[m].run, clouds[m].run) for m in clouds)
    perm = np.random.default_rng(5).permutation(t["run"].size)
    shuffled = _clouds({k: v[perm] for k, v in t.items()}, CLOUD_POINTS)
    for m in clouds:
        order = np.argsort(shuffled[m].run)
        assert np.array_equal(shuffled[m].run[order], clouds[m].run)
        assert np.array_equal(shuffled[m].path_iae[order], clouds[m].path_iae)
    assert "a deterministic sample of 1,000 runs per method" in caption(clouds)


def test_small_tables_draw_every_drawable_run_and_say_what_is_left_out() -> None:
    t = _table(40)
    t["path_iae"][[0, 1, 2]] = np.nan  # no path error: not drawn
    copied = np.zeros(40, dtype=bool)
    copied[[4, 6]] = True
    clouds = _clouds(t, CLOUD_POINTS, copied)
    tt = clouds["tt"]
    assert tt.runs == 20 and tt.copies == 2 and tt.candidates == 20 - 2 - 2 and not tt.sampled
    assert list(tt.run) == [r for r in range(0, 40, 2) if r not in (0, 2, 4, 6)]
    assert clouds["ndeat"].candidates == 19
    text = caption(clouds)
    assert "every run" in text and "2 rows repeat another run (same_as)" in text
    assert "3 runs without path_iae or schedule_iae are not drawn" in text
    assert f"{int((~t['completed'][~copied]).sum())} runs did not complete" in text
    t["path_iae"][:] = np.nan
    assert tradeoff_clouds(t["run"], t["mcode"], ["tt", "ndeat"], t["completed"], t["settled"], t["path_iae"],
                           t["schedule_iae"], t["lag"]) is None


def test_run_hash_is_a_bijection() -> None:
    r = np.arange(1_000_000, dtype=np.int64)
    assert np.unique(run_hash(r)).size == r.size
    assert run_hash(np.array([0]))[0] == np.uint64(0xE220A8397B1DCDAF)  # splitmix64's first output from seed 0


def _equal_clouds(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for m in a:
        for f in ("runs", "candidates", "failed", "copies"):
            assert getattr(a[m], f) == getattr(b[m], f), (m, f)
        for f in CloudSampler.FIELDS:
            assert np.array_equal(getattr(a[m], f), getattr(b[m], f), equal_nan=f != "kind"), (m, f)


@pytest.mark.parametrize("sizes", [[32_768], [1, 7, 999, 4096], [250_000]])
def test_slices_give_the_clouds_of_the_whole_table(sizes: list[int]) -> None:
    t = _table(300_000, methods=3, seed=2)
    t["path_iae"][::97] = np.nan
    t["lag"][::13] = np.nan
    copied = np.zeros(300_000, dtype=bool)
    copied[5::11] = True
    methods = ["tt", "ndeat", "sdeat"]
    whole = tradeoff_clouds(t["run"], t["mcode"], methods, t["completed"], t["settled"], t["path_iae"],
                            t["schedule_iae"], t["lag"], copied, 700)
    sampler = CloudSampler(methods, 700)
    start, k = 0, 0
    while start < 300_000:
        sl = slice(start, start + sizes[k % len(sizes)])
        sampler.add(t["run"][sl], t["mcode"][sl], t["completed"][sl], t["settled"][sl], t["path_iae"][sl],
                    t["schedule_iae"][sl], t["lag"][sl], copied[sl])
        start, k = sl.stop, k + 1
    assert whole is not None
    _equal_clouds(sampler.clouds(), whole)  # type: ignore[arg-type]
    assert all(c.run.size == 700 for c in whole.values())


def test_sweep_stats_reads_the_cloud_a_row_group_at_a_time(tmp_path: Path) -> None:
    """sweep_stats on a table of many row groups (nulls, same_as copies, a failed run) gives the
    clouds of its whole columns."""
    n = 50_000
    t = _table(n, methods=2, seed=4)
    same = t["run"].copy()
    same[3::5] -= 2  # rows repeating an earlier run of the same method (both methods)
    path = t["path_iae"].copy()
    path[::101] = np.nan
    status = np.where(t["completed"], "completed", "diverged")
    table = pa.table({"run": t["run"], "method": np.array(["tt", "ndeat"])[t["mcode"]], "same_as": same,
                      "engine": np.full(n, "compiled"), "status": status,
                      "message": pa.array([None if s == "completed" else "diverged at t = 1 s" for s in status]),
                      "convergence_time": t["lag"], "settled": t["settled"], "iae": t["lag"],
                      "saturation_time": t["lag"],
                      "path_iae": pa.array(path, from_pandas=True), "schedule_iae": t["schedule_iae"],
                      "max_abs_r_minus_t": t["lag"]})
    pq.write_table(table, tmp_path / "sweep.parquet", row_group_size=4096)
    assert pq.ParquetFile(tmp_path / "sweep.parquet").metadata.num_row_groups == 13
    st = sweep_stats(tmp_path / "sweep.parquet", NS(grid=[], monte_carlo=0, metrics=()), cloud=300)
    ok = t["completed"] & t["settled"]
    want = tradeoff_clouds(t["run"], t["mcode"], ["tt", "ndeat"], t["completed"], ok, path, t["schedule_iae"],
                           t["lag"], same != t["run"], 300)
    assert st.tradeoff is not None and want is not None
    _equal_clouds(st.tradeoff, want)
    for k, m in enumerate(["tt", "ndeat"]):
        assert st.tradeoff[m].copies == int(((same != t["run"]) & (t["mcode"] == k)).sum()) == 5000
    assert st.tradeoff["tt"].runs - st.tradeoff["tt"].copies > st.tradeoff["tt"].candidates  # the NaN path errors
