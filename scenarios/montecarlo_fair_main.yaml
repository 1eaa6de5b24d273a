# The headline of the fair safety study at full size: the guarded proposed controller (the
# default), design "rest", all 1000 draws of montecarlo_safety.yaml, uncensored (solo).
# Its first 200 cases are grid point 0 of montecarlo_fair.yaml, case by case.
# Run: quadform sweep scenarios/montecarlo_fair_main.yaml --out out/sweeps/montecarlo_fair_main
extends: montecarlo_fair.yaml
name: montecarlo_fair_main
description: "Fair safety study, 1000 draws, followers at rest, guarded proposed controller, uncensored"
grid: {$delete: true}
random:
  n: 1000
