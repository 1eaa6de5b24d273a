"""A foreign-looking FMU (fmus/testmodels/pointmass: Modelica-style names such as body.r_0[1],
thrust_in, units m/s2 and N.s/m) fits a quadform diagram through a port map alone."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadform import Diagram, Simulator, SolverOptions
from quadform.errors import BuildError
from quadform.fmu.block import FmuBlock
from quadform.fmu.build import build_fmus
from quadform.stdblocks import Constant, Gain, Sum

PORT_MAP = {
    "inputs": {"thrust": "thrust_in", "f": ["f_ext[1]", "f_ext[2]", "f_ext[3]"]},
    "outputs": {"p": ["body.r_0[1]", "body.r_0[2]", "body.r_0[3]"],
                "v": ["body.v_0[1]", "body.v_0[2]", "body.v_0[3]"],
                "a": ["body.a_0[1]", "body.a_0[2]", "body.a_0[3]"]},
}
M, CD, G = 2.0, 0.2, 9.81


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    return {p.stem: p for p in build_fmus(models=["pointmass"])}


def analytic(t: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """m r'' = F - c_d r' from rest: v = F/c (1 - e^{-c t/m}), r = F/c (t - m/c (1 - e^{-c t/m}))."""
    e = 1.0 - np.exp(-CD * t[:, None] / M)
    return force / CD * (t[:, None] - M / CD * e), force / CD * e


def diagram(path: Path, kind: str) -> Diagram:
    d = Diagram("pm")
    d.add(Constant("thrust", value=25.0, unit="N"))
    d.add(Constant("f", value=[0.3, -0.2, 0.1], unit="N"))
    d.add(FmuBlock("body", path=str(path), kind=kind, port_map=PORT_MAP, parameters={"body.m": M}))
    d.add(Constant("ref", value=[1.0, 2.0, 3.0], unit="m"))
    d.add(Sum("err", signs="+-", size=3, unit="m"))  # quadform's own blocks take the FMU's ports
    d.connect("thrust.y", "body.thrust")
    d.connect("f.y", "body.f")
    d.connect("ref.y", "err.u1")
    d.connect("body.p", "err.u2")
    return d


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("kind", ["me", "cs"])
def test_point_mass_through_a_port_map(fmus, fmi, kind):
    b = FmuBlock("b", path=str(fmus[f"pointmass_fmi{fmi}"]), kind=kind, port_map=PORT_MAP)
    assert [(q.name, q.shape, q.unit) for q in b.inputs] == [("thrust", (), "N"), ("f", (3,), "N")]
    assert [(q.name, q.shape, q.unit) for q in b.outputs] == [("p", (3,), "m"), ("v", (3,), "m/s"), ("a", (3,), "m/s^2")]
    r = Simulator(diagram(fmus[f"pointmass_fmi{fmi}"], kind).build(), SolverOptions(t_stop=2.0, dt=1e-3)).run()
    force = np.array([0.3, -0.2, 25.0 + 0.1 - M * G])
    p, v = analytic(r.t, force)
    np.testing.assert_allclose(r["body.p"], p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r["body.v"], v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r["err.y"], np.array([1.0, 2.0, 3.0]) - r["body.p"], rtol=0, atol=0)
    acc = (force - CD * r["body.v"]) / M
    np.testing.assert_allclose(r["body.a"][1:], acc[1:], rtol=0, atol=1e-9)


def test_feedthrough_comes_from_the_model_structure(fmus):
    b = FmuBlock("b", path=str(fmus["pointmass_fmi2"]), port_map=PORT_MAP)
    assert b.depends_on("p") == () and b.depends_on("v") == ()
    assert b.depends_on("a") == ("thrust", "f")
    only_thrust = FmuBlock("c", path=str(fmus["pointmass_fmi3"]),
                           port_map={"inputs": {"thrust": "thrust_in"}, "outputs": {"az": "body.a_0[3]"}})
    assert only_thrust.depends_on("az") == ("thrust",)


def feedback(path: Path, out: str, unit: str) -> Diagram:
    """thrust = m g + k (z_ref - out): an altitude loop closed through the FMU's output ``out``.

    (Feedthrough is per block in quadform's evaluation order, so the loop through the state z
    maps only z: an unused feedthrough output on the same block would make it a loop too.)"""
    var = {"z": "body.r_0[3]", "az": "body.a_0[3]"}[out]
    d = Diagram("loop")
    d.add(FmuBlock("body", path=str(path), port_map={"inputs": {"thrust": "thrust_in"}, "outputs": {out: var}},
                   parameters={"body.c_d": 3.0}))
    d.add(Gain("k", k=-8.0, unit_in=unit, unit_out="N"))
    d.add(Constant("hover", value=1.5 * G + 8.0, unit="N"))
    d.add(Sum("F", signs="++", unit="N"))
    d.connect(f"body.{out}", "k.u")
    d.connect("k.y", "F.u1")
    d.connect("hover.y", "F.u2")
    d.connect("F.y", "body.thrust")
    return d


def test_closed_loop_through_a_state_output(fmus):
    r = Simulator(feedback(fmus["pointmass_fmi2"], "z", "m").build(), SolverOptions(t_stop=30.0, dt=1e-2)).run()
    assert r["body.z"][-1] == pytest.approx(1.0, abs=1e-3)  # default mass 1.5 kg: settles where thrust = m g
    assert r["body.z"].max() > 1.0 + 1e-3  # after an overshoot: the loop really acted


def test_feedback_of_a_feedthrough_output_is_an_algebraic_loop(fmus):
    with pytest.raises(BuildError, match="algebraic loop"):
        feedback(fmus["pointmass_fmi2"], "az", "m/s^2").build()


def test_units_are_checked_at_the_connection(fmus):
    d = Diagram("units")
    d.add(FmuBlock("body", path=str(fmus["pointmass_fmi3"]), port_map={"outputs": {"v": ["body.v_0[1]", "body.v_0[2]", "body.v_0[3]"]},
                                                                       "inputs": {}}))
    d.add(Sum("s", signs="+", size=3, unit="m"))
    d.connect("body.v", "s.u1")
    with pytest.raises(BuildError, match=r"unit mismatch: body\.v is in 'm/s' but s\.u1 expects 'm'"):
        d.build()


def test_unmapped_inputs_keep_their_parameter_value(fmus):
    d = Diagram("free")
    d.add(FmuBlock("body", path=str(fmus["pointmass_fmi2"]), kind="cs",
                   port_map={"inputs": {}, "outputs": {"v": ["body.v_0[1]", "body.v_0[2]", "body.v_0[3]"]}},
                   parameters={"f_ext[1]": 0.6, "thrust_in": 1.5 * G}))
    r = Simulator(d.build(), SolverOptions(t_stop=1.0, dt=1e-3)).run()
    e = 1.0 - np.exp(-CD * r.t / 1.5)
    np.testing.assert_allclose(r["body.v"][:, 0], 0.6 / CD * e, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r["body.v"][:, 2], 0.0, rtol=0, atol=1e-12)  # thrust balances gravity
