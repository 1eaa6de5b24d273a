# Design "moving": montecarlo_fair.yaml with the followers starting at the leader's velocity
# p_i'(0) = [0, 2 pi, 0] m/s (Section IV-A's leader at t = 0) instead of at rest. Same draws.
# Run: quadform sweep scenarios/montecarlo_fair_moving.yaml --out out/sweeps/montecarlo_fair_moving
extends: montecarlo_fair.yaml
name: montecarlo_fair_moving
description: "Fair safety study, followers at the leader's velocity, l(0) in (r_a, r_c)"
set:
  f*.plant.v0: [0, 2*pi, 0]
