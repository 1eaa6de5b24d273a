# A closed system made only of FMUs (the project's quadrotor and test models, built by
# `quadform fmu build`), ME and CS, with one SSP-style linear transformation (ssp_linear):
# the SSP round trip of tests/ssp runs on it. `--set 'air.kind=cs' --set 'demo.kind=cs'` makes
# every component Co-Simulation (what fmpy's simulate_ssp runs).
name: fmu_system
description: "tunable -> 42 y + 0.5 [N] -> quadrotor thrust and vertical disturbance; stair counter and tunable -> typesdemo"
time: {stop: 2, step: 0.001}
log: {every: 0.01}
blocks:
  src:
    type: fmu
    params:
      path: "@tunable_fmi2.fmu"
      kind: cs
      port_map: {inputs: {}, outputs: {y: y}}
      parameters: {k: 0.5, b: 0.2, offset: 0.1}
  thrust: {type: "ssp_linear", params: {factor: 42.0, offset: 0.5, unit_in: "1", unit_out: N}}
  air:
    type: fmu
    params:
      path: "@quadrotor_fmi2.fmu"
      kind: me
      port_map: {inputs: {u: F, dz: d_3}, outputs: {p: [x, y, z], v: [vx, vy, vz]}}
      parameters: {m: 4.34, x0: 1.0, z0: 0.5}
  count:
    type: fmu
    params: {path: "@stair_fmi2.fmu", kind: cs, port_map: {inputs: {}, outputs: {counter: counter}}}
  demo:
    type: fmu
    params:
      path: "@typesdemo_fmi2.fmu"
      kind: me
      port_map: {inputs: {real_in: real_in, int_in: int_in}, outputs: {real_out: real_out, int_out: int_out, x: x}}
      parameters: {bool_in: true, enum_in: Fast, label: hello}
connections:
  - src.y -> thrust.u, demo.real_in
  - thrust.y -> air.u, air.dz
  - count.counter -> demo.int_in
