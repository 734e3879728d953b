"""Ctrl-C (SIGINT) and SIGTERM for the ``eatrun`` command line.

:func:`install` (called by :func:`eatrun.cli.main`) makes both signals unwind the main process
the way Ctrl-C does, so every ``with RunFolder(...)`` and every :func:`~eatrun.io.output.atomic_write`
removes its temporary files: SIGINT raises ``KeyboardInterrupt``, SIGTERM
:class:`~eatrun.errors.Terminated` (a ``KeyboardInterrupt``). The handler also

- stops the process's worker processes (compare's runs, report's figures), which write only
  into temporary folders that the main process removes while it unwinds;
- asks :mod:`eatrun.io.output` to refuse every later write under a final name
  (:func:`~eatrun.io.output.request_stop`), because an exception raised by a signal handler is lost
  when the signal lands where Python ignores exceptions (an at-fork hook, a ``__del__``).

A forked worker that inherited the handler just dies of the signal. Once the command has
unwound, :func:`eatrun.cli.main` ends the process with :func:`exit_now`.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Any, NoReturn

from eatrun.errors import Terminated

EXIT_CODES = {int(signal.SIGINT): 130, int(signal.SIGTERM): 143}
"""Exit code after each signal: 128 + its number, as a shell reports it."""
SIGINT = int(signal.SIGINT)
_MAIN_PID: list[int] = []
_RECEIVED: list[int] = []
_REPORTED: list[bool] = []


def _exception(signum: int) -> BaseException:
    return Terminated(signum) if signum == signal.SIGTERM else KeyboardInterrupt()


def _on_signal(signum: int, frame: Any) -> None:
    if not _MAIN_PID or os.getpid() != _MAIN_PID[0]:
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    _RECEIVED.append(signum)
    from eatrun.io.output import request_stop

    request_stop(lambda: _exception(signum))
    _stop_workers(kill=False)  # gone before this process removes the temporary folders they write into
    raise _exception(signum)


def _stop_workers(kill: bool) -> None:
    """SIGTERM every live worker process and wait up to 2 s for each; with ``kill``, SIGKILL
    those still alive."""
    mp = sys.modules.get("multiprocessing")
    if mp is None:
        return
    children = mp.active_children()
    for child in children:
        child.terminate()
    for child in children:
        child.join(timeout=2.0)
        if kill and child.is_alive():
            child.kill()
            child.join(timeout=1.0)


def _unraisable(info: Any) -> None:
    """Stay quiet about the signal's exception where Python could not raise it."""
    if _RECEIVED and isinstance(getattr(info, "exc_value", None), KeyboardInterrupt):
        return
    sys.__unraisablehook__(info)


def install() -> None:
    """Handle SIGINT and SIGTERM in this (the main) process as described in the module docstring."""
    _MAIN_PID[:] = [os.getpid()]
    for signum in EXIT_CODES:
        signal.signal(signum, _on_signal)
    sys.unraisablehook = _unraisable


def exit_now(code: int) -> NoReturn:
    """Exit with ``code`` after a signal, skipping the interpreter's shutdown.

    The unwinding has removed every temporary file by then; what the shutdown would still do is
    join the executors' threads and worker processes, and a pool whose workers the signal handler
    stopped can leave such a join waiting for ever (a reproduce run hung so, once, after printing
    "interrupted"). Workers still alive are stopped (SIGTERM, then SIGKILL after 2 s) first, and
    the standard streams flushed.
    """
    _stop_workers(kill=True)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def received() -> int | None:
    """The first signal handled since :func:`install`, or None."""
    return _RECEIVED[0] if _RECEIVED else None


def mark_reported() -> None:
    """The command has printed its own line about the signal (:func:`describe` and what it kept);
    :func:`eatrun.cli.main` then prints none."""
    _REPORTED.append(True)


def reported() -> bool:
    """Whether :func:`mark_reported` was called."""
    return bool(_REPORTED)


def describe(signum: int) -> str:
    """What to print on stderr after ``signum``."""
    return "terminated (SIGTERM)" if signum == signal.SIGTERM else "interrupted"
