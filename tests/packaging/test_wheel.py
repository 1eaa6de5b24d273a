"""The package installs whole: the built wheel, installed into a fresh virtual environment,
runs the shipped scenarios, the report and the FMU build from an empty folder (no checkout)."""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.support.paths import ROOT


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel as ``pip wheel`` builds it in an environment with quadform's dependencies: with
    the machine code of ``[tool.quadform] precompile`` (``required``: a failing precompile fails
    the build, where it would otherwise only warn)."""
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(ROOT)],
                   check=True, capture_output=True, text=True, timeout=1200, env={**os.environ, "QUADFORM_BUILD_PRECOMPILE": "required"})
    (whl,) = out.glob("quadform-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A new venv that sees the already-installed dependencies (numpy, numba, fmpy, ...) but
    gets quadform only from the wheel."""
    v = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(v)], check=True, timeout=300)
    subprocess.run([str(v / "bin" / "python"), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                   check=True, capture_output=True, text=True, timeout=600)
    return v


def quadform(venv: Path, cwd: Path, *args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["QUADFORM_CACHE"] = str(cwd / ".cache")  # an empty cache: nothing from the checkout's runs
    env["HOME"] = str(cwd)
    return subprocess.run([str(venv / "bin" / "quadform"), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_the_wheel_carries_scenarios_fmu_sources_and_the_layout(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "quadform_blocks/scenarios/paper_iv_a.yaml" in names
    assert "quadform_blocks/scenarios/followers.yaml" in names
    assert "quadform/fmu/sources/quadrotor/model.c" in names and "quadform/fmu/sources/common/fmi3.c" in names
    assert {"quadform/fmu/sources/testmodels/common/tm_core.c", "quadform/fmu/sources/testmodels/bouncingball/model.c",
            "quadform/fmu/sources/testmodels/arrays/fmi3/modelDescription.xml"} <= set(names)  # hand-written descriptions too
    assert {"quadform/fmu/export/__init__.py", "quadform/fmu/sources/common/native_rt.c"} <= set(names)  # fmu export
    assert any(n.endswith("foxglove_layout.json") for n in names)
    assert not any(n.startswith("tests/") for n in names)  # no test helpers in the package
    assert "quadform/precompiled/manifest.json" in names  # shipped machine code (quadform.precompile)
    assert any(n.startswith("quadform/precompiled/kernels/qft_") and n.endswith(".nbc") for n in names)
    assert any(n.startswith("quadform/precompiled/__pycache__/qf_") and n.endswith(".nbc") for n in names)
    assert any(n.startswith("quadform/precompiled/images/run_") for n in names)  # run images (quadform.runimage)
    assert any(n.startswith("quadform/precompiled/paramtypes_") for n in names)


def test_from_an_empty_folder(venv, tmp_path):
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import quadform; print(quadform.__file__)"],
                           cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(venv)), where  # the installed wheel, not the checkout

    listed = quadform(venv, tmp_path, "scenarios")
    assert listed.returncode == 0, listed.stderr
    assert "paper_iv_a" in listed.stdout and "paper_iv_b" in listed.stdout

    run = quadform(venv, tmp_path, "run", "paper_iv_a", "--quiet", "--summary", "s.json", "--out", "iv_a.mcap")
    assert run.returncode == 0, run.stderr
    import json

    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["completed"] and summary["followers"]["R1"]["safe"] and summary["followers"]["R2"]["safe"]
    assert 0.01 < summary["followers"]["R1"]["rms_e1_ss"] < 0.05  # Table 1, first row (paper: 0.0431)
    assert (tmp_path / "iv_a.mcap").stat().st_size > 100_000
    # nothing was compiled (numba would have written its index files into the empty cache): the
    # loop and the kernels came from the wheel, compiled for a generic CPU, and give the bits of
    # a run compiled here
    assert not list((tmp_path / ".cache").rglob("*.nbi"))
    # and it ran the wheel's run image (quadform.runimage): one refused would have had numba load
    # the shipped cache files and write an image of its own into the cache
    assert not list((tmp_path / ".cache").rglob("run_*.pkl"))
    here = tmp_path / "checkout.mcap"
    subprocess.run([sys.executable, "-m", "quadform.cli", "run", "paper_iv_a", "--quiet", "--out", str(here)],
                   cwd=ROOT, check=True, capture_output=True, text=True, timeout=900)
    assert (tmp_path / "iv_a.mcap").read_bytes() == here.read_bytes()

    built = quadform(venv, tmp_path, "fmu", "build")
    assert built.returncode == 0, built.stderr
    assert list((tmp_path / ".cache" / "fmus").glob("quadrotor_fmi2.fmu"))

    exported = quadform(venv, tmp_path, "fmu", "export", "hover_pd", "--block", "ctrl", "-o", "ctrl.fmu")
    assert exported.returncode == 0, exported.stderr  # the C wrappers and native_rt.c come from the wheel
    assert zipfile.ZipFile(tmp_path / "ctrl.fmu").namelist()

    copied = quadform(venv, tmp_path, "scenarios", "--copy", "paper_iv_a_rbsmc", str(tmp_path))
    assert copied.returncode == 0, copied.stderr
    check = quadform(venv, tmp_path, "validate", "paper_iv_a_rbsmc.yaml")  # extends the shipped base by name
    assert check.returncode == 0, check.stderr

    report = quadform(venv, tmp_path, "report", "--quick", "--out", "report")
    assert report.returncode == 0, report.stderr
    assert (tmp_path / "report").is_dir() and any((tmp_path / "report").iterdir())
