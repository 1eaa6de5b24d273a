# expect: 3: time: missing 'step'
name: x
time: {stop: 1}
blocks: {c: {type: constant, params: {value: 1}}}
