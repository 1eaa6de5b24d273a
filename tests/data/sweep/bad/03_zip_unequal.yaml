# expect: 5: zipped lists must have equal lengths
scenario: ../tiny_formation.yaml
zip:
  f*.ctrl.kp: [1, 2, 3]
  f*.ctrl.kd: [1, 2]
