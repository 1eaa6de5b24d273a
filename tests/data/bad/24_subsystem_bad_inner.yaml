# expect: 12: no inner block 'ctl'
name: x
time: {stop: 1, step: 0.01}
subsystems:
  air:
    inputs: {F: sat.F}
    outputs: {u: sat.u}
    blocks:
      sat: {type: thrust_saturation}
blocks:
  c: {type: constant, params: {value: 50, unit: N}}
  a1: {type: air, params: {ctl.k: 1}}
connections: [c.y -> a1.F]
