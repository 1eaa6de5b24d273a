# expect: 3: seed: expected an integer >= 0
scenario: ../tiny_formation.yaml
seed: -4
