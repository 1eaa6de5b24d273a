"""The paper's formation in the log: the same message bytes as before the engine was made generic."""
from __future__ import annotations

import json

import quadform
from tests.support.fingerprint import mcap_digest
from tests.support.paths import DATA, SCENARIOS


def test_iv_a_log_has_the_reference_message_data_on_every_topic(tmp_path):
    """``quadform run scenarios/paper_iv_a.yaml --out X.mcap``: every topic's messages (log time
    and data) hash as they did before the redesign (the metadata records may change)."""
    ref = json.loads((DATA / "reference" / "paper_iv_a.mcap_digest.json").read_text())["topics"]
    path = tmp_path / "iv_a.mcap"
    quadform.run(SCENARIOS / "paper_iv_a.yaml", out=str(path))
    got = mcap_digest(str(path))["topics"]
    assert set(got) == set(ref), f"topics differ: {sorted(set(got) ^ set(ref))}"
    changed = sorted(t for t in ref if got[t] != ref[t])
    assert not changed, f"message data changed on {changed}"
