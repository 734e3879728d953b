"""Exceptions that the CLI turns into exit codes.

Only :mod:`eatrun.cli` catches these; library code raises them and never prints.
"""

from __future__ import annotations

from dataclasses import dataclass


class EatrunError(Exception):
    """Base class of every error eatrun reports to a user (exit code 2)."""


@dataclass
class ScenarioError(EatrunError):
    """A scenario (file or ``--set`` override) is invalid.

    Parameters
    ----------
    message
        What is wrong, in plain words.
    file
        Path of the scenario file, or ``"<--set>"`` for a command-line override.
    line, col
        1-based position in ``file`` of the offending node, when known.
    key
        The dotted key (``tracking.k_sigma``), when known.
    allowed
        What is allowed instead (``"a number > 0"``, ``"one of: tt, ndeat, sdeat"``).
    """

    message: str
    file: str | None = None
    line: int | None = None
    col: int | None = None
    key: str | None = None
    allowed: str | None = None

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.file is not None:
            where = self.file
            if self.line is not None:
                where += f":{self.line}"
                if self.col is not None:
                    where += f":{self.col}"
            where += ": "
        key = f"{self.key}: " if self.key else ""
        allowed = f"; allowed: {self.allowed}" if self.allowed else ""
        return f"{where}{key}{self.message}{allowed}"


class ScenarioErrors(ScenarioError):
    """Several errors of one scenario, reported together (``eatrun validate`` prints each).

    The fields (``message``, ``file``, ``line``, ...) are those of the first error, so that code
    handling one :class:`ScenarioError` sees the first; ``errors`` holds them all.

    Parameters
    ----------
    errors
        The errors, at least one, in the order to report them.
    more
        How many more were found and left out (past the most reported).
    """

    def __init__(self, errors: list[ScenarioError], more: int = 0) -> None:
        first = errors[0]
        self.errors = list(errors)
        self.more = more
        super().__init__(first.message, first.file, first.line, first.col, first.key, first.allowed)

    def lines(self) -> list[str]:
        """One line per error (and a last one counting those left out)."""
        out = [ScenarioError.__str__(e) for e in self.errors]
        if self.more:
            out.append(f"... and {self.more} more error{'s' if self.more > 1 else ''} in this file")
        return out

    def __str__(self) -> str:
        return "\n".join(self.lines())


class OutputError(EatrunError):
    """An output location cannot be used (exists without --force, unwritable, ...)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised by the CLI's signal handler so that the process unwinds exactly as after
    Ctrl-C (temporary files and folders removed) and exits with 143.

    Parameters
    ----------
    signum
        The signal received.
    """

    def __init__(self, signum: int = 15) -> None:
        super().__init__(f"received signal {signum}")
        self.signum = signum
