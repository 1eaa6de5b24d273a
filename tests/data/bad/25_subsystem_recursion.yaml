# expect: 7: subsystem 'loop' contains itself
name: x
time: {stop: 1, step: 0.01}
subsystems:
  loop:
    blocks:
      inner: {type: loop}
blocks:
  l: {type: loop}
