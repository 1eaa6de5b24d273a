# expect: 8: no draw in 20 tries satisfied the constraint distance
scenario: ../tiny_formation.yaml
random:
  n: 2
  max_tries: 20
  f1.plant.p0: {uniform_ball: {center: leader.p, radius: 1}}
constraints:
  - distance: {between: [leader.p, f1.plant.p], within: [2, 15]}
  - distance: {between: [leader.p, f1.plant.p0], within: [f1.sensor.r_a, f1.sensor.r_c]}
