# expect: 4: unknown key 'grd'
scenario: ../tiny_formation.yaml
set: {time.stop: 0.1}
grd:
  f*.ctrl.kp: [1, 2]
