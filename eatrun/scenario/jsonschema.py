"""The JSON Schema of scenario files (``eatrun schema``), for editors with a YAML language server.

It is generated from the pydantic models of :mod:`eatrun.scenario` (``Scenario.model_json_schema()``)
and adjusted to what a scenario *file* may say, which is less than a resolved scenario holds:

- only ``name`` and ``plant`` (with ``plant.type``) are required; every other section has the
  defaults of the plant named in ``plant.type``;
- ``controller`` and ``path`` may leave out ``type`` (the plant's default type), so their
  discriminated unions are ``anyOf`` (a ``type`` given still selects exactly one member, whose
  ``type`` is a ``const``), with the ``discriminator`` keyword kept for tools that use it;
- names checked against registries (``tracking.method``, ``simulation.solver``) get an ``enum``;
- ``perturbations.custom`` is an object with one optional property per registered perturbation
  type (its settings; ``type`` may be left out, it is the key), nothing else.

The schema cannot say everything the loader checks (NaN/inf, ``lo < hi`` of saturation limits,
cross-section rules, the PVTOL feasibility of a path): ``eatrun validate`` is the final word.
"""

from __future__ import annotations

import copy
import json
import re
from typing import Any

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
_UNIONS = ("plant", "controller", "path")


def _rename_defs(schema: dict[str, Any]) -> dict[str, Any]:
    """``eatrun__paths__SinePath__Config`` -> ``SinePathConfig`` (pydantic's name for the nested
    ``Config`` classes of the paths), in ``$defs`` and in every ``$ref``."""
    renames = {}
    for name in schema.get("$defs", {}):
        m = re.fullmatch(r"(?:[A-Za-z0-9]+__)+([A-Za-z0-9]+)__([A-Za-z0-9]+)", name)
        if m:
            renames[name] = m.group(1) + m.group(2)
    text = json.dumps(schema)
    for old, new in renames.items():
        text = text.replace(f'"#/$defs/{old}"', f'"#/$defs/{new}"').replace(f'"{old}":', f'"{new}":')
    return json.loads(text)


def _variant_names(schema: dict[str, Any], section: str) -> list[tuple[str, str]]:
    """(def name, type const) of each member of a section's discriminated union."""
    prop = schema["properties"][section]
    refs = [m["$ref"] for m in prop.get("oneOf", prop.get("anyOf", []))] or [prop["$ref"]]
    out = []
    for ref in refs:
        name = ref.rsplit("/", 1)[1]
        out.append((name, schema["$defs"][name]["properties"]["type"]["const"]))
    return out


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of an eatrun scenario file.

    Returns
    -------
    dict
        A schema that accepts every valid scenario file (and its ``scenario.resolved.yaml``),
        with the titles and descriptions (units included) of the pydantic fields, and rejects
        unknown keys at every level.
    """
    from eatrun.engine.simulate import SOLVERS
    from eatrun.model.paths import PATHS
    from eatrun.model.tracking import METHODS
    from eatrun.scenario.sections import scenario_model

    schema = _rename_defs(copy.deepcopy(scenario_model().model_json_schema()))
    defs = schema["$defs"]
    for section in _UNIONS:
        prop = schema["properties"][section]
        if "oneOf" in prop:
            prop["anyOf"] = prop.pop("oneOf")
        for def_name, kind in _variant_names(schema, section):
            member = defs[def_name]
            member["title"] = f"{section} type '{kind}'"
            if section == "path" and "description" not in member:
                doc = (PATHS.get(kind).__doc__ or "").strip().split("\n\n")[0]
                member["description"] = " ".join(doc.split())
            if section == "plant":
                member["required"] = sorted({*member.get("required", []), "type"})
        prop.pop("default", None)
        prop["description"] = {
            "plant": "the robot model; type is required",
            "controller": "the trajectory-tracking controller; type defaults to the plant's controller",
            "path": "the reference path; type defaults to the plant's path",
        }[section]
    from eatrun.model.perturbations import PERTURBATIONS

    pert = next(d for d in defs.values() if "custom" in d.get("properties", {}) and "saturation" in d["properties"])
    custom = pert["properties"]["custom"]
    members = {}
    values = custom.get("additionalProperties")
    values = values if isinstance(values, dict) else {}  # (no type registered: any, never valid)
    for ref in [m["$ref"] for m in values.get("oneOf", [])] or ([values["$ref"]] if "$ref" in values else []):
        name = ref.rsplit("/", 1)[1]
        kind = defs[name]["properties"]["type"]["const"]
        defs[name]["title"] = f"perturbation type '{kind}'"
        if "description" not in defs[name] and PERTURBATIONS.doc(kind):
            defs[name]["description"] = PERTURBATIONS.doc(kind)
        members[kind] = {"$ref": ref}
    pert["properties"]["custom"] = {"title": custom.get("title", "Custom"), "description": custom["description"],
                                    "type": "object", "properties": members, "additionalProperties": False}
    defs["TrackingConfig"]["properties"]["method"]["enum"] = list(METHODS.names())
    defs["SimulationConfig"]["properties"]["solver"]["enum"] = list(SOLVERS)
    schema["required"] = ["name", "plant"]
    schema["title"] = "eatrun scenario"
    schema["description"] = ("A scenario file of eatrun (tracking-rate regulation experiments). A file states "
                             "only what it changes; defaults are the paper's values for plant.type. "
                             "Check a file with 'eatrun validate'.")
    return {"$schema": SCHEMA_DIALECT, **schema}


def schema_text() -> str:
    """:func:`scenario_json_schema` as indented JSON text, ending in a newline."""
    return json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"
