# expect: 8: formation.plant: no block 'plant9'
name: x
time: {stop: 1, step: 0.01}
blocks:
  leader: {type: leader_iv_a}
formation:
  - {name: R1, leader: leader,
     plant: plant9}
