# The fair safety study (issue 17), design "rest": the 1000 draws of montecarlo_safety.yaml
# (same seed: followers at rest anywhere in Assumption 2), without censoring and on the same
# draws for every variant of the proposed controller:
#   solo: true        each follower runs on its own (the other removed), so R1 and R2 each get
#                     their own outcome (a run of both stops at the first follower's violation)
#   same_draws: true  every grid point below takes the same 1000 draws
#   grid              guarded (paper_safe, the default) / literal (none) x thrust governor off
#                     (the paper) / scale (the saturation-aware option, blocks/proposed.py)
# Every follower row holds the cause record of blocks/safety.py (cause, forced_margin, F_peak,
# thrust_high_s, tilt_peak_deg, speed_peak, guard_s, ...). RB-SMC: montecarlo_fair_rbsmc.yaml.
# Run: quadform sweep scenarios/montecarlo_fair.yaml --out out/sweeps/montecarlo_fair; tools/safety_study.py
extends: montecarlo_safety.yaml
name: montecarlo_fair
description: "Fair safety study, followers at rest, l(0) in (r_a, r_c): guarded/literal x governor off/scale, uncensored"
solo: true
random:
  n: 200            # the README's run (case r draws as case r of montecarlo_safety.yaml: n = 1000 extends it)
  same_draws: true
grid:
  f*.ctrl.guards: [paper_safe, none]
  f*.ctrl.thrust_governor: ["off", scale]
