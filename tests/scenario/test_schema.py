"""The JSON Schema is generated from quadform.formats: it accepts every shipped scenario (all
layers merged), rejects malformed structure, and carries the loader's enums."""
from __future__ import annotations

import jsonschema
import pytest
import yaml

from quadform import formats
from quadform.formats import scenario_schema
from quadform.layering import format_resolved, load_layers
from quadform.scenario import load_scenario
from quadform.shipped import find_scenario
from tests.support.paths import ROOT

SCHEMA = scenario_schema()
SCENARIOS = [p for p in sorted((ROOT / "scenarios").glob("*.yaml"))
             if "blocks" in (merged := load_layers(p, find_scenario)) and "scenario" not in merged]  # not sweeps, libraries


def test_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


def test_schema_enums_are_the_loaders():
    solver = SCHEMA["properties"]["solver"]["properties"]
    assert solver["method"]["enum"] == list(formats.METHODS)
    assert solver["ivp_method"]["enum"] == list(formats.IVP_METHODS)
    assert solver["engine"]["enum"] == list(formats.ENGINES)
    assert set(SCHEMA["properties"]["time"]["properties"]) == set(formats.TIME.names())


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenarios_validate_once_resolved(path):
    resolved = yaml.safe_load(format_resolved(load_scenario(path).doc, with_origins=False))
    jsonschema.validate(resolved, SCHEMA)


@pytest.mark.parametrize("doc", [
    {"blocks": {"a": {"type": "constant"}}},                                  # no time
    {"time": {"stop": 1, "step": 0.1}, "blocks": {"a": {"params": {}}}},       # no type
    {"time": {"stop": 1, "step": 0.1}, "blocks": {"a": {"type": "constant"}}, "blokcs": {}},
    {"time": {"stop": 1, "step": 0.1}, "blocks": {"a b": {"type": "constant"}}},
    {"time": {"stop": 1, "step": 0.1}, "blocks": {"a": {"type": "constant"}}, "solver": {"method": "euler"}},
    {"time": {"stop": 1, "step": 0.1}, "blocks": {"a": {"type": "constant"}}, "connections": [["a.y"]]},
])
def test_schema_rejects_malformed_structure(doc):
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, SCHEMA)


def test_the_loader_rejects_what_the_schema_rejects():
    from quadform.errors import ScenarioError

    with pytest.raises(ScenarioError, match="solver.method: expected 'rk4' or 'solve_ivp'"):
        load_scenario({"time": {"stop": 1, "step": 0.1}, "blocks": {"a": {"type": "constant", "params": {"value": 1.0}}},
                       "solver": {"method": "euler"}})
