"""Shared test helpers: build short scenarios from text."""

from __future__ import annotations

from eatrun.engine.simulate import SimulationResult
from eatrun.scenario.build import run
from eatrun.scenario.load import load_scenario_text
from eatrun.scenario.sections import LoadedScenario

PVTOL = "name: t\nplant: {type: pvtol}\n"
INTEGRATOR = "name: t\nplant: {type: integrator}\n"


def scenario(text: str, *overrides: str) -> LoadedScenario:
    return load_scenario_text(text, "<test>", list(overrides))


def simulate(text: str, *overrides: str) -> SimulationResult:
    return run(scenario(text, *overrides).scenario)
