# expect: 8: shape mismatch: c.y is vector[3] in N but sat.F expects scalar in N
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: [1, 2, 3], unit: N}}
  sat: {type: thrust_saturation}
connections:
  - c.y -> sat.F
