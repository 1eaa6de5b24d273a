# Design "moving" (montecarlo_fair_moving.yaml), RB-SMC baseline. Same draws.
extends: montecarlo_fair_rbsmc.yaml
name: montecarlo_fair_moving_rbsmc
description: "Fair safety study, followers at the leader's velocity, RB-SMC"
set:
  f*.plant.v0: [0, 2*pi, 0]
