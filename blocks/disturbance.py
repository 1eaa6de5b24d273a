"""Disturbances d_j, tau_d_j as their own block (bounded, Assumption 1).

Every kind is a deterministic function of t, so RK4 stages, repeated runs and sweeps see the
same signal: ``sinusoid`` (the paper's: w = A sin(omega t + phase) + offset), ``constant``
and ``random`` (a seeded multi-sine whose norm never exceeds ``bound``).
"""
from __future__ import annotations

import math

import numpy as np

from quadform import Block, Param
from quadform.kernel import Kernel, jitable

HALF_PI = math.pi / 2
KIND_SINUSOID, KIND_CONSTANT, KIND_RANDOM = 0, 1, 2
_KINDS = {"sinusoid": KIND_SINUSOID, "constant": KIND_CONSTANT, "random": KIND_RANDOM}


@jitable
def disturbance_output(t, x, P, w):
    """Kernel: w(t) of every kind. P = (kind, amplitude, omega, phase, offset, A, W, PH) with
    A, W, PH the (3, harmonics) amplitudes, frequencies and phases of kind ``random``."""
    kind, amplitude, omega, phase, offset, A, W, PH = P
    for i in range(3):
        if kind == KIND_SINUSOID:
            w[i] = amplitude[i] * math.sin(omega[i] * t + phase[i]) + offset[i]
        elif kind == KIND_CONSTANT:
            w[i] = offset[i]
        else:
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * math.sin(W[i, k] * t + PH[i, k])
            w[i] = acc
    return 0


class Disturbance(Block):
    """w(t) in N (force d) or N*m (torque tau_d). Defaults: the paper's d_j = [sin t, sin t, cos t]."""

    type_name = "disturbance"
    summary = "disturbance: sinusoid, constant or seeded random multi-sine"
    params = (
        Param("kind", "str", "sinusoid", "sinusoid | constant | random", choices=("sinusoid", "constant", "random")),
        Param("unit", "str", "N", "N for a force d, N*m for a torque tau_d", choices=("N", "N*m")),
        Param("amplitude", "vector", [1.0, 1.0, 1.0], "sinusoid amplitude", unit="{unit}", shape=(3,), broadcast=True),
        Param("omega", "vector", [1.0, 1.0, 1.0], "sinusoid angular frequency", unit="rad/s", shape=(3,), broadcast=True),
        Param("phase", "vector", [0.0, 0.0, HALF_PI], "sinusoid phase (pi/2 turns sin into cos)", unit="rad", shape=(3,), broadcast=True),
        Param("offset", "vector", [0.0, 0.0, 0.0], "constant part (the value for kind=constant)", unit="{unit}", shape=(3,), broadcast=True),
        Param("seed", "int", 0, "random: seed of the draw", unit="1", low=0),
        Param("bound", "float", 1.0, "random: bound on the norm of w (Assumption 1)", unit="{unit}", low=0.0),
        Param("harmonics", "int", 5, "random: sinusoids per axis", unit="1", low=1),
        Param("max_omega", "float", 2 * math.pi, "random: highest angular frequency", unit="rad/s", positive=True),
    )

    def setup(self, p) -> None:
        self.add_output("w", 3, p.unit, "disturbance vector", depends=())
        if p.kind == "random":
            rng = np.random.default_rng(p.seed)
            k = p.harmonics
            weights = rng.uniform(0.2, 1.0, size=(3, k))
            # sum over harmonics of |a| <= bound / sqrt(3) per axis  =>  ||w|| <= bound
            self._amp = weights / weights.sum(axis=1, keepdims=True) * (p.bound / math.sqrt(3))
            self._omega = rng.uniform(0.1, p.max_omega, size=(3, k))
            self._phase = rng.uniform(0.0, 2 * math.pi, size=(3, k))
        none = np.zeros((3, 1))
        rnd = p.kind == "random"
        self._kp = (_KINDS[p.kind], p.amplitude, p.omega, p.phase, p.offset,
                    self._amp if rnd else none, self._omega if rnd else none, self._phase if rnd else none)

    def output(self, t, x, u, p):
        if p.kind == "constant":
            return (p.offset,)
        w = np.empty(3)
        disturbance_output(t, x, self._kp, w)
        return (w,)

    def kernel(self) -> Kernel:
        return Kernel(self._kp, output=disturbance_output)
