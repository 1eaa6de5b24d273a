# expect: 4: unknown top-level key 'blokcs'
name: x
time: {stop: 1, step: 0.01}
blokcs: {}
