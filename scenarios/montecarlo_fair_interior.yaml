# Design "interior": montecarlo_fair.yaml with l(0) in (4, 10) m, away from both bounds
# (r_a = 2 m, r_c = 15 m), followers at rest. Draws from the same seed, redrawn to this constraint.
extends: montecarlo_fair.yaml
name: montecarlo_fair_interior
description: "Fair safety study, followers at rest, l(0) in (4, 10) m"
constraints:
  - distance: {between: [leader.p, f*.plant.p], within: [4, 10]}
  - value: {of: f*.plant.p, index: 2, min: 0}
random:
  n: 100            # the README's run
