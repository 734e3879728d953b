"""Peak memory of large sweeps (issue 16): it must not grow with the number of runs.

Runs ``eatrun sweep scenarios/pvtol_delayed.yaml --methods ndeat --monte-carlo N`` (the Table 1
PVTOL run, 7.5 s, initial errors drawn as in ``bench_sweep.py``) in a fresh process for each N
and prints, per N:

- the peak resident memory of the sweep process (``ru_maxrss`` from ``wait4``: the high-water
  mark of that one process);
- the peak of the resident memory summed over the sweep process and all its children (the
  figure process), sampled from ``/proc`` every 0.2 s;
- the wall time, the runs per second and the sizes of ``sweep.parquet`` and ``sweep.csv``.

Goal: under 1 GiB for 1,000,000 runs on this 2-core machine (the sweep held about 8 KiB per
run before the rows were streamed to disk: 367 MiB for 10,000 runs, 526 MiB for 30,000).

Run: ``python benchmarks/bench_sweep_memory.py`` (10,000 and 200,000 runs, about 6 minutes on
2 idle cores), or ``--runs 1000000`` (about 20-25 minutes; needs about 0.5 GB of disk in the
temporary folder). ``--runs`` takes a comma list.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "pvtol_delayed.yaml"
PAGE = os.sysconf("SC_PAGE_SIZE")


def _tree_rss(pid: int) -> int:
    """Resident bytes of ``pid`` and its descendants (from /proc; 0 for a process gone)."""
    total = 0
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/statm") as f:
                total += int(f.read().split()[1]) * PAGE
            with open(f"/proc/{p}/task/{p}/children") as f:
                todo += [int(c) for c in f.read().split()]
        except (OSError, ValueError):
            continue
    return total


def run(n: int, out: Path, eatrun: str) -> dict[str, float]:
    cmd = [eatrun, "sweep", str(SCENARIO), "--methods", "ndeat", "--monte-carlo", str(n), "--seed", "1",
           "--draw", "initial.error.x=uniform(-2,2)", "--draw", "initial.error.y=uniform(-0.5,0.5)",
           "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak_tree = [0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            peak_tree[0] = max(peak_tree[0], _tree_rss(proc.pid))
            stop.wait(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    err = proc.stderr.read().decode() if proc.stderr else ""
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stop.set()
    sampler.join()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"eatrun sweep failed ({proc.returncode}):\n{err[-2000:]}")
    man = json.loads((out / "manifest.json").read_text())
    return {"n": n, "wall": wall, "maxrss_mib": usage.ru_maxrss / 1024, "tree_mib": peak_tree[0] / 2**20,
            "parquet_mib": (out / "sweep.parquet").stat().st_size / 2**20,
            "csv_mib": (out / "sweep.csv").stat().st_size / 2**20, "timings": man["timings_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default="10000,200000", help="comma list of sweep sizes (default 10000,200000)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the sweep folders under this folder")
    args = ap.parse_args()
    sizes = [int(x) for x in args.runs.split(",") if x]
    eatrun = shutil.which("eatrun", path=os.path.dirname(sys.executable)) or "eatrun"
    work = Path(tempfile.mkdtemp(prefix="bench-sweep-mem-")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    try:
        run(8, work / "warm", eatrun)  # the numba cache warm, as in a user's second sweep
        print(f"eatrun sweep {SCENARIO.name} --methods ndeat --monte-carlo N (Table 1 PVTOL, 7.5 s per run, dp5)")
        for n in sizes:
            r = run(n, work / f"n{n}", eatrun)
            t = r["timings"]
            print(f"N = {n:>9,}: peak RSS {r['maxrss_mib']:6.0f} MiB (sweep process, ru_maxrss), "
                  f"{r['tree_mib']:6.0f} MiB (with its figure process, sampled); goal < 1024 MiB; "
                  f"{r['wall']:7.1f} s wall = {n / r['wall']:5.0f} runs/s (validate {t['validate']:.1f} s, build "
                  f"{t['build']:.1f} s, integrate {t['tasks']:.1f} s, write {t['write']:.1f} s); sweep.parquet "
                  f"{r['parquet_mib']:.0f} MiB, sweep.csv {r['csv_mib']:.0f} MiB", flush=True)
            if args.keep is None:
                shutil.rmtree(work / f"n{n}", ignore_errors=True)
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    print(f"machine: {os.cpu_count()} cores; load average now {os.getloadavg()[0]:.2f} (other work inflates the times)")


if __name__ == "__main__":
    main()
