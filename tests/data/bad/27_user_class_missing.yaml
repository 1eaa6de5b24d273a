# expect: 5: cannot import module 'mypkg.blocks'
name: x
time: {stop: 1, step: 0.01}
blocks:
  b: {type: "mypkg.blocks:MyBlock"}
