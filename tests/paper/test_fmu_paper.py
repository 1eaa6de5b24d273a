"""Section IV-A with the exported FMU as both followers' plants vs the native plant block."""
from __future__ import annotations

import math

import numpy as np
import pytest

import quadform
from quadform.fmu.build import build_fmus
from tests.support.paths import ROOT

SCEN = ROOT / "scenarios/paper_iv_a.yaml"
SCEN_FMU = ROOT / "scenarios/paper_iv_a_fmu.yaml"
T_STOP, T_SS = 12.0, 8.0  # the saturated climb and turn-in, then 4 s of the paper's steady state
T = [f"time.stop={T_STOP}"]
# fastest leader speed of Section IV-A: |p_0'| = pi sqrt(4 sin^2 + 4 cos^2 + 0.81 sin^2) <= pi sqrt(4.81)
V_LEADER_MAX = math.pi * math.sqrt(4.81)


@pytest.fixture(scope="module")
def native():
    build_fmus(models=["quadrotor"])
    return quadform.run(SCEN, T)


def _diff(a, b, paths, t_from=0.0):
    keep = a.t >= t_from
    return max(np.abs(a[p][keep] - b[p][keep]).max() for p in paths)


PATHS = ["f1.plant.p", "f1.plant.q", "f2.plant.p", "f2.plant.q", "f1.ctrl.tau", "f2.ctrl.F"]
POS = ["f1.plant.p", "f2.plant.p"]


def test_model_exchange_fmu_reproduces_the_native_run(native):
    me = quadform.run(SCEN_FMU, T)
    assert me.meta["engine"] == native.meta["engine"] == "compiled"  # the FMU calls from the generated loop
    # the same RK4 integrates the same arithmetic (the C core follows blocks/plant.py term by
    # term); only the floating-point evaluation order may differ: 1e-9 is a generous bound
    assert _diff(me, native, PATHS) < 1e-9
    for name in ("R1", "R2"):
        a, b = me.summary["followers"][name], native.summary["followers"][name]
        for key in ("rms_e1_ss", "rms_e1", "l_min", "l_max", "rms_tau", "max_tilt_deg", "thrust_saturated_s"):
            assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-12), key
        assert a["safe"] == b["safe"]


def test_co_simulation_fmu_agrees_to_first_order_in_the_step(native):
    """CS holds the plant's inputs over each communication step h: to first order an input delay
    of h/2. In the steady state the followers fly with the leader, so a delay of h/2 shifts
    positions by about |v| h/2 <= V_LEADER_MAX h/2 (3.4 mm at h = 1 ms); we allow twice that
    for the loop's own response. Halving h (engine and communication step together; RK4's own
    change is O(h^4), ~1e-9 m) must halve the difference. In the saturated, guarded transient the
    loop amplifies the delay (0.14 m at h = 1 ms), so no size bound is claimed there."""
    cs = "f*.plant.kind=cs"
    r1 = quadform.run(SCEN_FMU, [*T, cs])
    r2 = quadform.run(SCEN_FMU, [*T, cs, "time.step=0.0005"])
    h = 1e-3
    e1, e2 = _diff(r1, native, POS, T_SS), _diff(r2, native, POS, T_SS)
    assert e1 < 2 * V_LEADER_MAX * h / 2, e1
    assert 1.6 < e1 / e2 < 2.4, (e1, e2)
    assert 1.6 < _diff(r1, native, POS) / _diff(r2, native, POS) < 2.4
    for name in ("R1", "R2"):
        a, b = r1.summary["followers"][name], native.summary["followers"][name]
        # a few mm on a 6 m formation moves the RMS of e1 by well under 5 %
        assert a["rms_e1_ss"] == pytest.approx(b["rms_e1_ss"], rel=0.05)
        assert a["safe"] and b["safe"]
