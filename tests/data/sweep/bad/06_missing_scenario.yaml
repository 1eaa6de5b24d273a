# expect: 2: missing 'scenario'
name: nothing
grid:
  f1.ctrl.kp: [1, 2]
