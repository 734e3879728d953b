"""A tour of eatrun's Python API (the same steps as the CLI, for notebooks and scripts).

Run from the repository root: ``python examples/api_tour.py [OUT]`` (OUT: where the run folder
goes, default a temporary folder). ``tests/test_api.py`` runs this file.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import eatrun


def main(out: Path) -> dict[str, object]:
    # a scenario with one key changed, as `--set tracking.method=ndeat` does
    sc = eatrun.load_scenario("scenarios/pvtol_delayed.yaml", overrides={"tracking.method": "ndeat"})
    run = eatrun.simulate(sc)  # nothing is written
    print(f"{sc.scenario.name} under {sc.scenario.tracking.method}: {run.status}, "
          f"IAE {run.metrics['iae']:.4f} m s, converged at {run.metrics['convergence_time']} s")
    ts = run.timeseries  # a pandas DataFrame with the columns of timeseries.csv
    print(f"{len(ts)} samples; largest |e_x| {ts['e_x'].abs().max():.3f} m")

    folder = run.save(out / "delayed-ndeat")  # the run folder `eatrun simulate` writes
    back = eatrun.read_run(folder / "log.mcap")  # read back from the log alone
    assert back.metrics["iae"] == run.metrics["iae"]

    # the three methods side by side: one row per method, comparison.csv's columns
    table = eatrun.compare(sc, methods=["tt", "ndeat", "sdeat"])
    print(table[["method", "status", "convergence_time", "iae", "saturation_time"]].to_string(index=False))

    # a small sweep on the compiled engine: one row per run
    rows = eatrun.sweep(sc, grid={"perturbations.delta": [-0.2, 0.0, 0.2]}, methods=["tt", "ndeat"])
    print(rows[["method", "perturbations.delta", "status", "iae"]].to_string(index=False))

    try:  # errors name the file, line, key and what is allowed, as on the command line
        eatrun.load_scenario("scenarios/pvtol_delayed.yaml", overrides={"tracking.k_sigma": -1.0})
    except eatrun.ScenarioError as exc:
        print(f"refused: {exc}")
    return {"run": run, "table": table, "rows": rows, "folder": folder}


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
