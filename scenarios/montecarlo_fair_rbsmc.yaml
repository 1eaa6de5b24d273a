# The same draws as montecarlo_fair.yaml (design "rest"), RB-SMC baseline, each follower on its own.
# Run: quadform sweep scenarios/montecarlo_fair_rbsmc.yaml --out out/sweeps/montecarlo_fair_rbsmc
extends: montecarlo_safety.yaml
name: montecarlo_fair_rbsmc
description: "Fair safety study, followers at rest, RB-SMC, uncensored"
scenario: paper_iv_a_rbsmc.yaml
solo: true
random:
  n: 200            # the README's run; the same draws as montecarlo_fair.yaml
