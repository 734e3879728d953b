"""timeseries.csv columns of the path and schedule errors and of the active perturbations, and
their ``/perturbation`` MCAP channel: a run with a perturbation can be checked from its own logs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers import PVTOL, scenario

from eatrun.io.mcap.reader import inspect_mcap, iter_mcap_json, read_mcap_columns
from eatrun.io.output import read_csv
from eatrun.io.runs import simulate_to_folder
from eatrun.io.timeseries import columns
from eatrun.scenario.build import run

WIND = "perturbations.wind={force: [0.5, -0.2], gust_amplitude: [0.2, 0.1], gust_period: 2.0}"


def test_no_perturbation_no_columns() -> None:
    cols = columns(run(scenario(PVTOL, "simulation.duration=0.5").scenario))
    assert not [c for c in cols if c.startswith("F_wind_") or c.endswith(("_lag", "_delayed", "_measured"))]
    assert list(cols)[-4:] == ["e_path", "r_path", "e_sched_x", "e_sched_y"]


def test_wind_force_columns() -> None:
    cols = columns(run(scenario(PVTOL, "simulation.duration=2", WIND).scenario))
    t = cols["t"]
    s = np.sin(2 * math.pi * t / 2.0)
    assert np.array_equal(cols["F_wind_x"], 0.5 + 0.2 * s)
    assert np.array_equal(cols["F_wind_y"], -0.2 + 0.1 * s)


def test_random_wind_is_the_seeded_profile() -> None:
    s = scenario(PVTOL, "simulation.duration=1", "seed=3",
                 "perturbations.wind={random_std: [0.3, 0.1], correlation_time: 0.2}").scenario
    res = run(s)
    cols = columns(res)
    from eatrun.util.xp import ARRAY

    fx, fy = res.loop.wind.random(cols["t"], ARRAY)
    assert np.array_equal(cols["F_wind_x"], fx) and np.array_equal(cols["F_wind_y"], fy)
    assert np.std(cols["F_wind_x"]) > 0.05


def test_lag_state_is_the_pre_clip_signal() -> None:
    """u2 lagged by tau = 0.05 s before its [-1, 1] clip: the logged lag state obeys
    w' = (u2 - w) / tau and the applied u2 is the clipped lag state, exactly."""
    cols = columns(run(scenario(PVTOL, "simulation.duration=2", "initial.mode=hover",
                                "perturbations.actuator_lag={u2: 0.05}").scenario))
    w, u2, t = cols["u2_lag"], cols["u2"], cols["t"]
    assert np.array_equal(cols["u2_applied"], np.clip(w, -1.0, 1.0))
    assert np.any(np.abs(w) > 1.0)  # the lagged signal goes past the limit: the clip is visible
    dw = np.gradient(w, t)
    lhs, rhs = dw[5:-5], ((u2 - w) / 0.05)[5:-5]
    assert np.max(np.abs(lhs - rhs)) < 1e-2 * np.max(np.abs(rhs))


def test_delayed_signal_is_the_chain_tau_ago() -> None:
    """u1 delayed by 20 ms: u1_delayed(t) = u1(t - 0.02) (the demanded u1 logged 20 samples
    earlier, to the solver's accuracy), the pre-history is the initial value, and with no lag
    or clip on u1 it is what the plant receives."""
    cols = columns(run(scenario(PVTOL, "simulation.duration=1", "perturbations.delay={u1: 0.02}").scenario))
    d, u1 = cols["u1_delayed"], cols["u1"]
    assert np.array_equal(cols["u1_applied"], d)
    assert np.max(np.abs(d[20:] - u1[:-20])) < 1e-6 * np.max(np.abs(u1))
    assert np.all(d[:21] == d[0])


def test_measured_state_is_state_plus_noise() -> None:
    s = scenario(PVTOL, "simulation.duration=0.5", "seed=4",
                 "perturbations.sensor_noise={std: {x: 0.01, theta: 0.002}}").scenario
    res = run(s)
    cols = columns(res)
    from eatrun.util.xp import ARRAY

    nx, nth = res.loop.noise.profile(cols["t"], ARRAY)
    assert np.array_equal(cols["x_measured"], cols["x"] + nx)
    assert np.array_equal(cols["theta_measured"], cols["theta"] + nth)
    assert "y_measured" not in cols


def test_perturbation_channel_in_the_log(tmp_path: Path) -> None:
    loaded = scenario(PVTOL, "simulation.duration=0.5", WIND, "perturbations.actuator_lag={u2: 0.05}",
                      "perturbations.delay={u1: 0.01}", "perturbations.sensor_noise={std: {x: 0.001}}")
    folder = simulate_to_folder(loaded, tmp_path / "run").folder
    csv = read_csv(folder / "timeseries.csv")
    logged = read_mcap_columns(folder / "log.mcap")
    assert list(logged) == list(csv) and all(np.array_equal(logged[c], csv[c]) for c in csv)
    info = inspect_mcap(folder / "log.mcap")
    chans = {c["topic"]: c for c in info["channels"]}
    assert chans["/perturbation"]["schema"] == "eatrun.Perturbation"
    assert chans["/perturbation"]["message_count"] == len(csv["t"])
    first = next(d for tp, _, d in iter_mcap_json(folder / "log.mcap", ["/perturbation"]))
    assert list(first) == ["t", "F_wind_x", "F_wind_y", "u2_lag", "u1_delayed", "x_measured"]
    meta = info["metadata"]["eatrun"]
    where = json.loads(meta["column_topics"])
    assert {where[c] for c in ("F_wind_x", "u2_lag", "u1_delayed", "x_measured")} == {"/perturbation"}
    assert where["e_path"] == where["e_sched_x"] == "/error" and where["r_path"] == "/tracking"
    from eatrun.io.mcap.reader import _Reader

    with _Reader(folder / "log.mcap") as reader:
        schemas = {s.name: json.loads(s.data) for s in reader.get_summary().schemas.values()}
    props = schemas["eatrun.Perturbation"]["properties"]
    assert props["F_wind_x"]["description"].startswith("wind force along x, N")
    assert "before saturation" in props["u2_lag"]["description"]
    assert "tau ago" in props["u1_delayed"]["description"]
    assert "sensor noise" in props["x_measured"]["description"]


@pytest.mark.parametrize("extra", ["", WIND])
def test_export_rebuilds_the_same_log_channels(tmp_path: Path, extra: str) -> None:
    """``eatrun export --to mcap`` (the log from the CSV) has the same channels as the run's own log."""
    from eatrun.io.mcap.writer import write_mcap_from_folder

    over = ["simulation.duration=0.3"] + ([extra] if extra else [])
    folder = simulate_to_folder(scenario(PVTOL, *over), tmp_path / "run").folder
    rebuilt = write_mcap_from_folder(folder, tmp_path / "again.mcap")
    a = [(c["topic"], c["schema"], c["message_count"]) for c in inspect_mcap(folder / "log.mcap")["channels"]]
    b = [(c["topic"], c["schema"], c["message_count"]) for c in inspect_mcap(rebuilt)["channels"]]
    assert a == b and (("/perturbation" in [x[0] for x in a]) == bool(extra))
