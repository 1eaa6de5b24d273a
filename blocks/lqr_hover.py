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


def gain_layer(base: str = "hover_lqr.yaml") -> dict[str, Any]:
    """A scenario layer on ``base`` with the designed gain written out: the controller as the
    ``lti`` static gain ``D = -K`` (numbers, no Python reference), offsets x_trim and u_trim."""
    d = design()
    return {"name": "hover_lqr_gain", "description": "hover_lqr with the LQR gain K written into the file",
            "extends": base,
            "blocks": {"ctrl": {"params": {"system": "", "D": (-d.K).tolist(),
                                           "u0": d.x_trim.tolist(), "y0": d.u_trim.tolist()}}}}


def main(argv: list[str] | None = None) -> int:
    """``python -m quadform_blocks.lqr_hover OUT.yaml [--base hover_lqr.yaml]``: design K, write the layer."""
    import argparse

    import yaml

    ap = argparse.ArgumentParser(prog="python -m quadform_blocks.lqr_hover", description=main.__doc__)
    ap.add_argument("out", help="the layer to write (YAML)")
    ap.add_argument("--base", default="hover_lqr.yaml", help="the scenario it extends (default: hover_lqr.yaml)")
    args = ap.parse_args(argv)
    d = design()
    text = yaml.safe_dump(gain_layer(args.base), sort_keys=False, default_flow_style=None, width=120)
    with open(args.out, "w") as f:
        f.write(f"# written by python -m quadform_blocks.lqr_hover: K = control.lqr of the plant trimmed at p_ref\n"
                f"# closed-loop poles: {', '.join(f'{p:.4g}' for p in d.poles)}\n" + text)
    print(f"wrote {args.out}: K ({d.K.shape[0]} x {d.K.shape[1]}), slowest closed-loop pole {max(d.poles.real):.4g}/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
