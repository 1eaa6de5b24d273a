# expect: 3: solver.method: expected 'rk4' or 'solve_ivp', got 'euler'
name: x
solver: {method: euler}
time: {stop: 1, step: 0.01}
blocks: {c: {type: constant, params: {value: 1}}}
