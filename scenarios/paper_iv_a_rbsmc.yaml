# Section IV-A flown by the RB-SMC baseline (blocks/rbsmc.py) instead of the proposed
# controller: same leader, initial positions, desired formation, disturbances and saturation.
# The sensor only measures (on_violation: flag), since the baseline has no range guarantee.
# Used by scenarios/montecarlo_safety_rbsmc.yaml to compare safety statistics.
extends: paper_iv_a.yaml
description: "Section IV-A with the RB-SMC baseline"
blocks:
  f1: {type: follower_rbsmc, params: {ctrl.psi_d: {$delete: true}}}   # the RB-SMC has no psi_d
  f2: {type: follower_rbsmc, params: {ctrl.psi_d: {$delete: true}}}
