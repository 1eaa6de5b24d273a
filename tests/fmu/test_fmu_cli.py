"""``quadform fmu build|inspect`` (the verb module quadform.cli.fmu) and ``inspect_text``."""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from quadform.cli import fmu as fmu_verb
from quadform.cli import main as quadform_main
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import MODELS, build_fmus, fmi_versions
from quadform.fmu.inspect import inspect_text


def main(argv: list[str]) -> int:
    """``quadform fmu ...``"""
    return quadform_main(["fmu", *argv])


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus()}


def suggested_block(text: str) -> dict:
    """The suggested block as it pastes under ``blocks:`` ({name: {type, params}}), its params."""
    pasted = yaml.safe_load(text.split("suggested block", 1)[1].split("\n", 1)[1].split("\n\n", 1)[0])
    (name, block), = pasted.items()
    assert block["type"] == "fmu" and set(block) == {"type", "params"}
    return block["params"]


def test_the_verb_module_follows_the_verb_protocol(tmp_path):
    parser = argparse.ArgumentParser(prog="quadform fmu")
    fmu_verb.add_arguments(parser)
    args = parser.parse_args(["build", "--fmi", "3", "--out", str(tmp_path), "-q"])
    assert fmu_verb.run(args) == 0
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == sorted(f"{m}_fmi3.fmu" for m in MODELS if 3 in fmi_versions(m))
    assert {"pointmass_fmi3.fmu", "quadrotor_fmi3.fmu", "arrays_fmi3.fmu"} <= {p.name for p in tmp_path.glob("*.fmu")}
    args = parser.parse_args(["inspect", str(tmp_path / "quadrotor_fmi3.fmu")])
    assert fmu_verb.run(args) == 0


@pytest.mark.parametrize("argv", [["--help"], ["build", "--help"], ["inspect", "--help"]])
def test_help(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: quadform fmu") and ("inspect" in out or "--fmi" in out)


def test_inspect_quadrotor(fmus, capsys):
    assert main(["inspect", str(fmus["quadrotor_fmi2"])]) == 0
    out = capsys.readouterr().out
    assert "FMI 2.0; Model Exchange, Co-Simulation" in out and "continuous states: 12" in out
    line = next(ln for ln in out.splitlines() if ln.split()[:1] == ["tau_1"])
    assert line.split()[1:7] == ["input", "continuous", "exact", "Real", "N.m", "-"]
    line = next(ln for ln in out.splitlines() if ln.split()[:1] == ["m"])
    assert line.split()[1:8] == ["parameter", "fixed", "exact", "Real", "kg", "-", "4.34"]
    block = suggested_block(out)
    assert block["port_map"]["inputs"]["tau"] == ["tau_1", "tau_2", "tau_3"]
    assert block["port_map"]["inputs"]["F"] == "F" and block["port_map"]["outputs"]["z"] == "z"


def test_suggested_port_map_builds_a_block(fmus):
    block = suggested_block(inspect_text(fmus["pointmass_fmi3"]))
    assert block["kind"] == "me"
    assert block["port_map"]["outputs"]["body_r_0"] == ["body.r_0[1]", "body.r_0[2]", "body.r_0[3]"]
    b = FmuBlock("b", path=str(fmus["pointmass_fmi3"]), port_map=block["port_map"])
    assert [(q.name, q.shape, q.unit) for q in b.outputs] == [
        ("body_r_0", (3,), "m"), ("body_v_0", (3,), "m/s"), ("body_a_0", (3,), "m/s^2")]
    assert [(q.name, q.shape) for q in b.inputs] == [("thrust_in", ()), ("f_ext", (3,))]


def _not_a_zip(d: Path) -> Path:
    (d / "x.fmu").write_text("hi")
    return d / "x.fmu"


@pytest.mark.parametrize("make, expected", [
    (lambda d: d / "missing.fmu", "FMU file not found: "),
    (_not_a_zip, "x.fmu: not an FMU (not a zip file)"),
])
def test_inspect_bad_input_is_one_line(tmp_path, make, expected, capsys):
    assert main(["inspect", str(make(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and expected in err, err


def test_build_bad_fmi_is_one_line(tmp_path, capsys):
    assert main(["build", "--fmi", "5", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == "error: --fmi must be 2, 3 or all, got '5'\n"


def test_as_a_program(fmus, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quadform.cli", "fmu", "inspect", str(fmus["pointmass_fmi2"])],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0 and "naming convention structured" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "quadform.cli", "fmu", "inspect", "nope.fmu"], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.startswith("error: FMU file not found") and proc.stderr.count("\n") == 1
