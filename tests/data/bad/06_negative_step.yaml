# expect: 3: time.step: expected a number > 0
name: x
time: {stop: 1, step: -0.01}
blocks: {c: {type: constant, params: {value: 1}}}
