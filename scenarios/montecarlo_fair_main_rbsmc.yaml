# montecarlo_fair_main.yaml (1000 draws, design "rest") with the RB-SMC baseline, uncensored.
# Run: quadform sweep scenarios/montecarlo_fair_main_rbsmc.yaml --out out/sweeps/montecarlo_fair_main_rbsmc
extends: montecarlo_fair_rbsmc.yaml
name: montecarlo_fair_main_rbsmc
description: "Fair safety study, 1000 draws, followers at rest, RB-SMC, uncensored"
random:
  n: 1000
