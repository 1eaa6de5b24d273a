# Design "interior, moving" (montecarlo_fair_interior_moving.yaml), RB-SMC baseline. Same draws.
extends: montecarlo_fair_interior_rbsmc.yaml
name: montecarlo_fair_interior_moving_rbsmc
description: "Fair safety study, followers at the leader's velocity, l(0) in (4, 10) m, RB-SMC"
set:
  f*.plant.v0: [0, 2*pi, 0]
