# expect: 6: unknown distribution 'uniformly'
scenario: ../tiny_formation.yaml
random:
  n: 3
  f1.plant.m:
    uniformly: [4, 5]
