"""Run folders and the files in them. Every file is written under a temporary name and renamed
when complete; a run folder is assembled under a temporary name and renamed into place, so an
interrupted run leaves either nothing or a complete folder under the final name.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import platform
import secrets
import shutil
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from eatrun import __version__
from eatrun.errors import OutputError

_STOP: list[Callable[[], BaseException]] = []


def request_stop(make: Callable[[], BaseException]) -> None:
    """From now on, :func:`atomic_write` and :meth:`RunFolder.commit` raise ``make()`` instead of
    putting anything under a final name.

    The CLI's signal handler calls this as well as raising at once: an exception raised by a
    signal handler is lost when the signal lands where Python ignores exceptions (an at-fork
    hook, a ``__del__``), and this makes sure the command still stops at its next write.

    Parameters
    ----------
    make
        Builds the exception to raise (``KeyboardInterrupt``, :class:`~eatrun.errors.Terminated`).
    """
    _STOP.append(make)


def _stop_if_requested() -> None:
    if _STOP:
        raise _STOP[0]()


def atomic_write(path: Path, write: Callable[[Any], None], mode: str = "w") -> None:
    """Write ``path`` through ``write(fileobj)`` on a temporary sibling, then rename.

    Parameters
    ----------
    path
        The final file; it appears only complete (or keeps its old content).
    write
        Writes the content to the open temporary file.
    mode
        ``"w"`` (UTF-8 text, ``\n`` line ends kept) or ``"wb"``.

    Raises
    ------
    OutputError
        The file cannot be written (missing or read-only folder, full disk, ...); the
        temporary file is removed.
    """
    path = Path(path)
    # The temporary name is chosen before the file is made, so that an interruption at any point
    # (even right after os.open returns) leaves nothing the except clause does not remove. The
    # file gets the umask's permissions (0o644 under 022), not mkstemp's 0o600.
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.part")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, mode, **({"encoding": "utf-8", "newline": ""} if "b" not in mode else {})) as f:
            write(f)
        _stop_if_requested()
        os.replace(tmp, path)
    except BaseException as exc:
        if not isinstance(exc, FileExistsError):  # (a clash of random names: not ours to remove)
            try:
                os.unlink(tmp)
            except (FileNotFoundError, NotADirectoryError):
                pass
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
        raise


def copy_file(src: Path, dest: Path) -> None:
    """Copy ``src`` to ``dest`` atomically (``dest`` appears only complete).

    Raises
    ------
    OutputError
        ``src`` cannot be read or ``dest`` cannot be written.
    """
    def copy(f: Any) -> None:
        with open(src, "rb") as source:
            shutil.copyfileobj(source, f)

    atomic_write(dest, copy, mode="wb")


def write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda f: f.write(text))


def write_json(path: Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


def format_float(x: float) -> str:
    """Shortest text that reads back to the same double (what :func:`float_texts` writes).

    Parameters
    ----------
    x
        The value; NaN and infinities give ``nan``, ``inf`` and ``-inf`` (as in the CSV).
    """
    x = float(x)
    return orjson.dumps(x).decode() if math.isfinite(x) else repr(x)


def float_texts(values: np.ndarray) -> bytes:
    """The shortest round-trip decimal text of every value of a float array, as one JSON array.

    Parameters
    ----------
    values
        Any float array; it is converted to C-contiguous float64.

    Returns
    -------
    bytes
        ``orjson``'s serialisation (``[[1.5,0.001],[...]]`` for a 2-D array): every finite value
        as the shortest decimal text that reads back to the same double (Ryu), NaN and
        infinities as ``null``. This is the one float formatter of the CSV and the MCAP log,
        so the two files hold the same text for the same value.
    """
    a = np.ascontiguousarray(values, dtype=np.float64)
    return orjson.dumps(a, option=orjson.OPT_SERIALIZE_NUMPY)


def csv_bytes(cols: dict[str, np.ndarray]) -> bytes:
    """The text of ``timeseries.csv``: a header line, then one line per sample.

    Parameters
    ----------
    cols
        Equal-length float columns, in file order.

    Returns
    -------
    bytes
        UTF-8 text with ``\n`` line ends; finite values in the shortest round-trip text,
        non-finite ones as ``nan``, ``inf`` and ``-inf`` (which :func:`read_csv` reads back).
    """
    names = list(cols)
    head = (",".join(names) + "\n").encode()
    if not names:
        return head
    table = np.column_stack([np.asarray(cols[n], dtype=np.float64) for n in names])
    if table.shape[0] == 0:
        return head
    # [[a,b],[c,d]] -> a,b\nc,d: the values contain no brackets or commas
    body = float_texts(table)[2:-2].replace(b"],[", b"\n") + b"\n"
    bad = ~np.isfinite(table)
    if not bad.any():
        return head + body
    lines = body.split(b"\n")
    for i in np.flatnonzero(bad.any(axis=1)).tolist():
        cells = lines[i].split(b",")
        for j in np.flatnonzero(bad[i]).tolist():
            cells[j] = repr(float(table[i, j])).encode()
        lines[i] = b",".join(cells)
    return head + b"\n".join(lines)


def write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    """Write ``timeseries.csv`` (atomically) from equal-length float columns.

    Parameters
    ----------
    path
        The file to write; a temporary sibling is renamed onto it when complete.
    cols
        The columns, in file order (:func:`eatrun.io.timeseries.columns`).
    """
    data = csv_bytes(cols)
    atomic_write(path, lambda f: f.write(data), mode="wb")


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a ``timeseries.csv`` back into float columns."""
    with open(path, encoding="utf-8") as f, warnings.catch_warnings():
        # a file without rows is reported by the caller (its missing columns), not as numpy's warning
        warnings.filterwarnings("ignore", message="loadtxt: input contained no data", category=UserWarning)
        names = f.readline().strip().split(",")
        arr = np.loadtxt(f, delimiter=",", ndmin=2)
    return {n: arr[:, i] for i, n in enumerate(names)}


def environment() -> dict[str, str]:
    import scipy

    return {"eatrun": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "platform": platform.platform()}


def manifest(command: list[str], source: str, text: str, overrides: list[str], started: str,
             wall_time: float, extra: dict[str, Any] | None = None, scenario_sha256: str | None = None,
             inputs: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The ``manifest.json`` of a run: versions, command, scenario file and hash (of its text
    and of every file it read, ``scenario_sha256``; default the text's SHA-256), the files it
    read (``inputs``: key, path, SHA-256, size, copy in the folder), overrides, times, ``extra``."""
    return {
        "eatrun_version": __version__,
        "versions": environment(),
        "command": command,
        "scenario_file": source,
        "scenario_sha256": scenario_sha256 or hashlib.sha256(text.encode()).hexdigest(),
        **({"inputs": inputs} if inputs else {}),
        "overrides": overrides,
        "started_utc": started,
        "wall_time_s": wall_time,
        **(extra or {}),
    }


def utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def utc_stamp() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%S%fZ")


class RunFolder:
    """A folder assembled under a temporary name and renamed into place by :meth:`commit`.

    Use as a context manager: on an exception (or Ctrl-C, or SIGTERM through the CLI) the
    temporary folder, and any parent folder it had to create, is removed and nothing appears
    under the final name; with ``force`` an old folder under the final name is kept until the
    new one replaces it.

    Parameters
    ----------
    final
        The run folder's final name.
    force
        Replace an existing folder at ``final``.

    Raises
    ------
    OutputError
        ``final`` exists (without ``force``) or is not a folder; on entering, the folder cannot
        be created.
    """

    def __init__(self, final: Path, force: bool = False) -> None:
        self.final = Path(final)
        self.force = force
        if self.final.exists() and not force:
            raise OutputError(f"{self.final}: output folder exists; choose another --out or pass --force")
        if self.final.exists() and not self.final.is_dir():
            raise OutputError(f"{self.final}: exists and is not a folder")
        self.tmp = self.final.with_name(f".{self.final.name}.{secrets.token_hex(6)}.tmp")
        self._made: list[Path] = []
        self._trash: Path | None = None

    def __enter__(self) -> RunFolder:
        # The temporary name is chosen before the folder is made, so an interruption at any
        # point leaves nothing that __exit__ (or the except below) does not know about.
        try:
            self._made = [p for p in reversed(self.final.parents) if not p.exists()]
            self.final.parent.mkdir(parents=True, exist_ok=True)
            os.mkdir(self.tmp)  # 0o777 under the umask (0o755), not mkdtemp's 0o700
        except BaseException as exc:
            self._remove(tmp=not isinstance(exc, FileExistsError))  # (a clash of random names: not ours)
            if isinstance(exc, OSError):
                raise OutputError(f"{self.final}: cannot create the output folder: {exc.strerror or exc}") from None
            raise
        return self

    def path(self, name: str) -> Path:
        return self.tmp / name

    def commit(self) -> Path:
        """Rename the assembled folder to its final name (replacing an old one with ``force``).

        Raises
        ------
        OutputError
            The rename fails; the assembled folder is then removed by :meth:`__exit__`.
        """
        _stop_if_requested()
        try:
            if self.final.exists():
                self._trash = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
                os.replace(self.final, self._trash)
                os.replace(self.tmp, self.final)
                shutil.rmtree(self._trash, ignore_errors=True)
                self._trash = None
            else:
                os.replace(self.tmp, self.final)
        except OSError as exc:
            raise OutputError(f"{self.final}: cannot move the run folder into place: {exc.strerror or exc}") from None
        return self.final

    def _remove(self, tmp: bool = True) -> None:
        """Remove the temporary folder (if ``tmp``) and the parents made for it; put back an old
        folder that an interrupted :meth:`commit` had moved aside."""
        if tmp:
            shutil.rmtree(self.tmp, ignore_errors=True)
        if self._trash is not None and self._trash.exists():
            if self.final.exists():
                shutil.rmtree(self._trash, ignore_errors=True)
            else:
                os.replace(self._trash, self.final)
        for parent in reversed(self._made):
            try:
                parent.rmdir()
            except OSError:
                break

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            self._remove()
        elif self.tmp.exists():
            self.commit()


def command_line() -> list[str]:
    return [Path(sys.argv[0]).name, *sys.argv[1:]]
