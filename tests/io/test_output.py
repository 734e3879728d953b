"""timeseries.csv text: every double reads back bit for bit, non-finite values included."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from eatrun.io.output import csv_bytes, float_texts, format_float, read_csv, write_csv

SPECIAL = [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1e-5, 1e-4, 0.1, 1e15, 1e16, 1e22,
           1.7976931348623157e308, -1.5, 123456789.123456789]


def _bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all((a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))))


def test_csv_round_trips_every_double_bit_for_bit(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**64, 20_000, dtype=np.uint64).view(np.float64)
    finite = bits[np.isfinite(bits)]
    cols = {"t": np.arange(len(finite)) * 1e-3, "a": finite, "b": np.resize(np.array(SPECIAL), len(finite)),
            "c": rng.standard_normal(len(finite))}
    path = tmp_path / "timeseries.csv"
    write_csv(path, cols)
    back = read_csv(path)
    assert list(back) == list(cols)
    assert all(_bits_equal(back[k], cols[k]) for k in cols)
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_non_finite_values_are_nan_and_inf_in_the_csv(tmp_path: Path) -> None:
    cols = {"t": np.array([0.0, 0.001, 0.002]), "u": np.array([math.inf, math.nan, 1.5]),
            "v": np.array([-math.inf, 2.0, -0.0])}
    text = csv_bytes(cols).decode()
    assert text == "t,u,v\n0.0,inf,-inf\n0.001,nan,2.0\n0.002,1.5,-0.0\n"
    path = tmp_path / "timeseries.csv"
    write_csv(path, cols)
    back = read_csv(path)
    assert all(_bits_equal(back[k], cols[k]) for k in cols)


def test_the_formatter_is_shortest_round_trip_text() -> None:
    values = np.array(SPECIAL)
    texts = float_texts(values)[1:-1].split(b",")
    assert [float(t) for t in texts] == SPECIAL
    assert all(len(t) <= len(repr(v)) + 2 for t, v in zip(texts, SPECIAL))  # e.g. 0.00001 for 1e-05
    assert float_texts(np.array([math.nan, math.inf])) == b"[null,null]"
    assert format_float(0.1) == "0.1" and format_float(math.inf) == "inf" and format_float(math.nan) == "nan"
    assert csv_bytes({"t": np.array([])}) == b"t\n"
