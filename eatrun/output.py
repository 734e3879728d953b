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
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from . import __version__
from .errors import OutputError


def atomic_write(path: Path, write: Callable[[Any], None], mode: str = "w") -> None:
    """Write ``path`` through ``write(fileobj)`` on a temporary sibling, then rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({"encoding": "utf-8", "newline": ""} if "b" not in mode else {})) as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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
        The columns, in file order (:func:`eatrun.timeseries.columns`).
    """
    data = csv_bytes(cols)
    atomic_write(path, lambda f: f.write(data), mode="wb")


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a ``timeseries.csv`` back into float columns."""
    with open(path, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
        arr = np.loadtxt(f, delimiter=",", ndmin=2)
    return {n: arr[:, i] for i, n in enumerate(names)}


def environment() -> dict[str, str]:
    import scipy

    return {"eatrun": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "platform": platform.platform()}


def manifest(command: list[str], source: str, text: str, overrides: list[str], started: str,
             wall_time: float, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    return {
        "eatrun_version": __version__,
        "versions": environment(),
        "command": command,
        "scenario_file": source,
        "scenario_sha256": hashlib.sha256(text.encode()).hexdigest(),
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

    Use as a context manager: on an exception (or Ctrl-C) the temporary folder is removed and
    nothing appears under the final name.
    """

    def __init__(self, final: Path, force: bool = False) -> None:
        self.final = Path(final)
        self.force = force
        if self.final.exists() and not force:
            raise OutputError(f"{self.final}: output folder exists; choose another --out or pass --force")
        if self.final.exists() and not self.final.is_dir():
            raise OutputError(f"{self.final}: exists and is not a folder")
        try:
            self.final.parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.", suffix=".tmp", dir=self.final.parent))
        except OSError as exc:
            raise OutputError(f"{self.final}: cannot create the output folder: {exc.strerror}") from None

    def __enter__(self) -> RunFolder:
        return self

    def path(self, name: str) -> Path:
        return self.tmp / name

    def commit(self) -> Path:
        if self.final.exists():
            trash = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
            os.replace(self.final, trash)
            os.replace(self.tmp, self.final)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(self.tmp, self.final)
        return self.final

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
        elif self.tmp.exists():
            self.commit()


def command_line() -> list[str]:
    return [Path(sys.argv[0]).name, *sys.argv[1:]]
