"""Batched blocks: n vehicles in one block, for swarms (N followers of one leader).

Each block carries ``n`` copies of a single-vehicle block, with ports that stack the n
vehicles (a 3-vector per vehicle becomes a port of 3n entries, vehicle j at ``3j:3j+3``; a
scalar per vehicle a port of n entries). Their kernels loop over the vehicles and call the
single-vehicle kernels (``plant_derivatives``, ``pd_hover_output``, ``saturate``), so vehicle j
of a batched block computes exactly what the single block computes. One diagram of five
batched blocks then simulates a swarm of any size with a cost per vehicle that does not grow
with n (no per-vehicle block dispatch, no per-vehicle wiring).

State of ``quadrotor_batch``: vehicle j's 12 states (the order of ``quadrotor``) at 12j:12j+12.
"""
from __future__ import annotations

import math

import numpy as np

from quadform import Block, Param
from quadform.errors import ParamError
from quadform.kernel import Kernel, jitable, py_derivatives, py_output

from .pd import PDPositionController, pd_hover_output
from .plant import CORIOLIS_AS_PRINTED, CORIOLIS_PHYSICAL, STATE_NAMES, plant_derivatives
from .saturation import saturate

HALF_PI = math.pi / 2


#: the most vehicles one batched block takes: 100,000 quadrotors are 1.2 million states, a few
#: hundred MB of buffers and already about 300x slower than real time at 1 ms; beyond it a
#: mistyped n (1e9) would allocate until the machine runs out of memory
MAX_VEHICLES = 100_000


def _n_param(doc: str = "number of vehicles") -> Param:
    return Param("n", "int", 1, doc, unit="1", low=1, high=MAX_VEHICLES)


# -- plant --------------------------------------------------------------------------------
@jitable
def plant_batch_output(t, x, u, tau, d, tau_d, P, p, v, q, dq):
    """Kernel: p, v, q, q' of every vehicle (the state)."""
    n = u.shape[0]
    for j in range(n):
        for i in range(3):
            p[3 * j + i] = x[12 * j + i]
            v[3 * j + i] = x[12 * j + 3 + i]
            q[3 * j + i] = x[12 * j + 6 + i]
            dq[3 * j + i] = x[12 * j + 9 + i]
    return 0


@jitable
def plant_batch_derivatives(t, x, u, tau, d, tau_d, P, dx):
    """Kernel: (1)-(2) for every vehicle (``plant_derivatives`` on vehicle j's slices)."""
    n = u.shape[0]
    for j in range(n):
        plant_derivatives(t, x[12 * j:12 * j + 12], u[j], tau[3 * j:3 * j + 3], d[3 * j:3 * j + 3],
                          tau_d[3 * j:3 * j + 3], P, dx[12 * j:12 * j + 12])
    return 0


class QuadrotorBatch(Block):
    """n quadrotors (1)-(2) with the same airframe; initial positions from ``p0`` (n x 3) or on a ring."""

    type_name = "quadrotor_batch"
    summary = "n quadrotors (1)-(2) in one block (batched ports of 3n entries)"
    params = (
        _n_param(),
        Param("m", "float", 4.34, "total mass", unit="kg", positive=True),
        Param("J", "vector", [0.082, 0.0845, 0.1377], "diagonal inertia", unit="kg*m^2", shape=(3,), positive=True),
        Param("g", "float", 9.8, "gravitational acceleration", unit="m/s^2", low=0.0),
        Param("p0", "matrix", None, "initial positions, n x 3 (default: a ring of radius ring_radius at z = 0)", unit="m"),
        Param("ring_radius", "float", 10.0, "radius of the default initial ring", unit="m", positive=True),
        Param("coriolis", "str", "physical", "first entry of C in (2) (see quadrotor)", choices=("physical", "as_printed")),
    )

    def setup(self, p) -> None:
        n = p.n
        self.add_input("u", n, "N", "saturated thrust of each vehicle")
        self.add_input("tau", 3 * n, "N*m", "control torques, 3 per vehicle")
        self.add_input("d", 3 * n, "N", "force disturbances, 3 per vehicle")
        self.add_input("tau_d", 3 * n, "N*m", "torque disturbances, 3 per vehicle")
        self.add_output("p", 3 * n, "m", "positions, 3 per vehicle", depends=())
        self.add_output("v", 3 * n, "m/s", "velocities", depends=())
        self.add_output("q", 3 * n, "rad", "Euler angles", depends=())
        self.add_output("dq", 3 * n, "rad/s", "Euler-angle rates", depends=())
        if p.p0 is not None:
            if p.p0.shape != (n, 3):
                raise ParamError(f"block {self.name!r} (quadrotor_batch): parameter 'p0' must be {n} x 3, got {p.p0.shape}")
            p0 = p.p0
        else:
            a = 2 * math.pi * np.arange(n) / n
            p0 = np.stack([p.ring_radius * np.cos(a), p.ring_radius * np.sin(a), np.zeros(n)], axis=1)
        x0 = np.zeros((n, 12))
        x0[:, 0:3] = p0
        self.declare_state(x0.ravel(), [f"{j}.{s}" for j in range(n) for s in STATE_NAMES])
        self._kp = (p.m, np.asarray(p.J, dtype=float), p.g,
                    CORIOLIS_PHYSICAL if p.coriolis == "physical" else CORIOLIS_AS_PRINTED)

    def kernel(self) -> Kernel:
        return Kernel(self._kp, output=plant_batch_output, derivatives=plant_batch_derivatives)

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]

    def derivatives(self, t, x, u, p):
        return py_derivatives(self, self.kernel(), t, x, u)[1]


# -- PD controller ------------------------------------------------------------------------
@jitable
def pd_batch_output(t, x, p_leader, p, v, q, dq, P, F, tau):
    """Kernel: ``pd_hover_output`` for every vehicle, p_ref_j = p_leader + offset_j."""
    kp, kd, kq, kdq, m, J, g, psi, tilt, offsets = P
    single = (kp, kd, kq, kdq, m, J, g, psi, tilt)
    pref = np.empty(3)
    n = F.shape[0]
    for j in range(n):
        for i in range(3):
            pref[i] = p_leader[i] + offsets[j, i]
        pd_hover_output(t, x, pref, p[3 * j:3 * j + 3], v[3 * j:3 * j + 3], q[3 * j:3 * j + 3],
                        dq[3 * j:3 * j + 3], single, F[j:j + 1], tau[3 * j:3 * j + 3])
    return 0


def ring_offsets(n: int, radius: float, dz: float) -> np.ndarray:
    """Formation offsets from the leader: n points on a horizontal ring of ``radius``, ``dz`` below."""
    a = 2 * math.pi * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, dz)], axis=1)


class PDBatchController(Block):
    """n hierarchical PD controllers (``pd_hover``) tracking p_leader + offset_j."""

    type_name = "pd_hover_batch"
    summary = "n PD position controllers (pd_hover) tracking leader + offset (batched)"
    params = (
        _n_param(),
        Param("offsets", "matrix", None, "offset of each vehicle from the leader, n x 3 (default: a ring)", unit="m"),
        Param("ring_radius", "float", 6.0, "radius of the default ring of offsets", unit="m", positive=True),
        Param("ring_dz", "float", -3.0, "height of the default ring relative to the leader", unit="m"),
        *PDPositionController.params,  # the same gains as the single-vehicle controller
    )

    def setup(self, p) -> None:
        n = p.n
        self.add_input("p_leader", 3, "m", "leader position")
        self.add_input("p", 3 * n, "m", "positions")
        self.add_input("v", 3 * n, "m/s", "velocities")
        self.add_input("q", 3 * n, "rad", "Euler angles")
        self.add_input("dq", 3 * n, "rad/s", "Euler-angle rates")
        self.add_output("F", n, "N", "thrust commands")
        self.add_output("tau", 3 * n, "N*m", "torque commands")
        if p.offsets is not None:
            if p.offsets.shape != (n, 3):
                raise ParamError(f"block {self.name!r} (pd_hover_batch): parameter 'offsets' must be {n} x 3, got {p.offsets.shape}")
            self._offsets = np.ascontiguousarray(p.offsets)
        else:
            self._offsets = ring_offsets(n, p.ring_radius, p.ring_dz)

    def kernel(self) -> Kernel:
        p = self.p
        return Kernel((p.kp, p.kd, p.kq, p.kdq, p.m, p.J, p.g, p.psi_d, math.radians(p.max_tilt_deg), self._offsets),
                      output=pd_batch_output)

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]


# -- saturation, disturbance ----------------------------------------------------------------
@jitable
def saturation_batch_output(t, x, F, P, u, saturated):
    """Kernel: u(F) of (3) for every vehicle."""
    for j in range(F.shape[0]):
        uF = saturate(F[j], P[0], P[1])
        u[j] = uF
        saturated[j] = 1.0 if uF != F[j] else 0.0
    return 0


class ThrustSaturationBatch(Block):
    """u(F) of (3) for n vehicles."""

    type_name = "thrust_saturation_batch"
    summary = "thrust saturation (3) of n vehicles (batched)"
    params = (
        _n_param(),
        Param("F_min", "float", 20.0, "lower bound F_m", unit="N", low=0.0),
        Param("F_max", "float", 100.0, "upper bound F_M", unit="N", positive=True),
    )

    def setup(self, p) -> None:
        if not p.F_min < p.F_max:
            raise ParamError(f"block {self.name!r} (thrust_saturation_batch): need F_min < F_max, got {p.F_min} and {p.F_max}")
        self.add_input("F", p.n, "N", "commanded thrusts")
        self.add_output("u", p.n, "N", "saturated thrusts")
        self.add_output("saturated", p.n, "1", "1 where F is outside [F_m, F_M]")

    def kernel(self) -> Kernel:
        return Kernel((self.p.F_min, self.p.F_max), output=saturation_batch_output)

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]


@jitable
def disturbance_batch_output(t, x, P, w):
    """Kernel: w_j = amplitude sin(omega t + phase + j phase_step) + offset for vehicle j."""
    amplitude, omega, phase, offset, step = P
    n = w.shape[0] // 3
    for j in range(n):
        for i in range(3):
            w[3 * j + i] = amplitude[i] * math.sin(omega[i] * t + (phase[i] + j * step)) + offset[i]
    return 0


class DisturbanceBatch(Block):
    """The sinusoidal disturbance of ``disturbance`` for n vehicles, vehicle j shifted by j phase_step."""

    type_name = "disturbance_batch"
    summary = "sinusoidal disturbances of n vehicles, phase-shifted per vehicle (batched)"
    params = (
        _n_param(),
        Param("unit", "str", "N", "N for a force d, N*m for a torque tau_d", choices=("N", "N*m")),
        Param("amplitude", "vector", [1.0, 1.0, 1.0], "amplitude", unit="{unit}", shape=(3,), broadcast=True),
        Param("omega", "vector", [1.0, 1.0, 1.0], "angular frequency", unit="rad/s", shape=(3,), broadcast=True),
        Param("phase", "vector", [0.0, 0.0, HALF_PI], "phase of vehicle 0", unit="rad", shape=(3,), broadcast=True),
        Param("offset", "vector", [0.0, 0.0, 0.0], "constant part", unit="{unit}", shape=(3,), broadcast=True),
        Param("phase_step", "float", 0.1, "phase added per vehicle", unit="rad"),
    )

    def setup(self, p) -> None:
        self.add_output("w", 3 * p.n, p.unit, "disturbances, 3 per vehicle", depends=())

    def kernel(self) -> Kernel:
        p = self.p
        return Kernel((p.amplitude, p.omega, p.phase, p.offset, p.phase_step), output=disturbance_batch_output)

    def output(self, t, x, u, p):
        return py_output(self, self.kernel(), t, x, u)[1]
