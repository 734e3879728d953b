"""``eatrun schema``: the JSON Schema of scenario files accepts every shipped scenario (and its
resolved form) and rejects unknown keys, as a YAML language server would check them."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from jsonschema import Draft202012Validator
from typer.testing import CliRunner

from eatrun.cli import app
from eatrun.scenario.jsonschema import scenario_json_schema
from eatrun.scenario.load import load_scenario
from eatrun.scenario.yamlio import load_yaml_file

runner = CliRunner()
SCENARIOS = sorted(Path(__file__).parents[2].glob("scenarios/*.yaml"))


@pytest.fixture(scope="module")
def validator() -> Draft202012Validator:
    schema = scenario_json_schema()
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def _errors(validator: Draft202012Validator, data: Any) -> list[str]:
    return [e.message for e in validator.iter_errors(data)]


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_schema_accepts_shipped_scenarios_and_their_resolved_form(validator: Draft202012Validator,
                                                                   path: Path) -> None:
    data, _ = load_yaml_file(path)  # YAML 1.2 values, as a language server reads them
    assert _errors(validator, data) == []
    resolved = yaml.safe_load(load_scenario(path).resolved_yaml())
    assert _errors(validator, resolved) == []


@pytest.mark.parametrize("where", [(), ("tracking",), ("path",), ("plant",), ("initial", "error"),
                                   ("perturbations", "saturation"), ("simulation",)])
def test_schema_rejects_an_unknown_key_at_every_level(validator: Draft202012Validator,
                                                      where: tuple[str, ...]) -> None:
    data, _ = load_yaml_file(Path("scenarios/pvtol_ahead.yaml"))
    bad = copy.deepcopy(data)
    target = bad
    for key in where:
        target = target[key]
    target["not_a_key"] = 1
    assert _errors(validator, bad), f"unknown key under {where} accepted"


def test_schema_rejects_wrong_types_and_values(validator: Draft202012Validator) -> None:
    data, _ = load_yaml_file(Path("scenarios/pvtol_delayed.yaml"))
    for section, key, value in [("simulation", "duration", "7.5"), ("simulation", "duration", -1),
                                ("tracking", "method", "nedat"), ("path", "type", "sinus"),
                                ("perturbations", "saturation", "yes")]:
        bad = copy.deepcopy(data)
        bad[section][key] = value
        assert _errors(validator, bad), (section, key, value)
    no_plant_type = copy.deepcopy(data)
    del no_plant_type["plant"]["type"]
    assert _errors(validator, no_plant_type)


def test_schema_keeps_the_discriminated_unions_titles_and_units() -> None:
    schema = scenario_json_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["required"] == ["name", "plant"]
    for section in ("plant", "controller", "path"):
        prop = schema["properties"][section]
        assert prop["discriminator"]["propertyName"] == "type"
        assert len(prop["anyOf"]) == len(prop["discriminator"]["mapping"]) >= 3
    sim = schema["$defs"]["SimulationConfig"]["properties"]
    assert sim["duration"]["description"] == "simulated time, s" and sim["duration"]["exclusiveMinimum"] == 0
    assert "LSODA" in sim["solver"]["enum"]
    assert {"tt", "ndeat", "sdeat"} <= set(schema["$defs"]["TrackingConfig"]["properties"]["method"]["enum"])
    assert schema["$defs"]["CirclePathConfig"]["title"] == "path type 'circle'"


def test_schema_command_prints_and_writes_atomically(tmp_path: Path) -> None:
    res = runner.invoke(app, ["schema"])
    assert res.exit_code == 0
    assert json.loads(res.stdout) == scenario_json_schema()
    out = tmp_path / "scenario.schema.json"
    res = runner.invoke(app, ["schema", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text()) == scenario_json_schema()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenario.schema.json"]  # no temporary left
    res = runner.invoke(app, ["schema", "--out", str(tmp_path / "missing" / "s.json")])
    assert res.exit_code == 2 and "cannot write" in res.stderr and "Traceback" not in res.output
