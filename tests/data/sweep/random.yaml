# Random initial positions of both followers around the leader's position at t = 0, redrawn
# until r_a < l(0) < r_c and z(0) >= 3 m (the leader hovers at z = 5 m: many draws are rejected),
# plus mass uncertainty and disturbance amplitudes; 12 short cases.
scenario: tiny_formation.yaml
name: tiny_random
seed: 7
set: [time.stop=0.1, summary.t_ss=0.05]
random:
  n: 12
  f1.plant.p0: {uniform_ball: {center: leader.p, radius: [0, 8]}}
  f2.plant.p0: {uniform_ball: {center: leader.p, radius: [0, 8]}}
  f*.plant.m: {factor: [0.9, 1.1]}
  f1.d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f2.ctrl.kp: {choice: [1.5, 2.0, 3.0]}
constraints:
  - distance: {between: [leader.p, f*.plant.p], within: [f*.sensor.r_a, f*.sensor.r_c]}
  - require: {value: {of: f*.plant.p0, index: 2, min: 3}}
