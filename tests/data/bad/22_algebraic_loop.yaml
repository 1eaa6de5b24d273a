# expect: algebraic loop: s.y -> g.u, g.y -> s.u2
name: x
time: {stop: 1, step: 0.01}
blocks:
  c: {type: constant, params: {value: 1.0}}
  s: {type: sum}
  g: {type: gain, params: {k: 0.5}}
connections: [c.y -> s.u1, g.y -> s.u2, s.y -> g.u]
