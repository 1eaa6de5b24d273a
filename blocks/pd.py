"""A simple hierarchical PD position controller (hover / waypoint), for tests and benchmarks.

Not the paper's method: a plain baseline that needs no formation geometry. Outer loop:
a_c = kp (p_ref - p) - kd v + G; thrust F = m ||a_c|| (projected on the body axis), desired
roll/pitch from the direction of a_c (ZYX angles, yaw psi_d), clipped to ``max_tilt_deg``.
Inner loop: tau = J (kq (q_d - q) - kdq q').
"""
from __future__ import annotations

import math

from quadform import Block, Param
from quadform.kernel import Kernel, jitable, py_output


@jitable
def pd_hover_output(t, x, p_ref, p, v, q, dq, P, F, tau):
    """Kernel of ``PDPositionController`` (module docstring), written entry by entry.

    P = (kp, kd, kq, kdq, m, J, g, psi_d, max tilt in rad). ``hypot`` is written as a square
    root so that Python and numba give the same bits.
    """
    kp, kd, kq, kdq, m, J, g, psi, tilt = P
    ax = kp[0] * (p_ref[0] - p[0]) - kd[0] * v[0]
    ay = kp[1] * (p_ref[1] - p[1]) - kd[1] * v[1]
    az = kp[2] * (p_ref[2] - p[2]) - kd[2] * v[2] + g
    cps, sps = math.cos(psi), math.sin(psi)
    fwd = ax * cps + ay * sps
    theta_d = math.atan2(fwd, az)
    phi_d = math.atan2(ax * sps - ay * cps, math.sqrt(az * az + fwd * fwd))
    theta_d = -tilt if theta_d < -tilt else (tilt if theta_d > tilt else theta_d)
    phi_d = -tilt if phi_d < -tilt else (tilt if phi_d > tilt else phi_d)
    # F = m a . R(q), R(q) the body z axis of (1) (plant.thrust_direction)
    sph, cph = math.sin(q[0]), math.cos(q[0])
    sth, cth = math.sin(q[1]), math.cos(q[1])
    sq, cq = math.sin(q[2]), math.cos(q[2])
    F[0] = m * (ax * (sq * sph + cq * sth * cph) + ay * (sq * sth * cph - cq * sph) + az * (cth * cph))
    tau[0] = J[0] * (kq[0] * (phi_d - q[0]) - kdq[0] * dq[0])
    tau[1] = J[1] * (kq[1] * (theta_d - q[1]) - kdq[1] * dq[1])
    tau[2] = J[2] * (kq[2] * (psi - q[2]) - kdq[2] * dq[2])
    return 0


class PDPositionController(Block):
    type_name = "pd_hover"
    summary = "hierarchical PD position controller (baseline for tests/benchmarks)"
    params = (
        Param("kp", "vector", [2.0, 2.0, 4.0], "position gain", unit="1/s^2", shape=(3,), broadcast=True, low=0.0),
        Param("kd", "vector", [2.5, 2.5, 4.0], "velocity gain", unit="1/s", shape=(3,), broadcast=True, low=0.0),
        Param("kq", "vector", [60.0, 60.0, 20.0], "attitude gain", unit="1/s^2", shape=(3,), broadcast=True, low=0.0),
        Param("kdq", "vector", [14.0, 14.0, 8.0], "attitude-rate gain", unit="1/s", shape=(3,), broadcast=True, low=0.0),
        Param("m", "float", 4.34, "nominal mass", unit="kg", positive=True),
        Param("J", "vector", [0.082, 0.0845, 0.1377], "nominal inertia", unit="kg*m^2", shape=(3,), positive=True),
        Param("g", "float", 9.8, "gravity", unit="m/s^2", low=0.0),
        Param("psi_d", "float", 0.0, "desired yaw", unit="rad"),
        Param("max_tilt_deg", "float", 35.0, "limit of the desired roll and pitch", unit="deg", positive=True, high=89.0),
    )

    def setup(self, p) -> None:
        self.add_input("p_ref", 3, "m", "position reference")
        self.add_input("p", 3, "m", "position")
        self.add_input("v", 3, "m/s", "velocity")
        self.add_input("q", 3, "rad", "Euler angles")
        self.add_input("dq", 3, "rad/s", "Euler-angle rates")
        self.add_output("F", (), "N", "thrust command")
        self.add_output("tau", 3, "N*m", "torque command")
        self._tilt = math.radians(p.max_tilt_deg)

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]

    def kernel(self) -> Kernel:
        p = self.p
        return Kernel((p.kp, p.kd, p.kq, p.kdq, p.m, p.J, p.g, p.psi_d, self._tilt), output=pd_hover_output)
