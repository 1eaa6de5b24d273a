# Design "interior" (montecarlo_fair_interior.yaml), RB-SMC baseline. Same draws.
extends: montecarlo_fair_rbsmc.yaml
name: montecarlo_fair_interior_rbsmc
description: "Fair safety study, followers at rest, l(0) in (4, 10) m, RB-SMC"
constraints:
  - distance: {between: [leader.p, f*.plant.p], within: [4, 10]}
  - value: {of: f*.plant.p, index: 2, min: 0}
random:
  n: 100            # the README's run
