"""Directional derivatives of the airframe ME FMU (fmi2/fmi3GetDirectionalDerivative) and the
block-by-block linearization that uses them (``quadform.analysis.blockwise``)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from quadform.analysis import Cut, linearize, operating_point
from quadform.analysis.blockwise import DIFFERENCES, EXACT
from quadform.analysis.differences import central_jacobian
from quadform.analysis.linearize import load
from quadform.errors import ParamError
from quadform.fmu.loader import open_fmu
from tests.support.cli import quadform

from .test_linearize import PSI, analytic_hover, plant_yaml
from .test_linearize_fmu import fmu_yaml, fmus  # noqa: F401 - the module fixture

IN = ["plant.u", "plant.tau", "plant.d", "plant.tau_d"]


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_fmu_declares_and_gives_directional_derivatives(fmus, fmi):  # noqa: F811
    """The FMU's forward-mode derivative (written by hand in model.c) against central
    differences of its own getDerivatives, at a random state far from hover."""
    path = fmus[f"quadrotor_fmi{fmi}"]
    assert open_fmu(path).provides_directional("me") and open_fmu(path).provides_directional("cs")
    rng = np.random.default_rng(7)
    q0, dq0 = tuple(rng.uniform(-0.8, 0.8, 3)), tuple(rng.uniform(-2, 2, 3))
    built, _ = load(fmu_yaml(path, q0=q0, dq0=dq0, u=57.0))
    plant = dict(built.blocks)["plant"]
    plant.start(0.0)
    try:
        x0 = plant.initialize(0.0, plant.x0, (), plant.p)
        u0 = (np.array(57.0), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
        A, B, C, D = plant.jacobian(0.0, x0, u0, plant.p)

        def f(z):
            return plant.derivatives(0.0, z[:12], (np.array(z[12]), z[13:16], z[16:19], z[19:22]), plant.p).copy()

        Jfd = central_jacobian(f, np.concatenate([x0, *[np.ravel(v) for v in u0]]))
        # differences err by ~1e-10 here (linearize's docstring); the derivative is exact
        np.testing.assert_allclose(np.hstack([A, B]), Jfd, rtol=0, atol=1e-8)
        assert np.abs(A).max() > 1 and np.count_nonzero(np.abs(A[9:12, 9:12]) > 1e-3) >= 4  # Coriolis terms present
        np.testing.assert_array_equal(C, np.eye(12))  # the outputs are the states
        np.testing.assert_array_equal(D, 0)
        # outside the thrust bounds (3) the saturation blocks the seed of F
        _, B_sat, _, _ = plant.jacobian(0.0, x0, (np.array(150.0), *u0[1:]), plant.p)
        assert np.all(B_sat[:, 0] == 0) and np.abs(B[:, 0]).max() > 0.1
    finally:
        plant.stop()


@pytest.mark.parametrize("fmi", [2, 3])
def test_linearize_through_the_fmu_uses_them_and_is_exact_at_hover(fmus, fmi):  # noqa: F811
    built, opt = load(fmu_yaml(fmus[f"quadrotor_fmi{fmi}"]))
    cut = Cut(built, IN, ["plant.p"])
    A, B, _, _ = cut.jacobians(operating_point(cut, opt))
    assert cut.method == "blockwise" and cut.sources["plant"] == EXACT and cut.sources["thrust"] == DIFFERENCES
    A0, B0 = analytic_hover(PSI)
    # exact: only rounding of the C arithmetic (u/m = m g / m), where differences give ~1e-10
    np.testing.assert_allclose(A, A0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(B[:, :4], B0, rtol=0, atol=1e-14)
    native = Cut(*[load(plant_yaml())[0]], IN, ["plant.p"])
    An, _, _, _ = native.jacobians(operating_point(native, opt))
    assert native.method == "differences" and 1e-13 < np.abs(An - A0).max() < 1e-8


def test_blockwise_equals_whole_diagram_differences_in_closed_loop():
    """hover_pd (PD + saturation + plant, 5 s in): the chain rule through the wiring gives what
    differences of the whole diagram give (both differences: agree to their error, ~1e-9)."""
    ref = linearize("hover_pd", at=5.0, inputs=["sat.F"], outputs=["plant.p"], method="differences")
    bw = linearize("hover_pd", at=5.0, inputs=["sat.F"], outputs=["plant.p"], method="blockwise")
    assert np.abs(ref.A).max() > 1
    for a, b in zip((bw.A, bw.B, bw.C, bw.D), (ref.A, ref.B, ref.C, ref.D)):
        np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-7)
    with pytest.raises(ParamError, match=r"method: expected one of auto, differences, blockwise, got 'exact'"):
        linearize("hover_pd", inputs=["sat.F"], method="exact")


def test_cli_reports_the_method_and_where_each_jacobian_came_from(fmus, tmp_path):  # noqa: F811
    f = tmp_path / "fmu_plant.yaml"
    f.write_text(fmu_yaml(fmus["quadrotor_fmi2"]))
    proc = quadform(["linearize", f, "--inputs", "plant.u,plant.tau", "--outputs", "plant.p", "--json"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["method"] == "blockwise" and doc["jacobians"]["plant"] == EXACT
    text = quadform(["linearize", f, "--inputs", "plant.u", "--outputs", "plant.p"])
    assert text.returncode == 0 and "method: blockwise (exact Jacobians from plant)" in text.stdout
    forced = json.loads(quadform(["linearize", f, "--inputs", "plant.u", "--method", "differences", "--json"]).stdout)
    assert forced["method"] == "differences"
    np.testing.assert_allclose(forced["A"], doc["A"], rtol=0, atol=1e-8)
