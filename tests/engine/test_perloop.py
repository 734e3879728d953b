"""The per-loop DP5 rows integrator (eatrun.engine.compiled.perloop) against the shared one:
the same metrics rows and final states to the bit, on every kind of loop (so which of the two a
sweep runs on, which depends on the cache, never changes a result)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from eatrun.engine import compiled as C
from eatrun.engine.compiled import batch, perloop, rows
from eatrun.engine.compiled.generate import load
from eatrun.engine.compiled.spec import structure_ints
from eatrun.scenario.build import build_loop, initial_state
from eatrun.scenario.load import load_scenario

pytestmark = pytest.mark.skipif(not C.HAVE_NUMBA, reason="numba not installed")

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

CASES = [
    ("pvtol_delayed", (), 7.5),
    ("pvtol_corner", ("path.speed=1.5", "perturbations.delay={u2: 0.02}", "perturbations.actuator_lag={T_d: 0.02}",
                      "perturbations.wind={force: [0.3, 0], gust_amplitude: [0.5, 0.2], random_std: [0.3, 0.3]}",
                      "perturbations.sensor_noise={std: {x: 0.001, theta: 0.0002}}", "seed=3"), 3.0),
    ("unicycle_circle", (), 4.0),
]
"""Table 1 (the sine, saturation, delta); the corner at 1.5 m/s, where NDEAT traps r (the hold and
restarts of slide.py), with a transport delay (the state history), a lag, gusts and random wind and
sensor noise (the profiles): one structure, one compile; the unicycle. Each under TT, NDEAT and
SDEAT (one module: the method is a code in F), three initial states each."""


def _rows(stem: str, overrides: tuple[str, ...], duration: float) -> tuple[object, np.ndarray, np.ndarray, int]:
    specs, Y0 = [], []
    rng = np.random.default_rng(5)
    for method in ("tt", "ndeat", "sdeat"):
        s = load_scenario(SCENARIOS / f"{stem}.yaml", [f"tracking.method={method}", *overrides,
                                                       "perturbations.saturation.require_feasible=false",
                                                       f"simulation.duration={duration}"]).scenario
        sim = s.simulation
        loop = build_loop(s)
        spec = C.kernel_spec(loop, sim.divergence_bound, sim.rtol, sim.atol, sim.max_step, sim.max_steps, duration,
                             s.initial.r0)
        assert spec is not None
        for _ in range(3):
            y0 = initial_state(s, loop).copy()
            y0[0] += rng.uniform(-0.3, 0.3)
            specs.append(C.with_metrics(spec.F, s.metrics))
            Y0.append(y0)
        key = spec.key
    assert len({len(f) for f in specs}) == 1
    return key, np.array(Y0), np.array(specs), int(round(duration / 0.01))


@pytest.mark.parametrize("stem, overrides, duration", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_the_per_loop_integrator_gives_the_shared_ones_rows_to_the_bit(stem: str, overrides: tuple[str, ...],
                                                                       duration: float) -> None:
    key, Y0, F, n_steps = _rows(stem, overrides, duration)
    n = Y0.shape[0]
    tol = np.full(n, 0.05)
    I = structure_ints(key)
    mod = load(key)
    M1, Y1 = np.zeros((n, C.N_M)), np.zeros_like(Y0)
    M2, Y2 = np.zeros((n, C.N_M)), np.zeros_like(Y0)
    rows.rows_kernel(C.SCHEME_DP5)(mod.ev, mod.vw, Y0, I, F, 0.0, 0.01, n_steps, 1, tol, M1, Y1)
    perloop.compile_now(key)(Y0, I, F, 0.0, 0.01, n_steps, 1, tol, M2, Y2)
    assert np.all(M1[:, C.M_STATUS] == 0) and np.all(M1[:, C.M_N_SAMPLES] == n_steps + 1)
    if stem == "pvtol_corner":
        assert np.any(M1[:, C.M_N_HOLDS] > 0)  # the hold of r is exercised
    assert np.array_equal(M1.view(np.int64), M2.view(np.int64)), np.argwhere(M1.view(np.int64) != M2.view(np.int64))
    assert np.array_equal(Y1.view(np.int64), Y2.view(np.int64))
    assert perloop.cached(key) is not None  # compile_now put it in numba's cache; run_batch now uses it
    M3, Y3 = np.zeros((n, C.N_M)), np.zeros_like(Y0)
    C.run_batch(key, Y0, F, 0.0, 0.01, n_steps, 1, tol, M3, Y3, C.SCHEME_DP5, threads=2)
    assert np.array_equal(M3.view(np.int64), M1.view(np.int64)) and np.array_equal(Y3, Y1)


def _key() -> object:
    s = load_scenario(SCENARIOS / "pvtol_delayed.yaml", []).scenario
    return C.kernel_spec(build_loop(s), 1e6).key


def test_the_specialised_source_drops_ev_and_vw_and_inlines_ev_only_in_the_dp5_loop() -> None:
    text = perloop.specialised_source(load(_key()).__name__)
    tree = ast.parse(text)
    defs = {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}
    assert set(defs) == {n for _, n in perloop.SPECIALISED}
    for f in defs.values():
        assert not {a.arg for a in f.args.args} & {"ev", "vw"}, f.name
        calls = [c.func.id for c in ast.walk(f) if isinstance(c, ast.Call) and isinstance(c.func, ast.Name)]
        if f.name == "_integrate_dp5":  # inlined in the step loop (stages, samples), not at the first sample
            assert calls.count("_ev_inline") == 2 and calls.count("ev") == 1
        else:
            assert "_ev_inline" not in calls
    assert "fastmath={'arcp', 'contract'}, inline='always')(ev.py_func)" in text
    assert "cache=True" in ast.unparse(defs["_rows_dp5"].decorator_list[0])
    assert sum("cache=True" in ast.unparse(f.decorator_list[0]) for f in defs.values()) == 1
    assert text == perloop.specialised_source(load(_key()).__name__)  # deterministic: its hash names the file


def test_ev_is_not_inlined_where_its_flags_differ_from_the_dp5_loops(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(perloop, "_loop_flags", lambda d: {**d.targetoptions, "fastmath": {"contract"}})
    text = perloop.specialised_source(load(_key()).__name__)
    assert "_ev_inline" not in text and "with nothing inlined" in text


def test_background_compile_starts_only_past_the_work_threshold_and_after_the_shared_compile(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    started: list[list[str]] = []

    class Job:
        def __init__(self, cmd: list[str], **kw: object) -> None:
            started.append(cmd)
            assert kw.get("start_new_session") is True

        def poll(self) -> int | None:
            return None

    key = _key()
    monkeypatch.setattr(perloop.subprocess, "Popen", Job)
    monkeypatch.setattr(perloop, "_JOBS", {})
    monkeypatch.setattr(perloop, "_WORK", {})
    monkeypatch.setattr(perloop, "_lock_path", lambda k: tmp_path / "x.compiling")
    perloop.note_work(key, perloop.AFTER_S * 0.6)
    assert started == []
    monkeypatch.setattr(rows, "_PREFETCH", {C.SCHEME_DP5: object()})  # the shared integrator still compiling
    perloop.note_work(key, perloop.AFTER_S * 0.6)
    assert started == []
    monkeypatch.setattr(rows, "_PREFETCH", {})
    monkeypatch.setenv(perloop.ENV, "0")
    perloop.note_work(key, 0.0)
    assert started == []
    monkeypatch.delenv(perloop.ENV)
    perloop.note_work(key, 0.0)
    assert len(started) == 1 and "os.nice(19)" in started[0][-1] and (tmp_path / "x.compiling").exists()
    perloop.note_work(key, 100.0)
    assert len(started) == 1 and not perloop.finished(key)
    monkeypatch.setattr(perloop, "_JOBS", {})  # another process: the lock file stops a second compile
    perloop.note_work(key, 0.0)
    assert len(started) == 1


def test_a_loop_not_in_the_cache_runs_on_the_shared_integrator(monkeypatch: pytest.MonkeyPatch) -> None:
    used: list[str] = []
    monkeypatch.setattr(perloop, "cached", lambda key: used.append("cached") or None)
    monkeypatch.setattr(perloop, "note_work", lambda key, s: used.append("note"))
    monkeypatch.setattr(perloop, "_READY", {})
    monkeypatch.setattr(perloop, "_PROBED", set())
    key, Y0, F, _ = _rows("pvtol_delayed", (), 0.05)
    n = Y0.shape[0]
    M, Yout = np.zeros((n, C.N_M)), np.zeros_like(Y0)
    batch.run_batch(key, Y0, F, 0.0, 0.01, 5, 1, np.full(n, 0.05), M, Yout, C.SCHEME_DP5, threads=1)
    assert used == ["cached", "note"] and np.all(M[:, C.M_N_SAMPLES] == 6)
