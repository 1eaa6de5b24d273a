# expect: 5: invalid YAML
scenario: ../tiny_formation.yaml
grid:
  f1.ctrl.kp: [1, 2
