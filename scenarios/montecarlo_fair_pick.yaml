# Check of the setting picked from montecarlo_fair_gains.yaml / montecarlo_fair_lambda.yaml on
# fresh draws (another seed: no draw here was used to pick it): the paper's setting against the
# pick Lambda1 = 0.5, (k1_bar, k2, k3) = (7, 7, 7), guarded law, design "rest", the same 150 draws.
# Run: quadform sweep scenarios/montecarlo_fair_pick.yaml --out out/sweeps/montecarlo_fair_pick
extends: montecarlo_fair.yaml
name: montecarlo_fair_pick
description: "Fair safety study: the pick (Lambda1 0.5, gains 7, 7, 7) against the paper's setting on fresh draws"
seed: 20251219
random:
  n: 150
grid:
  $delete: true
zip:
  f*.ctrl.Lambda1: [1.5, 0.5]
  f*.ctrl.k1_bar: [3, 7]
  f*.ctrl.k2: [3, 7]
  f*.ctrl.k3: [2, 7]
