"""Table 1 of the paper through the sweep equals Table 1 through three separate runs."""
from __future__ import annotations

import quadform
from quadform.sweep import expand, load_sweep, read_table, run_sweep
from tests.support.paths import ROOT

METRICS = ("rms_e1_ss", "rms_e1", "l_min", "l_max", "safe", "rms_tau", "max_tilt_deg", "thrust_saturated_s")


def test_table1_through_the_sweep_equals_three_separate_runs(tmp_path):
    sw = load_sweep(ROOT / "scenarios" / "table1.yaml")
    res = run_sweep(sw, tmp_path / "t1", workers=2)
    assert (res.n_cases, res.failed) == (3, 0)
    rows = read_table(tmp_path / "t1")
    ss = {}
    for case in expand(sw):
        separate = quadform.run(ROOT / "scenarios" / "paper_iv_a.yaml", case.overrides).summary["followers"]
        for r in (r for r in rows if r["case"] == case.index):
            for m in METRICS:
                assert r[m] == separate[r["follower"]][m], (case.index, r["follower"], m)
            ss[(case.index, r["follower"])] = r["rms_e1_ss"]
    # and the table is Table 1's: both followers safe, the error falls as the gains grow
    assert all(r["safe"] for r in rows)
    for f in ("R1", "R2"):
        assert ss[(0, f)] > ss[(1, f)] > ss[(2, f)]
