"""Plant registry: each plant module provides its plant, its controllers and its defaults.

Adding a plant: write ``model/plants/<name>.py`` with a plant class, at least one controller class
(each with a pydantic ``Config`` whose ``type`` literal is its name), ``DEFAULTS`` (the
scenario values that differ from the generic ones) and ``SPEC``, its
:class:`~eatrun.model.base.PlantSpec`, then add one ``PLANTS.register`` line naming
``"eatrun.model.plants.<name>:SPEC"``: the module is imported when a scenario names the plant
(the first ``PLANTS.get``), so a run imports only its own plant. ``initial_error_keys`` names
the ``initial.error`` keys the plant's ``initial_state`` uses; a non-zero value of any other
key is a scenario error.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from eatrun.model.base import PlantSpec
from eatrun.util.registry import Registry

PLANTS: Registry[PlantSpec] = Registry("plant type")
PLANTS.register("integrator", "eatrun.model.plants.integrator:SPEC", "one-state system x' = u (paper Section 1)")
PLANTS.register("pvtol", "eatrun.model.plants.pvtol:SPEC",
                "planar VTOL aircraft, eq. (3), with feedback-linearising controller (4)-(6)")
PLANTS.register("unicycle", "eatrun.model.plants.unicycle:SPEC",
                "kinematic unicycle (Section 2) with the Morin-Samson TT controller (Handbook of Robotics 34.4.2)")
PLANTS.register("quadrotor", "eatrun.model.plants.quadrotor_control:SPEC",
                "quadrotor in 3D with rotor dynamics (RotorPy's Crazyflie, Hummingbird): the paper's flat design "
                "carried to 3D (flat_dynamic) and Lee's geometric SE(3) controller (se3)")


def saturation_limits(scenario: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    """The saturation limits a resolved scenario (a ``scenario.resolved.yaml`` mapping) puts into
    effect, by actuator signal: its ``limits`` with a group name (the quadrotor's ``rotor_speed``)
    given to each of its signals, or, with none given, the plant's own ``default_limits()``
    (the quadrotor preset's rotor speed range); {} when the saturation is off."""
    sat = (scenario.get("perturbations") or {}).get("saturation") or {}
    if not sat.get("enabled"):
        return {}
    plant_section = scenario.get("plant") or {}
    ptype = plant_section.get("type")
    cls = PLANTS.get(ptype).plant if isinstance(ptype, str) and ptype in PLANTS else None
    groups = dict(getattr(cls, "actuator_groups", {}))
    out: dict[str, tuple[float, float]] = {}
    for name, lim in (sat.get("limits") or {}).items():
        for n in groups.get(name, (name,)):
            out[n] = (float(lim[0]), float(lim[1]))
    if not out and cls is not None and callable(getattr(cls, "default_limits", None)):
        try:
            out = dict(cls(cls.Config.model_validate(dict(plant_section))).default_limits())
        except ValueError:
            return {}
    return out


__all__ = ["PLANTS", "PlantSpec", "saturation_limits"]
