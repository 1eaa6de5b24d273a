# expect: 5: missing 'type'
name: x
time: {stop: 1, step: 0.01}
blocks:
  plant: {params: {m: 1}}
