"""quadform.analysis.trim: hover and a steady climb of the plant (1)-(2), held open-loop."""
from __future__ import annotations

import numpy as np
import pytest

import quadform
from quadform.analysis import trim
from quadform.errors import ParamError

from .test_linearize import PSI, G, M, analytic_hover, plant_yaml

FREE = ["plant.u", "plant.tau", "plant.phi", "plant.theta"]
#: a start away from the answer, so that the solver has work to do
GUESS = {"plant.u": 30.0, "plant.phi": 0.1, "plant.theta": -0.05, "plant.tau": [0.01, -0.02, 0.03]}


def test_hover_trim_gives_mg_and_level_attitude():
    tr = trim(plant_yaml(u=30.0), inputs=["plant.u", "plant.tau"], free=FREE, guess=GUESS)
    assert tr.success, tr.message
    assert tr.residual < 1e-12
    assert tr.op.value("plant.u") == pytest.approx(M * G, abs=1e-9)  # u = m g
    for n in ("plant.phi", "plant.theta", "plant.tau[0]", "plant.tau[1]", "plant.tau[2]"):
        assert abs(tr.op.value(n)) < 1e-10, n
    assert tr.op.value("plant.psi") == PSI  # fixed at the scenario's value
    A, B = analytic_hover(PSI)
    sys = tr.linearize()
    np.testing.assert_allclose(sys.A, A, atol=1e-8)
    np.testing.assert_allclose(sys.B, B, atol=1e-8)


def test_steady_climb_holds_for_10_s_open_loop():
    T, VZ = 10.0, 1.0
    tr = trim(plant_yaml(u=30.0), inputs=["plant.u", "plant.tau"], free=FREE, guess=GUESS,
              fix={"plant.vz": VZ}, derivatives={"plant.z": VZ})
    assert tr.success and tr.residual < 1e-12, (tr.residual, tr.worst)
    u = tr.op.value("plant.u")
    tau = [tr.op.value(f"plant.tau[{i}]") for i in range(3)]
    q0 = [tr.op.value(n) for n in ("plant.phi", "plant.theta", "plant.psi")]
    text = plant_yaml(u=u, tau=tau, q0=q0).replace("p0: [1, 2, 3],", f"p0: [1, 2, 3], v0: [0, 0, {VZ}],")
    text = text.replace("time: {stop: 10.0, step: 0.001}", "time: {stop: 10.0, step: 0.01}\nsolver: {method: rk4, engine: python}")
    res = quadform.run(text)
    p = res["plant.p"]
    line = np.array([1.0, 2.0, 3.0]) + np.outer(res.t, [0.0, 0.0, VZ])
    # an acceleration error a (<= the trim residual r) moves p by a T^2 / 2; RK4 integrates the
    # resulting polynomial exactly, so beyond that only rounding (~1e3 steps of ~1e-15) remains
    bound = 0.5 * max(tr.residual, 1e-15) * T**2 + 1e-10
    assert res.t[-1] == pytest.approx(T)
    assert np.abs(p - line).max() <= bound, (np.abs(p - line).max(), bound)
    assert np.abs(res["plant.q"] - q0).max() <= bound


def test_trim_names_unknown_variables():
    with pytest.raises(ParamError, match=r"free: 'plant\.nope' names no state or cut input; they are: plant\.x"):
        trim(plant_yaml(), inputs=["plant.u"], free=["plant.nope"])
    with pytest.raises(ParamError, match=r"fix: 'plant\.tau' names 3 values but 2 are given"):
        trim(plant_yaml(), inputs=["plant.tau"], free=["plant.u"], fix={"plant.tau": [0, 0]})


def test_steady_turn_bank_angle_and_circle():
    """A level coordinated turn at speed V, yaw rate w (v along x at psi = 0): the centripetal
    acceleration V w along +y needs -sin(phi) u/m = V w and cos(phi) u/m = g, so phi = -atan(V w / g),
    u = m sqrt(g^2 + (V w)^2), theta = 0, tau = 0 (the Coriolis terms vanish with only psi' != 0).
    Held open-loop the model's yaw symmetry keeps it on the circle of radius V / w."""
    V, W, T = 2.0, 0.5, 10.0
    tr = trim(plant_yaml(u=30.0, q0=(0, 0, 0), dq0=(0, 0, W)), inputs=["plant.u", "plant.tau"], free=FREE, guess=GUESS,
              fix={"plant.vx": V}, derivatives={"plant.x": V, "plant.vy": V * W, "plant.psi": W})
    assert tr.success and tr.residual < 1e-12, (tr.residual, tr.worst)
    assert tr.op.value("plant.phi") == pytest.approx(-np.arctan(V * W / G), abs=1e-10)
    assert tr.op.value("plant.u") == pytest.approx(M * np.hypot(G, V * W), abs=1e-9)
    assert abs(tr.op.value("plant.theta")) < 1e-10 and max(abs(tr.op.value(f"plant.tau[{i}]")) for i in range(3)) < 1e-10
    u = tr.op.value("plant.u")
    q0 = [tr.op.value(n) for n in ("plant.phi", "plant.theta", "plant.psi")]
    text = plant_yaml(u=u, q0=q0, dq0=(0, 0, W)).replace("p0: [1, 2, 3],", f"p0: [1, 2, 3], v0: [{V}, 0, 0],")
    text = text.replace("time: {stop: 10.0, step: 0.001}", "time: {stop: 10.0, step: 0.01}\nsolver: {method: rk4, engine: python}")
    res = quadform.run(text)
    p = res["plant.p"]
    r = V / W
    radius = np.hypot(p[:, 0] - 1.0, p[:, 1] - (2.0 + r))  # centre at (1, 2 + r)
    # RK4's global error on a rotation at w h = 5e-3 is ~ T V w^4 h^4 ~ 1e-9 here; 1e-7 leaves margin
    assert np.abs(radius - r).max() < 1e-7
    assert np.abs(p[:, 2] - 3.0).max() < 1e-7
    ang = np.unwrap(np.arctan2(p[:, 1] - (2.0 + r), p[:, 0] - 1.0))
    assert ang[-1] - ang[0] == pytest.approx(W * T, abs=1e-7)  # at the yaw rate
