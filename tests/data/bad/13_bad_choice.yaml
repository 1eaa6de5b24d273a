# expect: 5: parameter 'kind' expects one of 'sinusoid', 'constant', 'random'
name: x
time: {stop: 1, step: 0.01}
blocks:
  d: {type: disturbance, params: {kind: gust}}
