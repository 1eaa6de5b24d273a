# expect: 5: low must be <= high
scenario: ../tiny_formation.yaml
random:
  n: 2
  f1.plant.m: {uniform: [5, 4]}
