# expect: 5: parameter 'p0' expects a list of 3 numbers
name: x
time: {stop: 1, step: 0.01}
blocks:
  plant: {type: quadrotor, params: {p0: [1, 2]}}
