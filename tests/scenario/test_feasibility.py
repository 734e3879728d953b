"""Every path and plant checked before a run: PVTOL nominal inputs for every path type over the
horizon, the unicycle's reference speed floor, PF's search window against a closed path's period."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from helpers import PVTOL, scenario
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.errors import ScenarioError
from eatrun.scenario.feasibility import MIN_REFERENCE_SPEED, closed_period, horizon

runner = CliRunner()
UNICYCLE = "name: u\nplant: {type: unicycle}\n"
OPT_OUT = " (or perturbations.saturation.require_feasible: false, to study a reference beyond the limits)"


def _refusal(text: str, *overrides: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        scenario(text, *overrides)
    return info.value


@pytest.mark.parametrize("path, key, bound", [
    ("{type: circle, radius: 0.5, speed: 4}", "path.speed", r"a lower speed: at most about ([0-9.]+) m/s \(now 4\)"),
    ("{type: sine, omega: 3}", "path.omega", r"a lower omega: at most about ([0-9.]+) rad/s \(now 3\)"),
    ("{type: lemniscate, size: 2, period: 3}", "path.period", r"a longer period: at least about ([0-9.]+) s \(now 3\)"),
    ("{type: arc, radius: 0.5, speed: 4, sweep: 6}", "path.speed", r"a lower speed: at most about ([0-9.]+) m/s \(now 4\)"),
])
def test_pvtol_infeasible_path_of_every_type_is_refused_at_its_pace_key(path: str, key: str, bound: str) -> None:
    """The circle of the issue (radius 0.5 m at 4 m/s: T_d would reach 470 N in the run) is refused
    at path.speed with the largest feasible speed, about 1.04 m/s; that value is then accepted."""
    err = _refusal(PVTOL + f"path: {path}\n")
    assert err.key == key and "above its saturation limit 16 N" in err.message
    m = re.fullmatch(bound + re.escape(OPT_OUT), err.allowed or "")
    assert m, err.allowed
    if path.startswith("{type: circle"):
        assert m.group(1) == "1.04"
    field = key.split(".")[1]
    assert scenario(PVTOL + f"path: {path}\n", f"{key}={m.group(1)}").scenario.path.model_dump()[field] \
        == float(m.group(1))


def test_feasibility_is_over_the_run_horizon_and_the_nominal_only() -> None:
    # the same fast circle with saturation off, or run for no time at all past its start, is fine
    fast = PVTOL + "path: {type: circle, radius: 0.5, speed: 4}\n"
    assert scenario(fast, "perturbations.saturation.enabled=false").scenario.path.speed == 4
    # a deliberate study of a reference beyond the limits (C12's thrust limits below m g + ...)
    assert scenario(fast, "perturbations.saturation.require_feasible=false").scenario.path.speed == 4
    s = scenario(PVTOL, "initial.r0=2", "simulation.duration=3").scenario
    assert horizon(s) == (2.0, 5.0)
    # TT on Table 1 saturates in its transient (the paper's TT case): the nominal path is feasible
    s = scenario(PVTOL, "tracking.method=tt", "initial.error.x=-1.5").scenario
    assert s.tracking.method == "tt"


@pytest.mark.parametrize("method", ["tt", "ndeat"])
def test_unicycle_waypoints_from_rest_are_refused_at_start_velocity(method: str) -> None:
    """The issue's case: a mission that starts at rest, whose heading reference atan2 of 1e-16 was
    -2.43 rad under TT and whose NDEAT refusal pointed at `initial`."""
    text = UNICYCLE + f"path: {{type: waypoints, points: [[0, 0], [2, 0], [2, 2]]}}\ntracking: {{method: {method}}}\n"
    err = _refusal(text)
    assert err.key == "path.start_velocity" and err.file == "<test>" and err.line == 3
    assert "the reference stops: its speed |p'| is" in err.message and "at r = 0 s" in err.message
    assert "the mission starts at rest" in err.message
    assert err.allowed == "a non-zero start velocity [vx, vy] (m/s, along the first leg)"


def test_unicycle_end_velocity_zero_is_refused_unless_the_run_ends_first() -> None:
    text = UNICYCLE + "path: {type: waypoints, points: [[0, 0], [2, 0], [2, 2]], start_velocity: [1, 0]}\n"
    err = _refusal(text)  # 20 s, the mission ends at r = 6 s and holds its end point
    assert err.key == "path.end_velocity" and "the mission ends at r = 6 s" in err.message
    r_stop = float(re.search(r"r < ([0-9.]+) s", err.allowed or "").group(1))
    assert 5.5 < r_stop < 6.0
    assert scenario(text, f"simulation.duration={r_stop - 0.1}").scenario.simulation.duration == pytest.approx(
        r_stop - 0.1)
    moving = scenario(text, "path.end_velocity=[0, 1]").scenario  # goes straight on after the last point
    assert moving.path.end_velocity == (0.0, 1.0)


@pytest.mark.parametrize("path, key, allowed", [
    ("{type: line, velocity: [0, 0]}", "path.velocity", "a non-zero velocity [vx, vy]"),
    ("{type: sine}", "path.type", "a path that never stops: circle, arc, lemniscate, line, waypoints with non-zero "
                                  "start and end velocities"),
])
def test_unicycle_paths_that_stop(path: str, key: str, allowed: str) -> None:
    err = _refusal(UNICYCLE + f"path: {path}\n")
    assert err.key == key and err.allowed == allowed and f"below {MIN_REFERENCE_SPEED:g} m/s" in err.message


def test_shipped_unicycle_paths_pass_the_speed_floor() -> None:
    for name in ("unicycle_circle", "unicycle_figure8"):
        assert scenario((Path(__file__).parents[2] / "scenarios" / f"{name}.yaml").read_text()).scenario


@pytest.mark.parametrize("plant, path, period", [
    (UNICYCLE, "{type: circle, radius: 2, speed: 1}", 4 * math.pi),
    (UNICYCLE, "{type: lemniscate, period: 16}", 16.0),
    (PVTOL, "{type: sine, omega: 1.2566370614359172}", 5.0),
    (UNICYCLE, "{type: arc, radius: 1.5, speed: 1}", 3 * math.pi),
])
def test_pf_window_at_least_half_a_closed_path_period_is_refused(plant: str, path: str, period: float) -> None:
    text = plant + f"path: {path}\ntracking: {{method: pf}}\n"
    s = scenario(text, f"tracking.pf_window={0.5 * period * 0.99}").scenario
    assert closed_period(s)[0] == pytest.approx(period)
    err = _refusal(text, f"tracking.pf_window={0.5 * period}")
    assert err.key == "tracking.pf_window" and err.allowed == f"a number < {0.5 * period:.4g} s"
    assert f"the period {period:.4g} s" in err.message and "not unique" in err.message
    # only PF searches: another method ignores pf_window
    assert scenario(text, f"tracking.pf_window={period}", "tracking.method=tt").scenario.tracking.pf_window == period


def test_pf_window_on_an_open_path_is_not_limited() -> None:
    s = scenario(UNICYCLE + "path: {type: line, velocity: [1, 0]}\ntracking: {method: pf, pf_window: 100}\n").scenario
    assert closed_period(s) is None and s.tracking.pf_window == 100


def test_the_cli_refuses_with_exit_2_and_writes_nothing(tmp_path: Path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text(PVTOL + "path: {type: circle, radius: 0.5, speed: 4}\n")
    res = runner.invoke(app, ["simulate", str(f), "--out", str(tmp_path / "run")])
    assert res.exit_code == 2 and not (tmp_path / "run").exists()
    assert res.stderr.startswith(f"error: {f}:3:42: path.speed: the path needs a peak thrust command T_d of ")
    assert res.stderr.rstrip().endswith("allowed: a lower speed: at most about 1.04 m/s (now 4)" + OPT_OUT)
