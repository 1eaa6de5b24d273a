# Section IV-A of the paper: one leader, two followers, proposed controller, 20 s.
# Every value is the paper's; where the paper is silent the block defaults say what was chosen
# (see blocks/CONTROLLER_NOTES.md). Run: quadform run scenarios/paper_iv_a.yaml
name: paper_iv_a
description: "Section IV-A: leader-follower safety formation, proposed controller (Figs. 3-6, Table 1)"
time: {stop: 20.0, step: 0.001}
solver: {method: rk4}

use: followers.yaml             # the subsystems `follower` and `follower_rbsmc`
blocks:
  leader: {type: leader_iv_a}    # p0 = [20 cos(pi t/10), 20 sin(pi t/10), 18 - 9 cos(pi t/10)], psi0 = 0
  f1:
    type: follower
    params: {plant.p0: [15, 5, 0], l_d: 6, alpha_d: pi/3, beta_d: pi/3, r_a: 2, r_c: 15, ctrl.psi_d: 0}
  f2:
    type: follower
    params: {plant.p0: [15, 0, 0], l_d: 6, alpha_d: -pi/3, beta_d: -pi/3, r_a: 2, r_c: 15, ctrl.psi_d: 0}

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
