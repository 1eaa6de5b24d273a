"""Small blocks and diagrams shared by the FMU tests and ``tools/bench_fmu.py``: smooth input
signals, a hover controller, and the quadrotor FMU wired next to the native plant (1)-(3)."""
from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadform import Block, Diagram, Param

#: port map that gives the quadrotor FMU the ports of QuadrotorPlant, with F in place of u(F)
QUADROTOR_PORT_MAP: dict[str, dict[str, Any]] = {
    "inputs": {"F": "F", "tau": ["tau_1", "tau_2", "tau_3"], "d": ["d_1", "d_2", "d_3"],
               "tau_d": ["tau_d_1", "tau_d_2", "tau_d_3"]},
    "outputs": {"p": ["x", "y", "z"], "v": ["vx", "vy", "vz"], "q": ["phi", "theta", "psi"],
                "dq": ["dphi", "dtheta", "dpsi"]},
}

#: the inputs of the comparisons: (a, b, w) of a + b sin(w t) per entry, crossing F_max and F_min
WAVES: dict[str, tuple[str, list[tuple[float, float, float]]]] = {
    "F": ("N", [(60.0, 50.0, 2.0)]),
    "tau": ("N*m", [(0.0, 0.02, 3.0), (0.005, 0.015, 2.0), (0.0, 0.01, 1.0)]),
    "d": ("N", [(0.1, 0.2, 1.5), (-0.1, 0.3, 0.7), (0.0, 0.5, 2.5)]),
    "tau_d": ("N*m", [(0.0, 0.002, 5.0), (0.001, 0.0, 0.0), (0.0, 0.003, 4.0)]),
}


class Wave(Block):
    """y_i = a_i + b_i sin(w_i (t - delay)) per entry; ``sample_time`` makes it a sampled (ZOH)
    source whose value is computed at its hits and held in between. Uses ``math.sin`` (the C
    library's sin), so a C host computing the same expression gets the same bits."""

    type_name = "wave"
    summary = "sum of a constant and a sine per entry (test signal)"
    params = (
        Param("terms", "any", None, "list of (a, b, w) per entry; one entry = scalar port", required=True),
        Param("unit", "str", "1", "unit of the output"),
        Param("delay", "float", 0.0, "time shift of the sine", unit="s"),
        Param("sample_time", "float", None, "if set: a sampled source (outputs held between hits)", unit="s", positive=True),
        Param("vector", "bool", False, "vector port even for one entry"),
    )

    def setup(self, p: Any) -> None:
        self._terms = [tuple(float(c) for c in term) for term in p.terms]
        n = len(self._terms)
        self.add_output("y", n if (n > 1 or p.vector) else (), p.unit, "a + b sin(w (t - delay))", depends=())
        if p.sample_time is not None:
            self.declare_state([0.0], ["hold"], sample_time=p.sample_time)

    def value(self, t: float) -> np.ndarray:
        s = t - self.p.delay
        return np.array([a + b * math.sin(w * s) for a, b, w in self._terms])

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        y = self.value(t)
        return (y if y.size > 1 or p.vector else float(y[0]),)

    def update(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        return x


class HoverPD(Block):
    """A small hover controller for the closed loops of the tests and the benchmark: altitude PD
    through the thrust F = m (g + kp (z_ref - z) - kd vz) / (cos phi cos theta) and attitude PD
    tau = -k_q q - k_dq dq (not the paper's controller; just something that closes the loop)."""

    type_name = "hover_pd"
    summary = "hover PD controller (tests, benchmark)"
    params = (
        Param("z_ref", "float", 1.0, "altitude set point", unit="m"),
        Param("m", "float", 4.34, "mass", unit="kg", positive=True),
        Param("g", "float", 9.8, "gravity", unit="m/s^2"),
        Param("kp", "float", 4.0, "altitude stiffness", unit="1/s^2"),
        Param("kd", "float", 3.0, "altitude damping", unit="1/s"),
        Param("k_q", "float", 2.0, "attitude stiffness", unit="N*m/rad"),
        Param("k_dq", "float", 0.6, "attitude damping", unit="N*m*s/rad"),
    )

    def setup(self, p: Any) -> None:
        self.add_input("p", 3, "m", "position")
        self.add_input("v", 3, "m/s", "velocity")
        self.add_input("q", 3, "rad", "Euler angles")
        self.add_input("dq", 3, "rad/s", "Euler-angle rates")
        self.add_output("F", (), "N", "commanded thrust")
        self.add_output("tau", 3, "N*m", "control torque")

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        pos, vel, q, dq = u
        tilt = max(0.5, math.cos(q[0]) * math.cos(q[1]))
        F = p.m * (p.g + p.kp * (p.z_ref - pos[2]) - p.kd * vel[2]) / tilt
        return F, -p.k_q * q - p.k_dq * dq


def add_waves(d: Diagram, prefix: str = "", delay: float = 0.0, sample_time: float | None = None,
              names: Sequence[str] = tuple(WAVES)) -> dict[str, str]:
    """Add one Wave block per entry of WAVES; return {input name: "block.y"}."""
    out = {}
    for name in names:
        unit, terms = WAVES[name]
        extra = {"sample_time": sample_time} if sample_time is not None else {}
        d.add(Wave(f"{prefix}{name}_src", terms=terms, unit=unit, delay=delay, **extra))
        out[name] = f"{prefix}{name}_src.y"
    return out


def fmu_vs_native(fmu_path: str | Path, kind: str = "me", step: float | None = None, native_delay: float = 0.0,
                  native_sample_time: float | None = None, **fmu_params: Any) -> Diagram:
    """The quadrotor FMU (block ``fmu``) and QuadrotorPlant + ThrustSaturation (``plant``, ``sat``)
    driven by the inputs WAVES (the native side optionally delayed or sampled)."""
    from quadform.fmu.block import FmuBlock
    from quadform_blocks.plant import QuadrotorPlant
    from quadform_blocks.saturation import ThrustSaturation

    d = Diagram("fmu_vs_native")
    src = add_waves(d)
    nat = src if native_delay == 0.0 and native_sample_time is None else add_waves(
        d, "nat_", delay=native_delay, sample_time=native_sample_time)
    if step is not None:
        fmu_params["step"] = step
    d.add(FmuBlock("fmu", path=str(fmu_path), kind=kind, port_map=QUADROTOR_PORT_MAP, **fmu_params))
    d.add(ThrustSaturation("sat"))
    d.add(QuadrotorPlant("plant"))
    for name, s in src.items():
        d.connect(s, f"fmu.{name}")
    d.connect(nat["F"], "sat.F")
    d.connect("sat.u", "plant.u")
    for name in ("tau", "d", "tau_d"):
        d.connect(nat[name], f"plant.{name}")
    return d


def closed_loop(plant: str, fmu_path: str | Path | None = None, kind: str = "me", step: float | None = None) -> Diagram:
    """HoverPD around one airframe: ``plant`` is "native" (QuadrotorPlant + ThrustSaturation) or
    "fmu" (the quadrotor FMU); disturbances zero. The plant block is called ``plant``."""
    from quadform.fmu.block import FmuBlock
    from quadform.stdblocks import Constant
    from quadform_blocks.plant import QuadrotorPlant
    from quadform_blocks.saturation import ThrustSaturation

    d = Diagram(f"loop_{plant}")
    d.add(HoverPD("ctrl"))
    d.add(Constant("d0", value=[0.0, 0.0, 0.0], unit="N"))
    d.add(Constant("td0", value=[0.0, 0.0, 0.0], unit="N*m"))
    if plant == "native":
        d.add(ThrustSaturation("sat"))
        d.add(QuadrotorPlant("plant", q0=[0.1, -0.05, 0.2]))
        d.connect("ctrl.F", "sat.F")
        d.connect("sat.u", "plant.u")
    else:
        extra = {"step": step} if step is not None else {}
        d.add(FmuBlock("plant", path=str(fmu_path), kind=kind, port_map=QUADROTOR_PORT_MAP,
                       parameters={"phi0": 0.1, "theta0": -0.05, "psi0": 0.2}, **extra))
        d.connect("ctrl.F", "plant.F")
    d.connect("ctrl.tau", "plant.tau")
    d.connect("d0.y", "plant.d")
    d.connect("td0.y", "plant.tau_d")
    for port in ("p", "v", "q", "dq"):
        d.connect(f"plant.{port}", f"ctrl.{port}")
    return d


def rebuilt_from_sources(fmu: Path, tmp_path: Path) -> Path:
    """``fmu`` without its binaries, rebuilt by ``fmpy compile`` from the sources it carries
    (asserting that the compile succeeds); the rebuilt file, in ``tmp_path``."""
    stripped = tmp_path / fmu.name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(stripped, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    proc = subprocess.run([sys.executable, "-m", "fmpy", "compile", str(stripped)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return stripped
