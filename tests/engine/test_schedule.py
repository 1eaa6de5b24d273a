"""The schedule of the generated loop's calls (quadform/schedule.py): a new number of blocks of
known types is a new schedule, not a new loop to compile, and the bits do not change."""
from __future__ import annotations

import numpy as np
import pytest

import quadform
from quadform.compiled import Plan, generated_source
from quadform.schedule import COLUMNS, Call, Schedule
from tests.support.paths import ROOT

#: Section IV-A with a third follower, layered on the shipped scenario
THREE = ROOT / "tests" / "data" / "three_followers.yaml"


def test_a_third_follower_is_rows_of_the_schedule_not_source():
    two = quadform.load_scenario("paper_iv_a").simulator([])
    three = quadform.load_scenario(THREE).simulator([])
    assert generated_source(two) == generated_source(three)
    p2, p3 = Plan(two), Plan(three)
    # outputs: the leader, then six blocks per follower; the events: sensor and controller of
    # each; the derivatives: each plant (the controller's dx comes with its outputs)
    assert [b - a for a, b in p2.schedule.runs] == [13, 4, 2]
    assert [b - a for a, b in p3.schedule.runs] == [19, 6, 3]
    assert p3.schedule.paths[:7] == ["leader", "f1.plant", "f1.sensor", "f1.ctrl", "f1.sat", "f1.d", "f1.tau_d"]
    assert p3.schedule.paths[-3:] == ["f1.plant", "f2.plant", "f3.plant"]
    SC, SR = p3.schedule.arrays()
    assert SR.tolist() == [[0, 19], [19, 25], [25, 28]]
    # the sources (no inputs, no state: the leader, the disturbances) are skipped in RK4's third
    # stage, as in the Python integrator; each row's slot is its block's
    slots = {s.path: s.index for s in p3.slots}
    sources = [p == "leader" or p.endswith((".d", ".tau_d")) for p in p3.schedule.paths[:19]]
    assert SC[:19, COLUMNS.index("skip")].tolist() == [int(b) for b in sources] and sum(sources) == 7
    assert [SC[j, COLUMNS.index("slot")] for j in range(28)] == [slots[p] for p in p3.schedule.paths]


def test_a_third_follower_runs_the_loop_compiled_for_two_with_the_others_bits():
    """One compiled loop for both (the same cache entry), the Python path's bits, and the first two
    followers' signals exactly as without the third (the followers do not interact)."""
    two = quadform.run("paper_iv_a", ["time.stop=0.3"])
    three = quadform.run(THREE, ["time.stop=0.3"])
    python = quadform.run(THREE, ["time.stop=0.3", "solver.engine=python"])
    assert two.meta["engine"] == three.meta["engine"] == "compiled"
    assert two.meta["engine_cache"] == three.meta["engine_cache"]
    assert np.array_equal(three.data, python.data) and np.array_equal(three.t, python.t)
    names = [sig.path for sig in two.signals]
    assert len(names) > 30
    for name in names:
        assert np.array_equal(two[name], three[name]), name
    assert any(sig.path.startswith("f3.") for sig in three.signals)
    assert set(three.summary["followers"]) == {"R1", "R2", "R3"}


def test_other_controllers_and_formations_share_the_loop_too():
    """Every trampoline called by address takes (t, table address, parameters' address): the loop
    of Section IV-A also runs IV-B and the RB-SMC baseline; a diagram without events (hover) has
    its own."""
    sources = {name: generated_source(quadform.load_scenario(name).simulator([]))
               for name in ("paper_iv_a", "paper_iv_a_rbsmc", "paper_iv_b", "hover_pd", "swarm_pd")}
    assert sources["paper_iv_a"] == sources["paper_iv_a_rbsmc"] == sources["paper_iv_b"]
    assert sources["hover_pd"] == sources["swarm_pd"] != sources["paper_iv_a"]
    assert sources["paper_iv_a"].count("kcall(") == 3  # outputs, events, derivatives: one call each


def test_the_rows_hold_each_call_and_the_runs_their_bounds():
    s = Schedule()
    lines = s.source([Call(addr=0, tag="t", table=0, params=0, slot=0, path="a", skip=True),
                      Call(addr=1, tag="t", table=16, params=1, slot=1, path="b")], " " * 12, 0, [2])
    SC, SR = s.arrays()
    assert SC.tolist() == [[0, 0, 0, 0, 1], [1, 16, 1, 1, 0]] and SR.tolist() == [[0, 2]] and s.paths == ["a", "b"]
    text = "\n".join(lines)
    assert text.count("kcall(") == 1 and "'fii'" in text
    assert "if SC[j_, 4] != 0 and (st == 2):" in text and "fwhat_ = 0" in text
    # an empty schedule still gives arrays the loop can take
    assert [a.shape for a in Schedule().arrays()] == [(1, len(COLUMNS)), (1, 2)]
    with pytest.raises(AssertionError, match="one argument type"):
        Schedule().source([Call(0, "t", 0, 0, 0, "a"), Call(1, "u", 16, 1, 1, "b")], " " * 12, 0, [2])
