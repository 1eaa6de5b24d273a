"""Falsification (``quadform falsify``): the worst case of a small sweep, written out and replayed.

``tests/data/falsify/near_leader.yaml``: f1 starts in a box whose corner lies within r_a = 2 m of
the leader's start [20, 0, 9], so part of the box is unsafe at t = 0. The replay must give the
search's margin to the bit: worst.yaml sets the same float64 values (repr round-trips), the run is
deterministic (same engine, same step, no wall-clock dependence), and the MCAP stores float64.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import quadform
from quadform.analysis.falsify import ball_point, falsify
from quadform.mcaplog import load_mcap
from quadform_blocks.margins import safety_margins
from tests.support.cli import one_error_line
from tests.support.cli import quadform as cli
from tests.support.paths import DATA, SCENARIOS

SWEEP = DATA / "falsify" / "near_leader.yaml"
LEADER0, R_A = np.array([20.0, 0.0, 9.0]), 2.0
BUDGET = ["--maxiter", "3", "--popsize", "3", "--seed", "1"]


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    out = tmp_path_factory.mktemp("falsify")
    proc = cli(["falsify", SWEEP, "--out", out, *BUDGET], timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out, proc, json.loads((out / "falsify.json").read_text())


def test_finds_the_unsafe_corner(found):
    out, proc, doc = found
    assert doc["margin"] < 0 and doc["margins"]["R1"] == doc["margin"]
    p0 = next(o for o in doc["overrides"] if o.startswith("f1.plant.p0="))
    p0 = np.array(json.loads(p0.partition("=")[2]))
    l0 = float(np.linalg.norm(p0 - LEADER0))
    assert l0 < R_A  # inside the known unsafe region
    assert doc["margin"] <= l0 - R_A + 1e-12  # l(0) is a logged sample
    assert doc["nfev"] == (1 + 3) * 3 * 2 + 1  # (1 + maxiter) x popsize x searched values, + the final run
    assert "worst margin -" in proc.stdout and "worst.mcap" in proc.stdout


def test_worst_case_replays_to_the_same_margin(found):
    out, _, doc = found
    res = quadform.run(out / "worst.yaml")
    replayed = safety_margins(quadform.load_scenario(out / "worst.yaml"), res)
    assert replayed == doc["margins"]  # bit for bit (JSON floats round-trip)
    assert doc["replay"]["same"] is True
    sc = quadform.load_scenario(out / "worst.yaml")
    assert safety_margins(sc, load_mcap(out / "worst.mcap")) == doc["margins"]


def test_same_seed_same_worst_case_in_python(found):
    _, _, doc = found
    res = falsify(SWEEP, margin=safety_margins, maxiter=3, popsize=3, seed=1)
    assert res.x == doc["x"] and res.margin == doc["margin"] and res.nfev == doc["nfev"]


@pytest.mark.parametrize("body, words", [
    ("random: {n: 2, f1.plant.m: {normal: [1.0, 0.1]}}", ["f1.plant.m", "normal is not supported"]),
    ("grid: {f1.ctrl.k_att: [1, 2]}\nrandom: {n: 2, f1.plant.p0: {uniform: [[16, 0, 5], [20, 0, 9]]}}",
     ["grid: f1.ctrl.k_att", "random: draws only"]),
    ("random: {n: 2, f1.plant.p0: {uniform: [[16, 0, 5], [16, 0, 5]]}}", ["at least one uniform, factor or uniform_ball draw"]),
])
def test_bad_sweeps_are_one_error_line(tmp_path, body, words):
    f = tmp_path / "bad.yaml"
    f.write_text(f"scenario: {SCENARIOS / 'paper_iv_a_rbsmc.yaml'}\n{body}\n")
    proc = cli(["falsify", f, "--out", tmp_path / "out"])
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert all(w in line for w in words), line
    assert not (tmp_path / "out").exists()


def test_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    proc = cli(["falsify", SWEEP, "--out", f, *BUDGET])
    assert proc.returncode == 2 and "is a file" in one_error_line(proc)


def test_sensitivity_of_an_idle_value_is_zero(tmp_path):
    proc = cli(["falsify", DATA / "falsify" / "with_idle.yaml", "--out", tmp_path, "--maxiter", "1", "--popsize", "2",
                "--sensitivity", "16"], timeout=300)
    assert proc.returncode == 0, proc.stderr
    sens = json.loads((tmp_path / "sensitivity.json").read_text())
    assert sens["runs"] == 16 * (3 + 2)
    idle, x = sens["indices"]["summary.t_ss"], sens["indices"]["f1.plant.p0[0]"]
    assert idle == {"first_order": 0.0, "total": 0.0}  # t_ss does not enter l(t): identical margins
    assert x["total"] > 0.1 and "summary.t_ss: first order 0, total 0" in proc.stdout


def test_sensitivity_needs_a_power_of_two(tmp_path):
    proc = cli(["falsify", SWEEP, "--out", tmp_path / "out", "--sensitivity", "12"])
    assert proc.returncode == 2 and "--sensitivity 12: expected a power of 2" in one_error_line(proc)
    assert not (tmp_path / "out").exists()


def test_ball_coordinates_are_uniform_by_volume():
    """Uniform (rho = r^3, cos polar, azimuth) give points uniform in the ball: the fraction
    within half the radius is 1/8 (20000 points: sd 0.0023, tolerance 4 sd); all on the shell."""
    rng = np.random.default_rng(3)
    c = np.array([1.0, -2.0, 3.0])
    coords = np.column_stack([rng.uniform(1.0, 27.0, 20000), rng.uniform(-1, 1, 20000), rng.uniform(0, 2 * np.pi, 20000)])
    r = np.array([np.linalg.norm(ball_point(c, q) - c) for q in coords])
    assert r.min() >= 1.0 - 1e-12 and r.max() <= 3.0 + 1e-12
    inner = np.mean(r <= 2.0)  # shell 1..3: (8 - 1) / (27 - 1)
    assert abs(inner - 7 / 26) < 4 * np.sqrt(7 / 26 * 19 / 26 / 20000)
    pts = np.array([ball_point(c, q) for q in coords]) - c
    assert np.abs(pts.mean(axis=0)).max() < 0.05  # no preferred direction
    np.testing.assert_allclose(ball_point(c, np.array([8.0, 1.0, 0.3])), c + [0, 0, 2.0], atol=1e-15)


def test_finds_the_unsafe_part_of_a_ball_and_replays_it(tmp_path):
    proc = cli(["falsify", DATA / "falsify" / "ball_near_leader.yaml", "--out", tmp_path, *BUDGET], timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "falsify.json").read_text())
    p0 = np.array(json.loads(next(o for o in doc["overrides"] if o.startswith("f1.plant.p0=")).partition("=")[2]))
    l0 = float(np.linalg.norm(p0 - LEADER0))
    # a start on the shell, unsafe (the worst need not start inside r_a: it may close in later)
    assert 1.0 - 1e-9 <= l0 <= 3.0 + 1e-9 and doc["margin"] < 0 and doc["margins"]["R1"] == doc["margin"]
    assert len(doc["bounds"]) == 3 and doc["bounds"][0] == [1.0, 27.0]  # rho = r^3, cos polar, azimuth
    assert doc["replay"]["same"] is True
    assert "\nextends: paper_iv_a_rbsmc.yaml\n" in (tmp_path / "worst.yaml").read_text()  # a shipped base by name


def test_a_factor_draw_searches_the_box_around_the_base_value(tmp_path):
    """``factor: [a, b]`` of a block parameter: its box is the scenario's value (here plant.J of
    Section IV-A) scaled by a..b, read from the base scenario as the sweep's draws read it."""
    from quadform.analysis.falsify import search_space
    from quadform.sweep import load_sweep

    f = tmp_path / "factor.yaml"
    f.write_text(f"scenario: {SCENARIOS / 'paper_iv_a.yaml'}\nrandom:\n  n: 2\n  f1.plant.J: {{factor: [0.9, 1.1]}}\n")
    _, dims = search_space(load_sweep(f))
    (dim,) = dims
    assert dim.key == "f1.plant.J" and dim.shape == (3,)
    assert np.array_equal(dim.factor, [0.082, 0.0845, 0.1377])  # followers.yaml's J
    assert np.array_equal(dim.lo, [0.9] * 3) and np.array_equal(dim.hi, [1.1] * 3)
