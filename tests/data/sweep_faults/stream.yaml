# 100000 cases (the limit), each drawn under a constraint (one scenario load per draw): drawn
# all before the first case runs, they would take half an hour. Every case interrupts the sweep.
scenario: formation_crash.yaml
name: stream
set: {c.mode: interrupt}
random:
  n: 100000
  f1.plant.p0: {uniform_ball: {center: leader.p, radius: [0, 8]}}
constraints:
  - distance: {between: [leader.p, f1.plant.p], within: [f1.sensor.r_a, f1.sensor.r_c]}
