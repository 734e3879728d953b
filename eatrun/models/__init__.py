"""Plant registry: each plant module provides its plant, its controllers and its defaults.

Adding a plant: write ``models/<name>.py`` with a plant class, at least one controller class
(each with a pydantic ``Config`` whose ``type`` literal is its name) and ``DEFAULTS`` (the
scenario values that differ from the generic ones), then add one ``PLANTS.register`` line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..registry import Registry
from . import integrator, pvtol


@dataclass(frozen=True)
class PlantSpec:
    plant: type
    controllers: dict[str, type]
    defaults: dict[str, Any]
    section1_methods: dict[str, type] = field(default_factory=dict)


PLANTS: Registry[PlantSpec] = Registry("plant type")
PLANTS.register(
    "integrator",
    PlantSpec(integrator.IntegratorPlant, {"proportional": integrator.ProportionalController},
              integrator.DEFAULTS, integrator.SECTION1_METHODS),
    "one-state system x' = u (paper Section 1)",
)
PLANTS.register(
    "pvtol",
    PlantSpec(pvtol.PVTOLPlant, {"flat_linear": pvtol.FlatLinearController}, pvtol.DEFAULTS),
    "planar VTOL aircraft, eq. (3), with feedback-linearising controller (4)-(6)",
)
