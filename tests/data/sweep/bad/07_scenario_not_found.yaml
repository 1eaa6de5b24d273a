# expect: 2: no such file
scenario: ../no_such_scenario.yaml
