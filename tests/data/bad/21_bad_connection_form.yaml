# expect: 7: connection 42: expected
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: 1.0}}
connections:
  - 42
