"""The quadrotor rigid-body model (1)-(2) of the paper, as a block."""
from __future__ import annotations

import math

import numpy as np

from quadform import Block, Param
from quadform.kernel import Kernel, jitable

STATE_NAMES = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]


@jitable
def thrust_direction(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(q) of (1): the body z axis in the inertial frame (ZYX Euler angles)."""
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    sps, cps = math.sin(psi), math.cos(psi)
    return np.array([sps * sph + cps * sth * cph, sps * sth * cph - cps * sph, cth * cph])


@jitable
def coriolis(dq: np.ndarray, J: np.ndarray, form: str = "physical") -> np.ndarray:
    """C(q') of (2). ``form="as_printed"`` uses the paper's first entry (Jx - Jz) th' psi';
    ``"physical"`` uses (Jy - Jz) th' psi' (ERRATA 6), the only choice for which the torque-free
    motion conserves the kinetic energy 1/2 q'^T J q' (see tests/test_blocks_physics.py)."""
    return coriolis_coded(dq, J, CORIOLIS_PHYSICAL if form == "physical" else CORIOLIS_AS_PRINTED)


#: integer codes of ``coriolis`` for the kernel
CORIOLIS_PHYSICAL, CORIOLIS_AS_PRINTED = 0, 1


@jitable
def coriolis_coded(dq: np.ndarray, J: np.ndarray, form: int) -> np.ndarray:
    """``coriolis`` with the form as its integer code, for kernels: a string compared in a
    kernel makes numba compile its unicode support (~2.5 s of a cold RB-SMC compile)."""
    Jx, Jy, Jz = J
    dphi, dth, dpsi = dq
    c1 = ((Jy - Jz) if form == CORIOLIS_PHYSICAL else (Jx - Jz)) * dth * dpsi
    return np.array([c1, (Jz - Jx) * dphi * dpsi, (Jx - Jy) * dphi * dth])


@jitable
def plant_output(t, x, u, tau, d, tau_d, P, p, v, q, dq):
    """Kernel: the outputs p, v, q, q' are the state (no feedthrough)."""
    for i in range(3):
        p[i] = x[i]
        v[i] = x[3 + i]
        q[i] = x[6 + i]
        dq[i] = x[9 + i]
    return 0


@jitable
def plant_derivatives(t, x, u, tau, d, tau_d, P, dx):
    """Kernel: (1) p'' = R(q) u/m + d/m - G and (2) q'' = J^-1 (C(q') + tau + tau_d).

    The same arithmetic as ``thrust_direction`` and ``coriolis`` (entry by entry).
    P = (m, J, g, coriolis code).
    """
    m, J, g, form = P
    sph, cph = math.sin(x[6]), math.cos(x[6])
    sth, cth = math.sin(x[7]), math.cos(x[7])
    sps, cps = math.sin(x[8]), math.cos(x[8])
    k = u / m
    dx[0] = x[3]
    dx[1] = x[4]
    dx[2] = x[5]
    dx[3] = (sps * sph + cps * sth * cph) * k + d[0] / m
    dx[4] = (sps * sth * cph - cps * sph) * k + d[1] / m
    dx[5] = (cth * cph) * k + d[2] / m - g
    Jx, Jy, Jz = J[0], J[1], J[2]
    dphi, dth, dpsi = x[9], x[10], x[11]
    c1 = ((Jy - Jz) if form == CORIOLIS_PHYSICAL else (Jx - Jz)) * dth * dpsi
    c2 = (Jz - Jx) * dphi * dpsi
    c3 = (Jx - Jy) * dphi * dth
    dx[6] = dphi
    dx[7] = dth
    dx[8] = dpsi
    dx[9] = (c1 + tau[0] + tau_d[0]) / Jx
    dx[10] = (c2 + tau[1] + tau_d[1]) / Jy
    dx[11] = (c3 + tau[2] + tau_d[2]) / Jz
    return 0


class QuadrotorPlant(Block):
    """Quadrotor (1)-(2): m p'' = R(q) u + d - m G,  J q'' = C(q') + tau + tau_d."""

    type_name = "quadrotor"
    summary = "quadrotor rigid body (1)-(2); input is the already saturated thrust u(F)"
    params = (
        Param("m", "float", 4.34, "total mass [31]", unit="kg", positive=True),
        Param("J", "vector", [0.082, 0.0845, 0.1377], "diagonal inertia Jx, Jy, Jz [31]", unit="kg*m^2", shape=(3,), positive=True),
        Param("g", "float", 9.8, "gravitational acceleration", unit="m/s^2", low=0.0),
        Param("p0", "vector", [0.0, 0.0, 0.0], "initial position", unit="m", shape=(3,)),
        Param("v0", "vector", [0.0, 0.0, 0.0], "initial velocity", unit="m/s", shape=(3,)),
        Param("q0", "vector", [0.0, 0.0, 0.0], "initial Euler angles phi, theta, psi", unit="rad", shape=(3,)),
        Param("dq0", "vector", [0.0, 0.0, 0.0], "initial Euler-angle rates", unit="rad/s", shape=(3,)),
        Param("coriolis", "str", "physical", "first entry of C in (2): 'physical' (Jy-Jz, ERRATA 6) or 'as_printed' (Jx-Jz)", choices=("physical", "as_printed")),
    )

    def setup(self, p) -> None:
        self.add_input("u", (), "N", "saturated total thrust u(F) of (3)")
        self.add_input("tau", 3, "N*m", "control torque tau")
        self.add_input("d", 3, "N", "force disturbance d")
        self.add_input("tau_d", 3, "N*m", "torque disturbance tau_d")
        self.add_output("p", 3, "m", "position of the centre of mass", depends=())
        self.add_output("v", 3, "m/s", "velocity", depends=())
        self.add_output("q", 3, "rad", "Euler angles phi, theta, psi", depends=())
        self.add_output("dq", 3, "rad/s", "Euler-angle rates", depends=())
        self.declare_state(np.concatenate([p.p0, p.v0, p.q0, p.dq0]), STATE_NAMES)
        self._kp = (p.m, np.asarray(p.J, dtype=float), p.g,
                    CORIOLIS_PHYSICAL if p.coriolis == "physical" else CORIOLIS_AS_PRINTED)

    def output(self, t, x, u, p):
        return x[0:3], x[3:6], x[6:9], x[9:12]

    def derivatives(self, t, x, u, p):
        thrust, tau, d, tau_d = u
        dx = np.empty(12)
        plant_derivatives(t, x, float(thrust), tau, d, tau_d, self._kp, dx)
        return dx

    def kernel(self) -> Kernel:
        return Kernel(self._kp, output=plant_output, derivatives=plant_derivatives)
