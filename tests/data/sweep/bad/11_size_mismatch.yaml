# expect: 5: needs scalar bounds or lists of 3 values
scenario: ../tiny_formation.yaml
random:
  n: 2
  f1.plant.p0: {uniform: [[0, 0], [1, 1]], size: 3}
