"""Signal set-up of worker processes (the main process's handling is :mod:`eatrun.commands.interrupt`)."""

from __future__ import annotations

import signal


def ignore_sigint() -> None:
    """Initializer of a worker process: leave Ctrl-C to the main process, which stops the workers
    itself (a terminal sends SIGINT to the whole process group, and a worker's own
    ``KeyboardInterrupt`` would print a traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


__all__ = ["ignore_sigint"]
