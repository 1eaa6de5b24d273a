# A swarm: N followers of one leader (Section IV-A's leader path), each a quadrotor (1)-(3)
# under the hierarchical PD controller tracking leader + its offset on a ring, with the
# paper's disturbances phase-shifted per vehicle. Every block is batched (blocks/swarm.py):
# five blocks for any N, so the compiled path's cost per follower-step is flat in N.
#   quadform run scenarios/swarm_pd.yaml --set swarm.n=1000
name: swarm_pd
description: "N PD followers of one leader (batched blocks; scale test of the compiled path)"
time: {stop: 10.0, step: 0.001}
solver: {method: rk4}

subsystems:
  swarm:
    description: "n followers: PD controllers, thrust saturation, quadrotors, disturbances (all batched)"
    params:
      n: [plant.n, ctrl.n, sat.n, d.n, tau_d.n]
    inputs:
      p_leader: ctrl.p_leader
    outputs:
      p: plant.p
    blocks:
      ctrl:  {type: pd_hover_batch, params: {ring_radius: 6.0, ring_dz: -3.0}}
      sat:   {type: thrust_saturation_batch, params: {F_min: 20, F_max: 100}}
      plant: {type: quadrotor_batch, params: {ring_radius: 10.0}}
      d:     {type: disturbance_batch, params: {unit: N, omega: 1, phase: [0, 0, pi/2], phase_step: 0.1}}
      tau_d: {type: disturbance_batch, params: {unit: N*m, omega: pi, phase: [0, 0, pi/2], phase_step: 0.1}}
    connections:
      - plant.p -> ctrl.p
      - plant.v -> ctrl.v
      - plant.q -> ctrl.q
      - plant.dq -> ctrl.dq
      - ctrl.F -> sat.F
      - sat.u -> plant.u
      - ctrl.tau -> plant.tau
      - d.w -> plant.d
      - tau_d.w -> plant.tau_d

blocks:
  leader: {type: leader_iv_a}
  swarm: {type: swarm, params: {n: 10}}

connections:
  - leader.p -> swarm.p_leader

log: {every: 0.1}
