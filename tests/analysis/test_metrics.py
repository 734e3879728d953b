"""Path error, schedule error, mission completion, windows and settling (eatrun.analysis.metrics).

Closed forms on the one-state system and a straight line, the sine path's segment distance, the
circle's radius minus distance to the centre, and agreement with a brute-force closest point
on every path type (the shipped scenarios' paths and the arc)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import INTEGRATOR, PVTOL, scenario, simulate

from eatrun.analysis.metrics import closest_point, compute_metrics, error_series
from eatrun.model.paths import PATHS, default_path_search
from eatrun.scenario.build import run
from eatrun.scenario.load import load_scenario
from eatrun.util.xp import ARRAY

ROOT = Path(__file__).resolve().parents[2]


def _pos(res) -> list[np.ndarray]:
    names = res.loop.plant.state_names
    return [res.y[names.index(n)] for n in res.loop.plant.position_names]


# --------------------------------------------------------------------------- one-state system


def test_one_state_ndeat_closed_forms() -> None:
    """Section 1 NDEAT, K_p = K_r = 0.5, u_des = 1, e0 = -1.5: e = e0 exp(-t), r - t = (e0 / 2)
    (1 - exp(-t)), the schedule error x - x_des(t) = (r - t) + e = -0.75 (1 + exp(-t)); the
    path (the x axis) contains every x, so the path error is 0 and r_path = x."""
    res = run(load_scenario(ROOT / "scenarios" / "integrator_fig3.yaml", ["tracking.method=ndeat"]).scenario)
    t = res.t
    ser = error_series(res)
    sched = -0.75 * (1.0 + np.exp(-t))
    assert np.max(np.abs(ser.e_sched["e_sched_x"] - sched)) < 1e-6
    assert np.max(np.abs(ser.e_path)) < 1e-12
    assert np.max(np.abs(ser.r_path - res.y[0])) < 1e-12
    m = compute_metrics(res, 0.05, ser)
    T = t[-1]
    assert m["schedule_iae"] == pytest.approx(0.75 * (T + 1.0 - math.exp(-T)), abs=1e-6)
    assert m["schedule_max_error"] == pytest.approx(1.5, abs=1e-9)
    assert m["schedule_final_error"] == pytest.approx(0.75 * (1 + math.exp(-T)), abs=1e-6)
    assert m["schedule_rms"] == pytest.approx(math.sqrt(0.5625 * (T + 2 * (1 - math.exp(-T))
                                                                  + 0.5 * (1 - math.exp(-2 * T))) / T), abs=1e-6)
    assert m["max_abs_r_minus_t"] == pytest.approx(0.75 * (1 - math.exp(-T)), abs=1e-6)
    assert m["path_iae"] == pytest.approx(0.0, abs=1e-10) and m["path_max_error"] < 1e-12
    assert m["time_to_complete"] is None  # a line without a length has no end


def test_one_state_tt_windows_and_settling() -> None:
    """TT: e = 1.5 exp(-0.5 t); schedule error = error; window [1, 3] closed forms; it converges
    at ln(30) / 0.5 = 6.80 s, so a 7 s run is settled for hold_time 0.1 but not 0.5."""
    text = INTEGRATOR + "tracking: {method: tt}\ninitial: {error: {x: 1.5}}\n"
    res = simulate(text, "simulation.duration=7", "metrics.window=[1, 3]", "metrics.hold_time=0.1")
    s = scenario(text, "simulation.duration=7", "metrics.window=[1, 3]", "metrics.hold_time=0.1").scenario
    m = compute_metrics(res, s.metrics)
    assert m["schedule_iae"] == m["iae"] and m["schedule_max_error"] == m["max_error"]
    assert m["window_max_error"] == pytest.approx(1.5 * math.exp(-0.5), rel=1e-7)
    assert m["window_rms"] == pytest.approx(math.sqrt(2.25 * (math.exp(-1) - math.exp(-3)) / 2), rel=1e-6)
    assert m["schedule_window_rms"] == pytest.approx(m["window_rms"], rel=1e-12)
    assert m["path_window_rms"] == pytest.approx(0.0, abs=1e-12)
    conv = math.log(30) / 0.5
    assert m["convergence_time"] == pytest.approx(conv, abs=2e-3)
    assert m["settled"] is True
    assert compute_metrics(res, s.metrics.model_copy(update={"hold_time": 0.5}))["settled"] is False
    assert compute_metrics(res, 0.05)["settled"] is False  # the default hold_time is 0.5 s
    assert "window_rms" not in compute_metrics(res, 0.05)


# --------------------------------------------------------------------------- closed forms in the plane


def test_straight_line_cross_track() -> None:
    """On a line start + v r the path error is the signed cross-track distance
    (v x (p - start)) / |v| (left of travel positive) and r_path the projection."""
    text = PVTOL + "path: {type: line, start: [0.5, -0.2], velocity: [1.0, 0.6]}\ninitial: {mode: hover, error: {x: -0.8, y: 0.4}}\n"
    res = simulate(text, "simulation.duration=3")
    x, y = _pos(res)
    v = np.array([1.0, 0.6])
    dx, dy = x - 0.5, y + 0.2
    cross = (v[0] * dy - v[1] * dx) / np.hypot(*v)
    ser = error_series(res)
    assert np.max(np.abs(ser.e_path - cross)) < 1e-12
    assert np.max(np.abs(ser.r_path - (dx * v[0] + dy * v[1]) / (v @ v))) < 1e-12
    assert ser.e_path[0] == pytest.approx((0.4 + 0.6 * 0.8) / np.hypot(*v), abs=1e-12)  # left of travel: +


def test_sine_path_is_a_segment() -> None:
    """The sine x = A sin(w r), y = 0 is the segment |x| <= A flown back and forth: the path
    error is |y| over it and the distance to its nearer end beyond it."""
    res = simulate(PVTOL + "initial: {mode: hover, error: {x: -1.5, y: 0.4}}\n", "simulation.duration=4")
    x, y = _pos(res)
    A = res.loop.path.config.amplitude
    d = np.where(np.abs(x) <= A, np.abs(y), np.hypot(np.abs(x) - A, y))
    ser = error_series(res)
    assert np.max(np.abs(ser.path - d)) < 1e-9
    beyond = np.abs(x) > A
    assert beyond.any() and (~beyond).any()  # both regimes are exercised
    # sign: + left of travel; travelling in +x (cos(w r_path) > 0) left is +y
    inner = (np.abs(x) < 0.99 * A) & (np.abs(y) > 1e-3)
    expected = np.sign(y) * np.sign(np.cos(res.loop.path.config.omega * ser.r_path))
    assert inner.sum() > 100 and np.array_equal(np.sign(ser.e_path[inner]), expected[inner])


@pytest.mark.parametrize("axis", ["x", "y"])
def test_sine_closest_point_is_the_passage_nearest_r(axis: str) -> None:
    """Over a point of the segment both passages (going and coming back) are equally near; the
    closest point is the one nearest the method's r, the robot's own passage, so the sign of the
    path error follows the reference's direction of travel at r (+ left of it). A generic
    search picks either passage (it did, at about half the samples of every sine scenario)."""
    from eatrun.analysis.metrics import signed_cross_track

    Cfg = PATHS.get("sine").Config
    path = PATHS.get("sine")(Cfg(axis=axis, offset=(0.3, -0.2)))
    A, om = path.config.amplitude, path.config.omega
    r = np.linspace(0.05, 9.95, 397)
    along = 0.3 + A * np.sin(om * r) if axis == "x" else -0.2 + A * np.sin(om * r)
    off = np.where(np.arange(r.size) % 2 == 0, 0.25, -0.25)  # across the path, both sides
    pos = [along, -0.2 + off] if axis == "x" else [0.3 + off, along]
    w = default_path_search(path)
    dist, r_path = closest_point(path, pos, r, w)
    assert np.max(np.abs(dist - 0.25)) < 1e-12
    assert np.max(np.abs(r_path - r)) < 1e-6  # asin near the turning points: about sqrt(eps)
    e = signed_cross_track(path, pos, r_path, dist)
    travel = np.sign(np.cos(om * r))  # + where the reference moves along +axis
    left = off if axis == "x" else -off  # travelling +x, left is +y; travelling +y, left is -x
    keep = np.abs(np.cos(om * r)) > 1e-3
    assert np.array_equal(np.sign(e[keep]), (np.sign(left) * travel)[keep])
    # beyond the segment's end the nearer turning point is the closest point, within the window
    d_end, s_end = closest_point(path, [np.array([0.3 + A + 0.5]), np.array([-0.2])] if axis == "x"
                                 else [np.array([0.3]), np.array([-0.2 + A + 0.5])], np.array([0.4]), w)
    assert d_end[0] == pytest.approx(0.5, abs=1e-12) and s_end[0] == pytest.approx(math.pi / 2 / om, abs=1e-9)


def test_circle_radius_minus_distance() -> None:
    """Counter-clockwise circle: the path error is R - |p - c| (inside, left of travel: +)."""
    res = simulate(PVTOL + "path: {type: circle, radius: 1.5, speed: 1.5}\n"
                   "initial: {mode: hover, error: {x: 0.6, y: -0.3}}\n", "simulation.duration=4")
    x, y = _pos(res)
    ser = error_series(res)
    assert np.max(np.abs(ser.e_path - (1.5 - np.hypot(x, y)))) < 1e-9
    cw = simulate(PVTOL + "path: {type: circle, radius: 1.5, speed: 1.5, direction: cw}\n"
                  "initial: {mode: hover, error: {x: 0.6, y: -0.3}}\n", "simulation.duration=2")
    x, y = _pos(cw)
    assert np.max(np.abs(error_series(cw).e_path - (np.hypot(x, y) - 1.5))) < 1e-9


def test_schedule_error_is_error_under_tt_and_differs_under_ndeat() -> None:
    tt = simulate(PVTOL + "tracking: {method: tt}\n", "simulation.duration=2")
    ser = error_series(tt)
    assert np.array_equal(ser.schedule, ser.e)
    nd = simulate(PVTOL + "tracking: {method: ndeat}\n", "simulation.duration=2")
    m = compute_metrics(nd, 0.05)
    assert m["schedule_iae"] > m["iae"] and m["max_abs_r_minus_t"] > 0.1
    assert m["max_abs_r_minus_t"] == pytest.approx(float(np.max(np.abs(nd.y[-1] - nd.t))))


# --------------------------------------------------------------------------- brute force, every path

PATH_CASES = {
    "integrator_line": (ROOT / "scenarios" / "integrator_fig3.yaml", []),
    "sine": (ROOT / "scenarios" / "pvtol_delayed.yaml", ["initial.mode=hover"]),
    "circle": (ROOT / "scenarios" / "pvtol_equidistant.yaml", []),
    "waypoints": (ROOT / "scenarios" / "pvtol_waypoints.yaml", []),
    "corner": (ROOT / "scenarios" / "pvtol_corner.yaml", ["initial.error.x=0.3", "path.speed=0.5"]),
    "unicycle_circle": (ROOT / "scenarios" / "unicycle_circle.yaml", []),
    "lemniscate": (ROOT / "scenarios" / "unicycle_figure8.yaml", []),
    "arc": (None, [PVTOL + "path: {type: arc, radius: 1.5, speed: 1.0, sweep: 3.0}\n"
                   "initial: {mode: hover, error: {x: 0.3, y: -0.4}}\nsimulation: {duration: 6}\n"]),
}


def _brute(path, pos: list[float], r: float, w: float, n: int = 400_001) -> tuple[float, float]:
    """min over a uniform grid of n points on [r - w, r + w]; also the largest |p'| there."""
    s = np.linspace(r - w, r + w, n)
    P = path.flat(s, 1, ARRAY)
    d2 = sum((np.broadcast_to(np.asarray(P[k][0], float), s.shape) - pos[k]) ** 2 for k in range(len(pos)))
    speed = np.sqrt(sum(np.broadcast_to(np.asarray(P[k][1], float), s.shape) ** 2 for k in range(len(pos))))
    return float(np.sqrt(d2.min())), float(speed.max())


@pytest.mark.parametrize("case", list(PATH_CASES))
def test_closest_point_agrees_with_brute_force(case: str) -> None:
    """At 25 samples of a run on each path type: the refined distance is never above a
    400,001-point grid's minimum, and below it by at most that grid's resolution |p'| h / 2."""
    file, extra = PATH_CASES[case]
    if file is None:
        s = scenario(extra[0]).scenario
    else:
        s = load_scenario(file, extra).scenario
    res = run(s)
    path = res.loop.path
    pos = _pos(res)
    ser = error_series(res)
    w = default_path_search(path)
    idx = np.linspace(0, len(res.t) - 1, 25).astype(int)
    for i in idx:
        p = [float(c[i]) for c in pos]
        if math.isinf(w):  # a line: compare with its exact projection over a wide window
            w_i = 50.0
        else:
            w_i = w
        d, vmax = _brute(path, p, float(res.y[-1][i]), w_i)
        h = 2 * w_i / 400_000
        assert ser.path[i] <= d + 1e-9, (case, i)  # 1 nm: rounding of sqrt(D) near the path
        assert d - ser.path[i] <= vmax * h / 2 + 1e-12, (case, i, d, ser.path[i])
        # r_path is where that distance is attained
        P = path.flat(np.array([ser.r_path[i]]), 0, ARRAY)
        d_at = math.sqrt(sum((float(np.asarray(P[k][0]).ravel()[0]) - p[k]) ** 2 for k in range(len(p))))
        assert d_at == pytest.approx(ser.path[i], abs=1e-12)
        assert abs(ser.r_path[i] - res.y[-1][i]) <= w_i + 1e-12


def test_window_is_respected() -> None:
    """A narrow search window: the closest point stays within it (a point at the window's
    end when the curve's nearest point is farther along)."""
    path = PATHS.get("sine")(PATHS.get("sine").Config())
    A = path.config.amplitude
    # the robot near x = +A, the method's r where x_des = -A (r = 3.75 s), window 0.5 s
    d, s = closest_point(path, [np.array([A]), np.array([0.0])], np.array([3.75]), 0.5)
    assert abs(s[0] - 3.75) <= 0.5 + 1e-12
    x_end = A * math.sin(path.config.omega * s[0])
    assert d[0] == pytest.approx(A - x_end, abs=1e-9)
    d_all, _ = closest_point(path, [np.array([A]), np.array([0.0])], np.array([3.75]), default_path_search(path))
    assert d_all[0] == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------- mission completion


def test_time_to_complete_on_a_line_with_length() -> None:
    """Starting on the reference of a 2 m line at 1 m/s, TT completes at r = 2 s."""
    text = PVTOL + "path: {type: line, velocity: [1.0, 0.0], length: 2.0}\ninitial: {error: {x: 0.0, y: 0.0}}\n" \
                   "tracking: {method: tt}\n"
    res = simulate(text, "simulation.duration=3")
    m = compute_metrics(res, 0.05)
    assert m["time_to_complete"] == pytest.approx(2.0, abs=1e-12)
    assert res.loop.path.duration == 2.0
    far = simulate(text, "simulation.duration=3", "initial.error.y=1.0", "initial.mode=hover")
    assert compute_metrics(far, 0.001)["time_to_complete"] is None or \
        compute_metrics(far, 0.001)["time_to_complete"] > 2.0
    assert compute_metrics(simulate(PVTOL, "simulation.duration=1"), 0.05)["time_to_complete"] is None


def test_time_to_complete_waypoints() -> None:
    res = run(load_scenario(ROOT / "scenarios" / "pvtol_waypoints.yaml").scenario)
    m = compute_metrics(res, 0.05)
    end = res.loop.path.duration
    x, y = _pos(res)
    k = int(np.searchsorted(res.t, m["time_to_complete"]))
    assert res.y[-1][k] >= end - 1e-9 and math.hypot(x[k] - 2.0, y[k] - 2.5) <= 0.05
    before = (res.y[-1][:k] >= end - 1e-9) & (np.hypot(x[:k] - 2.0, y[:k] - 2.5) <= 0.05)
    assert not before.any()


# --------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize("line, message", [
    ("metrics: {window: [2, 1]}", "<test>:3:19: metrics.window: window [2, 1] must satisfy 0 <= t0 < t1 (s)"),
    ("metrics: {window: [9, 10]}", "<test>:3:19: metrics.window: the window starts at 9 s, after the end of the "
                                   "run (7.5 s); allowed: [t0, t1] with t0 <= simulation.duration"),
    ("metrics: {hold_time: -1}", "<test>:3:22: metrics.hold_time: -1 is out of range; allowed: a number >= 0"),
    ("metrics: {path_search: 0}", "<test>:3:24: metrics.path_search: 0 is out of range; allowed: a number > 0"),
    ("path: {type: line, length: 2, velocity: [0, 0]}",
     "<test>:3:7: path: a line with a length needs a non-zero velocity (it never reaches its end)"),
    ("path: {type: line, length: -2}", "<test>:3:28: path.length: -2 is out of range; allowed: a number > 0"),
])
def test_bad_metric_options(line: str, message: str) -> None:
    from eatrun.errors import ScenarioError

    with pytest.raises(ScenarioError) as exc:
        scenario(PVTOL + line + "\n")
    assert str(exc.value) == message
