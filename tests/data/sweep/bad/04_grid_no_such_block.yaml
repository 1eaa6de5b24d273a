# expect: 4: no block matches 'f9'
scenario: ../tiny_formation.yaml
grid:
  f9.ctrl.kp: [1, 2]
