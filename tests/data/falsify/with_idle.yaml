# near_leader.yaml plus a drawn value that cannot change the margin (the summary's t_ss):
# its Sobol' indices must be zero.
name: falsify_with_idle
scenario: ../../../scenarios/paper_iv_a_rbsmc.yaml
set:
  time.stop: 2
  f*.sensor.on_violation: flag
random:
  n: 10
  f1.plant.p0: {uniform: [[16, 0, 5], [20, 0, 9]]}
  summary.t_ss: {uniform: [0.5, 1.5]}
