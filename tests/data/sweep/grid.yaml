# Grid x zip over the tiny formation scenario (4 cases), short runs.
scenario: tiny_formation.yaml
name: tiny_grid
set: {time.stop: 0.4, summary.t_ss: 0.2}
grid:
  f*.ctrl.kp: [1.5, 3.0]
zip:
  f1.ref.value: [[4, 3, 5], [4, 2, 5]]
  f2.ref.value: [[4, -3, 5], [4, -2, 5]]
