# A quadrotor (the paper's airframe, (1)-(3)) climbing to a hover point under a simple PD
# controller, with the paper's disturbances. The smallest complete closed loop.
name: hover_pd
description: quadrotor under a hierarchical PD controller, climbing to p_ref and holding it
time: {stop: 10.0, step: 0.001}
solver: {method: rk4}
blocks:
  ref:   {type: constant, params: {value: [1.0, -1.0, 5.0], unit: m}}
  ctrl:  {type: pd_hover}
  sat:   {type: thrust_saturation, params: {F_min: 20, F_max: 100}}
  plant: {type: quadrotor, params: {p0: [0, 0, 0]}}
  d:     {type: disturbance}                                   # d = [sin t, sin t, cos t] N
  tau_d: {type: disturbance, params: {unit: N*m, omega: pi}}   # [sin pi t, sin pi t, cos pi t] N*m
connections:
  - ref.y -> ctrl.p_ref
  - plant.p -> ctrl.p
  - plant.v -> ctrl.v
  - plant.q -> ctrl.q
  - plant.dq -> ctrl.dq
  - ctrl.F -> sat.F
  - sat.u -> plant.u
  - ctrl.tau -> plant.tau
  - d.w -> plant.d
  - tau_d.w -> plant.tau_d
log: {every: 0.01}
