"""Running a sweep's tasks (threads, processes or Dask), saving rows as they finish, resume,
progress, and the results files (see :mod:`eatrun.sweeps.spec`).
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from eatrun import __version__
from eatrun.errors import OutputError, ScenarioError
from eatrun.model.provenance import plugin_provenance
from eatrun.scenario.sections import LoadedScenario
from eatrun.sweeps.executor import Executor
from eatrun.sweeps.spec import (
    DEFAULT_BLOCK,
    MAX_RK4_DT,
    PAINTER_RUNS,
    PARTIAL,
    SCHEMES,
    PointSource,
    SweepSpec,
)
from eatrun.sweeps.tasks import CompiledBlock, TaskResult, plan_tasks
from eatrun.sweeps.validate import KEEP_VALIDATED, RunDef, drain, iter_runs
from eatrun.util.progress import Progress

# --------------------------------------------------------------------------- execution


@dataclass(frozen=True)
class SweepProgress:
    """Progress of a sweep, for the callback.

    Attributes
    ----------
    done, total
        Runs finished (including those skipped by ``--resume``) and in the sweep.
    skipped
        Runs done before this invocation (``--resume``).
    elapsed_s
        Wall time of this invocation, s.
    rate
        Runs per second over this invocation.
    eta_s
        Estimated seconds left (NaN before the first block).
    final
        True for the last report.
    """

    done: int
    total: int
    skipped: int
    elapsed_s: float
    rate: float
    eta_s: float
    final: bool = False


ProgressFn = Callable[[SweepProgress], None]


def progress_printer(stream: TextIO, every_s: float = 5.0) -> ProgressFn:
    """A progress callback writing ``sweep: done/total runs (%), rate runs/s, ETA`` to ``stream``.

    On a terminal a rich bar with rate and ETA (:class:`eatrun.util.progress.Progress`);
    otherwise a line is written at most every ``every_s`` seconds, and always for the last report.
    """
    tty = stream.isatty()
    last = [-math.inf]
    if tty:
        bars: list[Progress] = []

        def bar(p: SweepProgress) -> None:
            if not bars:
                bars.append(Progress("sweep", p.total, "runs", stream=stream))
            bars[0].advance(p.done - bars[0].done, f"{p.skipped} resumed" if p.skipped else "")
            if p.final:
                bars[0].close()

        return bar

    def show(p: SweepProgress) -> None:
        now = time.monotonic()
        if not p.final and now - last[0] < (0.2 if tty else every_s):
            return
        last[0] = now
        eta = "-" if math.isnan(p.eta_s) else f"{p.eta_s:.0f} s"
        line = (f"sweep: {p.done}/{p.total} runs ({100 * p.done / max(p.total, 1):.1f} %), {p.rate:.0f} runs/s, "
                f"ETA {eta}" + (f", {p.skipped} resumed" if p.skipped else ""))
        stream.write(("\r" + line + ("\n" if p.final else "")) if tty else line + "\n")
        stream.flush()

    return show


@dataclass
class SweepOutcome:
    folder: Path
    n_runs: int
    status_counts: dict[str, int]
    engines: dict[str, int]
    wall_time_s: float
    resumed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    nothing_to_do: bool = False
    """``--resume`` of a sweep that was already complete: nothing was run or written."""


def read_partial(partial: Path) -> tuple[list[dict[str, Any]], int]:
    """Rows saved in ``OUT/.partial`` (missing values NaN) and the next file number (for tests and
    small sweeps; a sweep itself reads only their ``run`` column, :func:`eatrun.report.sweep_rows.done_runs`)."""
    from eatrun.report.sweep_rows import next_seq, read_blocks

    return read_blocks(partial), next_seq(partial)


def _identity(loaded: LoadedScenario, spec: SweepSpec, keep_logs: bool, scheme: str) -> dict[str, Any]:
    return {"eatrun_version": __version__, "scenario_file": loaded.source,
            "scenario_sha256": loaded.sha256(), "overrides": list(loaded.overrides),
            "keep_logs": keep_logs, "scheme": scheme, **spec.identity()}


def _differences(stored: dict[str, Any], identity: dict[str, Any]) -> list[str]:
    return sorted(k for k in set(stored) | set(identity) if stored.get(k) != identity.get(k))


def _complete_identity(out: Path) -> dict[str, Any] | None:
    """The identity recorded by a complete sweep in ``out`` (its manifest), or None."""
    try:
        man = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    ident = man.get("sweep_identity") if isinstance(man, dict) else None
    return ident if isinstance(ident, dict) else None


def _prefetch_integrators(scheme: str) -> bool:
    """The first sweep on a machine: compile the batch integrators in a background process
    while this one validates the runs and compiles the loop's module
    (:func:`eatrun.engine.compiled.rows.prefetch`; nothing happens once they are cached).
    True if this sweep will wait for that compile."""
    from eatrun.engine.compiled.jit import HAVE_NUMBA

    if HAVE_NUMBA:
        from eatrun.engine.compiled.integrate import SCHEMES as CODES
        from eatrun.engine.compiled.rows import prefetch

        return prefetch(CODES[scheme])
    return False


def run_sweep(loaded: LoadedScenario, spec: SweepSpec, out: Path, *, resume: bool = False, force: bool = False,
              keep_logs: bool = False, scheduler: str | None = None, jobs: int = 0, block: int = DEFAULT_BLOCK,
              progress: ProgressFn | None = None, formats: tuple[str, ...] = ("png", "svg"),
              command: list[str] | None = None, scheme: str = SCHEMES[0],
              figure_process: Any = False) -> SweepOutcome:
    """Run a sweep and write its folder.

    Nothing is written before every run is valid. A sweep of at most
    :data:`eatrun.sweeps.validate.KEEP_VALIDATED` runs validates them as it builds them and
    integrates the first blocks meanwhile (the idle core would otherwise wait for validation,
    about 0.9 s for 10,000 runs), holding their rows until the last run is valid; then it
    creates the folder (``force`` removes the old one only then) and saves them. A larger sweep
    validates every run first, keeping nothing, then each again as it is built, so memory does
    not grow with the number of runs. Runs are built, integrated and saved block by block (at
    most a few blocks in flight), and the tables, summary and figures are made from the saved
    blocks (:func:`eatrun.report.sweep.write_results`).

    Parameters
    ----------
    loaded
        The base scenario (its ``--set`` overrides included).
    spec
        Methods, grid, draws and seed (:func:`make_spec`).
    out
        The sweep folder.
    resume
        Continue an interrupted sweep in ``out``: runs saved in ``out/.partial`` are skipped.
        The sweep must be the same (scenario file content, overrides, options). A complete
        sweep in ``out`` is left as it is (``SweepOutcome.nothing_to_do``).
    force
        Delete an existing ``out`` first.
    keep_logs
        Also write a full run folder per run (``out/runs/NNNNNN-method``) with the scipy
        engine; the rows then come from those runs.
    scheduler
        Address of a Dask scheduler to run the tasks on (``tcp://host:8786``), or None.
    jobs
        Processes for the scipy engine (0: one per core).
    block
        Runs per compiled block.
    progress
        Called after every finished task (and once at the start and the end).
    formats
        Figure formats.
    command
        Command line for the manifest (default: this process's).
    scheme
        Integration scheme of the compiled engine, one of :data:`SCHEMES`.
    figure_process
        True: draw the figures of a sweep of :data:`PAINTER_RUNS` runs or more, or of one that
        waits for the batch integrators' first compile, in a spawned process started at the
        outset; a :class:`eatrun.report.sweep.Painter`: draw them there
        (the CLI starts one before it loads the scenario); closed when the sweep ends. Off by
        default: a spawned process re-imports the caller's main module, which a script without
        an ``if __name__ == "__main__":`` guard does not survive.

    Returns
    -------
    SweepOutcome

    Raises
    ------
    ScenarioError
        An invalid option or combination (nothing is written).
    OutputError
        ``out`` exists (without ``resume``/``force``), or holds a different sweep.
    KeyboardInterrupt
        Passed on after the finished rows are saved.
    """
    from eatrun.io.output import command_line, utc_now, write_json
    from eatrun.report.sweep_rows import done_runs, key_kinds, next_seq, write_block

    wall0, cpu0 = time.perf_counter(), time.process_time()
    started = utc_now()
    if block < 1:
        raise ScenarioError(f"{block} runs per block", file="<--block>", allowed="an integer >= 1")
    if scheme not in SCHEMES:
        import difflib

        close = difflib.get_close_matches(scheme, SCHEMES, n=1)
        raise ScenarioError(f"unknown scheme '{scheme}'" + (f" (did you mean '{close[0]}'?)" if close else ""),
                            file="<--scheme>", allowed=", ".join(SCHEMES))
    out = Path(out)
    partial = out / PARTIAL
    identity = _identity(loaded, spec, keep_logs, scheme)
    total = spec.n_runs
    done = np.zeros(total, dtype=bool)
    seq = 0
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if out.exists() and resume:
        if not (partial / "sweep.json").is_file():
            if (out / "sweep.parquet").exists():
                stored = _complete_identity(out)
                diff = _differences(stored, identity) if stored is not None else ["(no sweep_identity in manifest)"]
                if diff:
                    raise OutputError(f"{out}: holds a different, complete sweep (differs in: {', '.join(diff)}); "
                                      "choose another --out, or --force to replace it")
                return SweepOutcome(out, total, {}, {}, 0.0, total, nothing_to_do=True)
            raise OutputError(f"{out}: not an interrupted sweep (no {PARTIAL}/sweep.json); choose another --out")
        stored = json.loads((partial / "sweep.json").read_text(encoding="utf-8"))
        diff = _differences(stored, identity)
        if diff:
            raise OutputError(f"{out}: holds a different sweep (differs in: {', '.join(diff)}); "
                              "resume with the same scenario and options, or choose another --out")
        done = done_runs(partial, total)
        seq = next_seq(partial)
    elif out.exists() and any(out.iterdir()) and not force:
        raise OutputError(f"{out}: output folder exists; choose another --out, pass --resume to continue it, "
                          "or --force to replace it")
    compiling = not keep_logs and scheduler is None and _prefetch_integrators(scheme)
    source = PointSource(spec)
    t_val = time.perf_counter()
    # Validation raises before anything is written: a sweep of up to
    # KEEP_VALIDATED runs to do validates them as it builds them, integrating the first blocks
    # meanwhile, and holds their rows until the last run is validated; with --keep-logs (whose
    # tasks write run folders) it validates them all first and keeps them; a larger sweep
    # validates them all first, keeps nothing and validates each again as it is built.
    remaining = total - int(done.sum())
    overlap = remaining <= KEEP_VALIDATED and not keep_logs
    kept: list[RunDef] | None = None
    if not overlap and remaining <= KEEP_VALIDATED:
        kept = list(iter_runs(loaded, spec, skip=done, source=source))
    elif not overlap:
        for _ in iter_runs(loaded, spec, skip=np.ones(total, dtype=bool), source=source):
            pass
    timings = {"validate": time.perf_counter() - t_val, "build": 0.0, "tasks": 0.0, "write": 0.0}
    ex = Executor(scheduler, jobs)  # connects to the scheduler before anything is written
    from eatrun.report.sweep import Painter

    skipped = int(done.sum())
    painter = figure_process if isinstance(figure_process, Painter) else None
    # a figure process for a large sweep, or for one that will wait for the integrators' first
    # compile (matplotlib's import then overlaps the wait, not the end)
    if figure_process is True and (total - skipped >= PAINTER_RUNS or compiling) and formats:
        painter = Painter()
    kinds = key_kinds(spec)
    from eatrun.sweeps.axes import Copies, inert_keys

    inert = [inert_keys(m, spec.keys) for m in spec.methods]
    copies = Copies(spec, inert)
    methods = spec.methods
    n_m = len(methods)
    ok = False
    n_done = skipped
    engines: dict[str, int] = {}
    held: list[TaskResult] = []
    """Results that finished before the last run was validated (written once it is)."""
    opened = False
    try:
        rate_t0 = time.perf_counter()

        def open_folder() -> None:
            """Create the folder (every run is valid by now) and save the held results."""
            nonlocal opened
            if out.exists() and force and not resume:
                shutil.rmtree(out)
            try:
                partial.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise OutputError(f"{out}: cannot create the sweep folder: {exc.strerror}") from None
            write_json(partial / "sweep.json", identity)
            opened = True
            report()
            while held:
                save(held.pop(0))

        def report(final: bool = False) -> None:
            if progress is None:
                return
            el = time.perf_counter() - rate_t0
            ran = n_done - skipped
            rate = ran / el if el > 0 else 0.0
            eta = (total - n_done) / rate if rate > 0 else (0.0 if n_done == total else math.nan)
            progress(SweepProgress(n_done, total, skipped, el, rate, eta, final))

        def save(res: TaskResult) -> None:
            nonlocal seq, n_done
            if not opened:
                held.append(res)
                return
            timings["tasks"] += res.wall_s
            rows = []
            for index, m in zip(res.indices, res.metrics):
                mark = {"same_as": index} if copies.any else {}
                rows.append({"run": index, "method": methods[index % n_m], **source.params(index // n_m),
                             **mark, "engine": res.engine, **m})
                for other in copies.copies_of(index):  # runs a key of no effect would only repeat
                    rows.append({"run": other, "method": methods[other % n_m], **source.params(other // n_m),
                                 "same_as": index, "engine": res.engine, **m})
            write_block(partial, seq, rows, kinds)
            seq += 1
            n_done += len(rows)
            engines[res.engine] = engines.get(res.engine, 0) + len(rows)
            report()

        validating = {"done": not overlap, "s": 0.0}
        if not overlap:
            open_folder()
        logs_dir = out / "runs" if keep_logs else None
        if logs_dir is not None:
            logs_dir.mkdir(exist_ok=True)
        if overlap:
            runs = _validated(iter_runs(loaded, spec, skip=done, source=source), validating)
        else:
            runs = iter_runs(loaded, spec, skip=done, source=source) if kept is None else drain(kept)
        todo = (r for r in runs if copies.canonical(r.index) == r.index)
        tasks = plan_tasks(todo, loaded, block, logs_dir, scheme)
        first = True
        while True:
            t_build, v0 = time.perf_counter(), validating["s"]
            task = next(tasks, None)
            timings["build"] += time.perf_counter() - t_build - (validating["s"] - v0)
            if validating["done"] and not opened:
                timings["validate"] += validating["s"]
                open_folder()
            if task is None:
                break
            ex.submit(task)
            wait_first = False
            if first:  # while the first task runs (a compiled kernel lets go of the GIL), not after it
                import pyarrow.parquet  # noqa: F401 (0.3 s)

                # a local compiled first block (FIRST_BLOCK runs, a few ms) is saved as soon as it is
                # done, before the next block is built: the first rows come at once. Not a scipy chunk
                # or a Dask task: waiting for those would leave the other workers idle meanwhile.
                wait_first = isinstance(task, CompiledBlock) and ex.client is None and opened
                first = False
            for res in ex.collect(block=ex.full() or wait_first):
                save(res)
            ex.raise_error()
        while ex.pending or ex.ready:
            for res in ex.collect(block=True):
                save(res)
            ex.raise_error()
        ok = True
    except BaseException:
        ex.close(cancel=True)  # lets a block already integrating finish, then keeps its rows
        for res in [*held, *ex.salvage()] if opened else ex.salvage():  # (unopened: nothing is written)
            save(res)
        raise
    finally:
        ex.close(cancel=not ok)
        if not ok and painter is not None:
            painter.close(cancel=True)
    t_write = time.perf_counter()
    from eatrun.report.sweep import write_results

    wall = time.perf_counter() - wall0
    info = {
        "eatrun_version": __version__,
        "command": command or command_line(),
        "scenario_file": loaded.source,
        "scenario_sha256": identity["scenario_sha256"],
        "overrides": list(loaded.overrides),
        "methods": list(spec.methods),
        "grid": [{"key": a.key, "spec": a.spec, "values": list(a.texts)} for a in spec.grid],
        "draws": [{"key": d.key, "spec": d.spec, "kind": d.kind} for d in spec.draws],
        "monte_carlo": spec.monte_carlo,
        "seed": spec.seed if spec.draws else None,
        "rng": "numpy Generator(PCG64), one stream per --draw from SeedSequence(seed).spawn(n_draws)"
        if spec.draws else None,
        "n_runs": total,
        "engine": "",
        "engine_runs": {},
        "scheme": scheme,
        "scheme_text": ("Dormand-Prince 5(4), error control at simulation.rtol / atol, samples from its dense output"
                        if scheme == "dp5" else f"classical RK4, fixed step of at most {MAX_RK4_DT:g} s"),
        "rk4_max_dt_s": MAX_RK4_DT,
        "block_runs": block,
        "scheduler": scheduler,
        "keep_logs": keep_logs,
        "resumed_rows": skipped,
        "started_utc": started,
        "wall_time_s": wall,
        "timings_s": timings,
        "sweep_identity": identity,
        "inert_keys": {m: sorted(k) for m, k in zip(spec.methods, inert) if k},
        "metrics_shown": list(spec.metrics),
        "plugins": plugin_provenance(loaded.scenario),
        **({"inputs": [f.record() for _, f in sorted(loaded.inputs.items())]} if loaded.inputs else {}),
    }
    from eatrun.io.output import atomic_write

    for f in loaded.inputs.values():  # the files the base scenario read, as read (OUT/inputs/<key>/<name>)
        (out / f.copy_name).parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out / f.copy_name, lambda fh, data=f.data: fh.write(data), mode="wb")
    try:
        from eatrun.report.sweep_rows import engine_counts

        counts = engine_counts(partial)
        info["engine"], info["engine_runs"] = _engine_text(counts, scheme), counts
        stats = write_results(out, partial, spec, info, formats, painter)
    finally:
        if painter is not None:
            painter.close(cancel=False)
    timings["write"] = time.perf_counter() - t_write
    info["wall_time_s"] = time.perf_counter() - wall0
    timings["cpu_this_process"] = time.process_time() - cpu0
    write_json(out / "manifest.json", info)
    shutil.rmtree(partial, ignore_errors=True)
    report(final=True)
    return SweepOutcome(out, total, stats.status_counts, dict(sorted(stats.engines.items())), info["wall_time_s"],
                        skipped, {"timings_s": timings})


def _validated(runs: Iterator[RunDef], state: dict[str, Any]) -> Iterator[RunDef]:
    """The runs of ``runs``, with the seconds spent validating them added up in ``state["s"]``
    and ``state["done"]`` set once the last one is validated."""
    while True:
        t0 = time.perf_counter()
        r = next(runs, None)
        state["s"] += time.perf_counter() - t0
        if r is None:
            state["done"] = True
            return
        yield r


def _engine_text(engines: dict[str, int], scheme: str) -> str:
    if set(engines) == {"compiled"}:
        return "compiled (numba, " + ("Dormand-Prince 5(4) with error control)" if scheme == "dp5"
                                      else "fixed-step RK4)")
    if set(engines) == {"scipy"}:
        return "scipy (LSODA or simulation.solver; the kernels do not cover this loop, or --keep-logs)"
    return "mixed: " + ", ".join(f"{k} {v} runs" for k, v in engines.items())
