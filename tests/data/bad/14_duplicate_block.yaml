# expect: 6: duplicate key 'c'
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: 1}}
  c: {type: constant, params: {value: 2}}
