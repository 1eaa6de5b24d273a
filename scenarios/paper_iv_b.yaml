# Section IV-B of the paper: the proposed controller and the RB-SMC baseline, each flying two
# followers behind the same leader (the two formations do not interact). The duration is not
# given in the paper (ERRATA, gaps): 20 s as in Section IV-A. Desired formation as in IV-A.
# The gains are the defaults; `quadform report` tunes the RB-SMC attitude gain so that both
# methods have the same formation error before comparing torques ("same errors" protocol).
extends: paper_iv_a.yaml
description: "Section IV-B: proposed vs RB-SMC (Fig. 7, Table 2)"
blocks:
  leader: {type: leader_iv_b}    # p0 = [5 cos(pi t/10), 4 sin(pi t/10), 10 + 5 sin(pi t/60)], psi0 = 0
  f1: {params: {plant.p0: [5, 5, 0]}}
  f2: {params: {plant.p0: [5, -5, 0]}}
  s1: {type: follower_rbsmc, params: {plant.p0: [5, 5, 0], l_d: 6, alpha_d: pi/3, beta_d: pi/3, r_a: 2, r_c: 15}}
  s2: {type: follower_rbsmc, params: {plant.p0: [5, -5, 0], l_d: 6, alpha_d: -pi/3, beta_d: -pi/3, r_a: 2, r_c: 15}}
connections:
  $append:
    - leader.p -> s1.p_leader, s2.p_leader
    - leader.v -> s1.v_leader, s2.v_leader
    - leader.a -> s1.a_leader, s2.a_leader
    - leader.psi -> s1.psi_leader, s2.psi_leader
    - leader.dpsi -> s1.dpsi_leader, s2.dpsi_leader
    - leader.ddpsi -> s1.ddpsi_leader, s2.ddpsi_leader
formation:
  $append:
    - {name: R1_rbsmc, leader: leader, plant: s1.plant, sensor: s1.sensor, controller: s1.ctrl, saturation: s1.sat}
    - {name: R2_rbsmc, leader: leader, plant: s2.plant, sensor: s2.sensor, controller: s2.ctrl, saturation: s2.sat}
