# Which design parameters make the law safe? (issue 17; Theorem 1 claims suitable ones exist.)
# The guarded proposed controller on the same draws (design "rest", montecarlo_fair.yaml) for
# settings of the gains that shape the transient, one family at a time around the paper's
# (setting 0 = the paper: Lambda1 = 1.5, k1_bar, k2, k3 = 3, 3, 2, gamma1 = gamma2 = 100,
# Gamma1..3 = 3). The steady-state error of each setting at the paper's initial condition
# (Table 1's measure) is montecarlo_fair_gains_paper.yaml; tools/safety_study.py puts both side by side.
# Run: quadform sweep scenarios/montecarlo_fair_gains.yaml --out out/sweeps/montecarlo_fair_gains
extends: montecarlo_fair.yaml
name: montecarlo_fair_gains
description: "Fair safety study: safe fraction per design-parameter setting on the same draws (guarded)"
random:
  n: 50             # 11 settings x 50 draws (the README's run)
grid:
  $delete: true
zip:
  f*.ctrl.Lambda1: [1.5, 0.5, 3.0, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5]
  f*.ctrl.k1_bar:  [3, 3, 3, 5, 7, 1.5, 3, 3, 3, 3, 3]
  f*.ctrl.k2:      [3, 3, 3, 5, 7, 1.5, 3, 3, 3, 3, 3]
  f*.ctrl.k3:      [2, 2, 2, 5, 7, 1, 2, 2, 2, 2, 2]
  f*.ctrl.gamma1:  [100, 100, 100, 100, 100, 100, 30, 300, 100, 100, 100]
  f*.ctrl.gamma2:  [100, 100, 100, 100, 100, 100, 30, 300, 100, 100, 100]
  f*.ctrl.Gamma1:  [3, 3, 3, 3, 3, 3, 3, 3, 1, 10, 3]
  f*.ctrl.Gamma2:  [3, 3, 3, 3, 3, 3, 3, 3, 1, 10, 3]
  f*.ctrl.Gamma3:  [3, 3, 3, 3, 3, 3, 3, 3, 1, 10, 3]
  f*.ctrl.thrust_governor: ["off", "off", "off", "off", "off", "off", "off", "off", "off", "off", scale]
