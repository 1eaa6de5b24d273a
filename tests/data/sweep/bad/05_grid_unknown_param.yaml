# expect: 4: unknown parameter 'kq9'
scenario: ../tiny_formation.yaml
grid:
  f1.ctrl.kq9: [1, 2]
