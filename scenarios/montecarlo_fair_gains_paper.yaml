# Table 1's steady-state error (rms_e1_ss, t >= 8 s, the paper's initial condition) for each
# setting of montecarlo_fair_gains.yaml (same zip, same order): the other side of the trade-off.
# Run: quadform sweep scenarios/montecarlo_fair_gains_paper.yaml --out out/sweeps/montecarlo_fair_gains_paper
scenario: paper_iv_a.yaml
name: montecarlo_fair_gains_paper
description: "Table 1's steady-state error for each setting of montecarlo_fair_gains.yaml"
set:
  f*.sensor.on_violation: flag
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
