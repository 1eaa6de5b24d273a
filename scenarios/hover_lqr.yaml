# hover_pd with the PD controller replaced by an LQR state feedback designed from the linearized
# plant (quadform_blocks/lqr_hover.py: trim to hover at p_ref, linearize, control.lqr):
# F, tau = -K (x - x_trim) + u_trim, x = (p, v, q, dq). Same start, saturation and disturbances.
name: hover_lqr
description: quadrotor under an LQR hover controller (linearize + control.lqr), climbing to p_ref and holding it
extends: hover_pd.yaml
blocks:
  ref: {$delete: true}                       # the setpoint is x_trim (u0 below)
  ctrl:
    $replace:
      type: lti
      params:
        system: "quadform_blocks.lqr_hover:controller"   # the static gain -K
        inputs: {p: [3, m], v: [3, m/s], q: [3, rad], dq: [3, rad/s]}
        outputs: {F: [0, N], tau: [3, N*m]}
        u0: [1.0, -1.0, 5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]  # x_trim: hover at p_ref = (1, -1, 5) m
        y0: [42.532, 0, 0, 0]                            # u_trim: m g = 4.34 * 9.8 N, no torque
