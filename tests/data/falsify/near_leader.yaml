# Falsification test: Section IV-A with the RB-SMC (it runs on outside r_a < l < r_c) for 2 s with follower f1 started in the box
# x in [16, 20], y = 0, z in [5, 9] m; the leader starts at [20, 0, 9], so the corner of the box
# within r_a = 2 m of it is unsafe from t = 0 (l(0) < r_a): the falsifier must find it.
name: falsify_near_leader
scenario: ../../../scenarios/paper_iv_a_rbsmc.yaml
set:
  time.stop: 2
  f*.sensor.on_violation: flag
random:
  n: 10
  f1.plant.p0: {uniform: [[16, 0, 5], [20, 0, 9]]}
