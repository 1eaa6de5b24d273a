# Follow-up of montecarlo_fair_gains.yaml, where Lambda1 = 0.5 was the only family that moved the
# safe fraction much: Lambda1 in 0.25-1 with the paper's and with Table 1's largest gains, and
# with the thrust governor; guarded law, design "rest", the same draws (first 50).
# Table 1's error for each setting: montecarlo_fair_lambda_paper.yaml.
# Run: quadform sweep scenarios/montecarlo_fair_lambda.yaml --out out/sweeps/montecarlo_fair_lambda
extends: montecarlo_fair.yaml
name: montecarlo_fair_lambda
description: "Fair safety study: Lambda1 x gains x governor on the same draws (guarded)"
random:
  n: 50
grid:
  $delete: true
zip:
  f*.ctrl.Lambda1: [0.25, 0.5, 0.75, 1.0, 0.25, 0.5, 0.5, 0.5]
  f*.ctrl.k1_bar:  [3, 3, 3, 3, 7, 7, 3, 7]
  f*.ctrl.k2:      [3, 3, 3, 3, 7, 7, 3, 7]
  f*.ctrl.k3:      [2, 2, 2, 2, 7, 7, 2, 7]
  f*.ctrl.thrust_governor: ["off", "off", "off", "off", "off", "off", scale, scale]
