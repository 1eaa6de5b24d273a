# The same random draws as montecarlo_safety.yaml (same seed), RB-SMC baseline.
# Run: quadform sweep scenarios/montecarlo_safety_rbsmc.yaml --report
extends: montecarlo_safety.yaml
description: "Monte Carlo of montecarlo_safety.yaml with the RB-SMC baseline"
scenario: paper_iv_a_rbsmc.yaml
