# expect: 5: 'size' must be an integer >= 1
scenario: ../tiny_formation.yaml
random:
  n: 2
  f1.d.amplitude: {uniform: [0, 1], size: 0}
