"""Tables, figures and ``report.md`` rebuilt from run folders (no re-simulation).

Works on a compare folder (``OUT/<method>/`` run folders) or on a single run folder. Each run's
time series come from ``timeseries.csv`` or, when that is absent, from ``log.mcap``; metrics
come from ``metrics.json`` (computed once, by :mod:`eatrun.analysis.metrics`, when the run was made).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from eatrun.errors import OutputError
from eatrun.io.output import write_text
from eatrun.io.rundata import load_run_data, read_mapping

# Direction of "better" for the metrics marked in comparison.md (None: no ranking).
BETTER: dict[str, str | None] = {
    "iae": "min", "ise": "min", "max_error": "min", "final_error": "min", "convergence_time": "min",
    "time_to_1pct_V": "min", "V_final": "min", "saturation_time": "min", "abs_final_r_minus_t": "min",
    "min_y": "max",
}
TABLE_COLUMNS = ["status", "convergence_time", "iae", "ise", "max_error", "final_error", "V_initial", "V_final",
                 "time_to_1pct_V", "final_r", "final_r_minus_t", "sigma_min", "sigma_max", "saturation_time",
                 "min_y", "max_T_d", "min_T_d"]


def find_runs(folder: Path) -> dict[str, Path]:
    """Method -> run folder for a compare folder, or {method: folder} for a single run."""
    folder = Path(folder)
    if not folder.is_dir():
        raise OutputError(f"{folder}: not a folder")
    if (folder / "metrics.json").exists():
        scen = read_mapping(folder / "scenario.resolved.yaml")
        method = (scen.get("tracking") or {}).get("method") if isinstance(scen.get("tracking"), dict) else None
        if not isinstance(method, str):
            raise OutputError(f"{folder / 'scenario.resolved.yaml'}: no tracking.method")
        return {method: folder}
    runs = {p.name: p for p in sorted(folder.iterdir()) if p.is_dir() and (p / "metrics.json").exists()}
    if not runs:
        raise OutputError(f"{folder}: no run folders (with metrics.json) inside")
    return runs


def table_rows(metrics: dict[str, dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """Column names and one row per method (peak inputs flattened to ``peak_<input>``)."""
    inputs = sorted({k for m in metrics.values() for k in m.get("peak_inputs", {})})
    cols = [c for c in TABLE_COLUMNS if any(c in m for m in metrics.values())] + [f"peak_{i}" for i in inputs]
    rows = []
    for method, m in metrics.items():
        row = [method]
        for c in cols:
            row.append(m.get("peak_inputs", {}).get(c[5:]) if c.startswith("peak_") else m.get(c))
        rows.append(row)
    return ["method", *cols], rows


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def comparison_markdown(metrics: dict[str, dict[str, Any]]) -> str:
    header, rows = table_rows(metrics)
    # Only completed runs compete for "best": a run that stopped early has short integrals.
    done = [r for r in rows if r[header.index("status")] == "completed"] if "status" in header else rows
    best: dict[int, Any] = {}
    for j, name in enumerate(header):
        key = "abs_final_r_minus_t" if name == "final_r_minus_t" else name
        direction = BETTER.get(key) or ("min" if name.startswith("peak_") else None)
        vals = [(abs(r[j]) if key.startswith("abs_") else r[j]) for r in done if isinstance(r[j], (int, float))
                and not isinstance(r[j], bool) and math.isfinite(r[j])]
        if direction and len(vals) > 1:
            best[j] = min(vals) if direction == "min" else max(vals)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = []
        competes = any(r is d for d in done)
        for j, v in enumerate(r):
            key_v = abs(v) if (header[j] == "final_r_minus_t" and isinstance(v, float)) else v
            cells.append(f"**{_fmt(v)}**" if competes and j in best and key_v == best[j] else _fmt(v))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Bold: best value in the column among the completed runs (smallest error, time, saturation, "
                 "|r - t| or peak input; highest min_y). Times in s, errors in m, IAE in m s, ISE in m^2 s.")
    return "\n".join(lines) + "\n"


def comparison_csv(metrics: dict[str, dict[str, Any]]) -> str:
    header, rows = table_rows(metrics)
    out = [",".join(header)]
    for r in rows:
        out.append(",".join("" if v is None else (repr(v) if isinstance(v, float) else str(v)) for v in r))
    return "\n".join(out) + "\n"


def modelling_choices(scenario: dict[str, Any]) -> list[str]:
    sat = scenario["perturbations"]["saturation"]
    sim = scenario["simulation"]
    return [
        f"initial state mode: `{scenario['initial']['mode']}`; "
        f"initial error {scenario['initial']['error']} (x, y in m, theta in rad)",
        f"saturation: {'on' if sat['enabled'] else 'off'}, limits {sat['limits']}, "
        f"anti-windup {'on' if sat['anti_windup'] else 'off'}",
        f"input scale delta: {scenario['perturbations']['delta']}",
        f"tracking: k_sigma = {scenario['tracking']['k_sigma']}, a_rt = {scenario['tracking']['a_rt']}, "
        f"form `{scenario['tracking']['form']}`",
        f"solver: {sim['solver']}, rtol {sim['rtol']:g}, atol {sim['atol']:g}, output_dt {sim['output_dt']:g} s, "
        f"duration {sim['duration']:g} s",
    ]


def _render_figure(name: str, folder: str, formats: tuple[str, ...]) -> list[str]:
    """Build and save one figure of the runs in ``folder`` (a process-pool task)."""
    from eatrun.report.plots import FIGURES, save_figure

    folder_p = Path(folder)
    data = {m: load_run_data(p) for m, p in find_runs(folder_p).items()}
    return [str(p.relative_to(folder_p)) for p in save_figure(FIGURES[name](data), folder_p / "figures" / name,
                                                                formats)]


def write_report(folder: Path, formats: tuple[str, ...] = ("png", "svg"), figures: bool = True,
                 jobs: int = 1) -> dict[str, Any]:
    """Write comparison.csv/.md, figures/ and report.md into ``folder``; returns the metrics.

    With ``jobs > 1`` the figures are drawn in that many processes (matplotlib is
    single-threaded; a 2x3 comparison figure costs 1-2 s per format here).
    """
    folder = Path(folder)
    runs = find_runs(folder)
    data = {m: load_run_data(p) for m, p in runs.items()}
    metrics = {m: d.metrics for m, d in data.items()}
    write_text(folder / "comparison.csv", comparison_csv(metrics))
    table = comparison_markdown(metrics)
    write_text(folder / "comparison.md", table)
    fig_files: list[str] = []
    if figures:
        from eatrun.report.plots import FIGURES, figure_names, save_figure

        (folder / "figures").mkdir(exist_ok=True)
        names = figure_names(data)
        if jobs > 1 and len(names) > 1:
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=min(jobs, len(names))) as pool:
                for files in pool.map(_render_figure, names, [str(folder)] * len(names),
                                      [formats] * len(names)):
                    fig_files += files
        else:
            for name in names:
                for p in save_figure(FIGURES[name](data), folder / "figures" / name, formats):
                    fig_files.append(str(p.relative_to(folder)))
    scen = next(iter(data.values())).scenario
    lines = [f"# {scen['name']}", "", scen.get("description", ""), "",
             f"Plant `{scen['plant']['type']}`, controller `{scen['controller']['type']}`, "
             f"path `{scen['path']['type']}`; methods: {', '.join(runs)}.", "", "## Metrics", "", table,
             "## Modelling choices in effect", ""]
    lines += [f"- {c}" for c in modelling_choices(scen)]
    lines += ["", "## Figures", ""]
    lines += [f"![{Path(f).stem}]({f})" for f in fig_files if f.endswith(".png")]
    write_text(folder / "report.md", "\n".join(lines) + "\n")
    return metrics
