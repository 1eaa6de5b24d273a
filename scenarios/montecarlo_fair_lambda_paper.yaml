# Table 1's steady-state error (the paper's initial condition) for each setting of
# montecarlo_fair_lambda.yaml (same zip, same order).
# Run: quadform sweep scenarios/montecarlo_fair_lambda_paper.yaml --out out/sweeps/montecarlo_fair_lambda_paper
scenario: paper_iv_a.yaml
name: montecarlo_fair_lambda_paper
description: "Table 1's steady-state error for each setting of montecarlo_fair_lambda.yaml"
set:
  f*.sensor.on_violation: flag
zip:
  f*.ctrl.Lambda1: [0.25, 0.5, 0.75, 1.0, 0.25, 0.5, 0.5, 0.5]
  f*.ctrl.k1_bar:  [3, 3, 3, 3, 7, 7, 3, 7]
  f*.ctrl.k2:      [3, 3, 3, 3, 7, 7, 3, 7]
  f*.ctrl.k3:      [2, 2, 2, 2, 7, 7, 2, 7]
  f*.ctrl.thrust_governor: ["off", "off", "off", "off", "off", "off", scale, scale]
