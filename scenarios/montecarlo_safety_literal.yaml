# The same 1000 cases as montecarlo_safety.yaml (same seed), literal controller: the controller
# as printed (typo fixes only, no guards).
# Run: quadform sweep scenarios/montecarlo_safety_literal.yaml --report
extends: montecarlo_safety.yaml
description: "Monte Carlo of montecarlo_safety.yaml with the literal controller (guards: none)"
set:
  f*.ctrl.guards: none
