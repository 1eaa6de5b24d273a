# expect: 5: unknown block type 'quadrotr'
name: x
time: {stop: 1, step: 0.01}
blocks:
  plant: {type: quadrotr}
