"""eatrun: experiment runner for tracking-rate regulation (error adaptive tracking).

Reproduces and extends Diaz-del-Rio et al., "Improving Tracking of Trajectories through
Tracking Rate Regulation: Application to UAVs", Sensors 2022, 22, 9795.

The Python API (:mod:`eatrun.api`) is available from the package itself::

    import eatrun
    run = eatrun.simulate(eatrun.load_scenario("scenarios/pvtol_delayed.yaml"))

Its names are imported on first use (PEP 562), so ``import eatrun`` and the CLI's start-up
stay light: this is the one import from the package root up to the top layer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = ["load_scenario", "simulate", "compare", "sweep", "read_run", "Run", "LoadedScenario", "Scenario",
           "EatrunError", "ScenarioError", "OutputError", "__version__"]

if TYPE_CHECKING:
    from eatrun.api import (
        EatrunError,
        LoadedScenario,
        OutputError,
        Run,
        Scenario,
        ScenarioError,
        compare,
        load_scenario,
        read_run,
        simulate,
        sweep,
    )


def __getattr__(name: str) -> Any:
    if name in __all__:
        from eatrun import api

        return getattr(api, name)
    raise AttributeError(f"module 'eatrun' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
