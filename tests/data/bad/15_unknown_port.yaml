# expect: 8: 'c' has no output port 'out'; its outputs are: y
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: 1.0}}
  g: {type: gain}
connections:
  - c.out -> g.u
