# expect: 5: parameter 'psi0' expects a number: not a number or arithmetic expression
name: x
time: {stop: 1, step: 0.01}
blocks:
  leader: {type: leader_iv_a, params: {psi0: "__import__('os')"}}
