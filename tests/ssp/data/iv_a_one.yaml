# Section IV-A with one follower (f2 removed, with its wires and its formation entry) and 3 s:
# what tests/ssp/test_ssp_iv_a.py exports block by block as FMUs (7 exports instead of 13).
extends: ../../../scenarios/paper_iv_a.yaml
description: "Section IV-A, leader and follower f1 only, 3 s"
time: {stop: 3.0}
blocks:
  f2: {$delete: true}
formation:
  - {name: R1, leader: leader, plant: f1.plant, sensor: f1.sensor, controller: f1.ctrl, saturation: f1.sat}
