# expect: 5: factor needs a block parameter
scenario: ../tiny_formation.yaml
random:
  n: 2
  f1.plant.mass: {factor: [0.9, 1.1]}
