"""``quadform linearize``: matrices by name, trim specs, .npz output, one-line errors (exit 2)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from tests.support.cli import one_error_line, quadform

from .test_linearize import PSI, G, M, analytic_hover, plant_yaml


@pytest.fixture
def plant_file(tmp_path):
    f = tmp_path / "plant.yaml"
    f.write_text(plant_yaml())
    return f


def test_json_matrices_equal_the_analytic_hover(plant_file):
    proc = quadform(["linearize", plant_file, "--inputs", "plant.u,plant.tau", "--outputs", "plant.p", "--json"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    A, B = analytic_hover(PSI)
    np.testing.assert_allclose(doc["A"], A, atol=1e-8)
    np.testing.assert_allclose(doc["B"], B, atol=1e-8)
    assert doc["states"][6] == "plant.phi" and doc["inputs"][0] == "plant.u" and doc["outputs"] == ["plant.p[0]", "plant.p[1]", "plant.p[2]"]
    assert doc["operating_point"]["u"]["plant.u"] == pytest.approx(M * G)


def test_text_output_names_rows_and_columns(plant_file):
    proc = quadform(["linearize", plant_file, "--block", "plant"])
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert out.startswith("plant_alone: linearized at t = 0 s: 12 states, 10 inputs, 12 outputs")
    row = next(ln for ln in out.splitlines() if ln.startswith("plant.vz ") and "0.230415" in ln)
    assert row.split()[1:].count("0.230415") == 2  # B: u / m and d_z / m
    assert "plant.tau_d[2]" in out


def test_trim_spec_climb_and_npz(plant_file, tmp_path):
    spec = tmp_path / "climb.yaml"
    spec.write_text("free: [plant.u, plant.tau, plant.phi, plant.theta]\nguess: {plant.u: 30, plant.phi: 0.1}\n"
                    "fix: {plant.vz: 1.0}\nderivatives: {plant.z: 1.0}\n")
    out = tmp_path / "sys.npz"
    proc = quadform(["linearize", plant_file, "--inputs", "plant.u,plant.tau", "--trim", spec, "--out", out, "--json"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["trim"]["residual"] < 1e-12
    assert doc["operating_point"]["u"]["plant.u"] == pytest.approx(M * G, abs=1e-9)
    assert doc["operating_point"]["x"]["plant.vz"] == 1.0
    z = np.load(out)
    assert list(z["states"])[:3] == ["plant.x", "plant.y", "plant.z"] and list(z["inputs"])[1] == "plant.tau[0]"
    np.testing.assert_allclose(z["A"], analytic_hover(PSI)[0], atol=1e-8)


@pytest.mark.parametrize("args, message", [
    (["--inputs", "plant.w"], "error: input 'plant.w': block 'plant' has no input port 'w'; its inputs are: u, tau, d, tau_d"),
    (["--inputs", "plant.u", "--outputs", "plant.zz"], "error: output 'plant.zz': block 'plant' has no output port 'zz'"),
    (["--block", "nope"], "error: --block: no block 'nope' in the diagram; blocks are: "),
    ([], "error: linearize: give --block PATH, or --inputs/--outputs"),
    (["--block", "plant", "--at", "0.0005"], "error: --at 0.0005: not a whole number of steps of 0.001 s"),
])
def test_bad_input_is_one_error_line(plant_file, args, message):
    proc = quadform(["linearize", plant_file, *args])
    assert proc.returncode == 2
    assert one_error_line(proc).startswith(message)


def test_discrete_block_and_bad_trim_spec_exit_2(tmp_path):
    f = tmp_path / "sampled.yaml"
    f.write_text(plant_yaml().replace("thrust: {type: constant,", "thrust: {sample_time: 0.01, type: constant,"))
    proc = quadform(["linearize", f, "--block", "plant"])
    assert proc.returncode == 2
    assert one_error_line(proc).startswith("error: block 'thrust' is discrete (sample time 0.01 s): only continuous-time diagrams")
    spec = tmp_path / "bad.yaml"
    spec.write_text("free: [plant.u]\nfixx: {plant.vz: 1}\n")
    proc = quadform(["linearize", tmp_path / "sampled.yaml", "--inputs", "plant.u", "--trim", spec])
    assert proc.returncode == 2
    assert "error: " in one_error_line(proc)
    good = tmp_path / "plant.yaml"
    good.write_text(plant_yaml())
    proc = quadform(["linearize", good, "--inputs", "plant.u", "--trim", spec])
    assert proc.returncode == 2
    assert one_error_line(proc) == f"error: {spec}: unknown key 'fixx'; expected inputs, outputs, free, fix, guess, derivatives, at, tol"


def test_subsystem_paths_outputs_by_alias_and_inputs_by_leaf():
    """In paper_iv_a: a subsystem's output alias (f1.p) is accepted; its input is named by its leaf."""
    proc = quadform(["linearize", "paper_iv_a", "--inputs", "f1.plant.u", "--outputs", "f1.p", "--json"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["outputs"] == ["f1.p[0]", "f1.p[1]", "f1.p[2]"] and doc["inputs"] == ["f1.plant.u"]
    assert "f2.plant.vz" in doc["states"] and "f1.ctrl" in " ".join(doc["states"])
    C = np.array(doc["C"])
    assert C[0, doc["states"].index("f1.plant.x")] == pytest.approx(1.0)
    proc = quadform(["linearize", "paper_iv_a", "--inputs", "f1.p_leader"])
    assert proc.returncode == 2
    assert one_error_line(proc) == "error: input 'f1.p_leader': 'f1' is a subsystem; name the input of one of its blocks: f1.sensor.p_leader"


def test_kink_is_a_warning_not_an_error(tmp_path):
    f = tmp_path / "sat.yaml"
    text = plant_yaml().replace("thrust.y -> plant.u", "thrust.y -> sat.F\n  - sat.u -> plant.u").replace(
        "  plant: {type: quadrotor", "  sat: {type: thrust_saturation, params: {F_min: 20, F_max: 100}}\n  plant: {type: quadrotor")
    f.write_text(text.replace(f"value: {M * G!r}", "value: 100.0"))
    proc = quadform(["linearize", f, "--inputs", "sat.F"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ("warning: sat.F: not differentiable here (one-sided slopes of d/dt plant.vz: 0 and 0.230415); "
                                   "the central difference is their mean")


def test_infeasible_trim_and_bad_out_exit_2(plant_file, tmp_path):
    spec = tmp_path / "tau_only.yaml"
    spec.write_text("free: [plant.tau]\nfix: {plant.u: 30}\n")  # thrust fixed below m g: v_z' = 30/m - g cannot be 0
    proc = quadform(["linearize", plant_file, "--inputs", "plant.u,plant.tau", "--trim", spec])
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert line.startswith(f"error: {spec}: trim did not converge: largest residual 2.89 in d/dt plant.vz"), line
    assert line.endswith("free: plant.tau[0], plant.tau[1], plant.tau[2]")
    proc = quadform(["linearize", plant_file, "--block", "plant", "--out", tmp_path])
    assert proc.returncode == 2
    assert one_error_line(proc) == f"error: --out {tmp_path}: is a folder, expected a file name"
    proc = quadform(["linearize", plant_file, "--block", "plant", "--at", "1", "--trim", spec])
    assert proc.returncode == 2
    assert one_error_line(proc).startswith("error: linearize: --at and --trim exclude each other")
