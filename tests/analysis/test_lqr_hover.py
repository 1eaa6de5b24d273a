"""The LQR hover scenario: designed from linearize + control.lqr, stable, and it converges in the graph."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import quadform
from quadform_blocks import lqr_hover
from tests.support.cli import quadform as quadform_cli

P_REF = np.array(lqr_hover.P_REF)
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
QUIET = ["d.amplitude=0", "tau_d.amplitude=0"]  # the disturbances off: the loop's own convergence


def error(res) -> np.ndarray:
    return np.linalg.norm(res["plant.p"] - P_REF, axis=1)


def settling(t: np.ndarray, e: np.ndarray, band: float) -> float:
    """The first time after which e stays within band (inf if it ends outside)."""
    out = np.nonzero(e > band)[0]
    return float(t[0]) if not len(out) else (float(t[out[-1] + 1]) if out[-1] + 1 < len(t) else float("inf"))


def test_design_is_stable_and_matches_the_linearized_plant():
    d = lqr_hover.design()
    A, B = d.plant.A, d.plant.B
    assert d.K.shape == (4, 12)
    eig = np.linalg.eigvals(A - B @ d.K)
    assert np.all(eig.real < 0), eig
    assert np.allclose(np.sort_complex(eig), np.sort_complex(d.poles), atol=1e-8)
    # the trim is the hover: u = m g, no torque, at p_ref
    assert d.u_trim == pytest.approx([4.34 * 9.8, 0, 0, 0], abs=1e-7)
    assert d.x_trim[:3] == pytest.approx(P_REF) and not np.any(d.x_trim[3:])
    assert d.plant.state_labels[:3] == ["plant.x", "plant.y", "plant.z"]


def test_scenario_offsets_are_the_trim():
    """hover_lqr.yaml states x_trim and u_trim as u0, y0: they must be the design's."""
    sc = quadform.load_scenario(str(SCENARIOS / "hover_lqr.yaml"))
    ctrl = dict(sc.built.blocks)["ctrl"]
    d = lqr_hover.design()
    assert ctrl._u0 == pytest.approx(d.x_trim, abs=1e-9)
    assert ctrl._y0 == pytest.approx(d.u_trim, abs=1e-6)
    assert ctrl._D == pytest.approx(-d.K)


def test_lqr_hover_converges_at_the_designed_rate():
    """From p = 0 to p_ref = (1, -1, 5) m (5.2 m off), disturbances off: within 1 mm and 1 mm/s by
    9.5 s (measured 0.24 mm at 10 s), and the error decays at the slowest closed-loop pole's rate
    (the loop in the graph is the designed one; 10 %: the tail still holds faster modes)."""
    res = quadform.run(str(SCENARIOS / "hover_lqr.yaml"), QUIET)
    t, e = res.t, error(res)
    late = t >= 9.5
    assert e[late].max() < 1e-3
    assert np.abs(res["plant.v"][late]).max() < 1e-3
    slowest = -max(lqr_hover.design().poles.real)
    i6, i10 = np.searchsorted(t, 6.0), len(t) - 1
    rate = np.log(e[i6] / e[i10]) / (t[i10] - t[i6])
    assert rate == pytest.approx(slowest, rel=0.1)


def test_lqr_and_pd_compared(capsys):
    """Settling (2 % of the initial 5.2 m error) and the disturbed error, LQR and PD, recorded; only
    physics asserted: both settle without disturbances and stay within 1 m with them."""
    rows = {}
    for name in ("hover_lqr", "hover_pd"):
        quiet = quadform.run(str(SCENARIOS / f"{name}.yaml"), QUIET)
        loud = quadform.run(str(SCENARIOS / f"{name}.yaml"))
        e0, e1 = error(quiet), error(loud)
        rows[name] = {"settling_2pct_s": settling(quiet.t, e0, 0.02 * e0[0]),
                      "e_10s_m": float(e0[-1]),
                      "disturbed_rms_5_10s_m": float(np.sqrt(np.mean(e1[loud.t >= 5] ** 2))),
                      "disturbed_max_5_10s_m": float(e1[loud.t >= 5].max()),
                      "engine": quiet.meta.get("engine")}
    with capsys.disabled():
        print("\nLQR vs PD hover:", json.dumps(rows, indent=1))
    for r in rows.values():
        assert r["settling_2pct_s"] < 10.0
        assert r["disturbed_max_5_10s_m"] < 1.0


def test_cli_runs_the_shipped_scenario(tmp_path):
    out = quadform_cli(["run", "hover_lqr", "--set", "time.stop=2", "--summary", tmp_path / "s.json"])
    assert out.returncode == 0, out.stderr
    assert "hover_lqr" in out.stdout and (tmp_path / "s.json").exists()


def test_gain_written_into_yaml_runs_like_the_python_reference(tmp_path):
    """``python -m quadform_blocks.lqr_hover K.yaml`` writes K as numbers (an ``lti`` static gain
    D = -K): the layer runs bit for bit like hover_lqr.yaml, which takes K by Python reference
    (the same matrix, repr round-trips float64, the same block arithmetic)."""
    import subprocess
    import sys

    import yaml

    out = tmp_path / "K.yaml"
    proc = subprocess.run([sys.executable, "-m", "quadform_blocks.lqr_hover", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout and "slowest closed-loop pole -1.026/s" in proc.stdout
    doc = yaml.safe_load(out.read_text())
    D = np.array(doc["blocks"]["ctrl"]["params"]["D"])
    assert D.shape == (4, 12) and "quadform_blocks" not in out.read_text().replace("# written by python -m quadform_blocks", "")
    np.testing.assert_array_equal(D, -lqr_hover.design().K)
    a = quadform.run(quadform.load_scenario(str(out), ["time.stop=2"]))
    b = quadform.run(quadform.load_scenario("hover_lqr", ["time.stop=2"]))
    np.testing.assert_array_equal(a["plant.p"], b["plant.p"])
    np.testing.assert_array_equal(a["ctrl.F"], b["ctrl.F"])
