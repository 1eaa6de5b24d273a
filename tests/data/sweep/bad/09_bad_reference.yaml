# expect: 7: block 'leader' has no output or parameter 'q'
scenario: ../tiny_formation.yaml
random:
  n: 2
  f1.plant.p0: {uniform: [0, 5], size: 3}
constraints:
  - distance: {between: [leader.q, f1.plant.p], within: [2, 15]}
