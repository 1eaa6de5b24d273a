# expect: unconnected input: sat.F
name: x
time: {stop: 1, step: 0.01}
blocks:
  sat: {type: thrust_saturation}
