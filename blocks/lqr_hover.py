"""An LQR hover controller for the quadrotor (1)-(2), designed from ``quadform.analysis``.

The plant alone (disturbances zero) is trimmed to hover at ``P_REF`` (free: thrust and torques,
so u = m g, tau = 0), linearized there (x = p, v, q, dq: 12 states; u = thrust, tau: 4 inputs)
and ``control.lqr(A, B, Q, R)`` gives K. ``scenarios/hover_lqr.yaml`` runs u = -K (x - x_trim)
+ u_trim as an ``lti`` block (``system: "quadform_blocks.lqr_hover:controller"``, the static
gain -K; ``u0``/``y0`` there are x_trim and u_trim, checked against ``design()`` by the tests).

Weights by Bryson's rule, Q_ii = 1 / (largest acceptable deviation)^2, R_jj likewise:
position 1 m, velocity 1 m/s (a hover controller, not a racer), angles 0.2 rad (about 11 deg,
small-angle range of the linearization), angular rates 1 rad/s; thrust 20 N (about half the
hover thrust m g = 42.5 N, inside the saturation 20..100 N of hover_pd), torques 0.5 N m.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

P_REF = (1.0, -1.0, 5.0)  # the hover point of hover_pd
MAX_DEV_X = [1.0] * 3 + [1.0] * 3 + [0.2] * 3 + [1.0] * 3  # m, m/s, rad, rad/s
MAX_DEV_U = [20.0, 0.5, 0.5, 0.5]  # N, N m
Q = np.diag(1.0 / np.square(MAX_DEV_X))
R = np.diag(1.0 / np.square(MAX_DEV_U))

PLANT = f"""
name: hover_plant
time: {{stop: 1.0, step: 0.001}}
blocks:
  thrust: {{type: constant, params: {{value: 40.0, unit: N}}}}
  torque: {{type: constant, params: {{value: [0, 0, 0], unit: N*m}}}}
  zero_d: {{type: constant, params: {{value: [0, 0, 0], unit: N}}}}
  zero_td: {{type: constant, params: {{value: [0, 0, 0], unit: N*m}}}}
  plant: {{type: quadrotor, params: {{p0: {list(P_REF)}}}}}
connections:
  - thrust.y -> plant.u
  - torque.y -> plant.tau
  - zero_d.y -> plant.d
  - zero_td.y -> plant.tau_d
"""


@dataclass
class Design:
    """The linearized plant, the gain and the closed loop's eigenvalues."""

    plant: Any  # control.StateSpace, states plant.x ... plant.dpsi, inputs plant.u, plant.tau[i]
    K: np.ndarray  # 4 x 12
    x_trim: np.ndarray
    u_trim: np.ndarray
    poles: np.ndarray  # eigenvalues of A - B K


@lru_cache(maxsize=1)
def design() -> Design:
    """Trim, linearize and solve the LQR problem (module docstring)."""
    import control

    from quadform.analysis import trim

    tr = trim(PLANT, inputs=["plant.u", "plant.tau"], free=["plant.u", "plant.tau"])
    if not tr.success:
        raise RuntimeError(f"hover trim failed: {tr.message} (residual {tr.residual:.3g} at {tr.worst})")
    sys = tr.linearize()
    K, _, poles = control.lqr(sys.A, sys.B, Q, R)
    return Design(sys, np.asarray(K), tr.op.x.copy(), tr.op.u.copy(), np.asarray(poles))


def __getattr__(name: str) -> Any:
    """``controller``: the static gain -K as a ``control.StateSpace`` (computed on first use)."""
    if name == "controller":
        import control

        return control.ss([], [], [], -design().K)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
