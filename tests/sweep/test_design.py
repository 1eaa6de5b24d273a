"""Quasi-random designs of a sweep's random draws (``design: sobol | lhs``, quadform/sweep/design.py)."""
from __future__ import annotations

import numpy as np
import pytest

from quadform import load_scenario
from quadform.sweep import load_sweep
from quadform.sweep.draws import case_at
from quadform.sweep.errors import SweepError
from tests.support.paths import SCENARIOS

BODY = """scenario: {scenario}
seed: 7
random:
  n: 8
  design: {design}
  f1.plant.p0: {{uniform: [[16, 0, 5], [20, 0, 9]]}}
  f1.plant.m: {{factor: [0.9, 1.1]}}
  f1.d.phase: {{uniform: [0, 1], size: 3}}
"""


def _sweep(tmp_path, design):
    f = tmp_path / f"{design}.yaml"
    f.write_text(BODY.format(scenario=SCENARIOS / "paper_iv_a_rbsmc.yaml", design=design))
    return load_sweep(f)


def _units(sweep):
    """Each case's draws mapped back to [0, 1): x, z of p0, the mass factor, the three phases."""
    m0 = load_scenario(sweep.scenario).built.block("f1.plant").p.m
    rows = []
    for k in range(sweep.n_cases):
        v = case_at(sweep, k).varied
        p0, m, ph = v["f1.plant.p0"], v["f1.plant.m"], v["f1.d.phase"]
        rows.append([(p0[0] - 16) / 4, (p0[2] - 5) / 4, (m / m0 - 0.9) / 0.2, *ph])
    return np.array(rows)


@pytest.mark.parametrize("design", ["sobol", "lhs"])
def test_each_value_is_stratified(tmp_path, design):
    sweep = _sweep(tmp_path, design)
    u = _units(sweep)
    for col in range(u.shape[1]):  # one point in each eighth of every range: n = 8 = 2^3
        assert sorted(np.floor(u[:, col] * 8 + 1e-9).astype(int)) == list(range(8)), (design, col, u[:, col])
    assert case_at(sweep, 5).overrides == case_at(sweep, 5).overrides  # a case on its own, reproducible


def test_pseudo_is_not_stratified_and_unchanged(tmp_path):
    sweep = _sweep(tmp_path, "pseudo")
    u = _units(sweep)
    assert any(sorted(np.floor(u[:, c] * 8).astype(int)) != list(range(8)) for c in range(u.shape[1]))


def test_bad_designs_are_located(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(BODY.format(scenario=SCENARIOS / "paper_iv_a_rbsmc.yaml", design="halton"))
    with pytest.raises(SweepError, match="'design' must be one of pseudo, sobol, lhs, got 'halton'"):
        load_sweep(f)
    f.write_text(f"scenario: {SCENARIOS / 'paper_iv_a_rbsmc.yaml'}\nrandom:\n  n: 4\n  design: lhs\n"
                 "  f1.plant.p0: {uniform_ball: {center: leader.p, radius: 15}}\n")
    with pytest.raises(SweepError, match=r"design lhs does not apply to uniform_ball \(f1.plant.p0\)") as e:
        load_sweep(f)
    assert e.value.line == 4


@pytest.mark.parametrize("name", ["montecarlo_fair_interior.yaml", "montecarlo_safety.yaml"])
def test_constraints_checked_on_rebuilt_blocks_draw_the_same_cases(name):
    """``draws._patched`` (the base scenario with only the drawn blocks rebuilt) accepts and
    rejects exactly the draws that loading each draw's scenario does: the same cases, redraws
    included (interior: l(0) in (4, 10) m, about 10 draws per case; safety: factor draws too)."""
    from quadform.sweep import draws

    sw = load_sweep(SCENARIOS / name)
    try:
        draws.FAST_CONSTRAINTS = False
        full = [draws.case_at(sw, k).overrides for k in range(12)]
    finally:
        draws.FAST_CONSTRAINTS = True
    assert [draws.case_at(sw, k).overrides for k in range(12)] == full
