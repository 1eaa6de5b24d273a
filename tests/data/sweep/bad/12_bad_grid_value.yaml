# expect: 4: parameter 'kp' expects
scenario: ../tiny_formation.yaml
grid:
  f*.ctrl.kp: [1.0, fast]
