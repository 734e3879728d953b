"""The rows of a sweep on disk, with memory that does not grow with the number of runs.

While a sweep runs, every finished task's rows go to one parquet file ``OUT/.partial/
rows-NNNNNN.parquet`` (:func:`write_block`, atomically: an interruption keeps whole blocks
only). At the end :func:`merge_blocks` merges those files in run order into ``sweep.parquet``
(one row group per :data:`WINDOW` runs) and ``sweep.csv``, holding one window of rows (plus the
unread rest of the blocks that straddle it) at a time: blocks are sorted by their first run and
read only when the window reaches them.

Column types. A swept key's column has one type for the whole sweep, fixed by the values the
option can give (:func:`key_kinds`): numbers (``int64`` if every value is an integer, else
``float64``), text, booleans, or, for anything else (a list, a mapping, a mix of text and
numbers), its YAML/JSON text. A metric column is ``float64`` (missing values NaN), ``int64``
when every run has an integer (``nfev``, ``n_steps``), or text (``status``, ``message``).
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eatrun.io.output import atomic_write

BLOCK_GLOB = "rows-*.parquet"
WINDOW = 32_768
"""Runs per row group of ``sweep.parquet`` (and per merge window)."""

CSV_SLICE = 4096
"""Rows turned into CSV text at a time (each value a Python object meanwhile)."""

KINDS = ("int", "float", "bool", "str", "text")


@functools.cache
def _kind_of_type(t: type) -> str:
    if issubclass(t, bool):
        return "bool"
    if issubclass(t, (int, np.integer)):
        return "int"
    if issubclass(t, (float, np.floating)) or t is type(None):
        return "float"
    return "str" if issubclass(t, str) else "text"


def value_kind(values: Iterable[Any]) -> str:
    """The column kind of some values: ``bool``, ``int``, ``float`` (numbers, None as NaN),
    ``str``, or ``text`` (anything else, stored as its YAML/JSON text)."""
    kinds = {_kind_of_type(t) for t in set(map(type, values))}  # a type at a time, not a value
    if not kinds:
        return "float"
    if len(kinds) == 1:
        return kinds.pop()
    return "float" if kinds <= {"int", "float"} else "text"


def yaml_text(v: Any) -> str:
    """A value of a ``text`` column: text as it is, anything else as JSON (``[0, 12]``, ``true``)."""
    if isinstance(v, str):
        return v
    return json.dumps(v) if isinstance(v, (dict, list, tuple, bool)) or v is None else str(v)


def key_kinds(spec: Any) -> dict[str, str]:
    """The kind of each swept key's column, from every value its ``--grid`` or ``--draw`` can give.

    Parameters
    ----------
    spec
        The :class:`eatrun.sweeps.spec.SweepSpec`.
    """
    kinds = {a.key: value_kind(a.values) for a in spec.grid}
    kinds["same_as"] = "int"
    for d in spec.draws:
        kinds[d.key] = value_kind(d.args) if d.kind == "choice" else "float"
    return kinds


def _convert(values: list[Any], kind: str) -> Any:
    """An Arrow array of ``values`` in ``kind``, built from its buffers: ``pyarrow.array`` would
    import pandas on its first call (0.4-0.7 s before the first rows are saved)."""
    import pyarrow as pa

    n = len(values)
    if kind == "int":
        return pa.Array.from_buffers(pa.int64(), n, [None, pa.py_buffer(np.array(values, dtype=np.int64))])
    if kind == "float":
        data = np.array([math.nan if v is None else float(v) for v in values], dtype=np.float64)
        return pa.Array.from_buffers(pa.float64(), n, [None, pa.py_buffer(data)])
    valid = np.array([v is not None for v in values], dtype=bool)
    mask = None if valid.all() else pa.py_buffer(np.packbits(valid, bitorder="little"))
    if kind == "bool":
        bits = np.packbits(np.array([bool(v) for v in values], dtype=bool), bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [mask, pa.py_buffer(bits)], null_count=int(n - valid.sum()))
    texts = [b"" if v is None else (v if kind == "str" else yaml_text(v)).encode("utf-8") for v in values]
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum([len(t) for t in texts], out=offsets[1:])
    return pa.Array.from_buffers(pa.large_string() if offsets[-1] >= 2**31 else pa.string(), n,
                                 [mask, pa.py_buffer(offsets.astype(np.int32) if offsets[-1] < 2**31 else offsets),
                                  pa.py_buffer(b"".join(texts))], null_count=int(n - valid.sum()))


def block_table(rows: Sequence[dict[str, Any]], kinds: dict[str, str]) -> Any:
    """The rows of one task as a pyarrow Table: keys in first-seen order, swept keys of ``kinds``
    in their sweep-wide kind, other columns in the kind of their values (a missing value is
    NaN, or null for text)."""
    import pyarrow as pa

    names: dict[str, None] = {}
    for r in rows:
        for k in r:
            names.setdefault(k, None)
    cols = {}
    for name in names:
        values = [r.get(name) for r in rows]
        kind = kinds.get(name) or value_kind(v for v in values if v is not None)
        if kind == "int" and any(v is None for v in values):
            kind = "float"
        if kind == "str" and any(v is not None and not isinstance(v, str) for v in values):
            kind = "text"
        cols[name] = _convert(values, kind)
    return pa.Table.from_arrays(list(cols.values()), names=list(cols))


def write_block(partial: Path, seq: int, rows: Sequence[dict[str, Any]], kinds: dict[str, str]) -> None:
    """Save one task's rows as ``partial/rows-{seq:06d}.parquet`` (atomically)."""
    import pyarrow.parquet as pq

    table = block_table(rows, kinds)
    atomic_write(partial / f"rows-{seq:06d}.parquet", lambda f: pq.write_table(table, f), mode="wb")


def block_files(partial: Path) -> list[Path]:
    return sorted(partial.glob(BLOCK_GLOB))


def next_seq(partial: Path) -> int:
    """The number of the next block file."""
    files = block_files(partial)
    return int(files[-1].stem.split("-")[1]) + 1 if files else 0


def done_runs(partial: Path, n_runs: int) -> np.ndarray:
    """(n_runs,) bool: which runs have a saved row (read from the ``run`` columns only)."""
    import pyarrow.parquet as pq

    done = np.zeros(n_runs, dtype=bool)
    for p in block_files(partial):
        runs = pq.read_table(p, columns=["run"])["run"].to_numpy()
        done[runs[(runs >= 0) & (runs < n_runs)]] = True
    return done


def read_blocks(partial: Path) -> list[dict[str, Any]]:
    """Every saved row as a dict (NaN for missing values), in file order: for tests and small sweeps."""
    import pyarrow.parquet as pq

    rows: list[dict[str, Any]] = []
    for p in block_files(partial):
        for r in pq.read_table(p).to_pylist():
            rows.append({k: (math.nan if v is None else v) for k, v in r.items()})
    return rows


@dataclass(frozen=True)
class BlockInfo:
    path: Path
    first: int
    last: int
    rows: int


def _block_info(p: Path) -> BlockInfo:
    import pyarrow.parquet as pq

    md = pq.ParquetFile(p).metadata
    schema = md.schema.to_arrow_schema()
    i = schema.get_field_index("run")
    lo, hi = None, None
    for g in range(md.num_row_groups):
        st = md.row_group(g).column(i).statistics
        if st is None or not st.has_min_max:
            runs = pq.read_table(p, columns=["run"])["run"].to_numpy()
            lo, hi = int(runs.min()), int(runs.max())
            break
        lo = st.min if lo is None else min(lo, st.min)
        hi = st.max if hi is None else max(hi, st.max)
    return BlockInfo(p, int(lo if lo is not None else 0), int(hi if hi is not None else -1), md.num_rows)


Order = Callable[[Iterable[str]], list[str]]
"""Column names seen (in block order) -> the table's column order (:func:`eatrun.report.sweep.columns`)."""
TEXT_COLUMNS = ("run", "method", "engine", "status", "message")
"""Columns that are text when no block has them (the run index aside, which every block has)."""


def unified_schema(blocks: Sequence[BlockInfo], order: Order) -> Any:
    """The schema of the merged table: every column of any block, in ``order``; int64 only
    where every block has the column as int64, text where blocks disagree."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    types: dict[str, set[Any]] = {}
    present: dict[str, int] = {}
    for b in blocks:
        for f in pq.read_schema(b.path):
            types.setdefault(f.name, set()).add(f.type)
            present[f.name] = present.get(f.name, 0) + 1
    fields = []
    for name in order(types):
        if name not in types:
            t = pa.string() if name in TEXT_COLUMNS else pa.float64()
        else:
            ts = types[name]
            if ts == {pa.int64()}:
                t = pa.int64() if present[name] == len(blocks) else pa.float64()
            elif ts <= {pa.int64(), pa.float64()}:
                t = pa.float64()
            elif len(ts) == 1:
                t = next(iter(ts))
            else:
                t = pa.string()
        fields.append(pa.field(name, t))
    return pa.schema(fields)


def _conform(table: Any, schema: Any) -> Any:
    """``table`` with ``schema``'s columns and types (missing floats NaN, other missing null)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    n = table.num_rows
    cols = []
    for f in schema:
        if f.name in table.column_names:
            c = table[f.name]
            if c.type != f.type:
                c = pc.cast(c, f.type) if not pa.types.is_string(f.type) else pa.chunked_array(
                    [pa.array([None if v is None else yaml_text(v) for v in c.to_pylist()], type=pa.string())])
        elif pa.types.is_floating(f.type):
            c = pa.chunked_array([pa.array(np.full(n, math.nan))])
        else:
            c = pa.chunked_array([pa.nulls(n, type=f.type)])
        cols.append(c)
    return pa.Table.from_arrays(cols, schema=schema)


def csv_rows(table: Any) -> str:
    """The CSV text of a table's rows (no header), as ``pandas.DataFrame.to_csv`` writes them:
    NaN and null are empty fields, floats their shortest repr, text quoted where it must be."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    data = [table[c].to_pylist() for c in table.column_names]
    w.writerows(["" if isinstance(v, float) and v != v else v for v in row] for row in zip(*data))
    return buf.getvalue()


def iter_merged(partial: Path, order: Order, window: int = WINDOW) -> tuple[Any, Iterable[Any]]:
    """(schema, tables): the saved rows in run order, one table per window of ``window`` runs.

    A run saved twice (it cannot be, but a block file copied by hand could) keeps its first row.
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    blocks = sorted((_block_info(p) for p in block_files(partial)), key=lambda b: (b.first, b.path.name))
    schema = unified_schema(blocks, order)

    def tables() -> Iterable[Any]:
        pending: list[Any] = []
        nxt = 0
        lo = blocks[0].first if blocks else 0
        while nxt < len(blocks) or pending:
            hi = lo + window
            while nxt < len(blocks) and blocks[nxt].first < hi:
                pending.append(_conform(pq.read_table(blocks[nxt].path), schema))
                nxt += 1
            if not pending:
                lo = blocks[nxt].first
                continue
            table = pa.concat_tables(pending) if len(pending) > 1 else pending[0]
            runs = table["run"]
            inside = pc.less(runs, hi)
            now = table.filter(inside)
            rest = table.filter(pc.invert(inside))
            pending = [rest] if rest.num_rows else []
            if now.num_rows:
                order = np.argsort(now["run"].to_numpy(), kind="stable")
                now = now.take(pa.array(order))
                r = now["run"].to_numpy()
                if r.size > 1 and np.any(r[1:] == r[:-1]):
                    keep = np.concatenate(([True], r[1:] != r[:-1]))
                    now = now.filter(pa.array(keep))
                yield now
            lo = hi

    return schema, tables()


def merge_blocks(partial: Path, parquet_path: Path, csv_path: Path | None, order: Order,
                 window: int = WINDOW) -> int:
    """Write ``sweep.parquet`` (a row group per window) and, unless ``csv_path`` is None,
    ``sweep.csv`` from the block files, in run order, columns in ``order``, both atomically;
    returns the number of rows (:func:`parquet_csv` writes the CSV later from the parquet)."""
    import pyarrow.parquet as pq

    schema, tables = iter_merged(partial, order, window)
    count = [0]

    def both(fp: Any) -> None:
        def rows_csv(fc: Any | None) -> None:
            if fc is not None:
                csv.writer(fc, lineterminator="\n").writerow(schema.names)
            with pq.ParquetWriter(fp, schema) as writer:
                for t in tables:
                    writer.write_table(t, row_group_size=max(t.num_rows, 1))
                    if fc is not None:
                        _write_csv_rows(fc, t)
                    count[0] += t.num_rows

        if csv_path is None:
            rows_csv(None)
        else:
            atomic_write(csv_path, rows_csv)

    atomic_write(parquet_path, both, mode="wb")
    return count[0]


def _write_csv_rows(fc: Any, table: Any) -> None:
    for start in range(0, table.num_rows, CSV_SLICE):  # Python objects for a slice at a time
        fc.write(csv_rows(table.slice(start, CSV_SLICE)))


def parquet_csv(parquet_path: Path, csv_path: Path) -> None:
    """Write ``sweep.csv`` (atomically) from ``sweep.parquet``, a row group at a time: the same
    text :func:`merge_blocks` writes from the blocks."""
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(parquet_path)

    def rows_csv(fc: Any) -> None:
        csv.writer(fc, lineterminator="\n").writerow(pf.schema_arrow.names)
        for i in range(pf.num_row_groups):
            _write_csv_rows(fc, pf.read_row_group(i))

    atomic_write(csv_path, rows_csv)


__all__ = ["BLOCK_GLOB", "TEXT_COLUMNS", "WINDOW", "engine_counts", "block_files", "block_table", "csv_rows", "done_runs", "iter_merged", "key_kinds",
           "merge_blocks", "next_seq", "parquet_csv", "read_blocks", "unified_schema", "value_kind", "write_block",
           "yaml_text"]


def engine_counts(partial: Path) -> dict[str, int]:
    """Rows per ``engine`` in the block files (sorted by engine name)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    out: dict[str, int] = {}
    for p in block_files(partial):
        vc = pc.value_counts(pq.read_table(p, columns=["engine"])["engine"])
        for item in vc.to_pylist():
            out[str(item["values"])] = out.get(str(item["values"]), 0) + int(item["counts"])
    return dict(sorted(out.items()))
