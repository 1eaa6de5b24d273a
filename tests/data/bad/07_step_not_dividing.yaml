# expect: 3: not a whole number of steps
name: x
time: {stop: 1, step: 0.3}
blocks: {c: {type: constant, params: {value: 1}}}
