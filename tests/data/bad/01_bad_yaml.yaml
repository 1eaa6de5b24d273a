# expect: 4: invalid YAML
name: x
time: {stop: 1, step: 0.01}
blocks: {a: {type: constant, params: {value: [1, 2}}
