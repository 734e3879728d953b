"""Running a sweep's tasks (threads, processes or Dask), saving rows as they finish, resume,
progress, and the results files (see :mod:`eatrun.sweeps.spec`).
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import shutil
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from eatrun import __version__
from eatrun.errors import OutputError, ScenarioError
from eatrun.scenario.sections import LoadedScenario
from eatrun.sweeps.spec import DEFAULT_BLOCK, MAX_RK4_DT, PAINTER_RUNS, PARTIAL, SCHEMES, SweepError, SweepSpec
from eatrun.sweeps.tasks import CompiledBlock, ScipyChunk, TaskResult, plan_tasks, run_task
from eatrun.sweeps.validate import validate_runs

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

    On a terminal the line is rewritten in place (``\\r``); otherwise a line is written at
    most every ``every_s`` seconds, and always for the last report.
    """
    tty = stream.isatty()
    last = [-math.inf]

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


class _Executor:
    """Runs tasks locally (compiled: in this process, one block at a time in a worker thread,
    the kernel's numba threads on every core; scipy: a process pool) or on Dask.

    The worker thread lets the main thread build the next block and save the last block's rows
    while a block integrates (the kernel releases the GIL), instead of leaving a core idle."""

    def __init__(self, scheduler: str | None, jobs: int) -> None:
        self.jobs = jobs if jobs > 0 else (os.cpu_count() or 1)
        self.client: Any = None
        self.pool: ProcessPoolExecutor | None = None
        self.thread: Any = None
        self.pending: set[Any] = set()
        self.error: BaseException | None = None
        self.ready: list[TaskResult] = []
        if scheduler is not None:
            try:
                from dask.distributed import Client
            except ImportError:
                raise SweepError("--scheduler needs dask.distributed; install it with pip install 'eatrun[dask]'") \
                    from None
            try:
                self.client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None

    def submit(self, task: CompiledBlock | ScipyChunk) -> None:
        if self.client is not None:
            self.pending.add(self.client.submit(run_task, task, pure=False))
        elif isinstance(task, CompiledBlock):
            if self.thread is None:
                from concurrent.futures import ThreadPoolExecutor

                self.thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="eatrun-kernel")
            self.pending.add(self.thread.submit(run_task, task))
        elif self.jobs == 1:
            self.ready.append(run_task(task))
        else:
            if self.pool is None:  # spawn: this process runs numba threads, which a fork would copy badly
                self.pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"))
            self.pending.add(self.pool.submit(run_task, task))

    def collect(self, block: bool) -> list[TaskResult]:
        """Finished results; with ``block``, wait for at least one if any is pending."""
        out, self.ready = self.ready, []
        if self.pending and (block and not out):
            if self.client is not None:
                from dask.distributed import wait as dask_wait

                done, _ = dask_wait(list(self.pending), return_when="FIRST_COMPLETED")
            else:
                done, _ = wait(self.pending, return_when=FIRST_COMPLETED)
        else:
            done = {f for f in self.pending if f.done()}
        error: BaseException | None = None
        for f in done:
            self.pending.discard(f)
            exc = f.exception()
            if exc is None:
                out.append(f.result())
            elif error is None:
                error = exc
        if error is not None:  # the caller saves the finished results first (see raise_error)
            self.error = error
        return out

    def raise_error(self) -> None:
        """Raise the first exception a task ended with (after its siblings' rows were saved)."""
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def salvage(self) -> list[TaskResult]:
        """After :meth:`close`: the results of tasks that finished meanwhile."""
        out, self.ready = self.ready, []
        for f in list(self.pending):
            if f.done() and not f.cancelled() and f.exception() is None:
                out.append(f.result())
            self.pending.discard(f)
        return out

    def close(self, cancel: bool) -> None:
        """Shut the executors down (idempotent)."""
        if self.client is not None:
            if cancel and self.pending:
                self.client.cancel(list(self.pending))
            self.client.close()
            self.client = None
            self.pending.clear()  # Dask futures are gone with the client
        if self.pool is not None:
            self.pool.shutdown(wait=not cancel, cancel_futures=cancel)
            self.pool = None
        if self.thread is not None:  # a block already integrating finishes (under a second)
            self.thread.shutdown(wait=True, cancel_futures=cancel)
            self.thread = None


def _write_rows(partial: Path, seq: int, rows: list[dict[str, Any]]) -> None:
    import orjson

    from eatrun.io.output import atomic_write

    data = b"".join(orjson.dumps(r, option=orjson.OPT_SERIALIZE_NUMPY) + b"\n" for r in rows)
    atomic_write(partial / f"rows-{seq:06d}.jsonl", lambda f: f.write(data), mode="wb")


def read_partial(partial: Path) -> tuple[list[dict[str, Any]], int]:
    """Rows saved in ``OUT/.partial`` (NaN restored from null) and the next file number."""
    import orjson

    rows: list[dict[str, Any]] = []
    seq = 0
    for p in sorted(partial.glob("rows-*.jsonl")):
        seq = max(seq, int(p.stem.split("-")[1]) + 1)
        for line in p.read_bytes().splitlines():
            if line.strip():
                rows.append({k: (math.nan if v is None else v) for k, v in orjson.loads(line).items()})
    return rows, seq


def _identity(loaded: LoadedScenario, spec: SweepSpec, keep_logs: bool, scheme: str) -> dict[str, Any]:
    return {"eatrun_version": __version__, "scenario_file": loaded.source,
            "scenario_sha256": hashlib.sha256(loaded.text.encode()).hexdigest(), "overrides": list(loaded.overrides),
            "keep_logs": keep_logs, "scheme": scheme, **spec.identity()}


def run_sweep(loaded: LoadedScenario, spec: SweepSpec, out: Path, *, resume: bool = False, force: bool = False,
              keep_logs: bool = False, scheduler: str | None = None, jobs: int = 0, block: int = DEFAULT_BLOCK,
              progress: ProgressFn | None = None, formats: tuple[str, ...] = ("png", "svg"),
              command: list[str] | None = None, scheme: str = SCHEMES[0],
              figure_process: Any = False) -> SweepOutcome:
    """Run a sweep and write its folder.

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
        The sweep must be the same (scenario file content, overrides, options).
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
        True: draw the figures of a sweep of :data:`PAINTER_RUNS` runs or more in a spawned
        process started at the outset; a :class:`eatrun.report.sweep.Painter`: draw them there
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
    done_rows: list[dict[str, Any]] = []
    seq = 0
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if out.exists() and resume:
        if not (partial / "sweep.json").is_file():
            if (out / "sweep.parquet").exists():
                raise OutputError(f"{out}: this sweep is complete; nothing to resume (use --force to run it again)")
            raise OutputError(f"{out}: not an interrupted sweep (no {PARTIAL}/sweep.json); choose another --out")
        stored = json.loads((partial / "sweep.json").read_text(encoding="utf-8"))
        diff = sorted(k for k in set(stored) | set(identity) if stored.get(k) != identity.get(k))
        if diff:
            raise OutputError(f"{out}: holds a different sweep (differs in: {', '.join(diff)}); "
                              "resume with the same scenario and options, or choose another --out")
        done_rows, seq = read_partial(partial)
    elif out.exists() and any(out.iterdir()) and not force:
        raise OutputError(f"{out}: output folder exists; choose another --out, pass --resume to continue it, "
                          "or --force to replace it")
    done = {int(r["run"]) for r in done_rows}
    t_val = time.perf_counter()
    runs = validate_runs(loaded, spec, skip=done)  # raises before anything is written
    timings = {"validate": time.perf_counter() - t_val, "build": 0.0, "tasks": 0.0, "write": 0.0}
    ex = _Executor(scheduler, jobs)  # connects to the scheduler before anything is written
    from eatrun.report.sweep import Painter

    painter = figure_process if isinstance(figure_process, Painter) else None
    if figure_process is True and spec.n_runs - len(done) >= PAINTER_RUNS and formats:
        painter = Painter()
    ok = False
    try:
        if out.exists() and force and not resume:
            shutil.rmtree(out)
        try:
            partial.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{out}: cannot create the sweep folder: {exc.strerror}") from None
        write_json(partial / "sweep.json", identity)
        params_of = {r.index: (r.method, r.params) for r in runs}
        total = spec.n_runs
        skipped = len(done)
        n_done = skipped
        rate_t0 = time.perf_counter()
        engines: dict[str, int] = {}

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
            timings["tasks"] += res.wall_s
            rows = []
            for index, m in zip(res.indices, res.metrics):
                method, params = params_of[index]
                rows.append({"run": index, "method": method, **params, "engine": res.engine, **m})
            _write_rows(partial, seq, rows)
            seq += 1
            n_done += len(rows)
            engines[res.engine] = engines.get(res.engine, 0) + len(rows)
            report()

        report()
        logs_dir = out / "runs" if keep_logs else None
        if logs_dir is not None:
            logs_dir.mkdir(exist_ok=True)
        tasks = plan_tasks(runs, loaded, block, logs_dir, scheme)
        while True:
            t_build = time.perf_counter()
            task = next(tasks, None)
            timings["build"] += time.perf_counter() - t_build
            if task is None:
                break
            ex.submit(task)
            for res in ex.collect(block=False):
                save(res)
            ex.raise_error()
        while ex.pending or ex.ready:
            for res in ex.collect(block=True):
                save(res)
            ex.raise_error()
        ok = True
    except BaseException:
        ex.close(cancel=True)  # lets a block already integrating finish, then keeps its rows
        for res in ex.salvage():
            save(res)
        raise
    finally:
        ex.close(cancel=not ok)
        if not ok and painter is not None:
            painter.close(cancel=True)
    t_write = time.perf_counter()
    all_rows, _ = read_partial(partial)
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
        "engine": _engine_text(all_rows, scheme),
        "engine_runs": _count(all_rows, "engine"),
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
    }
    try:
        write_results(out, all_rows, spec, info, formats, painter)
    finally:
        if painter is not None:
            painter.close(cancel=False)
    timings["write"] = time.perf_counter() - t_write
    info["wall_time_s"] = time.perf_counter() - wall0
    timings["cpu_this_process"] = time.process_time() - cpu0
    write_json(out / "manifest.json", info)
    shutil.rmtree(partial, ignore_errors=True)
    report(final=True)
    return SweepOutcome(out, total, _count(all_rows, "status"), _count(all_rows, "engine"), info["wall_time_s"],
                        skipped, {"timings_s": timings})


def _count(rows: list[dict[str, Any]], key: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in rows:
        out[str(r.get(key))] = out.get(str(r.get(key)), 0) + 1
    return dict(sorted(out.items()))


def _engine_text(rows: list[dict[str, Any]], scheme: str) -> str:
    engines = _count(rows, "engine")
    if set(engines) == {"compiled"}:
        return "compiled (numba, " + ("Dormand-Prince 5(4) with error control)" if scheme == "dp5"
                                      else "fixed-step RK4)")
    if set(engines) == {"scipy"}:
        return "scipy (LSODA or simulation.solver; the kernels do not cover this loop, or --keep-logs)"
    return "mixed: " + ", ".join(f"{k} {v} runs" for k, v in engines.items())

