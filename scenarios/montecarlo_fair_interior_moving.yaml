# Design "interior, moving": l(0) in (4, 10) m and the followers at the leader's velocity.
extends: montecarlo_fair_interior.yaml
name: montecarlo_fair_interior_moving
description: "Fair safety study, followers at the leader's velocity, l(0) in (4, 10) m"
set:
  f*.plant.v0: [0, 2*pi, 0]
