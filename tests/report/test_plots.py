"""Tests of eatrun.report.plots on small synthetic run data (no simulation)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from eatrun.io.output import write_csv, write_json
from eatrun.report.plots import (
    CAPTION_GID,
    LINEAR_FACTOR,
    RunData,
    fig_inputs,
    fig_integrator_comparison,
    fig_pvtol_comparison,
    fig_tradeoff,
    fig_xy_sigma,
    figures_for,
    load_run_data,
    load_runs,
    method_styles,
    saturated_spans,
    save_figure,
    symlog_threshold,
)

METHODS = ("tt", "ndeat", "sdeat")
EXPECTED_LS = {"NDEAT": "-", "SDEAT": "--", "TT": "-."}
VIEWS = {"tt": (0.62, 1.85, 0.0), "ndeat": (0.001, 5.3, 0.32), "sdeat": (0.002, 2.7, 0.31)}
"""Synthetic (path_iae, schedule_iae, max_abs_r_minus_t) per method."""


def _scenario(plant: str, method: str, path: str = "sine") -> dict:
    sc = {"name": f"synthetic_{plant}", "plant": {"type": plant}, "path": {"type": path},
          "tracking": {"method": method}, "initial": {"error": {"x": -1.5, "y": 0.0}}}
    if plant == "pvtol":
        sc["perturbations"] = {"saturation": {"enabled": True, "limits": {"T_d": [0.0, 16.0], "u2": [-1.0, 1.0]}}}
    return sc


def _pvtol_run(k: int, method: str, path: str = "sine", n: int = 201) -> RunData:
    t = np.linspace(0.0, 2.0, n)
    lag = 0.1 * k * (1 - np.exp(-t))
    r = t if method == "tt" else t - lag
    sigma = np.gradient(r, t)
    if path == "circle":
        x_des, y_des = 1.5 * np.cos(np.pi + r), 1.5 * np.sin(np.pi + r)
    else:
        x_des, y_des = 2.9 * np.sin(1.26 * r), np.zeros(n)
    e_x = -1.5 * np.exp(-(1 + k) * t)
    e_y = -0.2 * np.sin(3 * t) * np.exp(-t)
    x, y = x_des + e_x, y_des + e_y
    u1 = 5 * np.sin(4 * t) + (300.0 * np.exp(-40 * t) if method == "tt" else 0.0)
    u2 = 0.3 * np.cos(2 * t)
    T_d = 10.7 + (40 * np.exp(-((t - 0.5) ** 2) / 0.02) if method == "tt" else 2 * np.sin(3 * t))
    V = 1000 * np.exp(-(2 + k) * 4 * t)
    V[-1] = 0.0  # a zero must not break the log axis
    cols = {"t": t, "r": r, "sigma": sigma, "V": V, "x": x, "x_dot": np.gradient(x, t), "y": y,
            "y_dot": np.gradient(y, t), "theta": 0 * t, "theta_dot": 0 * t, "T": np.clip(T_d, 0, 16), "T_d": T_d,
            "u1": u1, "u2": u2, "u1_applied": u1, "u2_applied": np.clip(u2, -1, 1),
            "T_d_applied": np.clip(T_d, 0, 16), "x_des": x_des, "y_des": y_des, "e_x": e_x, "e_y": e_y}
    p_iae, s_iae, rmt = VIEWS.get(method, (0.5, 1.0, 0.1))
    metrics = {"status": "completed", "settled": True, "path_iae": p_iae, "schedule_iae": s_iae,
               "max_abs_r_minus_t": rmt}
    return RunData(columns=cols, metrics=metrics, scenario=_scenario("pvtol", method, path))


def _integrator_run(k: int, method: str, n: int = 101) -> RunData:
    t = np.linspace(0.0, 10.0, n)
    e = -1.5 * np.exp(-(0.5 + 0.5 * k) * t)
    sigma = np.ones(n) if method == "tt" else 1 + 0.5 * e
    r = t if method == "tt" else t + np.concatenate([[0.0], np.cumsum(0.5 * (sigma[1:] + sigma[:-1]) - 1) * 0.1])
    cols = {"t": t, "r": r, "sigma": sigma, "V": e * e / 2, "x": r + e, "u": 1 - 0.5 * e, "u_applied": 1 - 0.5 * e,
            "x_des": r, "e_x": e}
    return RunData(columns=cols, metrics={"status": "completed"}, scenario=_scenario("integrator", method))


@pytest.fixture
def pvtol_runs() -> dict[str, RunData]:
    return {m: _pvtol_run(k, m) for k, m in enumerate(METHODS)}


@pytest.fixture
def circle_runs() -> dict[str, RunData]:
    return {m: _pvtol_run(k, m, path="circle") for k, m in enumerate(METHODS)}


@pytest.fixture
def integrator_runs() -> dict[str, RunData]:
    return {m: _integrator_run(k, m) for k, m in enumerate(METHODS)}


def _check_method_lines(ax) -> None:
    styles = {ln.get_label(): ln.get_linestyle() for ln in ax.get_lines()}
    for label, ls in EXPECTED_LS.items():
        assert styles.get(label) == ls, (ax.get_title(), label, styles)


def _caption(fig) -> str:
    return " ".join(txt.get_text() for txt in fig.texts if txt.get_gid() == CAPTION_GID)


def _check_saved(fig, tmp_path: Path, name: str) -> None:
    paths = save_figure(fig, tmp_path / name)
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in paths[1].read_bytes()[:2000]
    assert not list(tmp_path.glob(".*.part")), "temporary files left behind"


def test_styles_fixed_and_deterministic() -> None:
    s = method_styles(["tt", "zeta", "sdeat", "alpha", "ndeat"])
    assert list(s) == ["ndeat", "sdeat", "tt", "alpha", "zeta"]
    assert method_styles(["pf", "tt"])["pf"].label == "PF"  # the paper's names in every legend
    assert {v.label: v.linestyle for k, v in s.items() if k in METHODS} == EXPECTED_LS
    assert s == method_styles(["alpha", "ndeat", "zeta", "tt", "sdeat"])
    extra = [s["alpha"], s["zeta"]]
    assert len({(v.color, str(v.linestyle)) for v in s.values()}) == 5
    assert all(v.color not in {s[m].color for m in METHODS} for v in extra)


def test_pvtol_comparison(pvtol_runs, tmp_path) -> None:
    fig = fig_pvtol_comparison(pvtol_runs)
    axes = fig.get_axes()
    assert len(axes) == 6
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in axes]
    assert labels[0] == ("X [m]", "Y [m]")
    assert labels[1] == ("X [m]", "X-dot [m/s]")
    assert labels[2] == ("t [s]", "T_d [N]")
    assert labels[3] == ("t [s]", "V = e_z^T P e_z [m^2]")
    assert labels[4][1].startswith("sigma") and labels[5][1].startswith("||e||")
    assert all("[" in x and "[" in y for x, y in labels)
    assert axes[3].get_yscale() == "log"
    for ax in axes:
        _check_method_lines(ax)
    assert "desired path" in [ln.get_label() for ln in axes[0].get_lines()]
    assert axes[0].get_legend() is not None and axes[2].get_legend() is not None
    lo, hi = axes[2].get_ylim()
    assert lo < 0.0 and hi > pvtol_runs["tt"].columns["T_d"].max()  # both limits and the TT peak in view
    # only the saturated regions are shaded: above 16 N and below 0 N, never the band between
    spans = saturated_spans(axes[2])
    assert len(spans) == 2 and spans[0][1] == 0.0 and spans[1][0] == 16.0
    assert spans[0][0] == pytest.approx(lo) and spans[1][1] == pytest.approx(hi)
    assert axes[0].get_aspect() == 1.0  # Y vs X at equal scales
    title = fig._suptitle.get_text()
    assert "synthetic_pvtol" in title and "-1.5 m" in title and "saturation T_d [0, 16], u2 [-1, 1]" in title
    _check_saved(fig, tmp_path, "pvtol")


def test_failed_run_marked_where_it_stopped(pvtol_runs) -> None:
    """A run that did not complete ends in an X marker at its last sample, on every panel,
    labelled with its status and time; completed runs get none."""
    tt = pvtol_runs["tt"]
    keep = tt.columns["t"] <= 1.2
    pvtol_runs["tt"] = RunData({k: v[keep] for k, v in tt.columns.items()},
                               {**tt.metrics, "status": "diverged", "t_event": 1.2}, tt.scenario)
    axes = fig_pvtol_comparison(pvtol_runs).get_axes()
    for ax in axes:
        marks = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
        assert [m.get_label() for m in marks] == ["TT diverged at t = 1.2 s"], ax.get_title()
    x, y = pvtol_runs["tt"].columns["x"][-1], pvtol_runs["tt"].columns["y"][-1]
    m = next(ln for ln in axes[0].get_lines() if ln.get_marker() == "X")
    assert (m.get_xdata()[0], m.get_ydata()[0]) == (x, y)


def test_titles_name_the_perturbations(pvtol_runs) -> None:
    for run in pvtol_runs.values():
        run.scenario["perturbations"].update(
            delta=0.1, actuator_lag={"u2": 0.05}, delay={"u1": 0.01}, parameter_mismatch={"m": 0.1},
            wind={"force": [0.5, 0.0], "gust_amplitude": [0.0, 0.0], "random_std": [0.0, 0.0]},
            sensor_noise={"std": {"x": 0.001}, "sample_time": 0.001})
    title = fig_pvtol_comparison(pvtol_runs)._suptitle.get_text()
    assert title.splitlines()[1] == ("delta +0.1; saturation T_d [0, 16], u2 [-1, 1]; actuator lag u2 0.05 s; "
                                     "delay u1 0.01 s; parameter mismatch m +10 %; wind force [0.5, 0] N; "
                                     "sensor noise std x 0.001 (state units), every 0.001 s")
    for run in pvtol_runs.values():
        run.scenario["perturbations"] = {"saturation": {"enabled": False}}
    assert fig_inputs(pvtol_runs)._suptitle.get_text().splitlines()[1] == "no perturbation"


def test_t_d_limits_default_and_from_scenario(pvtol_runs) -> None:
    for run in pvtol_runs.values():
        run.scenario["perturbations"]["saturation"]["limits"]["T_d"] = [2.0, 12.0]
    ax = fig_pvtol_comparison(pvtol_runs).get_axes()[2]
    assert any(ln.get_label() == "limits [2, 12] N" for ln in ax.get_lines())
    for run in pvtol_runs.values():
        del run.scenario["perturbations"]
    ax = fig_pvtol_comparison(pvtol_runs).get_axes()[2]
    assert any(ln.get_label() == "limits [0, 16] N" for ln in ax.get_lines())


def test_integrator_comparison(integrator_runs, tmp_path) -> None:
    fig = fig_integrator_comparison(integrator_runs)
    axes = fig.get_axes()
    assert len(axes) == 2
    assert (axes[0].get_xlabel(), axes[0].get_ylabel()) == ("r [s]", "e = x - x_des(r) [m]")
    assert (axes[1].get_xlabel(), axes[1].get_ylabel()) == ("t [s]", "r-dot = sigma [-]")
    for ax in axes:
        _check_method_lines(ax)
        assert ax.get_legend() is not None
    tt = next(ln for ln in axes[0].get_lines() if ln.get_label() == "TT")
    np.testing.assert_array_equal(tt.get_xdata(), integrator_runs["tt"].columns["t"])
    _check_saved(fig, tmp_path, "integrator")


def test_symlog_threshold_rule(pvtol_runs) -> None:
    """Linear within LINEAR_FACTOR x the smallest positive median |u| of the runs; a linear axis
    when nothing goes beyond that."""
    meds = [np.median(np.abs(r.columns["u1"])) for r in pvtol_runs.values()]
    assert symlog_threshold(pvtol_runs, "u1") == pytest.approx(LINEAR_FACTOR * min(meds))
    # T_d: TT's 50.7 N peak stays within 5 x the 10.7 N median: a linear axis shows it all
    assert max(r.columns["T_d"].max() for r in pvtol_runs.values()) < LINEAR_FACTOR * 10.7
    assert symlog_threshold(pvtol_runs, "T_d") is None
    calm = {m: r for m, r in pvtol_runs.items() if m != "tt"}
    assert symlog_threshold(calm, "u1") is None  # NDEAT, SDEAT: no transient beyond 5 x the median


def test_inputs_show_the_whole_run_with_applied_and_limits(pvtol_runs, tmp_path) -> None:
    """Nothing hidden: every line starts at t = 0; the TT transient is on a symmetric-log axis;
    each row also has the applied signal (thin) and, where saturated, its limits."""
    fig = fig_inputs(pvtol_runs)
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == ["u1 [N/s]", "u2 [-]", "T_d [N]"]
    assert all(ax.get_xlabel() == "t [s]" for ax in axes)
    for ax in axes:
        _check_method_lines(ax)
        assert min(min(ln.get_xdata()) for ln in ax.get_lines() if len(ln.get_xdata()) > 2) == 0.0
    assert axes[0].get_yscale() == "symlog"
    assert axes[0].get_yaxis().get_transform().linthresh == pytest.approx(symlog_threshold(pvtol_runs, "u1"))
    thin = [ln for ln in axes[1].get_lines() if ln.get_label() == "_nolegend_" and ln.get_linewidth() < 1.0]
    np.testing.assert_array_equal(thin[-1].get_ydata(), pvtol_runs["tt"].columns["u2_applied"])
    limits = sorted(ln.get_ydata()[0] for ln in axes[1].get_lines() if ln.get_linestyle() == "--"
                    and ln.get_color() == "0.25" and len(ln.get_ydata()))
    assert limits == [-1.0, 1.0]
    assert "limits [0, 16] N" in [t.get_text() for t in axes[2].get_legend().get_texts()]
    caption = _caption(fig)
    assert caption.startswith("Whole run shown.") and "not shown" not in caption
    assert "u1: symmetric-log axis, linear within +-" in caption and "peak |u1| NDEAT" in caption
    _check_saved(fig, tmp_path, "inputs")


def test_inputs_of_the_integrator(integrator_runs) -> None:
    fig = fig_inputs(integrator_runs)
    assert [ax.get_ylabel() for ax in fig.get_axes()] == ["u [m/s]"]


def test_tradeoff_points(pvtol_runs, tmp_path) -> None:
    """One point per method at (schedule_iae, path_iae) and (max |r - t|, path_iae), with the
    path = schedule diagonal on the first panel; hollow when not settled, X when not completed."""
    pvtol_runs["sdeat"].metrics["settled"] = False
    pvtol_runs["tt"].metrics.update(status="diverged", t_event=1.25)
    fig = fig_tradeoff(pvtol_runs)
    a, b = fig.get_axes()
    for ax, j in ((a, 1), (b, 2)):
        pts = {ln.get_label().split()[0]: (ln.get_xdata()[0], ln.get_ydata()[0]) for ln in ax.get_lines()
               if ln.get_marker() in ("o", "X")}
        assert pts == {m.upper(): (v[j], v[0]) for m, v in VIEWS.items()}
    labels = [ln.get_label() for ln in a.get_lines()]
    assert "path error = schedule error" in labels
    assert "TT (diverged at t = 1.25 s)" in labels and "SDEAT (not settled)" in labels
    sd = next(ln for ln in a.get_lines() if ln.get_label().startswith("SDEAT"))
    assert sd.get_markerfacecolor() == "white"
    assert a.get_xlabel().startswith("schedule error IAE") and b.get_xlabel() == "max |r - t| [s]"
    _check_saved(fig, tmp_path, "tradeoff")


def test_xy_sigma(circle_runs, tmp_path) -> None:
    fig = fig_xy_sigma(circle_runs)
    axes = fig.get_axes()
    assert len(axes) == 2
    assert (axes[0].get_xlabel(), axes[0].get_ylabel()) == ("X [m]", "Y [m]")
    assert axes[1].get_ylabel().startswith("sigma")
    assert axes[0].get_aspect() == 1.0
    for ax in axes:
        _check_method_lines(ax)
    # the desired path comes from the run whose r spans most (TT): the whole circle arc
    desired = next(ln for ln in axes[0].get_lines() if ln.get_label() == "desired path")
    np.testing.assert_array_equal(desired.get_xdata(), circle_runs["tt"].columns["x_des"])
    _check_saved(fig, tmp_path, "xy")


def test_figures_for(pvtol_runs, circle_runs, integrator_runs) -> None:
    assert list(figures_for(pvtol_runs)) == ["pvtol_comparison", "inputs", "tradeoff"]
    assert list(figures_for(circle_runs)) == ["pvtol_comparison", "inputs", "xy_sigma", "tradeoff"]
    assert list(figures_for(integrator_runs)) == ["integrator_comparison", "tradeoff"]
    with pytest.raises(ValueError, match="different plant types"):
        figures_for({"tt": pvtol_runs["tt"], "ndeat": integrator_runs["ndeat"]})
    with pytest.raises(ValueError):
        figures_for({})


def test_unknown_method_gets_own_style(pvtol_runs) -> None:
    runs = {**pvtol_runs, "custom": _pvtol_run(3, "custom")}
    ax = fig_pvtol_comparison(runs).get_axes()[4]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert lines["custom"].get_linestyle() not in EXPECTED_LS.values()
    assert lines["custom"].get_color() not in {lines[m].get_color() for m in EXPECTED_LS}


def test_save_is_deterministic(pvtol_runs, integrator_runs, tmp_path) -> None:
    # two separately built figures from the same data give byte-identical files
    a = save_figure(fig_pvtol_comparison(pvtol_runs), tmp_path / "a" / "fig", formats=("svg",))
    b = save_figure(fig_pvtol_comparison(pvtol_runs), tmp_path / "b" / "fig", formats=("svg",))
    assert a[0].read_bytes() == b[0].read_bytes()
    assert "<dc:date>" not in a[0].read_text()
    fig = fig_integrator_comparison(integrator_runs)
    first = [p.read_bytes() for p in save_figure(fig, tmp_path / "c" / "fig", formats=("png", "svg", "pdf"))]
    second = save_figure(fig, tmp_path / "c" / "fig", formats=("png", "svg", "pdf"))  # overwrite in place
    for p, data in zip(second, first):
        assert p.read_bytes() == data, p.suffix
    assert second[2].read_bytes()[:5] == b"%PDF-"
    with pytest.raises(ValueError, match="unsupported figure format"):
        save_figure(fig, tmp_path / "x", formats=("bmp",))


def test_load_run_data_round_trip(tmp_path) -> None:
    src = _pvtol_run(1, "ndeat")
    d = tmp_path / "run"
    d.mkdir()
    write_csv(d / "timeseries.csv", src.columns)
    write_json(d / "metrics.json", {"status": "completed", "iae": 1.0})
    (d / "scenario.resolved.yaml").write_text(yaml.safe_dump(src.scenario), encoding="utf-8")
    run = load_run_data(d)
    assert list(run.columns) == list(src.columns)
    for k in src.columns:
        np.testing.assert_array_equal(run.columns[k], src.columns[k])
    assert run.metrics["iae"] == 1.0 and run.plant_type == "pvtol" and run.name == "synthetic_pvtol"
    assert list(load_runs([d])) == ["ndeat"]
    with pytest.raises(ValueError, match="second run"):
        load_runs([d, d])
    with pytest.raises(KeyError, match="no column 'nope'"):
        run.col("nope")


def test_no_pyplot_import() -> None:
    code = "import sys, eatrun.report.plots; assert 'matplotlib.pyplot' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
