# A small, fast formation scenario for the sweep tests: a hovering leader and two followers,
# each a PD-controlled quadrotor holding a point near the leader, measured by the range-limited
# formation sensor (so the summary has per-follower metrics, r_a = 2 m, r_c = 15 m).
name: tiny_formation
time: {stop: 1.0, step: 0.002}
solver: {method: rk4}
subsystems:
  follower:
    inputs:
      p_leader: sensor.p_leader
      v_leader: sensor.v_leader
      psi_leader: sensor.psi_leader
      dpsi_leader: sensor.dpsi_leader
    outputs: {p: plant.p}
    blocks:
      ref:    {type: constant, params: {value: [4.0, 3.0, 5.0], unit: m}}
      sensor: {type: formation_sensor, params: {l_d: 6, alpha_d: 0.3, beta_d: 0.5, r_a: 2, r_c: 15}}
      ctrl:   {type: pd_hover}
      sat:    {type: thrust_saturation, params: {F_min: 20, F_max: 100}}
      plant:  {type: quadrotor}
      d:      {type: disturbance}
      tau_d:  {type: disturbance, params: {unit: N*m, omega: pi}}
    connections:
      - ref.y -> ctrl.p_ref
      - plant.p -> ctrl.p, sensor.p
      - plant.v -> ctrl.v, sensor.v
      - plant.q -> ctrl.q
      - plant.dq -> ctrl.dq
      - ctrl.F -> sat.F
      - sat.u -> plant.u
      - ctrl.tau -> plant.tau
      - d.w -> plant.d
      - tau_d.w -> plant.tau_d
blocks:
  leader: {type: leader_harmonic, params: {offset: [0, 0, 5], amplitude: [1, 1, 0], omega: [0.5, 0.5, 0], phase: [0, -1.5707963267948966, 0]}}
  f1: {type: follower, params: {plant.p0: [4, 3, 2], ref.value: [4, 3, 5]}}
  f2: {type: follower, params: {plant.p0: [4, -3, 2], ref.value: [4, -3, 5]}}
connections:
  - leader.p -> f1.p_leader, f2.p_leader
  - leader.v -> f1.v_leader, f2.v_leader
  - leader.psi -> f1.psi_leader, f2.psi_leader
  - leader.dpsi -> f1.dpsi_leader, f2.dpsi_leader
log: {every: 0.02}
summary: {t_ss: 0.5}
formation:
  - {name: R1, leader: leader, plant: f1.plant, sensor: f1.sensor, controller: f1.ctrl, saturation: f1.sat}
  - {name: R2, leader: leader, plant: f2.plant, sensor: f2.sensor, controller: f2.ctrl, saturation: f2.sat}
