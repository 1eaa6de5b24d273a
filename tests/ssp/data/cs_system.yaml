# fmu_system.yaml with every component Co-Simulation, no connection transformation and only
# Real/Boolean parameters: what fmpy's simulate_ssp runs (FMI 2 CS only; it applies no
# LinearTransformation and cannot set Enumeration or String parameters). The fmpy reference of
# tests/ssp/test_fmpy_reference.py.
extends: fmu_system.yaml
description: "fmu_system, all Co-Simulation, no transformation (the quadrotor falls freely)"
log: {every: 0.001}
blocks:
  thrust: {$delete: true}
  air: {params: {kind: cs, port_map: {inputs: {$replace: {}}}}}
  demo: {params: {kind: cs, parameters: {$replace: {bool_in: true}}}}
