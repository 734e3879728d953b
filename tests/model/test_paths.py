"""The path library: analytic derivatives, scalar/array agreement, waypoint splines, feasibility."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import PVTOL, scenario, simulate
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.errors import ScenarioError
from eatrun.model.paths import PATHS
from eatrun.model.paths.piecewise import read_waypoints_csv
from eatrun.model.plants.pvtol import PVTOLConfig
from eatrun.scenario.feasibility import max_feasible_scale, pvtol_requirements
from eatrun.scenario.load import load_scenario
from eatrun.util.xp import ARRAY, SCALAR

runner = CliRunner()
MISSION = ((0.0, 0.0), (2.5, 1.0), (4.5, 0.0), (6.0, 1.5), (4.5, 3.0), (2.0, 2.5))

CASES: list[tuple[str, dict[str, Any]]] = [
    ("sine", {}),
    ("sine", {"axis": "y", "offset": (1.0, -2.0), "amplitude": 0.7, "omega": 2.1}),
    ("circle", {}),
    ("circle", {"direction": "cw", "center": (1.0, 2.0), "radius": 0.8, "speed": 1.1, "start_angle": 0.3}),
    ("line", {"start": (1.0, 2.0), "velocity": (0.3, -0.4)}),
    ("arc", {}),
    ("arc", {"sweep": -2.0, "radius": 2.0, "speed": 0.7, "start_angle": 0.5, "center": (1.0, -1.0)}),
    ("lemniscate", {}),
    ("lemniscate", {"size": 2.0, "period": 7.0, "phase": 0.4, "center": (0.5, 1.0)}),
    ("corner", {}),
    ("corner", {"points": ((0.0, 0.0), (1.0, 1.0), (2.0, 0.0), (3.0, 2.0)), "speed": 1.3}),
    ("waypoints", {"points": MISSION, "speed": 1.2}),
    ("waypoints", {"points": ((0.0, 0.0), (1.5, 0.5)), "speed": 0.8}),
    ("waypoints", {"points": MISSION, "speed": 1.0, "start_velocity": (0.5, 0.2), "end_velocity": (-0.3, 0.4)}),
]
IDS = [f"{name}-{i}" for i, (name, _) in enumerate(CASES)]


def make(name: str, **kw: Any) -> Any:
    cls = PATHS.get(name)
    return cls(cls.Config(**kw))


def _kinks(path: Any) -> list[float]:
    """Parameters where a derivative of order <= 5 may jump (ends, corners)."""
    if hasattr(path, "waypoint_times"):
        return [0.0, path.duration]
    if hasattr(path, "corner_times"):
        return list(path.corner_times)
    return []


def _sample_r(path: Any) -> np.ndarray:
    end = path.duration if path.duration is not None else 10.0
    r = np.linspace(-0.7, end + 1.3, 61)
    kinks = _kinks(path)
    return np.array([x for x in r if all(abs(x - k) > 1e-2 for k in kinks)])


@pytest.mark.parametrize("name,kw", CASES, ids=IDS)
def test_derivatives_match_central_differences_and_scalar_equals_array(name: str, kw: dict[str, Any]) -> None:
    path = make(name, **kw)
    r = _sample_r(path)
    h = 1e-4
    X, Y = path.flat(r, 4, ARRAY)
    Xp, Yp = path.flat(r + h, 4, ARRAY)
    Xm, Ym = path.flat(r - h, 4, ARRAY)
    for k in range(1, 5):
        for D, P, M in ((X, Xp, Xm), (Y, Yp, Ym)):
            fd = (np.asarray(P[k - 1]) - np.asarray(M[k - 1])) / (2 * h)
            exact = np.broadcast_to(D[k], r.shape)
            scale = 1.0 + max(float(np.max(np.abs(exact))), float(np.max(np.abs(fd))))
            assert np.max(np.abs(fd - exact)) < 1e-5 * scale, (name, k)
    for j, rj in enumerate(r):
        Xs, Ys = path.flat(float(rj), 4, SCALAR)
        assert len(Xs) == len(Ys) == 5
        assert all(isinstance(v, float) for v in (*Xs, *Ys))
        for k in range(5):
            assert Xs[k] == pytest.approx(float(np.broadcast_to(X[k], r.shape)[j]), rel=1e-12, abs=1e-12)
            assert Ys[k] == pytest.approx(float(np.broadcast_to(Y[k], r.shape)[j]), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name,kw", CASES, ids=IDS)
def test_every_order_is_consistent(name: str, kw: dict[str, Any]) -> None:
    """Lower orders are prefixes of order 4; order 7 extends it (derivative 5 by differences)."""
    path = make(name, **kw)
    r = float(_sample_r(path)[7])
    X4, Y4 = path.flat(r, 4, SCALAR)
    for order in range(4):
        X, Y = path.flat(r, order, SCALAR)
        assert X == X4[: order + 1] and Y == Y4[: order + 1]
    X7, Y7 = path.flat(r, 11, SCALAR)
    assert len(X7) == len(Y7) == 12
    assert X7[:5] == pytest.approx(X4, rel=1e-12, abs=1e-12) and Y7[:5] == pytest.approx(Y4, rel=1e-12, abs=1e-12)
    h = 1e-4
    (Xp, Yp), (Xm, Ym) = path.flat(r + h, 4, SCALAR), path.flat(r - h, 4, SCALAR)
    for D, P, M in ((X7, Xp, Xm), (Y7, Yp, Ym)):
        assert (P[4] - M[4]) / (2 * h) == pytest.approx(D[5], rel=1e-5, abs=1e-5 * (1 + abs(D[4])))
    Xa, Ya = path.flat(np.array([r, r]), 11, ARRAY)
    for k in range(12):
        assert np.broadcast_to(Xa[k], (2,))[0] == pytest.approx(X7[k], rel=1e-9, abs=1e-9)
        assert np.broadcast_to(Ya[k], (2,))[0] == pytest.approx(Y7[k], rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("kw", [c[1] for c in CASES if c[0] == "waypoints"])
def test_waypoints_pass_through_the_points_and_are_C4_everywhere(kw: dict[str, Any]) -> None:
    path = make("waypoints", **kw)
    times = path.waypoint_times
    assert times[0] == 0.0 and times[-1] == path.duration
    for (x, y), ri in zip(kw["points"], times):
        X, Y = path.flat(ri, 4, SCALAR)
        assert X[0] == pytest.approx(x, abs=1e-9) and Y[0] == pytest.approx(y, abs=1e-9)
    v0, v1 = kw.get("start_velocity", (0.0, 0.0)), kw.get("end_velocity", (0.0, 0.0))
    X, Y = path.flat(0.0, 4, SCALAR)
    assert (X[1], Y[1]) == pytest.approx(v0, abs=1e-9)
    assert X[2:] == pytest.approx((0.0,) * 3, abs=1e-8) and Y[2:] == pytest.approx((0.0,) * 3, abs=1e-8)
    X, Y = path.flat(path.duration, 4, SCALAR)
    assert (X[1], Y[1]) == pytest.approx(v1, abs=1e-9)
    # continuity of derivatives 0..4 across every waypoint, the two ends included (extensions)
    eps = 1e-9
    for ri in times:
        left, right = path.flat(ri - eps, 8, SCALAR), path.flat(ri + eps, 8, SCALAR)
        top = 8 if 0.0 < ri < path.duration else 4  # C8 inside, C4 onto the straight extensions
        for k in range(top + 1):
            for c in range(2):
                scale = 1.0 + abs(left[c][k]) + abs(path.flat(ri, 9, SCALAR)[c][min(k + 1, 9)])
                assert left[c][k] == pytest.approx(right[c][k], abs=1e-6 * scale), (ri, k, c)
    # outside: straight line at the end velocity (here or at rest)
    X, Y = path.flat(path.duration + 2.0, 4, SCALAR)
    end = kw["points"][-1]
    assert X[0] == pytest.approx(end[0] + 2.0 * v1[0]) and Y[0] == pytest.approx(end[1] + 2.0 * v1[1])
    assert X[2:] == (0.0, 0.0, 0.0)


def test_waypoint_time_allocation_keeps_the_speed_near_cruise() -> None:
    path = make("waypoints", points=MISSION, speed=1.0)
    r = np.linspace(0.0, path.duration, 4001)
    X, Y = path.flat(r, 1, ARRAY)
    speed = np.hypot(X[1], Y[1])
    assert 0.95 < speed.max() < 1.4
    legs = np.hypot(*np.diff(np.array(MISSION), axis=0).T)
    assert path.duration == pytest.approx(legs.sum() + legs[0] + legs[-1])


def test_waypoints_from_csv_file_headed_or_bare(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    headed = tmp_path / "w.csv"
    headed.write_text("# mission\nid,y,x\n" + "".join(f"{i},{y},{x}\n" for i, (x, y) in enumerate(MISSION)))
    bare = tmp_path / "bare.csv"
    bare.write_text("".join(f"{x},{y}\n" for x, y in MISSION) + "\n")
    assert read_waypoints_csv(headed) == MISSION == read_waypoints_csv(bare)
    inline = make("waypoints", points=MISSION, speed=1.2)
    monkeypatch.chdir(tmp_path)
    text = PVTOL + "path: {type: waypoints, file: w.csv, speed: 1.2}\n"
    loaded = scenario(text)
    assert loaded.scenario.path.file == str(headed)  # stored absolute: the resolved file reruns anywhere
    from_file = PATHS.get("waypoints")(loaded.scenario.path)
    r = np.linspace(-1, inline.duration + 1, 50)
    a, b = inline.flat(r, 4, ARRAY), from_file.flat(r, 4, ARRAY)
    for k in range(5):
        assert np.array_equal(a[0][k], b[0][k]) and np.array_equal(a[1][k], b[1][k])


@pytest.mark.parametrize("content,expected", [
    (None, "path.file: waypoint file '{f}' not found (a relative path in a scenario file is taken from that "
           "file's folder, one given with --set from the current directory)"),
    ("x,y\n1,2\n", "path.file: waypoint file '{f}': 1 point(s) given; at least 2 are needed"),
    ("x,y\n1,2\n1,zz\n", "path.file: waypoint file '{f}', line 3: '1,zz' has no numeric x, y"),
    ("a,b\n1,2\n3,4\n", "path.file: waypoint file '{f}': the header ['a', 'b'] has no 'x' and 'y' columns"),
    ("", "path.file: waypoint file '{f}' is empty"),
    ("x,y\n1,2\n1,2\n", "path.file: waypoint file '{f}': points 1 and 2 are both (1, 2); consecutive points must differ"),
])
def test_bad_waypoint_files_exit_2_at_the_file_key(tmp_path: Path, content: str | None, expected: str) -> None:
    csv_file = tmp_path / "w.csv"
    if content is not None:
        csv_file.write_text(content)
    f = tmp_path / "s.yaml"
    f.write_text(PVTOL + f"path: {{type: waypoints, file: '{csv_file}'}}\n")
    res = runner.invoke(app, ["validate", str(f)])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"error: {f}:3:31: " + expected.format(f=csv_file)), res.stderr


@pytest.mark.parametrize("path_yaml,at,expected", [
    ("{type: waypoints, speed: 1}", "{", ("path: give the waypoints either inline (points: [[x, y], ...]) or as a "
                                          "CSV file (file: name.csv); neither is given")),
    ("{type: waypoints, points: [[0, 0]]}", "[[", "path.points: 1 point(s) given; at least 2 are needed"),
    ("{type: waypoints, points: [[0, 0], [1, 1]], file: '{csv}'}", "{", ("path: give the waypoints either inline "
                                                                          "(points: [[x, y], ...]) or as a CSV file "
                                                                          "(file: name.csv); both are given")),
    ("{type: corner, points: [[0, 0], [0, 0]]}", "[[", ("path.points: points 1 and 2 are both (0, 0); "
                                                        "consecutive points must differ")),
    ("{type: arc, sweep: 0}", "0", "path.sweep: sweep must be non-zero"),
    ("{type: lemniscate, period: 0}", "0", "path.period: 0 is out of range; allowed: a number > 0"),
])
def test_bad_path_sections(tmp_path: Path, path_yaml: str, at: str, expected: str) -> None:
    csv_file = tmp_path / "w.csv"
    csv_file.write_text("0,0\n1,1\n")
    line = "path: " + path_yaml.replace("{csv}", str(csv_file))
    f = tmp_path / "s.yaml"
    f.write_text(PVTOL + line + "\n")
    res = runner.invoke(app, ["validate", str(f)])
    assert res.exit_code == 2, res.output
    col = line.index(at) + 1
    assert res.stderr.startswith(f"error: {f}:3:{col}: {expected}"), res.stderr


def test_path_file_is_read_once_by_the_loader(tmp_path: Path) -> None:
    """The loaded scenario's path is built from the bytes the loader read (and embeds in the
    run), whatever happens to the file afterwards; a config made without the loader reads the
    file when the path is built, and its disappearance is then a ScenarioError at path.file."""
    csv_file = tmp_path / "w.csv"
    csv_file.write_text("0,0\n1,1\n2,0\n")
    loaded = scenario(PVTOL + f"path: {{type: waypoints, file: '{csv_file}'}}\n")
    assert loaded.inputs["path.file"].data == b"0,0\n1,1\n2,0\n" and loaded.inputs["path.file"].path == str(csv_file)
    before = PATHS.get("waypoints")(loaded.scenario.path).flat(np.linspace(0, 5, 11), 4, ARRAY)
    csv_file.write_text("0,0\n5,5\n")
    after = PATHS.get("waypoints")(loaded.scenario.path).flat(np.linspace(0, 5, 11), 4, ARRAY)
    csv_file.unlink()
    gone = PATHS.get("waypoints")(loaded.scenario.path).flat(np.linspace(0, 5, 11), 4, ARRAY)
    for k in range(5):
        assert np.array_equal(before[0][k], after[0][k]) and np.array_equal(before[0][k], gone[0][k])
    bare = PATHS.get("waypoints").Config(file=str(tmp_path / "other.csv"), points=None) \
        if (tmp_path / "other.csv").write_text("0,0\n1,1\n") else None
    (tmp_path / "other.csv").unlink()
    with pytest.raises(ScenarioError, match="not found") as info:
        PATHS.get("waypoints")(bare)
    assert info.value.key == "path.file"


def test_corner_has_velocity_jumps_and_no_smoothing() -> None:
    pts = ((0.0, 0.0), (3.0, 0.0), (3.0, 3.0))
    path = make("corner", points=pts, speed=1.5)
    assert path.duration == pytest.approx(4.0)
    rc, eps = 2.0, 1e-9
    (Xl, Yl), (Xc, Yc), (Xr, Yr) = (path.flat(v, 4, SCALAR) for v in (rc - eps, rc, rc + eps))
    assert (Xl[0], Yl[0]) == pytest.approx((3.0, 0.0), abs=1e-8)  # position continuous
    assert (Xr[0], Yr[0]) == pytest.approx((3.0, 0.0), abs=1e-8) and (Xc[0], Yc[0]) == (3.0, 0.0)
    assert (Xl[1], Yl[1]) == (1.5, 0.0) and (Xr[1], Yr[1]) == (0.0, 1.5)  # velocity jumps
    assert (Xc[1], Yc[1]) == (0.0, 1.5)  # right-continuous at the corner
    assert Xl[2:] == Yl[2:] == Xr[2:] == (0.0, 0.0, 0.0)
    X, Y = path.flat(np.array([-1.0, 1.0, 3.0, 5.0]), 2, ARRAY)  # straight on beyond both ends
    assert np.allclose(X[0], [-1.5, 1.5, 3.0, 3.0]) and np.allclose(Y[0], [0.0, 0.0, 1.5, 4.5])
    assert np.allclose(X[1], [1.5, 1.5, 0.0, 0.0]) and np.allclose(Y[1], [0.0, 0.0, 1.5, 1.5])


def test_arc_ends_after_its_sweep_and_continues_on_the_circle() -> None:
    path = make("arc", center=(1.0, 2.0), radius=2.0, speed=0.5, start_angle=0.0, sweep=-math.pi / 2)
    assert path.duration == pytest.approx(2.0 * math.pi)
    X, Y = path.flat(path.duration, 1, SCALAR)
    assert (X[0], Y[0]) == pytest.approx((1.0, 0.0))  # a quarter turn clockwise from (3, 2)
    assert (X[1], Y[1]) == pytest.approx((-0.5, 0.0))
    circle = make("circle", center=(1.0, 2.0), radius=2.0, speed=0.5, start_angle=0.0, direction="cw")
    for a, b in zip(path.flat(20.0, 4, SCALAR), circle.flat(20.0, 4, SCALAR)):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12)


def test_lemniscate_is_a_figure_eight_with_its_period() -> None:
    path = make("lemniscate", size=2.0, period=8.0)
    r = np.linspace(0.0, 8.0, 801)
    X, Y = path.flat(r, 0, ARRAY)
    assert np.max(X[0]) == pytest.approx(2.0) and np.max(Y[0]) == pytest.approx(1.0)
    for a, b in zip(path.flat(0.0, 4, SCALAR), path.flat(8.0, 4, SCALAR)):
        assert a == pytest.approx(b, abs=1e-12)
    X, Y = path.flat(4.0, 1, SCALAR)  # crosses itself at the center, the other diagonal
    assert (X[0], Y[0]) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert (X[1], Y[1]) == pytest.approx((-2.0 * 2 * math.pi / 8, 2.0 * 2 * math.pi / 8))


def test_requirements_match_the_closed_forms_on_an_arc() -> None:
    """Constant speed v on radius R: T = m |a + g e_y| with |a| = v^2/R; T_d = T + T'/k_t."""
    p = PVTOLConfig()
    v, R = 1.2, 1.5
    path = make("arc", radius=R, speed=v, start_angle=-math.pi / 2, sweep=2 * math.pi)
    req = pvtol_requirements(path, p, samples=20001)
    a = v * v / R
    assert req.peak_thrust == pytest.approx(p.m * (p.g + a), rel=1e-6)  # at the bottom: a points up
    assert req.min_thrust == pytest.approx(p.m * (p.g - a), rel=1e-6)  # at the top
    phi = np.linspace(0, 2 * np.pi, 200001)
    ax, ay = -a * np.cos(phi), -a * np.sin(phi)
    T = p.m * np.hypot(ax, ay + p.g)
    Tdot = np.gradient(T, phi) * v / R
    assert req.peak_T_d == pytest.approx(float(np.max(T + Tdot / p.k_t)), rel=1e-6)
    assert req.peak_tilt == pytest.approx(float(np.max(np.abs(np.arctan2(-ax, ay + p.g)))), rel=1e-6)


def test_feasibility_refusal_through_the_cli_exit_2_at_speed(tmp_path: Path) -> None:
    f = tmp_path / "fast.yaml"
    f.write_text(PVTOL + "path:\n  type: waypoints\n  points: [[0, 0], [2.5, 1], [4.5, 0], [6, 1.5]]\n"
                 "  speed: 2.5\n")
    out = tmp_path / "run"
    res = runner.invoke(app, ["simulate", str(f), "--out", str(out)])
    assert res.exit_code == 2, res.output
    msg = res.stderr.strip()
    assert msg.startswith(f"error: {f}:6:10: path.speed: the path needs a peak thrust command T_d of "), msg
    assert "above its saturation limit 16 N (perturbations.saturation.limits.T_d: [0, 16])" in msg
    m = re.search(r"allowed: a lower speed: at most about ([0-9.]+) m/s \(now 2.5\) \(or perturbations", msg)
    assert m, msg
    assert not out.exists() and "Traceback" not in res.output
    # the suggested speed is accepted, and a disabled saturation or a periodic path is not checked
    ok = runner.invoke(app, ["validate", str(f), "--set", f"path.speed={m.group(1)}"])
    assert ok.exit_code == 0, ok.output
    assert runner.invoke(app, ["validate", str(f), "--set", "perturbations.saturation.enabled=false"]).exit_code == 0
    res = runner.invoke(app, ["validate", str(f), "--set", "path.speed=0.5", "--set", "simulation.duration=40",
                              "--set", "perturbations.saturation.limits={T_d: [0, 16], u2: [-0.01, 0.01]}"])
    assert res.exit_code == 2 and "path.speed: the path needs a peak stabilator input u2 of " in res.stderr, res.stderr
    res = runner.invoke(app, ["validate", str(f), "--set", "path.speed=2.5", "--set",
                              "perturbations.saturation.limits={T_d: [0, 100]}"])
    assert res.exit_code == 2 and "needs a thrust command T_d down to -" in res.stderr, res.stderr
    assert "below its saturation limit 0 N" in res.stderr


def test_shipped_waypoint_scenario_is_feasible() -> None:
    s = load_scenario("scenarios/pvtol_waypoints.yaml").scenario
    path = PATHS.get(s.path.type)(s.path)
    assert 4 <= len(s.path.points) <= 6 and 10.0 <= path.duration <= 15.0
    req = pvtol_requirements(path, s.plant)
    assert 0.0 < req.min_T_d and req.peak_T_d < 16.0
    limits = dict(s.perturbations.saturation.limits)
    assert max_feasible_scale(path, s.plant, limits) == 1.0


def test_short_pvtol_run_on_a_waypoint_path_completes() -> None:
    res = simulate(PVTOL + "path: {type: waypoints, points: [[0, 0], [1.5, 0.5], [3, 0], [4, 1]], speed: 1.0}\n",
                   "tracking.method=ndeat", "initial.error.x=-0.3", "simulation.duration=2",
                   "simulation.output_dt=0.01")
    assert res.status == "completed", res.message
    X, Y = res.signals.ref
    e = np.hypot(np.asarray(res.signals.q[0]) - X[0], np.asarray(res.signals.q[2]) - Y[0])
    assert e[-1] < 0.05


def test_scalar_flat_is_fast_enough() -> None:
    """A loose guard on the solver's inner loop (measured: about 1 us trig paths, 4 us waypoints)."""
    import timeit

    for name, kw in (("sine", {}), ("waypoints", {"points": MISSION})):
        flat = make(name, **kw).flat
        best = min(timeit.repeat(lambda f=flat: f(2.345, 4, SCALAR), number=2000, repeat=5)) / 2000
        assert best < 50e-6, (name, best)
