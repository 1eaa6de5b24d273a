# Table 1 of the paper: steady-state RMS of e1 (t >= 8 s) of R1 and R2 under three gain sets
# (k1, k2, k3) = (3, 3, 2), (5, 5, 5), (7, 7, 7), applied to both followers of Section IV-A.
# Run: quadform sweep scenarios/table1.yaml --report   (3 cases of 20 s; see the column rms_e1_ss)
name: table1
description: "Table 1: RMS of e1 at steady state for three sets of design parameters"
scenario: paper_iv_a.yaml
zip:
  f*.ctrl.k1_bar: [3, 5, 7]
  f*.ctrl.k2: [3, 5, 7]
  f*.ctrl.k3: [2, 5, 7]
