"""Wall time of one 7.5 s PVTOL run (simulation only, median of 10) and of `eatrun simulate`.

The simulation is timed with the Python right-hand side (``simulation.rhs: python``, what a
single ``eatrun simulate`` uses) and with the compiled one (``compiled``, after the kernels are
loaded once: what sweeps and long studies use). Also the final-state error against a
1e-10-tolerance run. Run: python benchmarks/bench_simulate.py
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from eatrun.scenario.build import run
from eatrun.scenario.load import load_scenario


def main() -> None:
    from eatrun.scenario import warmup

    t0 = time.perf_counter()
    warmup.warm_up()
    print(f"loading the compiled kernels: {time.perf_counter() - t0:.2f} s (once per process)")
    scen = ROOT / "scenarios" / "pvtol_delayed.yaml"
    for method in ("tt", "ndeat", "sdeat"):
        ref = run(load_scenario(scen, [f"tracking.method={method}", "simulation.rtol=1e-10",
                                       "simulation.atol=1e-12", "simulation.rhs=python"]).scenario)
        for rhs in ("python", "compiled"):
            s = load_scenario(scen, [f"tracking.method={method}", f"simulation.rhs={rhs}"]).scenario
            times = []
            for _ in range(10):
                t0 = time.perf_counter()
                res = run(s)
                times.append(time.perf_counter() - t0)
            err = float(np.max(np.abs(res.y[:, -1] - ref.y[:, -1])))
            print(f"{method} ({rhs} rhs): simulation median {statistics.median(times) * 1e3:.1f} ms over 10 runs "
                  f"(nfev {res.nfev}, steps {res.n_steps}); final-state error vs 1e-10 tolerance {err:.2e}")
    with tempfile.TemporaryDirectory() as d:
        walls = []
        for i in range(3):
            t0 = time.perf_counter()
            subprocess.run(["eatrun", "simulate", str(scen), "--out", f"{d}/run{i}"], check=True,
                           capture_output=True)
            walls.append(time.perf_counter() - t0)
        print(f"eatrun simulate (whole command, CSV + MCAP): median {statistics.median(walls):.2f} s over 3")
        walls = []
        for i in range(3):
            t0 = time.perf_counter()
            subprocess.run(["eatrun", "simulate", str(scen), "--out", f"{d}/nomcap{i}", "--no-mcap"], check=True,
                           capture_output=True)
            walls.append(time.perf_counter() - t0)
        print(f"eatrun simulate --no-mcap (whole command, CSV): median {statistics.median(walls):.2f} s over 3")


if __name__ == "__main__":
    main()
