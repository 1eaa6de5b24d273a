# The same 1000 cases as montecarlo_safety.yaml (same seed), literal controller.
# Monte Carlo study of the safety conditions r_a < l(t) < r_c (Section II-D) around Section IV-A:
# 1000 runs, each with random initial positions of f1 and f2 within Assumption 2
# (r_a < l(0) < r_c from the leader's position at t = 0, and above the ground, z(0) >= 0),
# small random initial roll and pitch, random disturbance amplitudes and phases, and the
# plant's mass and inertia off by up to +-10 % (the controllers keep the nominal values).
# Run: quadform sweep scenarios/montecarlo_safety.yaml --report   (1000 cases of 20 s)
name: montecarlo_safety_literal
description: "Monte Carlo of montecarlo_safety.yaml with the literal controller (guards: none)"
scenario: paper_iv_a.yaml
seed: 20240611
set:
  # a violation of r_a < l < r_c is flagged (metric 'safe' = false) instead of stopping the run
  f*.sensor.on_violation: flag
  # the controller as printed (typo fixes only, no guards)
  f*.ctrl.guards: none
random:
  n: 1000
  max_tries: 1000
  # initial positions: uniform in the ball of radius r_c = 15 m around the leader at t = 0;
  # the constraints below redraw those too close (l <= r_a) or below the ground
  f1.plant.p0: {uniform_ball: {center: leader.p, radius: 15}}
  f2.plant.p0: {uniform_ball: {center: leader.p, radius: 15}}
  # small initial roll and pitch (+-0.1 rad ~ 5.7 deg), yaw 0
  f1.plant.q0: {uniform: [[-0.1, -0.1, 0], [0.1, 0.1, 0]]}
  f2.plant.q0: {uniform: [[-0.1, -0.1, 0], [0.1, 0.1, 0]]}
  # disturbances d = A sin(omega t + phase): amplitudes 0.5-1.5 of the paper's, any phase
  f1.d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f1.d.phase: {uniform: [0, 2*pi], size: 3}
  f1.tau_d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f1.tau_d.phase: {uniform: [0, 2*pi], size: 3}
  f2.d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f2.d.phase: {uniform: [0, 2*pi], size: 3}
  f2.tau_d.amplitude: {uniform: [0.5, 1.5], size: 3}
  f2.tau_d.phase: {uniform: [0, 2*pi], size: 3}
  # model uncertainty: the plant's m and J within +-10 % of the nominal (paper) values
  f1.plant.m: {factor: [0.9, 1.1]}
  f1.plant.J: {factor: [0.9, 1.1]}
  f2.plant.m: {factor: [0.9, 1.1]}
  f2.plant.J: {factor: [0.9, 1.1]}
constraints:
  # Assumption 2: r_a < l_j(0) < r_c (f1 with f1's sensor, f2 with f2's)
  - distance: {between: [leader.p, f*.plant.p], within: [f*.sensor.r_a, f*.sensor.r_c]}
  # above the ground at t = 0
  - value: {of: f*.plant.p, index: 2, min: 0}
