"""A sweep's runs grouped into tasks: compiled blocks for the batch engine and scipy chunks,
and the rows each finished task gives (see :mod:`eatrun.sweeps.spec`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.model.plugins import load_plugins, loaded_plugins
from eatrun.scenario.sections import LoadedScenario
from eatrun.sweeps.spec import DEFAULT_BLOCK, FIRST_BLOCK, MAX_RK4_DT, SCHEMES, SCIPY_CHUNK
from eatrun.sweeps.validate import RunDef

# --------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class Naming:
    """How to name a kernel run's metric columns (per plant and saturation set-up)."""

    input_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    clipped: tuple[int, ...]
    pvtol_like: bool
    output_dt: float
    bound: float
    has_y: bool = False
    """The plant has a state y (``min_y``)."""


@dataclass
class CompiledBlock:
    """Runs of one kernel structure, integrated together by :func:`eatrun.engine.compiled.integrate.run_batch`.

    Everything :func:`run_task` needs is in these arrays, so a block gives the same numbers
    wherever it runs.
    """

    indices: np.ndarray
    """(n,) run indices."""
    Y0: np.ndarray
    """(n, n_y) initial states."""
    kernel: Any
    """The loop structure (:class:`eatrun.engine.compiled.generate.KernelKey`, shared by the block)."""
    F: np.ndarray
    """(n, n_F) kernel parameters."""
    tol: np.ndarray
    """(n,) metrics.tolerance, m."""
    dt: float
    """RK4 step (dp5: output_dt), s."""
    n_steps: int
    sample_every: int
    naming: list[Naming]
    """Per run."""
    scheme: str = "dp5"
    """:data:`SCHEMES`."""


@dataclass
class ScipyChunk:
    """Runs for the scipy engine (one process-pool or Dask task)."""

    runs: list[tuple[int, str, str, list[str]]]
    """(run index, scenario text, source name, overrides) per run."""
    folders: list[str | None]
    """Run folder per run (``--keep-logs``), or None."""
    inputs: dict[str, Any] = field(default_factory=dict)
    """The files the base scenario read (:attr:`eatrun.scenario.sections.LoadedScenario.inputs`),
    used instead of reading them again."""
    base_dir: str | None = None
    """The folder relative file names of the text are taken from."""
    plugins: list[str] = field(default_factory=list)
    """Plugins to load before the runs (those of the process that planned the task), so a
    spawned process-pool worker or a Dask worker knows their components."""


@dataclass
class TaskResult:
    """Rows of one task: per run, its index and metric columns."""

    indices: list[int]
    metrics: list[dict[str, Any]]
    engine: str
    wall_s: float


def step_grid(duration: float, output_dt: float, scheme: str) -> tuple[float, int, int]:
    """(dt, n_steps, sample_every) for :func:`eatrun.engine.compiled.integrate.run_batch`: :func:`rk4_grid`,
    or for dp5 the output grid itself (it chooses its steps)."""
    if scheme == "rk4":
        return rk4_grid(duration, output_dt)
    return output_dt, math.floor(duration / output_dt + 1e-9), 1


def rk4_grid(duration: float, output_dt: float) -> tuple[float, int, int]:
    """(dt, n_steps, sample_every) of the compiled engine for a run.

    dt = output_dt if output_dt <= 1 ms, else output_dt / k with k the least integer making
    it <= 1 ms; samples are every k-th step, at the times of :func:`eatrun.engine.simulate.simulate`.
    """
    n_out = math.floor(duration / output_dt + 1e-9) + 1
    k = 1 if output_dt <= MAX_RK4_DT * (1 + 1e-12) else math.ceil(output_dt / MAX_RK4_DT - 1e-9)
    return output_dt / k, (n_out - 1) * k, k


def run_task(task: CompiledBlock | ScipyChunk) -> TaskResult:
    """Run one task and return its metric columns per run (any process, any Dask worker)."""
    t0 = time.perf_counter()
    if isinstance(task, CompiledBlock):
        from eatrun.engine import compiled as C

        n = len(task.indices)
        M = np.zeros((n, C.N_M))
        Yout = np.zeros_like(task.Y0)
        C.run_batch(task.kernel, task.Y0, task.F, 0.0, task.dt, task.n_steps, task.sample_every, task.tol, M, Yout,
                    C.SCHEMES[task.scheme])
        rows = [{**kernel_metrics(M[k], task.naming[k], task.dt, task.scheme), **C.view_metrics(M[k], task.F[k])}
                for k in range(n)]
        return TaskResult(task.indices.tolist(), rows, "compiled", time.perf_counter() - t0)
    from eatrun.scenario.load import load_scenario_text

    load_plugins(task.plugins)
    rows = []
    for (index, text, source, overrides), folder in zip(task.runs, task.folders):
        loaded = load_scenario_text(text, source, overrides, inputs=task.inputs, base_dir=task.base_dir)
        from eatrun.io.runs import simulate_run, simulate_to_folder

        if folder is not None:
            # force: a folder left by an interrupted attempt at this run is replaced
            m = simulate_to_folder(loaded, Path(folder), force=True).metrics
        else:
            m = simulate_run(loaded, with_columns=False).metrics
        rows.append(flatten_metrics(m))
    return TaskResult([r[0] for r in task.runs], rows, "scipy", time.perf_counter() - t0)


def _fin(x: float) -> float:
    x = float(x)
    return x if math.isfinite(x) else math.nan


def _t(x: float) -> float:
    """A time from the kernel (t0 + step dt) on the samples' 1e-12 s grid, or NaN."""
    x = float(x)
    return round(x, 12) if math.isfinite(x) else math.nan


def kernel_metrics(m: np.ndarray, naming: Naming, dt: float, scheme: str = "dp5") -> dict[str, Any]:
    """The columns of one run from its row of the kernel's metrics array (names as
    :func:`eatrun.analysis.metrics.compute_metrics`, nested ones dotted, None as NaN)."""
    from eatrun.engine import compiled as C

    ok = m[C.M_STATUS] == 0
    t_event = _t(m[C.M_T_EVENT])
    status = "completed" if ok else "diverged"
    holds = int(m[C.M_N_HOLDS])
    if ok:
        message = f"integrated to t = {_t(m[C.M_T_END]):g} s"
    else:
        reason = int(m[C.M_REASON])
        why = {C.REASON_NONFINITE: "non-finite state",
               C.REASON_BOUND: f"a state beyond the divergence bound {naming.bound:g}",
               C.REASON_SINGULAR: "singular linearising map (|T| < thrust_min)",
               C.REASON_STEP_SMALL: "step size below 10 ulp of t",
               C.REASON_MAX_STEPS: f"{int(m[C.M_N_STEPS] + m[C.M_N_REJECTED])} steps (simulation.max_steps)",
               C.REASON_HISTORY: "the state history of the delay overflowed (more steps within the longest "
                                 "perturbations.delay than the compiled engine keeps; --keep-logs runs it on "
                                 "the scipy engine)",
               }.get(reason, "failed")
        if reason in (C.REASON_STEP_SMALL, C.REASON_MAX_STEPS, C.REASON_HISTORY):
            status = "solver_failed"
            message = f"solver DP5 stopped at t = {t_event:.6g} s: {why}"
        elif scheme == "rk4":
            message = f"diverged at t = {t_event:.6g} s: {why} (RK4, to one step of {dt:g} s)"
        else:
            message = f"diverged at t = {t_event:.6g} s: {why} (DP5, to one output sample of {dt:g} s)"
    if holds:  # as the scipy engine's message (eatrun.engine.simulate._run_stepped)
        message += f"; r held at a path discontinuity (sliding, sigma = 0) {holds} time{'s' if holds > 1 else ''}"
    n_samples = int(m[C.M_N_SAMPLES])
    sample_dt = naming.output_dt if n_samples > 1 else 0.0
    row: dict[str, Any] = {
        "status": status,
        "message": message,
        "t_event": t_event,
        "t_end": _t(m[C.M_T_END]),
        "iae": _fin(m[C.M_IAE]),
        "ise": _fin(m[C.M_ISE]),
        "max_error": _fin(m[C.M_MAX_ERR]),
        "final_error": _fin(m[C.M_FINAL_ERR]),
        "convergence_time": _t(m[C.M_CONV]),
        "V_initial": _fin(m[C.M_V0]),
        "V_final": _fin(m[C.M_VF]),
        "time_to_1pct_V": _t(m[C.M_T1PCT]),
        "final_r": _fin(m[C.M_FINAL_R]),
        "final_r_minus_t": _fin(m[C.M_FINAL_RMT]),
        "sigma_min": _fin(m[C.M_SIG_MIN]),
        "sigma_max": _fin(m[C.M_SIG_MAX]),
        "saturation_time": float(m[C.M_CLIP_ANY] * sample_dt),
    }
    for i in naming.clipped:
        row[f"saturation_time_by_signal.{naming.actuator_names[i]}"] = float(m[C.M_CLIP + i] * sample_dt)
    for i, name in enumerate(naming.input_names):
        row[f"peak_inputs.{name}"] = _fin(m[C.M_PEAK_U + i])
    if naming.has_y or naming.pvtol_like:
        row["min_y"] = _fin(m[C.M_MIN_Y])
    if naming.pvtol_like:
        row["max_T_d"] = _fin(m[C.M_MAX_TD])
        row["min_T_d"] = _fin(m[C.M_MIN_TD])
    row["nfev"] = int(m[C.M_NFEV])
    row["n_steps"] = int(m[C.M_N_STEPS])
    return row


def flatten_metrics(m: dict[str, Any]) -> dict[str, Any]:
    """A ``metrics.json`` dict as row columns: nested mappings dotted, None as NaN."""
    row: dict[str, Any] = {}
    for k, v in m.items():
        if isinstance(v, dict):
            for kk, vv in v.items():
                row[f"{k}.{kk}"] = math.nan if vv is None else vv
        elif k in ("status", "message"):
            row[k] = v
        else:
            row[k] = math.nan if v is None else v
    return row


def _naming(loop: Any, spec: Any, s: Any) -> Naming:
    return Naming(tuple(loop.plant.input_names), spec.actuator_names, spec.clipped_signals,
                  "T_d" in loop.plant.state_names, float(s.simulation.output_dt), float(s.simulation.divergence_bound),
                  "y" in loop.plant.state_names)


def plan_tasks(runs: Iterable[RunDef], loaded: LoadedScenario, block: int = DEFAULT_BLOCK,
               keep_logs: Path | None = None, scheme: str = SCHEMES[0]) -> Iterator[CompiledBlock | ScipyChunk]:
    """Build every run's kernel arrays in order and yield the tasks as they fill.

    Runs are grouped by kernel structure (key and parameter-row length, RK4 step, number of
    steps and samples);
    a group's pending runs are emitted as a :class:`CompiledBlock` when they reach
    :data:`FIRST_BLOCK` (the group's first block) or ``block`` runs, and the remainders at the
    end (in group order). Runs the
    kernels do not cover, and every run with ``keep_logs``, go in :class:`ScipyChunk` s of
    :data:`SCIPY_CHUNK`. The tasks depend only on the runs and ``block``.
    """
    from eatrun.engine import compiled as C
    from eatrun.scenario.build import build_loop, initial_state

    groups: dict[tuple[Any, ...], dict[str, Any]] = {}
    scipy: list[RunDef] = []

    def compiled_block(g: dict[str, Any], n: int) -> CompiledBlock:
        take = g["rows"][:n]
        del g["rows"][:n]
        return CompiledBlock(np.array([r[0] for r in take], dtype=np.int64), np.stack([r[1] for r in take]),
                             g["kernel"], np.stack([r[2] for r in take]), np.array([r[3] for r in take]),
                             g["dt"], g["n_steps"], g["every"], [r[4] for r in take], scheme)

    def scipy_chunk(rs: list[RunDef]) -> ScipyChunk:
        return ScipyChunk([(r.index, loaded.text, loaded.source, [*loaded.overrides, *r.overrides]) for r in rs],
                          [str(keep_logs / f"{r.index:06d}-{r.method}") if keep_logs is not None else None
                           for r in rs], loaded.inputs, loaded.base_dir, loaded_plugins())

    from eatrun.scenario.load import loop_key

    built: dict[str, tuple[Any, Any, Any]] = {}
    for r in runs:
        s = r.scenario
        spec = None
        if keep_logs is None and C.HAVE_NUMBA:
            # runs that differ only in initial / metrics / outputs share their loop and kernel arrays
            key = r.loop_key or loop_key(s)
            if key not in built:
                if len(built) >= 256:
                    built.clear()
                loop = build_loop(s)
                sim = s.simulation
                spec = C.kernel_spec(loop, sim.divergence_bound, sim.rtol, sim.atol, sim.max_step, sim.max_steps,
                                     sim.duration, s.initial.r0)
                if spec is not None and not C.supports(spec, C.SCHEMES[scheme]):
                    spec = None  # a transport delay under rk4: the scipy engine
                built[key] = (loop, spec, _naming(loop, spec, s) if spec is not None else None)
            loop, spec, naming = built[key]
        if spec is None:
            scipy.append(r)
            if len(scipy) == SCIPY_CHUNK:
                yield scipy_chunk(scipy)
                scipy = []
            continue
        dt, n_steps, every = step_grid(s.simulation.duration, s.simulation.output_dt, scheme)
        key = (spec.key, spec.F.shape[0], dt, n_steps, every)
        g = groups.get(key)
        if g is None:
            g = groups[key] = {"kernel": spec.key, "dt": dt, "n_steps": n_steps, "every": every, "rows": [], "emitted": 0}
        y0 = r.y0 if r.y0 is not None else initial_state(s, loop)
        g["rows"].append((r.index, y0, C.with_metrics(spec.F, s.metrics), float(s.metrics.tolerance), naming))
        want = min(FIRST_BLOCK if g["emitted"] == 0 else block, block)
        if len(g["rows"]) >= want:
            g["emitted"] += 1
            yield compiled_block(g, want)
    for g in groups.values():
        while g["rows"]:
            want = min(FIRST_BLOCK if g["emitted"] == 0 else block, block)
            g["emitted"] += 1
            yield compiled_block(g, min(want, len(g["rows"])))
    if scipy:
        yield scipy_chunk(scipy)
