# expect: 5: unknown parameter 'mass'
name: x
time: {stop: 1, step: 0.01}
blocks:
  plant: {type: quadrotor, params: {mass: 4.0}}
