# A sweep over a scenario without formation: one row per case, no follower.
scenario: ../../../scenarios/hover_pd.yaml
name: hover
set: {time.stop: 0.2}
grid:
  ctrl.kp: [1.0, 2.0]
