# Section IV-A with a third follower (tests/engine/test_schedule.py, tools/bench_cold.py): a new
# diagram of known block types, whose compiled loop is Section IV-A's (quadform.schedule).
extends: ../../scenarios/paper_iv_a.yaml
description: "Section IV-A with a third follower R3 (alpha_d = pi/6, beta_d = 0)"
blocks:
  f3:
    type: follower
    params: {plant.p0: [15, -5, 0], l_d: 6, alpha_d: pi/6, beta_d: 0, r_a: 2, r_c: 15, ctrl.psi_d: 0}
connections:
  $append:
    - leader.p -> f3.p_leader
    - leader.v -> f3.v_leader
    - leader.a -> f3.a_leader
    - leader.psi -> f3.psi_leader
    - leader.dpsi -> f3.dpsi_leader
    - leader.ddpsi -> f3.ddpsi_leader
formation:
  $append:
    - {name: R3, leader: leader, plant: f3.plant, sensor: f3.sensor, controller: f3.ctrl, saturation: f3.sat}
