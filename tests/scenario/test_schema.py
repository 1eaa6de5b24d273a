"""The shipped JSON Schema accepts every shipped scenario and rejects malformed structure."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import yaml

from quadform.schema import schema_path

from tests.support.paths import ROOT
SCHEMA = json.loads(schema_path().read_text())
SCENARIOS = [p for p in sorted((ROOT / "scenarios").glob("*.yaml")) if "scenario" not in yaml.safe_load(p.read_text())]


def test_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenarios_validate(path):
    jsonschema.validate(yaml.safe_load(path.read_text()), SCHEMA)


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
