"""comparison.md / comparison.csv / report.md (eatrun.report.tables): row order, the bold rule,
run status and t_end per row, the path and schedule table, the modelling choices."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from eatrun.errors import OutputError
from eatrun.io.output import write_json
from eatrun.report.tables import (
    best_value,
    comparison_csv,
    comparison_markdown,
    find_runs,
    modelling_choices,
    write_method_order,
)

BASE = {"status": "completed", "t_end": 7.5, "iae": 1.0, "max_error": 0.44805488782, "convergence_time": 2.0,
        "settled": True, "final_r_minus_t": -0.2, "path_iae": 0.5, "schedule_iae": 2.0, "max_abs_r_minus_t": 0.3,
        "time_to_complete": None, "peak_inputs": {"u1": 10.0}}


def _rows(md: str, table: int = 0) -> list[list[str]]:
    blocks = [b for b in md.split("\n\n") if b.startswith("| method")]
    lines = blocks[table].splitlines()
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]


def test_best_value_needs_a_margin() -> None:
    # four identical-looking max errors: no winner
    assert best_value([0.44805488782, 0.448054887879, 0.44805488785, 0.4480548878], "min") is None
    assert best_value([1.0, 1.0 + 2e-6, 3.0], "min") == 1.0
    assert best_value([1.0, 1.0 + 5e-7], "min") is None
    assert best_value([2.0, 1.0], "max") == 2.0
    assert best_value([1.0], "min") is None


def test_rows_in_the_given_order_with_labels_status_and_t_end() -> None:
    metrics = {
        "tt": {**BASE, "iae": 3.0},
        "ndeat": {**BASE, "iae": 1.0, "max_error": 0.448054887879, "path_iae": 0.1},
        "sdeat": {**BASE, "iae": 0.5, "status": "diverged", "t_end": 3.2, "path_iae": 0.01},
        "pf": {**BASE, "iae": 2.0, "path_iae": 0.2},
    }
    md = comparison_markdown(metrics)
    rows = _rows(md)
    head = rows[0]
    assert head[:3] == ["method", "status", "t_end"]
    assert [r[0] for r in rows[2:]] == ["TT", "NDEAT", "SDEAT", "PF"]
    col = {name: j for j, name in enumerate(head)}
    iae = [r[col["iae"]] for r in rows[2:]]
    assert iae == ["3", "**1**", "0.5", "2"]  # the diverged run's short integral does not compete
    assert [r[col["t_end"]] for r in rows[2:]] == ["7.5", "7.5", "3.2", "7.5"]
    assert [r[col["status"]] for r in rows[2:]] == ["completed", "completed", "diverged", "completed"]
    assert all("**" not in r[col["max_error"]] for r in rows[2:])  # within 1e-6 relative: no bold
    assert [r[col["settled"]] for r in rows[2:]] == ["yes"] * 4
    views = _rows(md, 1)
    vcol = {name: j for j, name in enumerate(views[0])}
    assert views[0][:3] == ["method", "status", "t_end"] and "time_to_complete" not in vcol
    assert [r[vcol["path_iae"]] for r in views[2:]] == ["0.5", "**0.1**", "0.01", "0.2"]
    assert "schedule_iae" in vcol and "max_abs_r_minus_t" in vcol
    csv = comparison_csv(metrics).splitlines()
    assert csv[0].split(",")[:3] == ["method", "status", "t_end"] and "time_to_complete" in csv[0].split(",")
    assert [ln.split(",")[0] for ln in csv[1:]] == ["tt", "ndeat", "sdeat", "pf"]  # the --methods keys


def test_time_to_complete_shown_for_a_path_with_an_end() -> None:
    md = comparison_markdown({"tt": {**BASE, "time_to_complete": 12.1}, "ndeat": {**BASE, "time_to_complete": 12.6}})
    views = _rows(md, 1)
    j = views[0].index("time_to_complete")
    assert [r[j] for r in views[2:]] == ["**12.1**", "12.6"]


def _run_folder(path: Path, method: str) -> None:
    path.mkdir(parents=True)
    write_json(path / "metrics.json", {**BASE})
    (path / "scenario.resolved.yaml").write_text(yaml.safe_dump({"tracking": {"method": method}}))


def test_find_runs_follows_the_recorded_methods_order(tmp_path: Path) -> None:
    for m in ("ndeat", "sdeat", "tt"):
        _run_folder(tmp_path / m, m)
    assert list(find_runs(tmp_path)) == ["ndeat", "sdeat", "tt"]  # no record: by name
    write_method_order(tmp_path, ["tt", "sdeat"])
    assert json.loads((tmp_path / "compare.json").read_text()) == {"methods": ["tt", "sdeat"]}
    assert list(find_runs(tmp_path)) == ["tt", "sdeat", "ndeat"]  # unrecorded folders after
    (tmp_path / "compare.json").write_text('{"methods": "tt"}')
    with pytest.raises(OutputError, match="compare.json: 'methods' must be a list of method names"):
        find_runs(tmp_path)


def test_modelling_choices_list_every_perturbation() -> None:
    scen = {"initial": {"mode": "hover", "error": {"x": 0.5}},
            "perturbations": {"delta": {"T_d": 0.1}, "saturation": {"enabled": True, "limits": {"u2": [-1, 1]},
                                                                     "anti_windup": False},
                              "actuator_lag": {"u2": 0.05}, "delay": {"u1": 0.02}, "parameter_mismatch": {"m": 0.1},
                              "wind": {"force": [0.5, 0.0], "gust_amplitude": [0.2, 0.1], "gust_period": 2.0,
                                       "random_std": [0.0, 0.0], "correlation_time": 0.5, "sample_time": 0.01},
                              "sensor_noise": {"std": {"x": 0.001}, "sample_time": 0.001}},
            "tracking": {"k_sigma": 0.001, "a_rt": 400.0, "form": "lyapunov"},
            "simulation": {"solver": "LSODA", "rtol": 1e-8, "atol": 1e-10, "output_dt": 0.001, "duration": 7.5},
            "metrics": {"tolerance": 0.05, "hold_time": 0.5, "window": [1.0, 3.0], "path_search": None}}
    lines = modelling_choices(scen)
    assert "actuator lag: u2 0.05 s" in lines
    assert "transport delay: u1 0.02 s" in lines
    assert "parameter mismatch (relative): m 0.1" in lines
    assert "wind: force [0.5, 0] N; gust [0.2, 0.1] N, period 2 s" in lines
    assert "sensor noise: std x 0.001 (state units), every 0.001 s" in lines
    assert "input scale delta: {'T_d': 0.1}" in lines
    assert "metrics: tolerance 0.05 m, hold_time 0.5 s, window [1, 3] s, path_search the whole curve" in lines
    scen["perturbations"].update(actuator_lag={}, delay={}, parameter_mismatch={}, wind=None, sensor_noise=None)
    lines = modelling_choices(scen)
    assert {"actuator lag: none", "transport delay: none", "parameter mismatch (relative): none", "wind: none",
            "sensor noise: none"} <= set(lines)
