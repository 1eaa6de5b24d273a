"""The fair safety study (issue 17): the forced-violation bound, the cause of an unsafe run on
constructed cases, solo (uncensored) sweeps and the same draws across grid points."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from blocks.safety import classify, reach_margins, wilson
from quadform.scenario import load_scenario, run
from quadform.sweep import case_at, load_sweep
from tests.support.cli import one_error_line, quadform
from tests.support.paths import ROOT

SCEN = ROOT / "scenarios"


def test_reach_margins_forced_only_when_braking_cannot_save_it():
    """Leader still at 0; follower 14.9 m away flying away at v: forced iff 14.9 + v^2/(2 a) >= 15."""
    t = np.arange(0.0, 3.0, 0.001)
    pl = np.zeros((t.size, 3))
    a = 100.0 / 4.34  # horizontal bound with tilt up to 90 deg, D = 0
    for v, forced in ((2.5, True), (1.5, False)):  # v^2 / (2a) = 0.136 m / 0.049 m against 0.1 m
        fm, tf, cm = reach_margins(t, pl, [14.9, 0, 0], [v, 0, 0], m=4.34, g=9.8, F_max=100.0, D=0.0, r_a=2.0, r_c=15.0)
        assert (fm > 0) is forced, (v, fm)
        assert cm < 0
    fm, tf, _ = reach_margins(t, pl, [14.9, 0, 0], [2.5, 0, 0], m=4.34, g=9.8, F_max=100.0, D=0.0, r_a=2.0, r_c=15.0)
    assert fm == pytest.approx(14.9 + 2.5 ** 2 / (2 * a) - 15.0, abs=1e-4) and tf == pytest.approx(2.5 / a, abs=2e-3)
    # falling: with no thrust at all the follower cannot hold a vertical separation against gravity
    fm, _, _ = reach_margins(t, pl, [0, 0, 14.9], [0, 0, 0], m=4.34, g=9.8, F_max=20.0, D=0.0, r_a=2.0, r_c=15.0)
    assert fm < 0  # downward: it falls toward the leader at 0, closer, never out of range
    fm, _, _ = reach_margins(t, pl, [0, 0, -14.9], [0, 0, 0], m=4.34, g=9.8, F_max=20.0, D=0.0, r_a=2.0, r_c=15.0)
    assert fm > 0  # below the leader with F_max/m < g: it falls out of range whatever it does


def test_wilson_interval():
    lo, hi = wilson(196, 1000)
    assert lo == pytest.approx(0.1725, abs=1e-3) and hi == pytest.approx(0.2219, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == pytest.approx(1.0)


def test_classify_order():
    assert classify({"safe": True, "flag_forced": True}) == "safe"
    assert classify({"safe": False, "flag_forced": True, "flag_thrust_saturated": True}) == "forced"
    assert classify({"safe": False, "flag_thrust_saturated": True, "flag_guard": True}) == "thrust_saturated"
    assert classify({"safe": False}) == "law"


def _solo_r1(p0: list[float], stop: float, *extra: str) -> dict:
    """Follower R1 alone (f2 removed) of Section IV-A from ``p0`` at rest, for ``stop`` s."""
    full = load_scenario(SCEN / "paper_iv_a.yaml")
    layer = {"time.stop": stop, "f1.plant.p0": p0, "blocks.f2": {"$delete": True},
             "formation": {"$replace": [full.sections["formation"][0]]}}
    for o in extra:
        k, v = o.split("=", 1)
        layer[k] = v
    try:
        s = run(load_scenario(SCEN / "paper_iv_a.yaml", layer)).summary
    except Exception as e:  # the run stops at the violation: its summary is kept
        s = e.result.summary
    return {**s["followers"]["R1"], **s["safety"]["R1"]}


@pytest.mark.parametrize("p0, stop, cause", [
    # behind the leader (at [20, 0, 9] flying +y at 2 pi m/s), 14.9 m away, at rest: no thrust
    # and tilt history could brake 6.3 m/s within 0.1 m -- forced
    ([20.0, -14.9, 9.0], 1.0, "forced"),
    # 12 m behind: braking is possible (forced_margin < 0), but the demand saturates the thrust
    ([20.0, -12.0, 9.0], 4.0, "thrust_saturated"),
    # the paper's own start of R1, 2 s: safe
    ([15.0, 5.0, 0.0], 2.0, "safe"),
])
def test_cause_of_constructed_cases(p0, stop, cause):
    m = _solo_r1(p0, stop)
    assert m["cause"] == cause, {k: m.get(k) for k in ("cause", "forced_margin", "thrust_high_s", "F_peak", "safe")}
    assert m["safe"] is (cause == "safe")
    if cause == "forced":
        assert m["forced_margin"] > 0 and m["t_forced"] is not None and m["t_violation"] <= m["t_forced"] + 0.01
    else:
        assert m["forced_margin"] < 0 and m["t_forced"] is None
    if cause == "thrust_saturated":
        assert m["F_peak"] > m["F_max"] == 100.0 and m["thrust_high_s"] >= 0.05
        assert m["tilt_peak_deg"] > 0 and m["speed_peak"] > 0


def test_same_draws_across_grid_points_and_files():
    fair = load_sweep(SCEN / "montecarlo_fair.yaml")
    n = fair.n_random
    draws = [[o for o in case_at(fair, g * n + 5).overrides if ".plant.p0=" in o] for g in range(4)]
    assert draws[0] and all(d == draws[0] for d in draws)
    old = load_sweep(SCEN / "montecarlo_safety.yaml")  # the README's first study: the same initial conditions
    assert [o for o in case_at(old, 5).overrides if ".plant.p0=" in o] == draws[0]
    rb = load_sweep(SCEN / "montecarlo_fair_rbsmc.yaml")
    assert [o for o in case_at(rb, 5).overrides if ".plant.p0=" in o] == draws[0]


def test_solo_sweep_gives_each_follower_its_own_outcome(tmp_path):
    """Case 1 of montecarlo_safety.yaml: R1 leaves the range at ~2.6 s, which stops a run of
    both; solo, R2 still runs to the end (safe) and R1's row is its own."""
    sw = tmp_path / "solo.yaml"
    sw.write_text(f"extends: {SCEN / 'montecarlo_fair.yaml'}\nname: solo\nrandom: {{n: 2}}\n"
                  "grid: {$delete: true}\nset: {time.stop: 4}\n")
    proc = quadform(["sweep", sw, "--workers", "1", "--out", tmp_path / "out"], timeout=600)
    assert proc.returncode == 0, proc.stderr
    entries = [json.loads(line) for line in (tmp_path / "out" / "cases.jsonl").read_text().splitlines()]
    e = next(e for e in entries if e["case"] == 1)
    rows = e["tables"]["follower"]
    assert set(rows) == {"R1", "R2"}
    assert rows["R1"]["safe"] is False and rows["R1"]["cause"] != "safe" and rows["R1"]["t_violation"] < 4
    assert rows["R2"]["safe"] is True and rows["R2"]["cause"] == "safe" and rows["R2"]["t_end"] == pytest.approx(4.0)
    assert e["status"] == "failed" and e["error"].startswith("R1: SimulationError")
    csv_text = (tmp_path / "out" / "results.csv").read_text()
    assert "cause" in csv_text.splitlines()[0]


def test_solo_must_be_a_boolean(tmp_path):
    sw = tmp_path / "bad.yaml"
    sw.write_text(f"extends: {SCEN / 'montecarlo_fair.yaml'}\nsolo: 3\n")
    proc = quadform(["sweep", sw, "--out", tmp_path / "out"])
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "'solo' must be true or false, got 3" in line and "bad.yaml" in line


def test_same_draws_must_be_a_boolean(tmp_path):
    sw = tmp_path / "bad.yaml"
    sw.write_text(f"extends: {SCEN / 'montecarlo_fair.yaml'}\nrandom: {{same_draws: maybe}}\n")
    proc = quadform(["sweep", sw, "--out", tmp_path / "out"])
    assert proc.returncode == 2
    assert "random: 'same_draws' must be true or false, got 'maybe'" in one_error_line(proc)


def test_wilson_brackets_the_fraction():
    for k, n in ((3, 20), (50, 100), (199, 200)):
        lo, hi = wilson(k, n)
        assert lo < k / n < hi and not math.isnan(lo)


def _entry(case: int, r1: dict, r2: dict, **varied) -> str:
    return json.dumps({"case": case, "varied": varied, "tables": {"follower": {"R1": r1, "R2": r2}}})


def test_safety_study_tables_from_journals(tmp_path):
    """tools/safety_study.py: safe fractions with Wilson intervals and causes, from a journal."""
    import subprocess
    import sys

    d = tmp_path / "sweeps" / "montecarlo_fair"
    d.mkdir(parents=True)
    ok = {"safe": True, "cause": "safe"}
    d.joinpath("cases.jsonl").write_text("\n".join([
        _entry(0, ok, ok, **{"f*.ctrl.guards": "paper_safe"}),
        _entry(1, {"safe": False, "cause": "forced", "flag_forced": True, "F_peak": 300.0, "F_max": 100.0}, ok,
               **{"f*.ctrl.guards": "paper_safe"}),
        _entry(2, {"safe": False, "cause": "thrust_saturated", "flag_thrust_saturated": True}, ok,
               **{"f*.ctrl.guards": "paper_safe"}),
    ]) + "\n")
    tool = [sys.executable, str(ROOT / "tools" / "safety_study.py"), "--sweeps", str(tmp_path / "sweeps")]
    proc = subprocess.run(tool, capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.startswith("| rest, l(0) in (2, 15) m | guarded |"))
    lo, hi = wilson(1, 3)
    assert f"1/3 = 33.3 % [{100 * lo:.1f}, {100 * hi:.1f}]" in row and "3/3 = 100.0 %" in row and "| 1/2 |" in row
    cause = [line for line in proc.stdout.splitlines() if line.startswith("| rest, l(0) in (2, 15) m | guarded | 2 |")]
    assert cause and "| 2 | 1 | 1 | 0 |" in cause[0]
    readme = tmp_path / "README.md"
    readme.write_text("no markers\n")
    proc = subprocess.run([*tool, "--readme", str(readme)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and one_error_line(proc).startswith(f"error: {readme}: no <!-- tools/safety_study.py: begin -->")


def test_the_leader_track_of_a_run_that_stopped_early_is_the_leaders_own_path():
    """Where the log ends, leader_track evaluates the leader's kernel (cached per parameters):
    it must be Section IV-A's leader p0(t) of the paper, and a changed leader a new track."""
    from blocks import safety

    entry = {"leader": "leader"}
    sc = load_scenario(SCEN / "paper_iv_a.yaml", ["time.stop=4.0"])
    res = run(sc)
    t, pl = safety.leader_track(sc, entry, res)  # logged to 4 s, the kernel for the rest
    w = math.pi / 10
    want = np.column_stack([20 * np.cos(w * t), 20 * np.sin(w * t), 18 - 9 * np.cos(w * t)])
    assert t[-1] == pytest.approx(4.0) and np.abs(pl - want).max() < 1e-12
    long = load_scenario(SCEN / "paper_iv_a.yaml")
    t2, pl2 = safety.leader_track(long, entry, res)  # 20 s: 16 s from the kernel
    want2 = np.column_stack([20 * np.cos(w * t2), 20 * np.sin(w * t2), 18 - 9 * np.cos(w * t2)])
    assert t2[-1] == pytest.approx(20.0) and np.abs(pl2 - want2).max() < 1e-12
    assert np.array_equal(safety.leader_track(long, entry, res)[1], pl2)  # the cached track: the same values
    moved = load_scenario(SCEN / "paper_iv_a.yaml", ["leader.offset=[1.0, 0.0, 18.0]"])
    _, pl3 = safety.leader_track(moved, entry, res)
    assert np.abs(pl3[t2 > 4.5, 0] - (want2[t2 > 4.5, 0] + 1.0)).max() < 1e-12  # not the cached track of another leader
