"""Progress of a long command on stderr: a bar with rate and ETA on a terminal, short lines elsewhere.

On a terminal (``stream.isatty()``) a rich progress bar (rich comes with typer) shows the
label, the bar, done/total, the rate and the time left; anywhere else (CI logs, pipes) a plain
line ``label: done/total unit (pct %), rate unit/s, ETA s`` is written at most every
``every_s`` seconds and once at the end, so logs stay readable. Library code never prints:
the commands (:mod:`eatrun.cli`, :mod:`eatrun.commands`) create these and pass ``advance``
on as a callback.
"""

from __future__ import annotations

import math
import sys
import time
from types import TracebackType
from typing import Any, TextIO


def _eta_text(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "-"
    if seconds < 60:
        return f"{seconds:.0f} s"
    return f"{seconds // 60:.0f} min {seconds % 60:02.0f} s"


class Progress:
    """``total`` steps of ``unit`` under ``label``; call :meth:`advance` as they finish.

    Parameters
    ----------
    label
        What is running (``compare``, ``reproduce``, ``animate``).
    total
        Number of steps.
    unit
        Their name, plural (``runs``, ``experiments``, ``frames``).
    stream
        Where to write (default ``sys.stderr``).
    every_s
        Off a terminal: the least time between two lines, s.
    enabled
        False: write nothing.
    started
        ``time.monotonic()`` when the work started (default: now), for the rate.
    """

    def __init__(self, label: str, total: int, unit: str = "steps", stream: TextIO | None = None,
                 every_s: float = 5.0, enabled: bool = True, started: float | None = None) -> None:
        self.label, self.total, self.unit = label, max(int(total), 0), unit
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s
        self.enabled = enabled
        self.done = 0
        self.t0 = time.monotonic() if started is None else started
        self._last = self.t0  # the first plain line comes every_s after the start (or at the end)
        self._bar: Any = None
        self._task: Any = None
        self.tty = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        if self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("{task.fields[rate]}"), TimeRemainingColumn(),
                                     console=Console(file=self.stream), transient=False)
            self._bar.start()
            self._task = self._bar.add_task(label, total=self.total, rate="")

    @property
    def rate(self) -> float:
        """Steps per second so far."""
        dt = time.monotonic() - self.t0
        return self.done / dt if dt > 0 else 0.0

    @property
    def eta_s(self) -> float:
        """Seconds left at the current rate (inf before the first step)."""
        r = self.rate
        return (self.total - self.done) / r if r > 0 else math.inf

    def line(self, note: str = "") -> str:
        """The plain progress line."""
        pct = 100.0 * self.done / self.total if self.total else 100.0
        text = (f"{self.label}: {self.done}/{self.total} {self.unit} ({pct:.0f} %), {self.rate:.3g} {self.unit}/s, "
                f"ETA {_eta_text(self.eta_s)}")
        return text + (f"; {note}" if note else "")

    def advance(self, n: int = 1, note: str = "") -> None:
        """``n`` more steps finished; ``note`` says what (the last method's status, say)."""
        self.done = min(self.done + n, self.total)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, rate=f"{self.rate:.3g} {self.unit}/s",
                             description=f"{self.label}" + (f" ({note})" if note else ""))
            return
        now = time.monotonic()
        if self.done < self.total and now - self._last < self.every_s:
            return
        self._last = now
        self.stream.write(self.line(note) + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
