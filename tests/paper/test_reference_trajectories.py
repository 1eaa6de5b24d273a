"""The shipped scenarios give, bit for bit, the trajectories of the engine before the redesign
(fingerprints in tests/data/reference/, made at commit d305ddc)."""
from __future__ import annotations

import json

import pytest

import quadform
from tests.support.fingerprint import run_fingerprint
from tests.support.paths import DATA, SCENARIOS

REFERENCE = json.loads((DATA / "reference" / "trajectories.json").read_text())


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_shipped_scenario_reproduces_the_reference_bit_for_bit(name):
    got = run_fingerprint(quadform.run(SCENARIOS / f"{name}.yaml"))
    ref = REFERENCE[name]
    assert set(got) == set(ref), f"signals differ: {sorted(set(got) ^ set(ref))}"
    changed = sorted(k for k in ref if got[k] != ref[k])
    assert not changed, f"{name}: {len(changed)} signals differ from the reference, e.g. {changed[:5]}"
