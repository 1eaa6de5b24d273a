# expect: 7: constraint: expected one of distance, value
scenario: ../tiny_formation.yaml
random:
  n: 2
  f1.plant.m: {uniform: [4, 5]}
constraints:
  - angle: {between: [leader.p, f1.plant.p], within: [0, 1]}
