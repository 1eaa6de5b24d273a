# Three cases: a good one, one that starts out of the measurement range (fails at t = 0, no
# metrics) and one whose reference leads f1 out of range during the run (fails at t > 0 with
# partial metrics).
scenario: tiny_formation.yaml
name: tiny_failing
zip:
  f1.plant.p0: [[4, 3, 2], [40, 0, 5], [4, 3, 2]]
  f1.ref.value: [[4, 3, 5], [4, 3, 5], [40, 3, 5]]
  time.stop: [0.2, 0.2, 4.0]
