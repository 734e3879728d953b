"""``eatrun foxglove-layout``: a Foxglove layout for eatrun's logs, as JSON that Foxglove imports
as it is (Layouts > Import from file).

The format is the one Foxglove exports: ``configById`` (panel id ``Type!name`` -> the panel's
configuration), ``layout`` (the mosaic tree: a panel id, or {direction, first, second,
splitPercentage}), ``globalVariables``, ``userNodes`` and ``playbackConfig``, as in Foxglove's
own layout files (the default layout of foxglove/studio, the layouts of the foxglove-sdk
examples). Panel configurations use only keys of those panels (3D: ``cameraState`` {distance,
perspective, phi, thetaOffset, targetOffset, target, targetOrientation, fovy, near, far},
``followTf``, ``followMode``, ``scene``, ``transforms``, ``topics`` {topic: {visible}},
``layers``; Plot: ``paths`` [{value, enabled, timestampMethod, label, color}], ``showLegend``,
``legendDisplay``, ``xAxisVal``, ``isSynced``; any panel: ``foxglovePanelTitle``).

The layout: on the left a 3D panel following the frame ``vehicle`` (``/tf``) in position, its
camera on -Y looking along +Y with Z up (phi 90 deg, thetaOffset 0), so x is to the right and y
up as in the paper's figures (see :mod:`eatrun.io.mcap.foxglove` for the mapping), showing
``/scene`` and ``/scene/path`` over a 1 m grid in the plane of motion; on the right one Plot
panel each for the position errors, sigma, r - t and every actuator signal (demanded, applied,
and its saturation limits from ``/limits``, dashed red). For a plant in 3D (one that gives its
``world_pose``) the camera looks obliquely down at a grid in the x-y plane instead.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from eatrun.errors import OutputError
from eatrun.io.mcap.foxglove import (
    LIMITS_TOPIC,
    PATH_TOPIC,
    SCENE_TOPIC,
    VEHICLE_FRAME,
    WORLD_FRAME,
    is_3d,
    saturation_limits,
)

PANEL_3D = "3D!eatrun"
LIMIT_COLOR = "#d62728"
_COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e")
_UNITS = {"pvtol": {"u1": "N/s", "T_d": "N", "u2": "rad"}, "integrator": {"u": "m/s"},
          "unicycle": {"u1": "m/s", "u2": "rad/s"}}


def _series(value: str, label: str, color: str) -> dict[str, Any]:
    return {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label, "color": color}


def _plot(title: str, series: list[dict[str, Any]]) -> dict[str, Any]:
    return {"foxglovePanelTitle": title, "paths": series, "showLegend": True, "legendDisplay": "floating",
            "showXAxisLabels": True, "showYAxisLabels": True, "xAxisVal": "timestamp", "isSynced": True}


def _three_d(spatial: bool = False) -> dict[str, Any]:
    """The 3D panel: for a planar plant the camera on -Y looking along +Y (x right, y up), the grid
    in the world's x-z plane; for a plant in 3D (its own ``world_pose``) an oblique view from
    60 deg above the horizon and 45 deg round from +X, the grid in the x-y plane (Z up)."""
    return {
        "foxglovePanelTitle": "flight (3D, Z up)" if spatial else "flight (x right, y up)",
        "cameraState": {"distance": 12.0 if spatial else 9.0, "perspective": True, "phi": 60.0 if spatial else 90.0,
                        "thetaOffset": 45.0 if spatial else 0.0,
                        "targetOffset": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.05, "far": 500.0},
        "followTf": VEHICLE_FRAME,
        "followMode": "follow-position",
        "scene": {},
        "transforms": {},
        "topics": {SCENE_TOPIC: {"visible": True}, PATH_TOPIC: {"visible": True}},
        "layers": {"grid": {"layerId": "foxglove.Grid", "instanceId": "grid", "visible": True, "label": "Grid",
                            "frameId": WORLD_FRAME, "size": 20, "divisions": 20, "lineWidth": 1,
                            "color": "#a0a0a4ff", "position": [0.0, 0.0, 0.0],
                            "rotation": [0.0, 0.0, 0.0] if spatial else [90.0, 0.0, 0.0]}},
    }


def _column(ids: list[str]) -> Any:
    """A balanced column of the panels ``ids`` (top to bottom), each of equal height."""
    if len(ids) == 1:
        return ids[0]
    mid = len(ids) // 2
    return {"direction": "column", "first": _column(ids[:mid]), "second": _column(ids[mid:]),
            "splitPercentage": round(100.0 * mid / len(ids), 3)}


def layout(plant: Any, plant_type: str, limits: dict[str, tuple[float, float]]) -> dict[str, Any]:
    """The layout for runs of a plant.

    Parameters
    ----------
    plant
        The plant (its ``position_names``, ``input_names``, ``actuator_names``, ``state_names``).
    plant_type
        Its registry name (units in the plot titles).
    limits
        Saturated actuator signal -> (lo, hi): those signals' plots also show ``/limits``.
    """
    units = _UNITS.get(plant_type, {})
    plots: dict[str, dict[str, Any]] = {
        "Plot!errors": _plot("position error (m)", [
            _series(f"/error.e_{p}", f"e_{p}", _COLORS[i % len(_COLORS)]) for i, p in enumerate(plant.position_names)]),
        "Plot!sigma": _plot("sigma = dr/dt", [_series("/tracking.sigma", "sigma", _COLORS[0])]),
        "Plot!r_minus_t": _plot("r - t (s)", [_series("/tracking.r_minus_t", "r - t", _COLORS[0])]),
    }
    for a in plant.actuator_names:
        source = "/input" if a in plant.input_names else "/state" if a in plant.state_names else None
        series = [] if source is None else [_series(f"{source}.{a}", f"{a} demanded", _COLORS[0])]
        series.append(_series(f"/input.{a}_applied", f"{a} applied", _COLORS[1]))
        if a in limits:
            series += [_series(f"{LIMITS_TOPIC}.{a}_lo", f"{a} lower limit", LIMIT_COLOR),
                       _series(f"{LIMITS_TOPIC}.{a}_hi", f"{a} upper limit", LIMIT_COLOR)]
        unit = f" ({units[a]})" if a in units else ""
        plots[f"Plot!{a}"] = _plot(f"{a}{unit}" + (" with its saturation limits" if a in limits else ""), series)
    return {
        "configById": {PANEL_3D: _three_d(is_3d(plant)), **plots},
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {"direction": "row", "first": PANEL_3D, "second": _column(list(plots)), "splitPercentage": 50.0},
    }


def _scenario_of(run: Path) -> Any:
    """The loaded resolved scenario of a run folder or a log.mcap."""
    from eatrun.io.mcap.reader import is_mcap_file, mcap_scenario_text
    from eatrun.scenario.load import load_scenario_text
    from eatrun.scenario.yamlio import read_scenario_text

    run = Path(run)
    if run.is_dir():
        resolved = run / "scenario.resolved.yaml"
        if resolved.is_file():
            return load_scenario_text(read_scenario_text(resolved), file=str(resolved))
        if (run / "log.mcap").is_file():
            run = run / "log.mcap"
        else:
            raise OutputError(f"{run}: neither scenario.resolved.yaml nor log.mcap; give a run folder or a log.mcap")
    if not run.exists():
        raise OutputError(f"{run}: no such run folder or log.mcap")
    if not is_mcap_file(run):
        raise OutputError(f"{run}: not a run folder or an MCAP log")
    return load_scenario_text(mcap_scenario_text(run), file=f"{run} (attachment scenario.resolved.yaml)")


def layout_for(run: Path | None = None, plant_type: str = "pvtol") -> dict[str, Any]:
    """The layout for a run (folder or ``log.mcap``: its plant and saturated signals), or, without
    one, for plant ``plant_type`` with its default saturation limits.

    Raises
    ------
    OutputError
        ``run`` is not a run folder or an eatrun log.
    ScenarioError
        Its scenario, or ``plant_type``, is not valid.
    """
    from eatrun.model.plants import PLANTS
    from eatrun.scenario.load import load_scenario_text

    if run is not None:
        loaded = _scenario_of(run)
    else:
        loaded = load_scenario_text(f"name: foxglove-layout\nplant: {{type: {json.dumps(plant_type)}}}\n",
                                    file="<--plant>")
    s = loaded.scenario
    plant = PLANTS.get(s.plant.type).plant(s.plant)
    return layout(plant, s.plant.type, saturation_limits(s))


def layout_text(run: Path | None = None, plant_type: str = "pvtol") -> str:
    """:func:`layout_for` as indented JSON text with a final newline."""
    return json.dumps(layout_for(run, plant_type), indent=2) + "\n"
