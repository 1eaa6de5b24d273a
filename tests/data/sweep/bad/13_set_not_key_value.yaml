# expect: 4: expected KEY=VALUE
scenario: ../tiny_formation.yaml
set:
  - time.stop
