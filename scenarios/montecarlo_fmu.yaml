# Monte Carlo on the exported airframe FMU (paper_iv_a_fmu.yaml: both follower plants are
# @quadrotor_fmi2.fmu, Model Exchange): the disturbances of montecarlo_safety.yaml (amplitudes
# 0.5-1.5 of the paper's, any phase) on Section IV-A's initial conditions and airframe; the
# proposed controller. The FMU blocks are the same in every case, so a sweep worker reads,
# extracts and loads each FMU once and instantiates it afresh per case (quadform/sweep/patch.py).
# Run: quadform sweep scenarios/montecarlo_fmu.yaml --report
name: montecarlo_fmu
description: "Monte Carlo on the airframe FMU: disturbance amplitudes and phases"
scenario: paper_iv_a_fmu.yaml
seed: 20261224
set:
  # a violation of r_a < l < r_c is flagged (metric 'safe' = false) instead of stopping the run
  f*.sensor.on_violation: flag
random:
  n: 200
  f1.d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f1.d.phase: {uniform: [0, 2*pi], size: 3}
  f1.tau_d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f1.tau_d.phase: {uniform: [0, 2*pi], size: 3}
  f2.d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f2.d.phase: {uniform: [0, 2*pi], size: 3}
  f2.tau_d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f2.tau_d.phase: {uniform: [0, 2*pi], size: 3}
