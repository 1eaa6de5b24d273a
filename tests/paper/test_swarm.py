"""Batched blocks (blocks/swarm.py) and the swarm scenario (scenarios/swarm_pd.yaml).

A batched block with n vehicles must compute, for vehicle j, exactly what the single-vehicle
blocks compute (its kernels call theirs), in both engines.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import quadform
from quadform import Diagram, Simulator, SolverOptions
from quadform.stdblocks import Constant, Sum
from quadform_blocks.disturbance import Disturbance
from quadform_blocks.leader import LeaderIVA
from quadform_blocks.pd import PDPositionController
from quadform_blocks.plant import QuadrotorPlant
from quadform_blocks.saturation import ThrustSaturation
from quadform_blocks.swarm import ring_offsets
from tests.support.paths import ROOT

SWARM = ROOT / "scenarios" / "swarm_pd.yaml"
STEP = 0.1


def single_follower(j: int, n: int) -> Diagram:
    """Vehicle j of the swarm scenario built from the single-vehicle blocks."""
    off = ring_offsets(n, 6.0, -3.0)[j]
    a = 2 * math.pi * j / n
    d = Diagram(f"single{j}")
    for b in (LeaderIVA("leader"), Constant("offset", value=list(off), unit="m"), Sum("ref", signs="++", size=3, unit="m"),
              PDPositionController("ctrl"), ThrustSaturation("sat", F_min=20.0, F_max=100.0),
              QuadrotorPlant("plant", p0=[10.0 * math.cos(a), 10.0 * math.sin(a), 0.0]),
              Disturbance("d", omega=1.0, phase=[0.0 + j * STEP, 0.0 + j * STEP, math.pi / 2 + j * STEP]),
              Disturbance("tau_d", unit="N*m", omega=math.pi, phase=[0.0 + j * STEP, 0.0 + j * STEP, math.pi / 2 + j * STEP])):
        d.add(b)
    for c in ("leader.p -> ref.u1", "offset.y -> ref.u2", "ref.y -> ctrl.p_ref", "plant.p -> ctrl.p", "plant.v -> ctrl.v",
              "plant.q -> ctrl.q", "plant.dq -> ctrl.dq", "ctrl.F -> sat.F", "sat.u -> plant.u", "ctrl.tau -> plant.tau",
              "d.w -> plant.d", "tau_d.w -> plant.tau_d"):
        src, dst = (s.strip() for s in c.split("->"))
        d.connect(src, dst)
    return d


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_batched_vehicle_j_is_the_single_vehicle(engine):
    n, stop = 3, 0.5
    res = quadform.run(SWARM, [f"swarm.n={n}", f"time.stop={stop}", "log.every=0.01", f"solver.engine={engine}"])
    assert res.meta["engine"] == engine
    for j in range(n):
        ref = Simulator(single_follower(j, n).build(), SolverOptions(t_stop=stop, dt=1e-3, log_every=10, engine="python")).run()
        for port in ("p", "v", "q", "dq"):
            np.testing.assert_allclose(res[f"swarm.plant.{port}"][:, 3 * j:3 * j + 3], ref[f"plant.{port}"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(res["swarm.ctrl.F"][:, j], ref["ctrl.F"], rtol=0, atol=1e-12)


def test_swarm_compiled_agrees_with_python():
    out = {e: quadform.run(SWARM, ["swarm.n=10", "time.stop=0.3", f"solver.engine={e}"]) for e in ("compiled", "python")}
    assert out["compiled"].data.shape == out["python"].data.shape
    np.testing.assert_allclose(out["compiled"].data, out["python"].data, rtol=0, atol=1e-9)


def test_swarm_flies_to_its_ring():
    res = quadform.run(SWARM, ["swarm.n=20"])
    assert res.meta["engine"] == "compiled"
    p = res["swarm.p"][-1].reshape(20, 3)
    lead = quadform.run(SWARM, ["swarm.n=1"])["leader.p"][-1]
    target = lead + ring_offsets(20, 6.0, -3.0)
    err = p - target  # a PD loop lags a moving leader by the same amount for every vehicle...
    assert np.abs(err).max() < 10.0
    assert np.abs(err - err.mean(axis=0)).max() < 1.0  # ... so the ring itself is kept


def test_batched_sizes_are_checked():
    with pytest.raises(quadform.ScenarioError, match="offsets"):
        quadform.load_scenario(SWARM, ["swarm.n=2", "swarm.ctrl.offsets=[[0, 0, 0]]"])
