# expect: 8: unit mismatch: c.y is in 'kg' but sat.F expects 'N'
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: 50, unit: kg}}
  sat: {type: thrust_saturation}
connections:
  - c.y -> sat.F
