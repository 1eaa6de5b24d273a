# expect: 5: log: interval 0.015 s is not a whole multiple of the step 0.01 s
name: x
time: {stop: 1, step: 0.01}
blocks: {c: {type: constant, params: {value: 1}}}
log: {every: 0.015}
