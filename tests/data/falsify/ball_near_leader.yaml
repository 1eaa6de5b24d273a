# Falsification over a uniform_ball draw: Section IV-A with the RB-SMC for 2 s, follower f1 started
# in the shell 1 m <= |p0 - p_leader(0)| <= 3 m around the leader (the shipped Monte Carlo files
# draw positions this way). The part of the shell inside r_a = 2 m (27 % of its volume) is unsafe
# from t = 0: the falsifier, searching the shell's spherical coordinates, must find it.
name: falsify_ball_near_leader
scenario: ../../../scenarios/paper_iv_a_rbsmc.yaml
set:
  time.stop: 2
  f*.sensor.on_violation: flag
random:
  n: 10
  f1.plant.p0: {uniform_ball: {center: leader.p, radius: [1, 3]}}
