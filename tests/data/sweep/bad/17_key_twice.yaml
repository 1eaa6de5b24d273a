# expect: 6: f*.ctrl.kp is already varied in 'grid'
scenario: ../tiny_formation.yaml
grid:
  f*.ctrl.kp: [1, 2]
zip:
  f*.ctrl.kp: [1, 2]
