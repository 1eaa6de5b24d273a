# expect: 8: no block named 'k'
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: 1.0}}
  g: {type: gain}
connections:
  - k.y -> g.u
