"""A simple hierarchical PD position controller (hover / waypoint), for tests and benchmarks.

Not the paper's method: a plain baseline that needs no formation geometry. Outer loop:
a_c = kp (p_ref - p) - kd v + G; thrust F = m ||a_c|| (projected on the body axis), desired
roll/pitch from the direction of a_c (ZYX angles, yaw psi_d), clipped to ``max_tilt_deg``.
Inner loop: tau = J (kq (q_d - q) - kdq q').
"""
from __future__ import annotations

import math

import numpy as np

from quadform import Block, Param
from quadform_blocks.plant import thrust_direction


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
        p_ref, pos, vel, q, dq = u
        a = p.kp * (p_ref - pos) - p.kd * vel
        a[2] += p.g
        psi = p.psi_d
        ax, ay, az = a
        theta_d = math.atan2(ax * math.cos(psi) + ay * math.sin(psi), az)
        phi_d = math.atan2(ax * math.sin(psi) - ay * math.cos(psi), math.hypot(az, ax * math.cos(psi) + ay * math.sin(psi)))
        theta_d = min(max(theta_d, -self._tilt), self._tilt)
        phi_d = min(max(phi_d, -self._tilt), self._tilt)
        F = p.m * float(a @ thrust_direction(q[0], q[1], q[2]))
        tau = p.J * (p.kq * (np.array([phi_d, theta_d, psi]) - q) - p.kdq * dq)
        return F, tau
