"""The saturation-aware option of the proposed controller (``thrust_governor: scale``, issue 17):
a named option, never the default; with it the thrust demand (24) stays within F_M."""
from __future__ import annotations

import numpy as np

from quadform.scenario import load_scenario, run
from tests.support.paths import ROOT

PAPER = ROOT / "scenarios" / "paper_iv_a.yaml"


def _run(*sets: str):
    return run(load_scenario(PAPER, ["time.stop=1.5", *sets]))


def test_default_is_off_and_saturates():
    r = _run()
    assert r.meta["guards"]["f1.ctrl"].get("thrust_governor") is None  # the paper's runs: no trace of it
    assert np.max(np.asarray(r["f1.ctrl.F"])) > 100.0  # R1's demand exceeds F_M = 100 N in the transient
    assert not np.any(np.asarray(r["f1.ctrl.guard_bits"]).astype(int) & 16)
    assert r.summary["safety"]["R1"]["thrust_high_s"] > 0.1


def test_governor_keeps_the_thrust_demand_within_F_max():
    r = _run("f*.ctrl.thrust_governor=scale")
    assert r.meta["guards"]["f1.ctrl"]["thrust_governor"] == "scale"
    F = np.asarray(r["f1.ctrl.F"])
    assert np.max(F) <= 100.0 + 1e-9
    assert np.any(np.asarray(r["f1.ctrl.guard_bits"]).astype(int) & 16)  # it acted
    assert r.summary["safety"]["R1"]["thrust_high_s"] == 0.0  # never clipped at F_M (the default: > 0, below)


def test_governor_with_the_literal_law():
    r = _run("f*.ctrl.guards=none", "f*.ctrl.thrust_governor=scale", "f*.ctrl.governor_F_max=90")
    assert np.max(np.asarray(r["f2.ctrl.F"])) <= 90.0 + 1e-9
