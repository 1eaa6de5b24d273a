# expect: 10: input sat.F is driven twice: by a.y (first at line 9) and by b.y
name: x
time: {stop: 1, step: 0.01}
blocks:
  a: {type: constant, params: {value: 30, unit: N}}
  b: {type: constant, params: {value: 40, unit: N}}
  sat: {type: thrust_saturation}
connections:
  - a.y -> sat.F
  - b.y -> sat.F
