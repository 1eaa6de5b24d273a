"""Linearizing through the airframe Model Exchange FMU gives the native plant's result."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadform.analysis import linearize, trim
from quadform.errors import ParamError
from quadform.fmu.build import build_fmus

from .test_linearize import PSI, G, M, analytic_hover, plant_yaml

PORT_MAP = ("{inputs: {u: F, tau: [tau_1, tau_2, tau_3], d: [d_1, d_2, d_3], tau_d: [tau_d_1, tau_d_2, tau_d_3]}, "
            "outputs: {p: [x, y, z], v: [vx, vy, vz], q: [phi, theta, psi], dq: [dphi, dtheta, dpsi]}}")


@pytest.fixture(scope="module")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["quadrotor"])}


def fmu_yaml(path: Path, kind: str = "me", q0=(0.0, 0.0, PSI), dq0=(0.0, 0.0, 0.0), u: float = M * G) -> str:
    """``plant_yaml`` with the plant replaced by the FMU (same parameters, same initial state)."""
    params = (f"{{path: '{path}', kind: {kind}, port_map: {PORT_MAP}, parameters: {{x0: 1, y0: 2, z0: 3, "
              f"phi0: {q0[0]}, theta0: {q0[1]}, psi0: {q0[2]}, dphi0: {dq0[0]}, dtheta0: {dq0[1]}, dpsi0: {dq0[2]}}}}}")
    text = plant_yaml(u=u, q0=q0, dq0=dq0)
    start = text.index("  plant: {type: quadrotor")
    end = text.index("\n", start)
    return text[:start] + f"  plant: {{type: fmu, params: {params}}}" + text[end:]


@pytest.mark.parametrize("fmi", [2, 3])
def test_me_fmu_hover_equals_native_and_analytic(fmus, fmi):
    fmu = fmus[f"quadrotor_fmi{fmi}"]
    ports = dict(inputs=["plant.u", "plant.tau", "plant.d", "plant.tau_d"], outputs=["plant.p", "plant.q"])
    native = linearize(plant_yaml(), **ports)
    through = linearize(fmu_yaml(fmu), **ports)
    assert through.state_labels == native.state_labels and through.input_labels == native.input_labels
    # same C arithmetic as the native kernel entry by entry, same differences: identical up to the
    # rounding of the two evaluations (eps |f| / h ~ 4e-10, module docstring of linearize)
    for a, b in zip((through.A, through.B, through.C, through.D), (native.A, native.B, native.C, native.D)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    A, B = analytic_hover(PSI)
    np.testing.assert_allclose(through.A, A, atol=1e-8)
    np.testing.assert_allclose(through.B[:, :4], B, atol=1e-8)


def test_me_fmu_off_hover_and_trim(fmus):
    fmu = fmus["quadrotor_fmi2"]
    q0, dq0 = (0.2, -0.1, 0.4), (0.5, -0.3, 0.8)
    native = linearize(plant_yaml(u=50.0, q0=q0, dq0=dq0), inputs=["plant.u", "plant.tau"])
    through = linearize(fmu_yaml(fmu, q0=q0, dq0=dq0, u=50.0), inputs=["plant.u", "plant.tau"])
    np.testing.assert_allclose(through.A, native.A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(through.B, native.B, rtol=0, atol=1e-9)
    tr = trim(fmu_yaml(fmu, u=30.0), inputs=["plant.u", "plant.tau"], free=["plant.u", "plant.tau", "plant.phi", "plant.theta"],
              guess={"plant.phi": 0.1}, fix={"plant.vz": 1.0}, derivatives={"plant.z": 1.0})
    assert tr.success and abs(tr.op.value("plant.u") - M * G) < 1e-9


def test_cs_fmu_is_refused(fmus):
    with pytest.raises(ParamError, match=r"block 'plant' is co-simulation: only continuous-time diagrams can be linearized"):
        linearize(fmu_yaml(fmus["quadrotor_fmi2"], kind="cs"), inputs=["plant.u"])
