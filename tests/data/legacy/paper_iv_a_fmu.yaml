# Section IV-A with both followers' plants replaced by the project's exported airframe FMU
# (fmus/quadrotor, built by `quadform fmu build` into build/fmus/). Everything else is
# scenarios/paper_iv_a.yaml unchanged. kind: me -> the engine's RK4 integrates the FMU's
# states (same trajectories as the native plant to ~1e-9); kind: cs -> the FMU's own RK4
# advances over each 1 ms communication step with the inputs held.
name: paper_iv_a_fmu
description: "Section IV-A, follower plants as the exported quadrotor FMU (FMI 2, Model Exchange)"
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
      plant:
        type: fmu
        params:
          path: ../build/fmus/quadrotor_fmi2.fmu   # relative to this file
          kind: me                                 # or cs
          port_map:
            inputs: {u: F, tau: [tau_1, tau_2, tau_3], d: [d_1, d_2, d_3], tau_d: [tau_d_1, tau_d_2, tau_d_3]}
            outputs: {p: [x, y, z], v: [vx, vy, vz], q: [phi, theta, psi], dq: [dphi, dtheta, dpsi]}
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

blocks:
  leader: {type: leader_iv_a}    # p0 = [20 cos(pi t/10), 20 sin(pi t/10), 18 - 9 cos(pi t/10)], psi0 = 0
  f1:
    type: follower
    params: {plant.parameters: {m: 4.34, Jx: 0.082, Jy: 0.0845, Jz: 0.1377, g: 9.8, x0: 15, y0: 5, z0: 0}, l_d: 6, alpha_d: pi/3, beta_d: pi/3, r_a: 2, r_c: 15, ctrl.psi_d: 0}
  f2:
    type: follower
    params: {plant.parameters: {m: 4.34, Jx: 0.082, Jy: 0.0845, Jz: 0.1377, g: 9.8, x0: 15, y0: 0, z0: 0}, l_d: 6, alpha_d: -pi/3, beta_d: -pi/3, r_a: 2, r_c: 15, ctrl.psi_d: 0}

connections:
  - leader.p -> f1.p_leader, f2.p_leader
  - leader.v -> f1.v_leader, f2.v_leader
  - leader.a -> f1.a_leader, f2.a_leader
  - leader.psi -> f1.psi_leader, f2.psi_leader
  - leader.dpsi -> f1.dpsi_leader, f2.dpsi_leader
  - leader.ddpsi -> f1.ddpsi_leader, f2.ddpsi_leader

log: {every: 0.01}
summary: {t_ss: 8.0}              # Table 1: steady state is t >= 8 s
formation:
  - {name: R1, leader: leader, plant: f1.plant, sensor: f1.sensor, controller: f1.ctrl, saturation: f1.sat}
  - {name: R2, leader: leader, plant: f2.plant, sensor: f2.sensor, controller: f2.ctrl, saturation: f2.sat}
