# Section IV-A flown by the RB-SMC baseline (blocks/rbsmc.py) instead of the proposed
# controller: same leader, initial positions, desired formation, disturbances and saturation.
# The sensor only measures (on_violation: flag), since the baseline has no range guarantee.
# Used by scenarios/montecarlo_safety_rbsmc.yaml to compare safety statistics.
name: paper_iv_a_rbsmc
description: "Section IV-A with the RB-SMC baseline"
time: {stop: 20.0, step: 0.001}
solver: {method: rk4}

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

blocks:
  leader: {type: leader_iv_a}
  f1:
    type: follower_rbsmc
    params: {plant.p0: [15, 5, 0], l_d: 6, alpha_d: pi/3, beta_d: pi/3, r_a: 2, r_c: 15}
  f2:
    type: follower_rbsmc
    params: {plant.p0: [15, 0, 0], l_d: 6, alpha_d: -pi/3, beta_d: -pi/3, r_a: 2, r_c: 15}

connections:
  - leader.p -> f1.p_leader, f2.p_leader
  - leader.v -> f1.v_leader, f2.v_leader
  - leader.a -> f1.a_leader, f2.a_leader
  - leader.psi -> f1.psi_leader, f2.psi_leader
  - leader.dpsi -> f1.dpsi_leader, f2.dpsi_leader
  - leader.ddpsi -> f1.ddpsi_leader, f2.ddpsi_leader

log: {every: 0.01}
summary: {t_ss: 8.0}
formation:
  - {name: R1, leader: leader, plant: f1.plant, sensor: f1.sensor, controller: f1.ctrl, saturation: f1.sat}
  - {name: R2, leader: leader, plant: f2.plant, sensor: f2.sensor, controller: f2.ctrl, saturation: f2.sat}
