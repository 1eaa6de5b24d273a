"""Independent importers agree with fmpy-through-FmuBlock on the quadrotor FMU:

* ``fmus/testhost/fmi2_host.c``, a small FMI 2 host compiled here (dlopen, its own RK4 for
  Model Exchange with the engine's arithmetic, doStep for Co-Simulation);
* ``ecospy`` (a C++ co-simulation engine from PyPI; needs Debian's ``libtbb12``), FMI 2 and 3 CS.

Both drive the inputs a + b sin(w t) of ``tests.support.fmu.WAVES`` (libm ``sin`` on both
sides), so agreement is to rounding.
"""
from __future__ import annotations

import math
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadform import Simulator, SolverOptions
from quadform.fmu.build import FMUS_DIR, build_fmus, find_compiler, fmi_headers
from tests.support.fmu import WAVES, fmu_vs_native

OUTPUTS = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
INPUTS = {"F": ["F"], "tau": ["tau_1", "tau_2", "tau_3"], "d": ["d_1", "d_2", "d_3"],
          "tau_d": ["tau_d_1", "tau_d_2", "tau_d_3"]}
H, N = 1e-3, 1500


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["quadrotor"])}


def engine_run(path: Path, kind: str) -> np.ndarray:
    """FmuBlock result as (N+1, 12): p, v, q, dq at t_0 ... t_N."""
    r = Simulator(fmu_vs_native(path, kind).build(), SolverOptions(t_stop=N * H, dt=H)).run()
    return np.hstack([r[f"fmu.{p}"] for p in ("p", "v", "q", "dq")])


def variables(path: Path) -> dict[str, int]:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="session")
def host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    src = FMUS_DIR / "testhost" / "fmi2_host.c"
    subprocess.run([find_compiler(), "-O2", "-std=c99", "-Wall", "-Wextra", f"-I{fmi_headers()}", str(src), "-o", str(exe),
                    "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


@pytest.mark.parametrize("kind", ["me", "cs"])
def test_c_host_agrees_with_fmpy(fmus, host, kind, tmp_path):
    import fmpy

    path = fmus["quadrotor_fmi2"]
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp_path)
    lib = tmp_path / "binaries" / fmpy.platform / f"quadrotor{fmpy.sharedLibraryExtension}"
    from fmpy import read_model_description

    guid = read_model_description(str(path)).guid
    vr = variables(path)
    waves = [f"{vr[name]}~{a!r}:{b!r}:{w!r}" for port, names in INPUTS.items()
             for name, (a, b, w) in zip(names, WAVES[port][1])]
    proc = subprocess.run([str(host), str(lib), guid, kind, repr(H), str(N), "12",
                           ",".join(str(vr[o]) for o in OUTPUTS), *waves], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()])
    assert rows.shape == (N + 1, 13)
    np.testing.assert_allclose(rows[:, 0], np.arange(N + 1) * H, rtol=0, atol=1e-12)
    ours = engine_run(path, kind)
    np.testing.assert_allclose(rows[:, 1:], ours, rtol=0, atol=1e-12)
    assert np.ptp(rows[:, 7:10], axis=0).min() > 0.01  # the attitude moved: a real comparison


def test_c_host_reports_a_wrong_guid(fmus, host, tmp_path):
    import fmpy

    with zipfile.ZipFile(fmus["quadrotor_fmi2"]) as zf:
        zf.extractall(tmp_path)
    lib = tmp_path / "binaries" / fmpy.platform / f"quadrotor{fmpy.sharedLibraryExtension}"
    proc = subprocess.run([str(host), str(lib), "{wrong}", "cs", "0.001", "10", "12", "31"], capture_output=True, text=True)
    assert proc.returncode == 1 and "wrong GUID" in proc.stderr


@pytest.mark.parametrize("fmi", [2, 3])
def test_ecospy_agrees_with_fmpy(fmus, fmi):
    try:
        from ecospy import EcosSimulation, EcosSimulationStructure, SimulationListener
    except Exception as e:  # not installed, or libtbb12 missing
        pytest.skip(f"ecospy not importable ({type(e).__name__}: {e}); "
                    "install with `apt-get install -y libtbb12 && pip install ecospy`")
    path = fmus[f"quadrotor_fmi{fmi}"]

    class Drive(SimulationListener):
        """Before each step: record the outputs at t_k, set the inputs u(t_k) (held over the step)."""

        def __init__(self, sim):
            self.sim, self.rows = sim, []

        def pre(self, info):
            t = info.time
            self.rows.append([t] + [self.sim.get_real(f"quad::{o}") for o in OUTPUTS])
            for port, names in INPUTS.items():
                for name, (a, b, w) in zip(names, WAVES[port][1]):
                    self.sim.set_real(f"quad::{name}", a + b * math.sin(w * t))

    ss = EcosSimulationStructure()
    ss.add_model("quad", str(path))
    sim = EcosSimulation(structure=ss, step_size=H)
    drive = Drive(sim)
    sim.add_listener("drive", drive)
    sim.init()
    sim.step(N)
    final = [sim.get_time()] + [sim.get_real(f"quad::{o}") for o in OUTPUTS]
    sim.terminate()
    sim.free()
    rows = np.array(drive.rows + [final])
    assert rows.shape == (N + 1, 13)
    ours = engine_run(path, "cs")
    # ecospy accumulates t += h, so its sample times (and sin(w t)) differ from k h in the last bits
    np.testing.assert_allclose(rows[:, 0], np.arange(N + 1) * H, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 1:], ours, rtol=0, atol=1e-9)
    assert np.ptp(rows[:, 7:10], axis=0).min() > 0.01
