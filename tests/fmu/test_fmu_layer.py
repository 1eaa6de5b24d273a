"""The FMU variant of Section IV-A, now a layer on paper_iv_a.yaml, runs bit for bit as the
copy-paste file it replaced (kept in tests/data/legacy/paper_iv_a_fmu.yaml)."""
from __future__ import annotations

import numpy as np

import quadform
from quadform.fmu.build import build_fmu
from tests.support.paths import DATA, SCENARIOS


def test_fmu_layer_equals_the_old_full_file_bit_for_bit():
    fmu = build_fmu("quadrotor", 2)
    short = ["time.stop=2.0"]
    layered = quadform.run(SCENARIOS / "paper_iv_a_fmu.yaml", short)
    legacy = quadform.run(DATA / "legacy" / "paper_iv_a_fmu.yaml", [*short, f"f*.plant.path={fmu}"])
    assert [s.path for s in layered.signals] == [s.path for s in legacy.signals]
    for s in layered.signals:
        assert np.array_equal(layered[s.path], legacy[s.path], equal_nan=True), s.path
    assert layered.meta["engine"] == "compiled"
