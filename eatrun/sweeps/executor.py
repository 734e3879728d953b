"""Where a sweep's tasks run: compiled blocks in a worker thread of this process, scipy chunks
in a process pool, or everything on a Dask cluster (:class:`Executor`, used by
:func:`eatrun.sweeps.execute.run_sweep`).
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from eatrun.sweeps.spec import DASK_RESUBMIT, SweepError
from eatrun.sweeps.tasks import CompiledBlock, ScipyChunk, TaskResult, run_task


class Executor:
    """Runs tasks locally (compiled: in this process, one block at a time in a worker thread,
    the kernel's numba threads on every core; scipy: a process pool) or on Dask.

    The worker thread lets the main thread build the next block and save the last block's rows
    while a block integrates (the kernel releases the GIL), instead of leaving a core idle.
    :attr:`limit` tasks at most are in flight (:meth:`full`), so the tasks waiting to run never
    hold more than a few blocks' arrays, whatever the size of the sweep.

    On Dask, a task whose worker died is run again: the scheduler itself reschedules the tasks
    of a lost worker, and one it gave up on (``KilledWorker``, after
    ``distributed.scheduler.allowed-failures`` deaths) is submitted again, up to
    :data:`DASK_RESUBMIT` times. A task's result depends only on its arrays, so a rerun task
    gives the same rows."""

    def __init__(self, scheduler: str | None, jobs: int) -> None:
        self.jobs = jobs if jobs > 0 else (os.cpu_count() or 1)
        self.client: Any = None
        self.pool: ProcessPoolExecutor | None = None
        self.thread: Any = None
        self.pending: set[Any] = set()
        self.tasks: dict[Any, tuple[CompiledBlock | ScipyChunk, int]] = {}
        """Dask future -> (its task, times resubmitted)."""
        self.error: BaseException | None = None
        self.ready: list[TaskResult] = []
        self.limit = max(3, 2 * self.jobs)
        self.finished = threading.Condition()
        """Notified when a Dask future finishes."""
        if scheduler is not None:
            try:
                from dask.distributed import Client
            except ImportError:
                raise SweepError("--scheduler needs dask.distributed; install it with pip install 'eatrun[dask]'") \
                    from None
            try:  # not the default client: a caller's own client keeps that role
                self.client = Client(scheduler, timeout=10, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
            try:
                threads = sum(self.client.nthreads().values())
            except Exception:  # noqa: BLE001 - a scheduler that cannot say: assume a few
                threads = 4
            self.limit = max(4, 2 * threads + 2)

    def full(self) -> bool:
        """Whether :attr:`limit` tasks are in flight (collect some before submitting more)."""
        return len(self.pending) >= self.limit

    def _dask_submit(self, task: CompiledBlock | ScipyChunk, tries: int) -> None:
        f = self.client.submit(run_task, task, pure=False)
        self.pending.add(f)
        self.tasks[f] = (task, tries)
        f.add_done_callback(self._notify)  # (run on this client's loop: no other client's loop touches f)

    def _notify(self, _: Any) -> None:
        with self.finished:
            self.finished.notify_all()

    def submit(self, task: CompiledBlock | ScipyChunk) -> None:
        if self.client is not None:
            self._dask_submit(task, 0)
        elif isinstance(task, CompiledBlock):
            if self.thread is None:
                from concurrent.futures import ThreadPoolExecutor

                self.thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="eatrun-kernel")
            self.pending.add(self.thread.submit(run_task, task))
        elif self.jobs == 1:
            self.ready.append(run_task(task))
        else:
            if self.pool is None:  # spawn: this process runs numba threads, which a fork would copy badly
                from eatrun.util.signals import ignore_sigint

                self.pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=ignore_sigint)
            self.pending.add(self.pool.submit(run_task, task))

    def _lost_worker(self, f: Any, exc: BaseException) -> bool:
        """On Dask: ``f`` failed because its worker died; submit its task again (True) unless
        it has been resubmitted :data:`DASK_RESUBMIT` times."""
        if self.client is None or f not in self.tasks:
            return False
        try:
            from distributed import KilledWorker
        except ImportError:  # pragma: no cover - the client exists, so distributed does
            return False
        task, tries = self.tasks.pop(f)
        if not isinstance(exc, KilledWorker) or tries >= DASK_RESUBMIT:
            return False
        self._dask_submit(task, tries + 1)
        return True

    def collect(self, block: bool) -> list[TaskResult]:
        """Finished results; with ``block``, wait for at least one if any is pending."""
        out, self.ready = self.ready, []
        if self.pending and (block and not out):
            if self.client is not None:  # not distributed.wait: it runs on the default client's loop
                with self.finished:
                    while not any(f.done() for f in self.pending):
                        self.finished.wait(timeout=1.0)
                done = {f for f in self.pending if f.done()}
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
                self.tasks.pop(f, None)
            elif self._lost_worker(f, exc):
                continue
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
        """Shut the executors down (idempotent). The process pool is waited for, so that its
        workers and semaphores are gone before the process exits (no resource-tracker warning)."""
        if self.client is not None:
            if cancel and self.pending:
                self.client.cancel(list(self.pending))
            self.client.close()
            self.client = None
            self.pending.clear()  # Dask futures are gone with the client
            self.tasks.clear()
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=cancel)
            self.pool = None
        if self.thread is not None:  # a block already integrating finishes (under a second)
            self.thread.shutdown(wait=True, cancel_futures=cancel)
            self.thread = None
