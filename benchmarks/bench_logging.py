"""Time the run-folder logging: timeseries.csv (eatrun.io.output.write_csv) against log.mcap
(eatrun.io.mcap.writer.write_mcap) for scenarios/pvtol_delayed.yaml (7.5 s at 1 ms: 7,501 samples).

    python benchmarks/bench_logging.py [--repeat 5] [--scenario FILE]

The scenario is simulated once; each writer then runs ``--repeat`` times into a temporary
folder and the median wall time is printed (with min and max: a loaded machine shows as a
wide spread). A breakdown of the MCAP writer (JSON text, of which the Foxglove channels, and the
container) follows, then the sum of
the two medians against the 0.5 s budget.
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np

from eatrun.analysis.metrics import compute_metrics
from eatrun.io import mcap as mcaplog
from eatrun.io.mcap import writer as mcap_writer
from eatrun.io.mcap.foxglove import foxglove_messages
from eatrun.io.output import write_csv
from eatrun.io.timeseries import columns
from eatrun.scenario.build import run
from eatrun.scenario.load import load_scenario

BUDGET_S = 0.5
"""Writing both logs of this run must take less than this (issue 3)."""


def timed(fn: Callable[[], Any], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def show(label: str, times: list[float]) -> None:
    print(f"{label:<34} median {statistics.median(times) * 1e3:7.1f} ms   "
          f"(min {min(times) * 1e3:.1f}, max {max(times) * 1e3:.1f}, n={len(times)})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "pvtol_delayed.yaml")
    args = ap.parse_args()

    loaded = load_scenario(args.scenario)
    t0 = time.perf_counter()
    res = run(loaded.scenario)
    sim = time.perf_counter() - t0
    cols = columns(res)
    metrics = compute_metrics(res, loaded.scenario.metrics.tolerance)
    n = len(res.t)
    print(f"{args.scenario.name}: {n} samples x {len(cols)} columns, status {res.status}, "
          f"simulated in {sim * 1e3:.0f} ms")

    with tempfile.TemporaryDirectory() as tmp:
        csv_path = Path(tmp) / "timeseries.csv"
        mcap_path = Path(tmp) / "log.mcap"
        csv_times = timed(lambda: write_csv(csv_path, cols), args.repeat)
        mcap_times = timed(lambda: mcaplog.write_mcap(mcap_path, loaded, res, cols, metrics), args.repeat)
        info = mcaplog.inspect_mcap(mcap_path)
        show("write_csv (timeseries.csv)", csv_times)
        show("write_mcap (log.mcap)", mcap_times)
        print(f"  timeseries.csv {csv_path.stat().st_size / 1e6:.2f} MB; "
              f"log.mcap {mcap_path.stat().st_size / 1e6:.2f} MB, "
              f"{info['message_count']} messages in {info['chunk_count']} chunks on "
              f"{len(info['channels'])} channels")
        read_times = timed(lambda: mcaplog.read_mcap_columns(mcap_path), max(1, args.repeat // 2))
        show("read_mcap_columns (log.mcap)", read_times)

    # Where the MCAP time goes.
    run_ = mcap_writer._run_from_result(loaded, res, cols, metrics)
    show("  JSON text + message list", timed(lambda: mcap_writer._build_log(run_), args.repeat))
    log = mcap_writer._build_log(run_)
    lt = np.rint(cols["t"] * 1e9).astype(np.int64)
    show("    of which the Foxglove channels",
         timed(lambda: foxglove_messages(loaded.scenario, res.loop.plant, cols, lt), args.repeat))
    show("  MCAP container (to memory)", timed(lambda: mcap_writer._write_container(io.BytesIO(), log), args.repeat))
    total = statistics.median(csv_times) + statistics.median(mcap_times)
    print(f"ratio write_mcap / write_csv: {statistics.median(mcap_times) / statistics.median(csv_times):.2f}")
    print(f"both logs: {total * 1e3:.1f} ms (budget {BUDGET_S * 1e3:.0f} ms, issue 3)")


if __name__ == "__main__":
    main()
