"""Scenario files: YAML with positions, pydantic sections, resolution, checks and the loop they build.

- :mod:`~eatrun.scenario.yamlio`: a safe YAML loader that keeps every node's file:line:col;
- :mod:`~eatrun.scenario.sections`: the pydantic models of every section (``extra="forbid"``);
- :mod:`~eatrun.scenario.load`: defaults, overrides, validation and error mapping;
- :mod:`~eatrun.scenario.feasibility`: the PVTOL's nominal inputs along a path;
- :mod:`~eatrun.scenario.build`: scenario -> closed loop, initial state and run;
- :mod:`~eatrun.scenario.jsonschema`: the JSON Schema for editors.
"""

from __future__ import annotations

from typing import Any

from eatrun.scenario.load import (
    LOOP_FREE_SECTIONS,
    LeafTemplate,
    load_scenario,
    load_scenario_text,
    loop_key,
    resolve,
    with_overrides,
)
from eatrun.scenario.sections import (
    GENERIC_DEFAULTS,
    TOP_KEYS,
    InitialConfig,
    InitialError,
    LoadedScenario,
    MetricsConfig,
    OutputsConfig,
    PerturbationsConfig,
    SaturationConfig,
    Scenario,
    SensorNoiseConfig,
    SimulationConfig,
    TrackingConfig,
    WindConfig,
    deep_merge,
    dump_scenario,
    scenario_model,
    scenario_model_for,
)

__all__ = [
    "CONTROLLER_CONFIGS",
    "GENERIC_DEFAULTS",
    "InitialConfig",
    "InitialError",
    "LOOP_FREE_SECTIONS",
    "LeafTemplate",
    "LoadedScenario",
    "MetricsConfig",
    "OutputsConfig",
    "PATH_CONFIGS",
    "PLANT_CONFIGS",
    "PerturbationsConfig",
    "SaturationConfig",
    "Scenario",
    "SensorNoiseConfig",
    "SimulationConfig",
    "TOP_KEYS",
    "TrackingConfig",
    "WindConfig",
    "deep_merge",
    "dump_scenario",
    "load_scenario",
    "load_scenario_text",
    "loop_key",
    "resolve",
    "scenario_model",
    "scenario_model_for",
    "with_overrides",
]


def __getattr__(name: str) -> Any:
    if name in ("CONTROLLER_CONFIGS", "PATH_CONFIGS", "PLANT_CONFIGS"):  # computed on use: they import every component
        from eatrun.scenario import sections

        return getattr(sections, name)
    raise AttributeError(f"module 'eatrun.scenario' has no attribute {name!r}")
