# expect: 2: missing 'time'
name: x
blocks: {c: {type: constant, params: {value: 1}}}
