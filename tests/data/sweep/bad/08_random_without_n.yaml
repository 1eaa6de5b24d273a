# expect: 3: 'n' (number of draws) must be an integer >= 1
scenario: ../tiny_formation.yaml
random:
  f1.plant.m: {uniform: [4, 5]}
