"""The Section IV report: files, tables beside the paper, and the same-errors tuning."""
from __future__ import annotations

import csv
import math

import pytest

from quadform.errors import QuadformError
from quadform_blocks import scenario_file
from quadform_blocks.report import make_report, match_gain, subset
from tests.support.paths import SCENARIOS


def test_quick_report_writes_figures_and_tables(tmp_path):
    lines: list[str] = []
    out = tmp_path / "out"
    numbers = make_report(str(out), quick=True, match=False, progress=lines.append)  # a str or a Path
    assert lines[0].startswith("Section IV-A") and lines[-1] == f"wrote {out / 'report.md'}"
    for name in ("fig3_trajectory_errors", "fig4_relative_distance", "fig5_euler_angles", "fig6_control_inputs", "fig7_comparison"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    rows = list(csv.DictReader(open(out / "table1.csv")))
    assert [r["paper R1"] for r in rows] == ["0.0431", "0.026", "0.0186"]
    ours = [float(r["ours R1"]) for r in rows]
    # R1 is in its steady state by t = 4 s: the error falls as the gains grow (Theorem 1)
    assert ours[0] > ours[1] > ours[2] > 0
    assert all(r["safe"] == "True" for r in rows)
    assert "literal" in numbers and (out / "report.md").read_text().count("![") == 5


def test_subset_keeps_only_the_named_followers():
    doc = subset(scenario_file("paper_iv_b.yaml"), {"leader", "s2"})
    assert set(doc["blocks"]) == {"leader", "s2"}
    assert all("f1" not in c and "s1" not in c for c in doc["connections"])
    assert [f["name"] for f in doc["formation"]] == ["R2_rbsmc"]


def test_shipped_scenarios_are_found_by_name():
    assert scenario_file("paper_iv_a") == scenario_file("paper_iv_a.yaml") == SCENARIOS / "paper_iv_a.yaml"
    with pytest.raises(QuadformError, match="no shipped scenario 'nope'"):
        scenario_file("nope")


def test_same_errors_tuning_brackets_and_approaches_the_target():
    doc = subset(scenario_file("paper_iv_b"), {"leader", "s1"})
    base = ["time.stop=5", "summary.t_ss=3"]
    lo = match_gain(doc, "s1.ctrl", "R1_rbsmc", 1e9, base, iters=0, log=lambda s: None)
    hi = match_gain(doc, "s1.ctrl", "R1_rbsmc", 0.0, base, iters=0, log=lambda s: None)
    assert not lo["reached"] and not hi["reached"]
    e_soft, e_stiff = lo["metrics"]["rms_e1_ss"], hi["metrics"]["rms_e1_ss"]
    assert e_soft > e_stiff  # a stiffer attitude loop tracks better (the knob is monotone)
    target = math.sqrt(e_soft * e_stiff)
    m = match_gain(doc, "s1.ctrl", "R1_rbsmc", target, base, iters=6, log=lambda s: None)
    assert m["reached"]
    # six bisection steps on log(k) over [1, 400] narrow k to a factor 400^(1/64) = 1.1: the
    # error is matched to well within 25 % (the curve is smooth, see tools/rbsmc_gains.md)
    assert abs(m["metrics"]["rms_e1_ss"] - target) < 0.25 * target
