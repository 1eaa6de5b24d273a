# The followers of Section IV, as subsystems that scenarios take with `use: followers.yaml`:
#   follower        range-limited sensor, proposed controller (Section III), thrust saturation (3),
#                   plant (1)-(2), force and torque disturbances (Section IV-A)
#   follower_rbsmc  the same airframe, saturation and disturbances under the RB-SMC baseline
#                   (blocks/rbsmc.py); its sensor only measures (on_violation: flag), for the metrics
# Every value is the paper's; where the paper is silent the block defaults say what was chosen
# (see blocks/CONTROLLER_NOTES.md).
description: "Section IV followers: proposed controller and RB-SMC baseline"
subsystems:
  follower:
    description: "follower j: range-limited sensor, proposed controller, saturation (3), plant (1)-(2), disturbances"
    params:                       # one value, set consistently in the sensor and the controller
      l_d: [sensor.l_d, ctrl.l_d]
      alpha_d: [sensor.alpha_d, ctrl.alpha_d]
      beta_d: [sensor.beta_d, ctrl.beta_d]
      r_a: [sensor.r_a, ctrl.r_a]
      r_c: [sensor.r_c, ctrl.r_c]
    inputs:
      p_leader: sensor.p_leader
      v_leader: [sensor.v_leader, ctrl.v_leader]
      a_leader: ctrl.a_leader
      psi_leader: [sensor.psi_leader, ctrl.psi_leader]
      dpsi_leader: [sensor.dpsi_leader, ctrl.dpsi_leader]
      ddpsi_leader: ctrl.ddpsi_leader
    outputs:
      p: plant.p
      q: plant.q
      e1: sensor.e1
    blocks:
      sensor: {type: formation_sensor}
      ctrl:   {type: proposed}                                        # k1_bar=3, k2=3, k3=2, gamma=100, ...
      sat:    {type: thrust_saturation, params: {F_min: 20, F_max: 100}}
      plant:  {type: quadrotor, params: {m: 4.34, J: [0.082, 0.0845, 0.1377], g: 9.8}}
      d:      {type: disturbance, params: {kind: sinusoid, unit: N, omega: 1, phase: [0, 0, pi/2]}}      # [sin t, sin t, cos t]
      tau_d:  {type: disturbance, params: {kind: sinusoid, unit: N*m, omega: pi, phase: [0, 0, pi/2]}} # [sin pi t, sin pi t, cos pi t]
    connections:
      - sensor.l -> ctrl.l
      - sensor.alpha -> ctrl.alpha
      - sensor.beta -> ctrl.beta
      - plant.p -> sensor.p, ctrl.p
      - plant.v -> sensor.v, ctrl.v
      - plant.q -> ctrl.q
      - plant.dq -> ctrl.dq
      - ctrl.F -> sat.F
      - sat.u -> plant.u
      - ctrl.tau -> plant.tau
      - d.w -> plant.d
      - tau_d.w -> plant.tau_d

  follower_rbsmc:
    description: "follower j under the RB-SMC baseline (blocks/rbsmc.py); the sensor only measures (for the metrics)"
    params:                       # one value, set consistently in the sensor and the controller
      l_d: [sensor.l_d, ctrl.l_d]
      alpha_d: [sensor.alpha_d, ctrl.alpha_d]
      beta_d: [sensor.beta_d, ctrl.beta_d]
      r_a: [sensor.r_a]
      r_c: [sensor.r_c]
    inputs:
      p_leader: [sensor.p_leader, ctrl.p_leader]
      v_leader: [sensor.v_leader, ctrl.v_leader]
      a_leader: ctrl.a_leader
      psi_leader: [sensor.psi_leader, ctrl.psi_leader]
      dpsi_leader: [sensor.dpsi_leader, ctrl.dpsi_leader]
      ddpsi_leader: ctrl.ddpsi_leader
    outputs:
      p: plant.p
      q: plant.q
      e1: sensor.e1
    blocks:
      sensor: {type: formation_sensor, params: {on_violation: flag}}
      ctrl:   {type: rbsmc}
      sat:    {type: thrust_saturation, params: {F_min: 20, F_max: 100}}
      plant:  {type: quadrotor, params: {m: 4.34, J: [0.082, 0.0845, 0.1377], g: 9.8}}
      d:      {type: disturbance, params: {kind: sinusoid, unit: N, omega: 1, phase: [0, 0, pi/2]}}      # [sin t, sin t, cos t]
      tau_d:  {type: disturbance, params: {kind: sinusoid, unit: N*m, omega: pi, phase: [0, 0, pi/2]}} # [sin pi t, sin pi t, cos pi t]
    connections:
      - plant.p -> sensor.p, ctrl.p
      - plant.v -> sensor.v, ctrl.v
      - plant.q -> ctrl.q
      - plant.dq -> ctrl.dq
      - ctrl.F -> sat.F
      - sat.u -> plant.u
      - ctrl.tau -> plant.tau
      - d.w -> plant.d
      - tau_d.w -> plant.tau_d

