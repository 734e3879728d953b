"""A sweep's rows on disk: the block tables built from their buffers equal pyarrow's own
conversion (nulls, lists as text, multi-byte text), byte for byte in parquet, and saving a block
does not import pandas."""

from __future__ import annotations

import io
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from eatrun.report.sweep_rows import block_table, value_kind, write_block, yaml_text


def _reference(rows: list[dict[str, Any]], kinds: dict[str, str]) -> pa.Table:
    """The rows through ``pyarrow.array`` (the conversion block_table must equal)."""
    names = list(dict.fromkeys(k for r in rows for k in r))
    cols = {}
    for name in names:
        values = [r.get(name) for r in rows]
        kind = kinds.get(name) or value_kind(v for v in values if v is not None)
        if kind == "int" and any(v is None for v in values):
            kind = "float"
        if kind == "str" and any(v is not None and not isinstance(v, str) for v in values):
            kind = "text"
        if kind == "int":
            cols[name] = pa.array(values, type=pa.int64())
        elif kind == "float":
            cols[name] = pa.array(np.array([math.nan if v is None else float(v) for v in values], dtype=float))
        elif kind == "bool":
            cols[name] = pa.array(values, type=pa.bool_())
        elif kind == "str":
            cols[name] = pa.array(values, type=pa.string())
        else:
            cols[name] = pa.array([None if v is None else yaml_text(v) for v in values], type=pa.string())
    return pa.table(cols)


def _same(a: list[Any], b: list[Any]) -> bool:
    """Equal lists, NaN equal to NaN, and -0.0 not equal to 0.0."""
    key = (lambda v: ("nan",) if isinstance(v, float) and v != v else (v, math.copysign(1, v))
           if isinstance(v, float) else (v,))
    return [key(v) for v in a] == [key(v) for v in b]


def _rows(n: int) -> list[dict[str, Any]]:
    out = []
    for i in range(n):
        r: dict[str, Any] = {"run": i, "method": ["tt", "ndeat", "sdeat"][i % 3],
                             "perturbations.saturation.limits.T_d": [0, 12 + i % 4] if i % 5 else None,
                             "limits": {"T_d": [0, 16], "u2": [-1, 1.5]} if i % 2 else [1, "a"],
                             "flag": None if i % 7 == 3 else bool(i % 3),
                             "status": "completed" if i % 4 else "diverged",
                             "message": None if i % 4 else f"diverged at t = {i / 7:.3f} s: |e| > 1e6 → é ü 漢",
                             "t_event": None if i % 4 else i / 7, "iae": i * 0.1, "convergence_time": None if i % 3 else
                             -0.0 if i == 0 else 1e-300 * i, "nfev": 16_064 + i, "mixed": ["x", 1, 2.5, None][i % 4]}
        if i % 6 == 0:
            r["saturation_time_by_signal.T_d"] = 0.25 * i  # present in some rows only
        out.append(r)
    return out


KINDS = {"perturbations.saturation.limits.T_d": "text", "limits": "text", "same_as": "int"}


@pytest.mark.parametrize("n", [1, 8, 37, 600])
def test_block_table_equals_pyarrows_conversion_byte_for_byte(n: int) -> None:
    rows = _rows(n)
    got, want = block_table(rows, KINDS), _reference(rows, KINDS)
    got.validate(full=True)
    assert got.schema.equals(want.schema)
    for name in got.column_names:
        assert got[name].null_count == want[name].null_count, name
        assert _same(got[name].to_pylist(), want[name].to_pylist()), name
    a, b = io.BytesIO(), io.BytesIO()
    pq.write_table(got, a)
    pq.write_table(want, b)
    assert a.getvalue() == b.getvalue()


def test_null_and_list_values_read_back(tmp_path: Path) -> None:
    rows = _rows(12)
    write_block(tmp_path, 0, rows, KINDS)
    back = pq.read_table(tmp_path / "rows-000000.parquet").to_pylist()
    key = "perturbations.saturation.limits.T_d"
    assert back[0][key] is None and back[1][key] == "[0, 13]"
    assert back[1]["limits"] == '{"T_d": [0, 16], "u2": [-1, 1.5]}' and back[0]["limits"] == '[1, "a"]'
    assert back[3]["flag"] is None and back[4]["flag"] is True and back[3]["message"] is None
    assert back[0]["message"].endswith("→ é ü 漢") and math.isnan(back[1]["convergence_time"])
    assert [back[i]["mixed"] for i in range(4)] == ["x", "1", "2.5", None]
    assert math.isnan(back[1]["saturation_time_by_signal.T_d"]) and back[6]["saturation_time_by_signal.T_d"] == 1.5


def test_saving_a_block_does_not_import_pandas(tmp_path: Path) -> None:
    code = ("import sys; from pathlib import Path; from eatrun.report.sweep_rows import write_block; "
            "write_block(Path(sys.argv[1]), 0, [{'run': 0, 'method': 'tt', 'status': 'completed', 'message': None, "
            "'iae': 0.5, 'settled': True, 'limits': [0, 16]}], {'limits': 'text'}); "
            "print('pandas' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False" and (tmp_path / "rows-000000.parquet").is_file()


def test_csv_from_the_parquet_is_the_csv_of_the_merge(tmp_path: Path) -> None:
    """parquet_csv (the CSV written while the painter draws) gives the text merge_blocks writes,
    over several blocks and merge windows, with nulls, text, -0.0 and unicode."""
    from eatrun.report.sweep_rows import merge_blocks, parquet_csv

    rows = _rows(90)
    (tmp_path / "partial").mkdir()
    for seq, a in enumerate(range(0, 90, 25)):  # blocks saved out of run order
        write_block(tmp_path / "partial", seq, list(reversed(rows[a:a + 25])), KINDS)

    def order(names: list[str]) -> list[str]:
        return sorted(names)

    n = merge_blocks(tmp_path / "partial", tmp_path / "a.parquet", tmp_path / "a.csv", order, window=32)
    assert merge_blocks(tmp_path / "partial", tmp_path / "b.parquet", None, order, window=32) == n == 90
    parquet_csv(tmp_path / "b.parquet", tmp_path / "b.csv")
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    text = (tmp_path / "a.csv").read_bytes()
    assert text == (tmp_path / "b.csv").read_bytes() and text.count(b"\n") == 91 and "漢".encode() in text
