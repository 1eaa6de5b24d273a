# expect: 6: parameter 'm' expects a number > 0
name: x
time: {stop: 1, step: 0.01}
blocks:
  plant: {type: quadrotor, params:
      {m: heavy}}
